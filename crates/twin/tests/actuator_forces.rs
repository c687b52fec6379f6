//! The twin's reported actuator forces and measured rates against independent truth: the
//! rigid-body inverse dynamics (`mechanism::InverseDynamics`, from the URDF inertias) of the
//! twin's own measured motion, and closed forms on reduced cases.
//!
//! Before the fix each reported force was the last Rapier substep's impulse: on the 2 Hz heave
//! at the legs' speed limit up to 7.36 kN off (RMS 5.2 kN), error = −7 190…−7 260 N·s/m × the
//! leg's own extension rate (−7 260…−7 420 on urban, rails −1 320), and at rest the measured
//! heave rate read +3.3 mm/s.

use std::path::PathBuf;

use mechanism::{InverseDynamics, Mechanism, Pose6, Pose8};
use twin::{Twin, TwinConfig};

const NAMES: [&str; 8] = [
    "rail_x", "rail_y", "leg1", "leg2", "leg3", "leg4", "leg5", "leg6",
];

fn mechanism() -> Mechanism {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    Mechanism::load(p).unwrap()
}

/// The twin settled for `seconds` at `pose`.
fn settled_at(m: &Mechanism, pose: &Pose8, seconds: f64) -> Twin {
    let mut t = Twin::new(m, TwinConfig::default()).unwrap();
    t.run_command(pose, &[0.0; 8], seconds).unwrap();
    t
}

/// A trajectory of the 8 DOFs: position at time t (s), DOF coordinates.
type Path8 = dyn Fn(f64) -> [f64; 8];

/// Position, velocity and acceleration of `p` at `t` (central differences of the closed form).
fn pva(p: &Path8, t: f64) -> ([f64; 8], [f64; 8], [f64; 8]) {
    let h = 1e-4;
    let (a, b, c) = (p(t - h), p(t), p(t + h));
    (
        b,
        std::array::from_fn(|d| (c[d] - a[d]) / (2.0 * h)),
        std::array::from_fn(|d| (c[d] - 2.0 * b[d] + a[d]) / (h * h)),
    )
}

/// What the twin did, physics step by physics step: `q[n]` the measured DOFs at the end of step
/// n (`q[0]` before the first), `f[n]` the actuator forces it reported for step n − 1 → n
/// (`f[0]` unused), `legs[n]` the leg lengths.
#[derive(Default)]
struct Record {
    dt: f64,
    q: Vec<[f64; 8]>,
    f: Vec<[f64; 8]>,
    legs: Vec<[f64; 6]>,
}

impl Record {
    fn start(t: &Twin) -> Self {
        let m = t.measure();
        Self {
            dt: t.config.physics_dt_s,
            q: vec![m.pose.dofs()],
            f: vec![[0.0; 8]],
            legs: vec![m.leg_lengths_m],
        }
    }

    fn push(&mut self, t: &Twin) {
        let m = t.measure();
        let f = t.actuator_forces_n();
        self.q.push(m.pose.dofs());
        self.f.push(std::array::from_fn(|k| f[k]));
        self.legs.push(m.leg_lengths_m);
    }
}

/// Drives `t` along `path` for `seconds`, one physics step per call, the setpoint of each step
/// the path's constant-acceleration extrapolation from the step's start.
fn record(t: &mut Twin, path: &Path8, seconds: f64) -> Record {
    let dt = t.config.physics_dt_s;
    let mut r = Record::start(t);
    for n in 0..(seconds / dt).round() as usize {
        let (p, v, a) = pva(path, n as f64 * dt);
        t.run_trajectory(&p, &v, &a, dt).unwrap();
        r.push(t);
    }
    r
}

/// Per actuator: the largest and RMS error of the reported force against the inverse dynamics,
/// the fitted coefficient c (N·s/m) of error = c · (own extension rate) + b, and the largest
/// truth and own rate seen.
#[derive(Debug, Default, Clone, Copy)]
struct Stats {
    max_err: f64,
    rms_err: f64,
    c: f64,
    max_truth: f64,
    max_rate: f64,
}

/// One physics step: the inverse dynamics' forces, the reported ones, the actuators' rates.
type Sample = ([f64; 8], [f64; 8], [f64; 8]);

