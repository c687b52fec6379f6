//! The coupled hexapod MPC (`constraints = "legs"`): it is the four channel MPCs when no leg is
//! near its stroke, it keeps every commanded pose inside the machine's leg strokes where the
//! per-axis MPC leaves them, its linearisation error stays inside the margin it keeps, and the
//! active-set and clarabel backends agree on its QPs.

use std::path::PathBuf;

use cueing::config::BrakingLaw;
use cueing::coupled::HexapodMpc;
use cueing::plant::IdealPlant;
use cueing::{run_on, Constraints, CueingConfig, QpBackend, RunResult, Strategy};
use mechanism::{Mechanism, Pose8};
use scenario::{Scenario, VehicleTrace};

/// A scenario by its path under `scenarios/`, without `.toml`.
fn trace(path: &str, seconds: f64) -> VehicleTrace {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(format!("{path}.toml"));
    Scenario::load(p).unwrap().trace_for(Some(seconds)).unwrap()
}

/// The MPC alone on the ideal plant: no safety filter, so what is asserted of the poses is
/// the MPC's own doing.
fn run_ideal(trace: &VehicleTrace, cfg: &CueingConfig, m: &Mechanism) -> RunResult {
    let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
    let cfg = CueingConfig {
        safety_filter: false,
        ..cfg.clone()
    };
    run_on(trace, &cfg, &mut plant, m, 0, &mut |_, _| {})
        .unwrap()
        .0
}

/// The coupled MPC with the paper's braking law (the default halves its gains) and the
/// `stop:2.5` preview these tests were measured with: with the default's `manoeuvre` the
/// normal strategy (no braking law, so not recursively feasible) meets 72 infeasible QPs in
/// slalom's first 6 s.
fn legs(strategy: Strategy) -> CueingConfig {
    CueingConfig {
        strategy,
        constraints: Constraints::Legs,
        braking: BrakingLaw::paper(),
        preview: cueing::Preview::Stop {
            tau_s: cueing::config::DEFAULT_PREVIEW_TAU_S,
        },
        ..CueingConfig::default()
    }
}

/// The per-channel MPC of the paper, with the default's preview and filter.
fn boxes() -> CueingConfig {
    CueingConfig {
        constraints: Constraints::Boxes,
        braking: BrakingLaw::paper(),
        ..CueingConfig::default()
    }
}

