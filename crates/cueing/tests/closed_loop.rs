//! Closed-loop behaviour on the ideal platform, checked against invariants on every tick.

use std::path::PathBuf;

use cueing::channel::ChannelKind;
use cueing::config::Dof;
use cueing::mpc::{ChannelMpc, Fallback};
use cueing::{run, CueingConfig, Mca, Preview, QpStatus, Strategy};
use nalgebra::DVector;
use scenario::Scenario;
use vestibular::Perception;

fn scenario(name: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{name}.toml"));
    Scenario::load(p).unwrap()
}

#[test]
fn braking_law_is_always_feasible_and_the_platform_never_leaves_table_i() {
    let cfg = CueingConfig {
        strategy: Strategy::Braking,
        ..CueingConfig::default()
    };
    for name in ["urban", "highway", "slalom"] {
        // the whole 50 s of each paper scenario, every tick
        let trace = scenario(name).vehicle;
        let result = run(&trace, &cfg, &mut |_, _| {}).unwrap();
        for t in &result.ticks {
            for c in &t.channels {
                assert_eq!(c.status, QpStatus::Solved, "{name} t={}", t.t_s);
            }
            for dof in Dof::ALL {
                let l = cfg.limits.get(dof);
                let d = dof.index();
                let s = &t.platform;
                assert!(
                    s.pos[d].abs() <= l.position * (1.0 + 1e-9),
                    "{name} t={} {dof:?} pos {}",
                    t.t_s,
                    s.pos[d]
                );
                assert!(
                    s.vel[d].abs() <= l.velocity * (1.0 + 1e-9),
                    "{name} t={} {dof:?} vel {}",
                    t.t_s,
                    s.vel[d]
                );
                assert!(
                    s.acc[d].abs() <= l.acceleration * (1.0 + 1e-9),
                    "{name} t={} {dof:?} acc {}",
                    t.t_s,
                    s.acc[d]
                );
                if dof.is_tilt() {
                    // tilt coordination stays under the perception threshold
                    assert!(s.vel[d].abs() <= cfg.tilt_rate_limit_radps() * (1.0 + 1e-6));
                }
            }
        }
        let summary = result.summary();
        assert_eq!(summary.qp.infeasible, 0);
        assert_eq!(summary.limit_violation_ticks, 0);
        // the cue is rendered, not just kept safe: closer to the car than a platform at rest
        for axis in [0, 1] {
            let still: f64 = (result
                .ticks
                .iter()
                .map(|t| t.vehicle_perceived[axis].powi(2))
                .sum::<f64>()
                / result.ticks.len() as f64)
                .sqrt();
            let rmse = summary.fidelity[axis].rmse;
            assert!(
                rmse < still || still < 1e-9,
                "{name} axis {axis}: RMSE {rmse} vs {still} at rest"
            );
        }
    }
}

#[test]
fn exact_plant_lands_on_the_mpc_one_step_prediction() {
    let cfg = CueingConfig::default();
    let trace = scenario("slalom").vehicle.window(3.0);
    let reference = cueing::sim::perceive_vehicle(&trace, &cfg).unwrap();
    let mut mpc = ChannelMpc::new(ChannelKind::Lateral, &cfg).unwrap();
    let mut plant = cueing::plant::IdealPlant::new(0.0, 0.01).unwrap();
    let mut per = Perception::new(&cfg.vestibular.model(), 0.01).unwrap();
    let dofs = mpc.channel.dofs.clone();
    for k in 0..trace.len() - 1 {
        let m = plant.measure();
        let pos: Vec<f64> = dofs.iter().map(|d| m.pos[d.index()]).collect();
        let vel: Vec<f64> = dofs.iter().map(|d| m.vel[d.index()]).collect();
        mpc.assemble_state(&pos, &vel, per.state());
        let x0 = mpc.state().clone();
        let out = mpc.solve(k as f64 * 0.01, &|_, r: &mut [f64]| {
            r[0] = reference[k][1];
            r[1] = reference[k][3];
        });
        assert_eq!(out.fallback, Fallback::None);
        let z = DVector::from_column_slice(&mpc.last_solution.z);
        let predicted = &mpc.phi[1] * &x0 + &mpc.gamma[1] * &z;
        let mut cmd = [0.0; 8];
        for (d, a) in dofs.iter().zip(&out.accel) {
            cmd[d.index()] = *a;
        }
        let now = plant.step(&cmd);
        let sim = cueing::sim::simulator_cue(&now);
        per.step([sim[0], sim[1], sim[2]], [sim[3], sim[4], sim[5]]);
        let next = plant.measure();
        for (j, d) in dofs.iter().enumerate() {
            assert!((predicted[2 * j] - next.pos[d.index()]).abs() < 1e-12);
            assert!((predicted[2 * j + 1] - next.vel[d.index()]).abs() < 1e-12);
        }
    }
}