/// Each step's reported forces beside the inverse dynamics of the measured motion over that
/// step, from step `skip` on. Rapier integrates positions with the velocity after each
/// substep's impulse (symplectic Euler, s substeps per step): with ū_n = (q_{n+1} − q_n)/dt the
/// step's mean velocity and a_n the acceleration its impulse gives, ū_{n+1} − ū_n = dt·((1−α)
/// a_n + α a_{n+1}), α = (s+1)/(2s); the combination (ū_{n+1} + ū_n − 2ū_{n−1})/(3dt) is a_n
/// exactly for s = 3 and accelerations linear in time (the plain central difference would lag
/// by dt/6). Positions at the step's middle, rates its mean velocity.
fn samples(m: &Mechanism, r: &Record, skip: usize) -> Vec<Sample> {
    let id = InverseDynamics::new(m);
    let dt = r.dt;
    (skip.max(1)..r.q.len() - 2)
        .map(|n| {
            let (qm, q0, q1, q2) = (r.q[n - 1], r.q[n], r.q[n + 1], r.q[n + 2]);
            let q: [f64; 8] = std::array::from_fn(|d| 0.5 * (q0[d] + q1[d]));
            let qd: [f64; 8] = std::array::from_fn(|d| (q1[d] - q0[d]) / dt);
            let qdd: [f64; 8] =
                std::array::from_fn(|d| (q2[d] - 3.0 * q0[d] + 2.0 * qm[d]) / (3.0 * dt * dt));
            let truth = id.actuator_forces_n(m, &q, &qd, &qdd).unwrap();
            let rate: [f64; 8] = std::array::from_fn(|k| {
                if k < 2 {
                    qd[k]
                } else {
                    (r.legs[n + 1][k - 2] - r.legs[n][k - 2]) / dt
                }
            });
            (truth, r.f[n + 1], rate)
        })
        .collect()
}

/// [`Stats`] of `samples` averaged over consecutive windows of `window` steps.
fn stats(samples: &[Sample], window: usize) -> [Stats; 8] {
    let mut out = [Stats::default(); 8];
    // per actuator: Σ1, Σx, Σy, Σxx, Σxy of the fit and Σy² for the RMS
    let mut sums = [[0.0f64; 6]; 8];
    for w in samples.chunks_exact(window) {
        let mean = |f: &dyn Fn(&Sample) -> f64| w.iter().map(f).sum::<f64>() / window as f64;
        for k in 0..8 {
            let truth = mean(&|s| s.0[k]);
            let e = mean(&|s| s.1[k]) - truth;
            let rate = mean(&|s| s.2[k]);
            let s = &mut out[k];
            s.max_err = s.max_err.max(e.abs());
            s.max_truth = s.max_truth.max(truth.abs());
            s.max_rate = s.max_rate.max(rate.abs());
            let f = &mut sums[k];
            f[0] += 1.0;
            f[1] += rate;
            f[2] += e;
            f[3] += rate * rate;
            f[4] += rate * e;
            f[5] += e * e;
        }
    }
    for k in 0..8 {
        let [n, sx, sy, sxx, sxy, syy] = sums[k];
        out[k].rms_err = (syy / n).sqrt();
        let var = sxx - sx * sx / n;
        out[k].c = if var > 1e-9 * n {
            (sxy - sx * sy / n) / var
        } else {
            0.0
        };
    }
    out
}

fn compare(m: &Mechanism, r: &Record, skip: usize) -> [Stats; 8] {
    stats(&samples(m, r, skip), 1)
}

fn print(label: &str, s: &[Stats; 8]) {
    eprintln!("{label}:");
    for (k, st) in s.iter().enumerate() {
        eprintln!(
            "  {:7} max err {:7.1} N  rms {:6.1} N  c {:7.1} N·s/m  (|truth| ≤ {:8.1} N, |rate| ≤ {:.3})",
            NAMES[k], st.max_err, st.rms_err, st.c, st.max_truth, st.max_rate
        );
    }
}

