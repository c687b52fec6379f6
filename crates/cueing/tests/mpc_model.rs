//! The condensed MPC against independent truth: step-by-step simulation of model (11), the KKT
//! conditions of QP (17), the DARE residual, and the small-angle sign convention against the
//! exact specific force.

use cueing::channel::{Channel, ChannelKind, ChannelModel};
use cueing::mpc::ChannelMpc;
use cueing::riccati::{dare_residual, solve_dare};
use cueing::{CueingConfig, QpStatus, Strategy};
use nalgebra::{DMatrix, DVector, Rotation3, Vector3};
use scenario::STANDARD_GRAVITY_MPS2 as G;

fn pseudo_random(seed: u64, n: usize) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn condensed_prediction_equals_step_by_step_simulation_over_the_nonuniform_horizon() {
    let cfg = CueingConfig::default();
    for kind in ChannelKind::ALL {
        let mpc = ChannelMpc::new(kind, &cfg).unwrap();
        let nx = mpc.n_states();
        let nz = mpc.gamma[0].ncols();
        let nu = mpc.channel.dofs.len();
        let x0 = DVector::from_vec(pseudo_random(1, nx));
        let z = DVector::from_vec(pseudo_random(2, nz));
        // simulate (11): Δu is z's block at move steps, zero between them
        let mut x = x0.clone();
        let mut j = 0;
        for (i, step) in mpc.steps.iter().enumerate() {
            let du = if cfg.moves.get(j) == Some(&i) {
                j += 1;
                z.rows((j - 1) * nu, nu).into_owned()
            } else {
                DVector::zeros(nu)
            };
            x = &step.a * &x + &step.b * du;
            let condensed = &mpc.phi[i + 1] * &x0 + &mpc.gamma[i + 1] * &z;
            let err = (&condensed - &x).amax() / (1.0 + x.amax());
            assert!(err < 1e-10, "{kind:?} step {}: {err}", i + 1);
        }
        assert_eq!(mpc.steps.len(), 80);
        let horizon: f64 = mpc.steps.iter().map(|s| s.step_s).sum();
        assert!((horizon - 7.1).abs() < 1e-12);
    }
}

#[test]
fn continuous_channel_model_realises_the_small_angle_specific_force() {
    // the tilt DOF drives the otolith with −gθ (pitch) and +gφ (roll)
    let cfg = CueingConfig::default();
    let lon = Channel::new(ChannelKind::Longitudinal, true);
    let lat = Channel::new(ChannelKind::Lateral, true);
    assert_eq!(lon.cues[0].pos[2], -G);
    assert_eq!(lat.cues[0].pos[2], G);
    assert!(ChannelModel::build(&lon, &cfg).is_ok());
}

#[test]
fn small_angle_cue_matches_exact_specific_force_for_small_tilts() {
    // exact: f = Rᵀ(a − g_vec), R = Rz(ψ) Ry(θ) Rx(φ), g_vec = (0, 0, −g)
    for &(phi, theta) in &[(0.01, 0.0), (0.0, 0.01), (-0.02, 0.015), (0.005, -0.01)] {
        let a = Vector3::new(0.7, -0.4, 0.2);
        let r = Rotation3::from_euler_angles(phi, theta, 0.0);
        // the platform accelerates in its own (head) axes in the channel model
        let a_world = r * a;
        let f = r.inverse() * (a_world - Vector3::new(0.0, 0.0, -G));
        let state = cueing::plant::PlatformState {
            pos: [0.0, 0.0, 0.0, 0.0, 0.0, phi, theta, 0.0],
            vel: [0.0; 8],
            acc: [0.0, 0.0, a.x, a.y, a.z, 0.0, 0.0, 0.0],
        };
        let cue = cueing::sim::simulator_cue(&state);
        let small = (phi.abs() + theta.abs()).powi(2) * G;
        assert!(
            (cue[0] - f.x).abs() < small + 1e-12,
            "fx {} vs {}",
            cue[0],
            f.x
        );
        assert!(
            (cue[1] - f.y).abs() < small + 1e-12,
            "fy {} vs {}",
            cue[1],
            f.y
        );
        assert!(
            (cue[2] - (f.z - G)).abs() < small + 1e-12,
            "fz {} vs {}",
            cue[2],
            f.z - G
        );
        // nose up (θ < 0) cues forward acceleration
        if theta < 0.0 {
            let up = cueing::plant::PlatformState {
                pos: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, theta, 0.0],
                ..Default::default()
            };
            assert!(cueing::sim::simulator_cue(&up)[0] > 0.0);
        }
    }
}