/// Per tick, the largest distance of a leg past its stroke (m; ≤ 0 inside).
fn worst_leg_excess_m(m: &Mechanism, r: &RunResult) -> Vec<f64> {
    r.ticks
        .iter()
        .map(|t| {
            let pose = Pose8::from_dofs(&t.platform.pos).hexapod;
            let lengths = m.inverse(&pose).lengths_m;
            m.legs
                .iter()
                .zip(lengths)
                .map(|(leg, l)| {
                    let (lo, hi) = leg.length_range_m();
                    (lo - l).max(l - hi)
                })
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect()
}

#[test]
fn coupled_mpc_equals_the_four_channel_mpcs_on_a_machine_whose_legs_never_limit() {
    // the bundled machine with strokes of ±10 m and a tilt threshold of 30 °/s, far above
    // this drive's tilt rates: no leg or tilt row can bind, so the coupled QP is the four
    // channel QPs side by side and must give their commands
    let mut roomy = Mechanism::bundled().clone();
    for leg in &mut roomy.legs {
        leg.stroke_m = (leg.stroke_m.0 - 10.0, leg.stroke_m.1 + 10.0);
        leg.velocity_limit_mps *= 100.0;
    }
    let trace = trace("slalom", 4.0);
    let no_tilt_bound = CueingConfig {
        tilt_rate_limit_dps: 30.0,
        ..boxes()
    };
    let boxes = run_ideal(&trace, &no_tilt_bound, Mechanism::bundled());
    let coupled = run_ideal(
        &trace,
        &CueingConfig {
            constraints: Constraints::Legs,
            ..no_tilt_bound.clone()
        },
        &roomy,
    );
    let mut moved: f64 = 0.0;
    for (a, b) in boxes.ticks.iter().zip(&coupled.ticks) {
        for d in 0..8 {
            moved = moved.max(a.command[d].abs());
            assert!(
                (a.command[d] - b.command[d]).abs() <= 1e-9,
                "t={} dof {d}: boxes {} coupled {}",
                a.t_s,
                a.command[d],
                b.command[d]
            );
        }
    }
    assert!(moved > 0.1, "the drive moved the platform");
}

#[test]
fn leg_constraints_keep_every_pose_inside_the_strokes_where_per_axis_boxes_leave_them() {
    // slalom: the per-axis normal strategy drives legs past their stroke from 2.3 s on
    let trace = trace("slalom", 6.0);
    let m = Mechanism::bundled();
    let boxes = run_ideal(
        &trace,
        &CueingConfig {
            strategy: Strategy::Normal,
            ..boxes()
        },
        m,
    );
    let outside = worst_leg_excess_m(m, &boxes)
        .iter()
        .filter(|e| **e > 1e-9)
        .count();
    assert!(
        outside > 10,
        "the per-axis MPC left the strokes on {outside} ticks"
    );
    for strategy in [Strategy::Normal, Strategy::Braking] {
        let r = run_ideal(&trace, &legs(strategy), m);
        let worst = worst_leg_excess_m(m, &r)
            .into_iter()
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            worst <= 0.0,
            "{strategy:?}: a leg {worst} m past its stroke"
        );
        let s = r.summary();
        assert_eq!(
            (s.qp.infeasible, s.qp.fallback_braking),
            (0, 0),
            "{strategy:?}"
        );
        // and it still cues: the perceived lateral force follows the vehicle's
        assert!(s.fidelity[1].correlation.unwrap() > 0.6, "{strategy:?}");
    }
}

#[test]
fn linearisation_error_of_the_plans_stays_inside_the_margin_the_leg_rows_keep() {
    let trace = trace("slalom", 6.0);
    // the per-axis normal strategy in leg space, and the default
    for cfg in [legs(Strategy::Normal), CueingConfig::default()] {
        // the closed loop of `run`, driven here so the MPC can be asked about its plan each tick
        let mut worst = (0.0f64, 0.0f64);
        let mut mpc = HexapodMpc::new(&cfg, Mechanism::bundled()).unwrap();
        // a direct loop: the ideal plant is the model, so states follow the plans
        let reference = cueing::sim::perceive_vehicle(&trace, &cfg).unwrap();
        let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
        let mut perception =
            vestibular::Perception::new(&cfg.vestibular.model(), trace.ts_s).unwrap();
        for k in 0..trace.len() {
            let s = plant.measure();
            for ch in mpc.channels_mut() {
                let pos: Vec<f64> = ch.channel.dofs.iter().map(|d| s.pos[d.index()]).collect();
                let vel: Vec<f64> = ch.channel.dofs.iter().map(|d| s.vel[d.index()]).collect();
                ch.assemble_state(&pos, &vel, perception.state());
            }
            let axes: Vec<Vec<usize>> = mpc
                .channels()
                .iter()
                .map(|c| c.channel.cues.iter().map(|q| q.axis.index()).collect())
                .collect();
            let outs = mpc.solve(k as f64 * trace.ts_s, &|c, _, out: &mut [f64]| {
                for (o, a) in out.iter_mut().zip(&axes[c]) {
                    *o = reference[k][*a];
                }
            });
            if let Some((all, first_s)) = mpc.linearisation_error_m(1.0) {
                worst = (worst.0.max(all), worst.1.max(first_s));
            }
            let mut cmd = [0.0; 8];
            for (ch, out) in mpc.channels().iter().zip(&outs) {
                for (d, a) in ch.channel.dofs.iter().zip(&out.accel) {
                    cmd[d.index()] = *a;
                }
            }
            let tick = plant.step(&cmd);
            let cue = cueing::sim::simulator_cue(&tick);
            perception.step([cue[0], cue[1], cue[2]], [cue[3], cue[4], cue[5]]);
        }
        assert!(worst.0 > 0.0, "the plans moved the legs");
        // the first second decides what is applied: there the error is far inside the margin
        assert!(
            worst.1 < 0.1 * cfg.legs.margin_m,
            "first-second error {} m against a margin of {} m",
            worst.1,
            cfg.legs.margin_m
        );
        assert!(worst.0 < cfg.legs.margin_m, "horizon error {} m", worst.0);
    }
}

#[test]
fn active_set_and_clarabel_agree_on_the_coupled_qps() {
    // a 3.1 s horizon keeps clarabel (rebuilt every tick) quick; slalom's legs bind by 2.3 s
    let trace = trace("slalom", 3.0);
    let m = Mechanism::bundled();
    let short = CueingConfig {
        horizon: vec![
            cueing::config::HorizonSegment {
                step_s: 0.01,
                count: 10,
            },
            cueing::config::HorizonSegment {
                step_s: 0.1,
                count: 30,
            },
        ],
        moves: vec![0, 10, 20],
        // the paper's constant reference: it drives the legs to their rows within the 3 s
        preview: cueing::Preview::Constant,
        ..legs(Strategy::Normal)
    };
    let a = run_ideal(&trace, &short, m);
    let c = run_ideal(
        &trace,
        &CueingConfig {
            qp: QpBackend::Clarabel,
            ..short.clone()
        },
        m,
    );
    // the leg rows shape these QPs: the same MPC in `boxes` mode commands otherwise
    let boxes = run_ideal(
        &trace,
        &CueingConfig {
            constraints: Constraints::Boxes,
            ..short.clone()
        },
        m,
    );
    let shaped = a
        .ticks
        .iter()
        .zip(&boxes.ticks)
        .filter(|(x, y)| (0..8).any(|d| (x.command[d] - y.command[d]).abs() > 1e-3))
        .count();
    assert!(
        shaped > 10,
        "leg rows changed {shaped} ticks: the test tests nothing"
    );
    let mut worst: f64 = 0.0;
    for (x, y) in a.ticks.iter().zip(&c.ticks) {
        for d in 0..8 {
            worst = worst.max((x.command[d] - y.command[d]).abs());
        }
    }
    // each closed loop feeds its own solutions back: clarabel's 1e-8 tolerances grow over
    // 300 ticks, but stay far below the commands' size (≈ 1 m/s²)
    assert!(worst < 1e-3, "first moves differ by {worst}");
}

#[test]
fn constraints_mode_is_read_from_the_cueing_table_and_a_wrong_one_is_named() {
    let t: toml::Table = toml::from_str("constraints = \"legs\"").unwrap();
    assert_eq!(
        CueingConfig::from_table(&t).unwrap().constraints,
        Constraints::Legs
    );
    let t: toml::Table = toml::from_str("constraints = \"workspace\"").unwrap();
    let e = CueingConfig::from_table(&t).unwrap_err().to_string();
    assert!(e.contains("workspace") && e.contains("boxes"), "{e}");
    let t: toml::Table = toml::from_str("[legs]\nmargin_m = -0.1").unwrap();
    let e = CueingConfig::from_table(&t).unwrap_err().to_string();
    assert!(e.contains("legs.margin_m"), "{e}");
}

/// The body rates are those of the rotation itself, Rᵀ Ṙ by a central difference, and their
/// gradients are the rates' own finite differences.
#[test]
fn body_rates_are_the_rotations_own_and_their_gradients_its_derivatives() {
    use cueing::coupled::body_rates;
    use nalgebra::Rotation3;
    let rot = |p: &[f64; 6]| Rotation3::from_euler_angles(p[3], p[4], p[5]);
    for (pose, vel) in [
        (
            [0.0, 0.0, 0.0, 0.2, -0.3, 0.4],
            [0.0, 0.0, 0.0, 0.05, 0.02, 0.3],
        ),
        (
            [0.1, 0.0, 0.0, -0.4, 0.25, -1.0],
            [0.0, 0.0, 0.0, -0.1, 0.07, -0.2],
        ),
    ] {
        let h = 1e-6;
        let at = |t: f64| -> [f64; 6] { std::array::from_fn(|q| pose[q] + vel[q] * t) };
        let rdot = (rot(&at(h)).matrix() - rot(&at(-h)).matrix()) / (2.0 * h);
        let skew = rot(&pose).matrix().transpose() * rdot;
        let rates = body_rates(&pose, &vel);
        assert!(
            (rates[0].0 - skew[(2, 1)]).abs() < 1e-8,
            "{} {}",
            rates[0].0,
            skew[(2, 1)]
        );
        assert!(
            (rates[1].0 - skew[(0, 2)]).abs() < 1e-8,
            "{} {}",
            rates[1].0,
            skew[(0, 2)]
        );
        for (axis, (_, grad)) in rates.iter().enumerate() {
            for q in 0..6 {
                for k in 0..2 {
                    let bump = |d: f64| {
                        let (mut p, mut v) = (pose, vel);
                        if k == 0 {
                            p[q] += d
                        } else {
                            v[q] += d
                        }
                        body_rates(&p, &v)[axis].0
                    };
                    let fd = (bump(h) - bump(-h)) / (2.0 * h);
                    let g: f64 = grad
                        .iter()
                        .filter(|t| t.0 == q && t.1 == k)
                        .map(|t| t.2)
                        .sum();
                    assert!(
                        (g - fd).abs() < 1e-7,
                        "axis {axis} q {q} k {k}: {g} vs {fd}"
                    );
                }
            }
        }
    }
}

/// Largest |roll| or |pitch| body rate of a run's hexapod motion, deg/s.
fn peak_body_tilt_rate_dps(r: &RunResult) -> f64 {
    r.ticks
        .iter()
        .map(|t| {
            let p: [f64; 6] = Pose8::from_dofs(&t.platform.pos).hexapod.to_vector().into();
            let v: [f64; 6] = Pose8::from_dofs(&t.platform.vel).hexapod.to_vector().into();
            let [(wx, _), (wy, _)] = cueing::coupled::body_rates(&p, &v);
            wx.abs().max(wy.abs()).to_degrees()
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_tilt_rows_hold_the_felt_body_rates_under_the_threshold_where_euler_rate_boxes_do_not() {
    // slalom: the yaw rate's coupling takes the per-axis MPC's felt roll rate past 3 °/s
    let trace = trace("slalom", 12.0);
    let m = Mechanism::bundled();
    let boxes = run_ideal(&trace, &boxes(), m);
    let coupled = run_ideal(&trace, &CueingConfig::default(), m);
    let (b, c) = (
        peak_body_tilt_rate_dps(&boxes),
        peak_body_tilt_rate_dps(&coupled),
    );
    assert!(b > 3.05, "boxes {b}");
    assert!(c <= 3.0 + 1e-3, "coupled {c}");
}

#[test]
fn degenerate_braking_rows_do_not_cycle_the_warm_started_active_set() {
    // evasive_swerve's −5 m/s² brake at 8 s with the `manoeuvre` preview: two leg braking rows
    // that are one constraint on the working set's span each looked violated by 1.4e-9 once
    // the other bound, and swapped places until the 1 000-iteration limit (4 ticks from
    // 8.32 s; on the twin's slalom, 205 infeasible ticks followed)
    let trace = trace("drives/evasive_swerve", 9.0);
    let cfg = CueingConfig {
        preview: cueing::Preview::Manoeuvre {
            tau_s: cueing::config::DEFAULT_PREVIEW_TAU_S,
            confidence_tau_s: None,
        },
        ..CueingConfig::default()
    };
    let s = run_ideal(&trace, &cfg, Mechanism::bundled()).summary();
    assert_eq!(
        (s.qp.iteration_limit, s.qp.infeasible, s.qp.solved),
        (0, 0, 4 * trace.len()),
        "{:?}",
        s.qp
    );
    let iterations = s.channels[0].iterations.max;
    assert!(iterations < 100.0, "a tick took {iterations} iterations");
}