/// A smooth start: 0 → 1 over `ramp_s` (zero slope and curvature at both ends).
fn envelope(t: f64, ramp_s: f64) -> f64 {
    let x = (t / ramp_s).clamp(0.0, 1.0);
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

/// Heave at 2 Hz with the amplitude that takes the fastest leg to `leg_speed` m/s.
fn heave_path(m: &Mechanism, leg_speed: f64) -> Box<Path8> {
    let w = 2.0 * std::f64::consts::PI * 2.0;
    let up = mechanism::Twist {
        linear: [0.0, 0.0, 1.0],
        angular: [0.0; 3],
    };
    let per_z = m
        .leg_velocities(&Pose6::default(), &up)
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    let amp = leg_speed / (w * per_z);
    Box::new(move |t| {
        let mut p = [0.0; 8];
        p[4] = amp * envelope(t, 0.5) * (w * t).sin();
        p
    })
}

/// Every DOF at once, slower: rails, translations and rotations at unrelated frequencies, the
/// rails within their force limits.
fn mixed_path() -> Box<Path8> {
    const A: [f64; 8] = [0.3, 0.25, 0.05, 0.04, 0.03, 0.05, 0.05, 0.08];
    const F: [f64; 8] = [0.4, 0.5, 0.7, 0.9, 1.1, 0.8, 0.6, 0.5];
    Box::new(|t| {
        let e = envelope(t, 0.5);
        std::array::from_fn(|d| A[d] * e * (2.0 * std::f64::consts::PI * F[d] * t + d as f64).sin())
    })
}

/// Per leg (and rail) within `tolerance_n`, no residual proportional to the own rate.
fn assert_within(s: &[Stats; 8], tolerance_n: [f64; 8], c_limit: f64) {
    for k in 0..8 {
        assert!(
            s[k].max_err <= tolerance_n[k],
            "{}: {:.1} N off (tolerance {} N)",
            NAMES[k],
            s[k].max_err,
            tolerance_n[k]
        );
        assert!(
            s[k].c.abs() <= c_limit,
            "{}: error ∝ rate, c = {:.1} N·s/m",
            NAMES[k],
            s[k].c
        );
    }
}

#[test]
fn leg_forces_match_inverse_dynamics_within_150_n_on_a_2_hz_heave_up_to_the_leg_speed_limit() {
    let m = mechanism();
    let limit = m.legs[0].velocity_limit_mps;
    let mut t = settled_at(&m, &Pose8::default(), 1.0);
    let r = record(&mut t, &*heave_path(&m, limit), 2.5);
    let s = compare(&m, &r, 250);
    print("2 Hz heave at the leg speed limit", &s);
    for st in &s[2..] {
        assert!(
            st.max_rate > 0.95 * limit,
            "leg speed reached {}",
            st.max_rate
        );
        assert!(st.max_truth > 7e3, "dynamic load {}", st.max_truth);
    }
    // the rails only hold the base: a few newtons
    assert_within(
        &s,
        [20.0, 20.0, 150.0, 150.0, 150.0, 150.0, 150.0, 150.0],
        150.0,
    );
    // the force the monitor judges is the same number: 8.2 kN here, far from the 15 kN limit
    assert!(!t.monitor.has(twin::BreachKind::LegForce));
}

#[test]
fn leg_and_rail_forces_match_inverse_dynamics_on_a_mixed_motion() {
    let m = mechanism();
    let mut t = settled_at(&m, &Pose8::default(), 1.0);
    let r = record(&mut t, &*mixed_path(), 3.0);
    let s = compare(&m, &r, 250);
    print("every DOF at once", &s);
    assert!(s[0].max_truth > 5e3 && s[1].max_truth > 5e3, "rails loaded");
    assert_within(&s, [150.0; 8], 150.0);
}

/// The closed loop on urban (its first 30 s: braking to a stop, pulling away, the left turn), the twin stepped physics
/// step by physics step as a live motion controller runs it.
#[test]
fn leg_and_rail_forces_match_inverse_dynamics_on_urban() {
    use cueing::Plant;
    struct Recording {
        plant: twin::TwinPlant,
        r: Record,
    }
    impl Plant for Recording {
        fn measure(&self) -> cueing::PlatformState {
            self.plant.measure()
        }
        fn step(&mut self, cmd: &[f64; 8]) -> Result<cueing::PlantTick, cueing::CueingError> {
            loop {
                let tick = self.plant.step_servo(cmd)?;
                self.r.push(&self.plant.twin);
                if let Some(tick) = tick {
                    return Ok(tick);
                }
            }
        }
        fn name(&self) -> &'static str {
            "twin"
        }
    }
    let m = mechanism();
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/urban.toml");
    let trace = scenario::Scenario::load(&path)
        .unwrap()
        .trace_for(Some(30.0))
        .unwrap();
    // the per-axis MPC's motion (the coupled default runs rail Y out to 2.3 m, where an f32
    // position's rounding alone is ±290 N per physics step: the per-tick bound below holds it)
    let cfg = cueing::CueingConfig {
        constraints: cueing::Constraints::Boxes,
        braking: cueing::config::BrakingLaw::paper(),
        ..cueing::CueingConfig::default()
    };
    let plant = twin::plant_for(&cfg, &m, &[], trace.ts_s).unwrap();
    let r = Record::start(&plant.twin);
    let mut rec = Recording { plant, r };
    cueing::run_on(&trace, &cfg, &mut rec, &m, 0, &mut |_, _| {}).unwrap();
    let all = samples(&m, &rec.r, 1);
    let s = stats(&all, 1);
    print("urban, 30 s, per physics step", &s);
    // The rail carriages run out to 1.9 m, where an f32 position's rounding (1.2e-7 m) makes
    // a step's acceleration uncertain by ±0.04 m/s², ±270 N on the rail's 7 t; over a cueing
    // tick (5 steps) it is a fifth of that.
    let ticks = stats(&all[4..], 5);
    print("urban, 30 s, per cueing tick", &ticks);
    eprintln!(
        "steps stepped substep by substep: {}",
        rec.plant.twin.substepped_steps()
    );
    assert!(s[0].max_truth > 5e3, "rail X loaded by the braking");
    assert_within(
        &s,
        [
            f64::INFINITY,
            150.0,
            150.0,
            150.0,
            150.0,
            150.0,
            150.0,
            150.0,
        ],
        150.0,
    );
    assert_within(&ticks, [150.0; 8], 150.0);
}