/// Checks KKT of min ½zᵀHz + fᵀz, l ≤ Az ≤ u with signed duals λ (>0 upper, <0 lower).
fn kkt_residuals(
    h: &DMatrix<f64>,
    f: &[f64],
    a: &DMatrix<f64>,
    l: &[f64],
    u: &[f64],
    z: &[f64],
    dual: &[f64],
) -> (f64, f64, f64) {
    let z = DVector::from_column_slice(z);
    let lam = DVector::from_column_slice(dual);
    let grad = h * &z + DVector::from_column_slice(f) + a.transpose() * &lam;
    let scale = 1.0 + (h * &z).amax().max(DVector::from_column_slice(f).amax());
    let stationarity = grad.amax() / scale;
    let az = a * &z;
    let mut primal: f64 = 0.0;
    let mut comp: f64 = 0.0;
    for i in 0..a.nrows() {
        let width = 1.0 + u[i].abs().min(1e6).max(l[i].abs().min(1e6));
        primal = primal.max((l[i] - az[i]).max(az[i] - u[i]).max(0.0) / width);
        // λ>0 only at the upper bound, λ<0 only at the lower bound
        let gap = if lam[i] > 0.0 {
            (u[i] - az[i]).abs()
        } else {
            (az[i] - l[i]).abs()
        };
        comp = comp.max(lam[i].abs() * gap.min(1e6) / width);
    }
    (stationarity, primal, comp)
}

#[test]
fn qp_solution_satisfies_kkt_of_the_condensed_problem() {
    for strategy in [
        Strategy::Normal,
        Strategy::Braking,
        Strategy::InvariantP,
        Strategy::ZeroTerminal,
    ] {
        let cfg = CueingConfig {
            strategy,
            ..CueingConfig::default()
        };
        let mut mpc = ChannelMpc::new(ChannelKind::Longitudinal, &cfg).unwrap();
        // a moving platform and a strong sustained reference: many active constraints
        let organ = vestibular::Perception::new(&cfg.vestibular.model(), 0.01).unwrap();
        mpc.assemble_state(&[0.5, 0.05, -0.02], &[0.3, 0.02, 0.0], organ.state());
        let out = mpc.solve(0.0, &|_, r: &mut [f64]| {
            r[0] = 1.2;
            r[1] = 0.0;
        });
        assert_eq!(out.status, QpStatus::Solved, "{strategy:?}");
        let p = &mpc.problem;
        let (f, lo, hi) = mpc.last_qp_vectors();
        let (st, pr, co) = kkt_residuals(
            &p.h,
            f,
            &p.a,
            lo,
            hi,
            &mpc.last_solution.z,
            &mpc.last_solution.dual,
        );
        assert!(
            st < 1e-6 && pr < 1e-7 && co < 1e-6,
            "{strategy:?}: stationarity {st:e}, primal {pr:e}, complementarity {co:e}"
        );
        let active = mpc
            .last_solution
            .dual
            .iter()
            .filter(|d| d.abs() > 1e-6)
            .count();
        assert!(
            active > 0,
            "{strategy:?}: the test should exercise active constraints"
        );
    }
}

#[test]
fn terminal_weight_solves_the_dare() {
    let cfg = CueingConfig {
        strategy: Strategy::NormalP,
        ..CueingConfig::default()
    };
    let mpc = ChannelMpc::new(ChannelKind::Lateral, &cfg).unwrap();
    let coarse = mpc.steps.last().unwrap();
    let nx = mpc.n_states();
    let nu = mpc.channel.dofs.len();
    let q = DMatrix::from_diagonal(&DVector::from_fn(nx, |i, _| if i < 6 { 1.0 } else { 0.0 }));
    let r = DMatrix::identity(nu, nu) * 0.1;
    let p = solve_dare(&coarse.a, &coarse.b, &q, &r).unwrap();
    assert!(dare_residual(&coarse.a, &coarse.b, &q, &r, &p) < 1e-9);
    assert!(p.clone().symmetric_eigen().eigenvalues.min() > -1e-9);
}