#[test]
fn a_state_outside_the_box_is_infeasible_hard_and_solvable_soft() {
    let organ_state = Perception::new(&vestibular::Preset::ReymondKemeny.model(), 0.01).unwrap();
    for soft in [false, true] {
        let mut cfg = CueingConfig {
            strategy: Strategy::Normal,
            ..CueingConfig::default()
        };
        cfg.soft.enabled = soft;
        let mut mpc = ChannelMpc::new(ChannelKind::Vertical, &cfg).unwrap();
        // 0.3 m heave with 0.39 m/s upward: no acceleration within 5 m/s² keeps z under 0.2 m
        mpc.assemble_state(&[0.3], &[0.39], organ_state.state());
        let out = mpc.solve(0.0, &|_, r: &mut [f64]| r[0] = 0.0);
        if soft {
            assert_eq!(out.status, QpStatus::Solved);
            assert_eq!(out.fallback, Fallback::None);
        } else {
            assert_eq!(out.status, QpStatus::Infeasible);
            assert_eq!(out.fallback, Fallback::Braking);
            // braking decelerates at the limit, no further
            assert!((out.accel[0] + cfg.limits.z.acceleration).abs() < 1e-12);
        }
    }
}

/// The longitudinal channel's plan from one fixed state under `preview`, for the reference
/// `r(t) = scale(t)·(0.7, −0.01)`.
fn plan(preview: Preview, scale: &dyn Fn(f64) -> f64) -> Vec<f64> {
    let organ_state = Perception::new(&vestibular::Preset::ReymondKemeny.model(), 0.01).unwrap();
    let cfg = CueingConfig {
        preview,
        ..CueingConfig::default()
    };
    let mut mpc = ChannelMpc::new(ChannelKind::Longitudinal, &cfg).unwrap();
    mpc.assemble_state(&[0.2, 0.01, 0.0], &[0.1, 0.0, 0.01], organ_state.state());
    mpc.solve(0.0, &|t, r: &mut [f64]| {
        r[0] = 0.7 * scale(t);
        r[1] = -0.01 * scale(t);
    });
    mpc.last_solution.z.clone()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

#[test]
fn decay_preview_equals_the_oracle_on_a_reference_that_really_decays() {
    let tau = 2.5;
    // the oracle sees r(t) = r(0)·e^(−t/τ); the decay preview is told only r(0)
    let decay = plan(Preview::Decay { tau_s: tau }, &|t| (-t / tau).exp());
    let oracle = plan(Preview::Oracle, &|t| (-t / tau).exp());
    let diff = max_diff(&decay, &oracle);
    assert!(diff < 1e-6, "{diff}");
    // and it is not the constant preview's plan
    let apart = max_diff(&decay, &plan(Preview::Constant, &|_| 1.0));
    assert!(apart > 1e-3, "{apart}");
}

#[test]
fn a_preview_is_written_and_read_as_constant_oracle_decay_tau_or_stop_tau() {
    for (text, p) in [
        ("constant", Preview::Constant),
        ("oracle", Preview::Oracle),
        ("decay:2.5", Preview::Decay { tau_s: 2.5 }),
        ("stop:1.5", Preview::Stop { tau_s: 1.5 }),
    ] {
        assert_eq!(text.parse::<Preview>().unwrap(), p);
        assert_eq!(p.to_string(), text);
        let t: toml::Table = toml::from_str(&format!("preview = \"{text}\"")).unwrap();
        assert_eq!(CueingConfig::from_table(&t).unwrap().preview, p);
    }
    for bad in [
        "decay:0",
        "decay:-1",
        "decay:nan",
        "decay:inf",
        "decay:",
        "fade:2",
        "decay:1e9",
        "stop:0",
        "stop:",
        "stop",
    ] {
        let e = bad.parse::<Preview>().unwrap_err();
        assert!(e.contains("decay:TAU"), "{bad}: {e}");
    }
}

#[test]
fn oracle_preview_of_a_constant_reference_equals_the_constant_preview() {
    let diff = max_diff(
        &plan(Preview::Constant, &|_| 1.0),
        &plan(Preview::Oracle, &|_| 1.0),
    );
    assert!(diff < 1e-6, "{diff}");
}

#[test]
fn invariant_terminal_state_lies_under_the_washout_parabola() {
    let cfg = CueingConfig {
        strategy: Strategy::Invariant,
        ..CueingConfig::default()
    };
    let organ_state = Perception::new(&cfg.vestibular.model(), 0.01).unwrap();
    let mut mpc = ChannelMpc::new(ChannelKind::Longitudinal, &cfg).unwrap();
    mpc.assemble_state(&[1.0, 0.1, -0.05], &[0.6, 0.1, 0.0], organ_state.state());
    let x0 = mpc.state().clone();
    let out = mpc.solve(0.0, &|_, r: &mut [f64]| {
        r[0] = 1.5;
        r[1] = 0.0;
    });
    assert_eq!(out.status, QpStatus::Solved);
    let z = DVector::from_column_slice(&mpc.last_solution.z);
    let np = mpc.steps.len();
    let xn = &mpc.phi[np] * &x0 + &mpc.gamma[np] * &z;
    for (j, l) in mpc.limits.iter().enumerate() {
        let a_s = if j == 2 {
            cfg.invariant.alpha_s_radps2
        } else {
            cfg.invariant.a_s_mps2
        };
        let (p, v) = (xn[2 * j], xn[2 * j + 1]);
        // braking at a_s from v stops inside the stroke
        let stop = p + v * v.abs() / (2.0 * a_s);
        assert!(
            stop.abs() <= l.position * (1.0 + 1e-6),
            "dof {j}: p {p} v {v} stops at {stop}"
        );
    }
}

#[test]
fn classical_tilt_never_exceeds_the_tilt_rate_threshold_and_washes_out() {
    let cfg = CueingConfig {
        mca: Mca::Classical,
        ..CueingConfig::default()
    };
    let trace = scenario("step_surge").vehicle;
    let result = run(&trace, &cfg, &mut |_, _| {}).unwrap();
    let rate_limit = cfg.tilt_rate_limit_radps();
    let mut max_tilt: f64 = 0.0;
    for t in &result.ticks {
        // the scenario has no vehicle rotation, so pitch motion is pure tilt coordination
        assert!(t.platform.vel[Dof::Pitch.index()].abs() <= rate_limit * (1.0 + 1e-9));
        max_tilt = max_tilt.max(-t.platform.pos[Dof::Pitch.index()]);
    }
    // a sustained forward push tilts nose up (θ < 0 in this crate's convention)
    assert!(max_tilt > 0.05, "{max_tilt}");
    // the third-order high-pass brings the hexapod back towards neutral after the step ends
    let last = result.ticks.last().unwrap();
    let peak = result
        .ticks
        .iter()
        .map(|t| t.platform.pos[Dof::X.index()].abs())
        .fold(0.0, f64::max);
    assert!(last.platform.pos[Dof::X.index()].abs() < 0.5 * peak);
}

#[test]
fn the_state_observer_changes_nothing_on_the_exact_plant_and_filters_a_lagged_one() {
    // On the exact plant the model's one-tick prediction is the measurement, so any observer
    // gain gives the raw-feedback run; on a lagged plant a gain below one must differ.
    let trace = scenario("urban").vehicle.window(8.0);
    let run_with = |gain: f64, lag: f64| {
        let mut cfg = CueingConfig::default();
        cfg.plant_lag_s = lag;
        cfg.feedback.position_gain = gain;
        cfg.feedback.velocity_gain = gain;
        run(&trace, &cfg, &mut |_, _| {}).unwrap()
    };
    let (raw, filtered) = (run_with(1.0, 0.0), run_with(0.1, 0.0));
    let mut worst: f64 = 0.0;
    for (a, b) in raw.ticks.iter().zip(&filtered.ticks) {
        for d in 0..8 {
            worst = worst.max((a.command[d] - b.command[d]).abs());
        }
    }
    assert!(worst < 1e-9, "exact plant: commands differ by {worst}");
    let (raw, filtered) = (run_with(1.0, 0.1), run_with(0.1, 0.1));
    let differ = raw
        .ticks
        .iter()
        .zip(&filtered.ticks)
        .any(|(a, b)| (0..8).any(|d| (a.command[d] - b.command[d]).abs() > 1e-6));
    assert!(differ, "lagged plant: the observer had no effect");
}

#[test]
fn an_observer_gain_outside_zero_to_one_is_rejected_naming_the_field() {
    let mut cfg = CueingConfig::default();
    cfg.feedback.velocity_gain = 0.0;
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("feedback.velocity_gain"), "{e}");
}