/// Held still at neutral and at an offset, tilted pose: the legs carry the machine's weight as
/// the statics of the URDF say, to a tenth of a percent.
#[test]
fn static_leg_forces_match_inverse_dynamics_to_a_tenth_of_a_percent() {
    let m = mechanism();
    let id = InverseDynamics::new(&m);
    let poses = [
        Pose8::default(),
        Pose8 {
            rail_x: 0.5,
            rail_y: -0.3,
            hexapod: Pose6 {
                x: 0.05,
                y: -0.04,
                z: 0.03,
                roll: 0.05,
                pitch: -0.04,
                yaw: 0.1,
            },
        },
    ];
    for pose in poses {
        // the rails settle within 0.1 % in about 5 s
        let mut t = settled_at(&m, &pose, 6.0);
        let mut mean = [0.0; 8];
        let mut q = [0.0; 8];
        let n = 100;
        for _ in 0..n {
            let meas = t.run_command(&pose, &[0.0; 8], 0.002).unwrap();
            let f = t.actuator_forces_n();
            for k in 0..8 {
                mean[k] += f[k] / n as f64;
                q[k] += meas.pose.dofs()[k] / n as f64;
            }
        }
        let truth = id.actuator_forces_n(&m, &q, &[0.0; 8], &[0.0; 8]).unwrap();
        eprintln!("{pose:?}\n  twin {mean:.2?}\n  id   {truth:.2?}");
        for k in 2..8 {
            let rel = (mean[k] - truth[k]).abs() / truth[k].abs();
            assert!(rel <= 1e-3, "{}: {} N vs {} N", NAMES[k], mean[k], truth[k]);
        }
        for k in 0..2 {
            assert!(
                mean[k].abs() < 2.0,
                "{} holds {} N at rest",
                NAMES[k],
                mean[k]
            );
        }
    }
}

/// At rest the measured rates carry no offset: Rapier's own velocities read +3.3 mm/s of heave
/// there (the stabilisation sweeps' correction velocities), the twin's are the positions'.
#[test]
fn measured_velocities_at_rest_are_below_ten_micrometres_per_second() {
    let m = mechanism();
    let mut t = settled_at(&m, &Pose8::default(), 2.0);
    let n = 500;
    let mut mean = [0.0f64; 8];
    let mut rms = [0.0f64; 8];
    let mut peak = [0.0f64; 8];
    for _ in 0..n {
        let rates = t
            .run_command(&Pose8::default(), &[0.0; 8], 0.002)
            .unwrap()
            .rates;
        for d in 0..8 {
            mean[d] += rates[d] / n as f64;
            rms[d] += rates[d] * rates[d] / n as f64;
            peak[d] = peak[d].max(rates[d].abs());
        }
    }
    let rms = rms.map(f64::sqrt);
    let e = |v: &[f64; 8]| v.map(|x| format!("{x:.1e}")).join(" ");
    eprintln!(
        "at rest over 1 s: mean {}\n  rms {}\n  peak {}",
        e(&mean),
        e(&rms),
        e(&peak)
    );
    for d in 0..8 {
        assert!(mean[d].abs() <= 1e-5, "{}: mean {:e}", NAMES[d], mean[d]);
    }
    // the heave rate sample by sample. Single samples peak at one f32 quantum of the
    // positions over the 2 ms step (heave 1.1e-4 m/s: the platform sits 2 m up, x / y
    // 2.4e-5–2.9e-5 from the orientation's rounding); rapier3d-f64 removes that at 1.75× the
    // cost of a step (137 µs against 77 µs, measured side by side), so the twin stays f32.
    // Reported rates are not filtered: a filter would add the lag the MPC's observer avoids.
    assert!(rms[4] <= 1e-5, "heave rate rms {:e}", rms[4]);
}

/// A rail move with the hexapod held at neutral: each rail's force is the mass it carries times
/// the acceleration of that mass's centre (X: every moving link; Y: all but the X carriage),
/// the centre from the simulated links' poses and the URDF's masses — nothing else acts along
/// a rail. (The hexapod sways on its legs under the rail's acceleration: the carried mass times
/// the carriage's own acceleration is off by up to 1.2 kN here.)
#[test]
fn rail_force_is_the_carried_mass_times_its_centres_acceleration() {
    let m = mechanism();
    let moving = |n: &str| {
        n.starts_with("rail_")
            || n.starts_with("leg")
            || ["hexapod_base", "platform", "cabin", "seat", "head"].contains(&n)
    };
    for axis in 0..2 {
        let carried = |n: &str| moving(n) && (axis == 0 || n != "rail_x_carriage");
        let links: Vec<(String, f64, nalgebra::Point3<f64>)> = m
            .robot
            .links
            .iter()
            .filter(|l| carried(&l.name) && l.inertial.mass.value > 0.0)
            .map(|l| {
                let o = &l.inertial.origin.xyz;
                (
                    l.name.clone(),
                    l.inertial.mass.value,
                    nalgebra::Point3::new(o[0], o[1], o[2]),
                )
            })
            .collect();
        let mass: f64 = links.iter().map(|l| l.1).sum();
        let centre = |t: &Twin| -> f64 {
            let poses = t.link_poses();
            links
                .iter()
                .map(|(name, mk, com)| {
                    let (_, p) = poses.iter().find(|(n, _)| n == name).unwrap();
                    mk * (p * com)[axis]
                })
                .sum::<f64>()
                / mass
        };
        let mut t = settled_at(&m, &Pose8::default(), 1.0);
        let dt = t.config.physics_dt_s;
        // 0.4 m out and back in 2 s, smoothly started: peak acceleration ≈ 2 m/s²
        let path = move |s: f64| {
            let mut p = [0.0; 8];
            p[axis] = 0.2 * (1.0 - (std::f64::consts::PI * s).cos()) * envelope(s, 0.3);
            p
        };
        let mut x = vec![centre(&t)];
        let mut f = vec![0.0];
        for n in 0..1000 {
            let (p, v, a) = pva(&path, n as f64 * dt);
            t.run_trajectory(&p, &v, &a, dt).unwrap();
            x.push(centre(&t));
            f.push(t.actuator_forces_n()[axis]);
        }
        let (mut worst, mut peak) = (0.0f64, 0.0f64);
        for n in 50..x.len() - 2 {
            // the acceleration over step n → n+1 (see `compare`)
            let a = (x[n + 2] - 3.0 * x[n] + 2.0 * x[n - 1]) / (3.0 * dt * dt);
            worst = worst.max((f[n + 1] - mass * a).abs());
            peak = peak.max((mass * a).abs());
        }
        eprintln!(
            "{}: {mass:.0} kg, peak {peak:.0} N, worst error {worst:.1} N",
            NAMES[axis]
        );
        assert!(peak > 1e4, "the rail was loaded ({peak} N)");
        assert!(worst <= 150.0, "{}: {worst} N off", NAMES[axis]);
    }
}
