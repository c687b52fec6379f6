//! The safety filter: what it passes it passes bit for bit, what it changes lands on the
//! edge of the admissible set, and a hostile MCA behind it never takes the ideal platform to a
//! pose the mechanism cannot reach — checked by simulating the motion and testing every pose
//! with the mechanism's inverse kinematics, not by asking the filter.

use std::path::PathBuf;

use cueing::config::{Dof, Limits};
use cueing::plant::{IdealPlant, PlatformState};
use cueing::safety_filter::{braking_command, Admission, SafetyFilter, STROKE_MARGIN_M};
use cueing::{run_on, CueingConfig, RunResult};
use mechanism::{Mechanism, Pose8};
use scenario::Scenario;

const TS: f64 = 0.01;
const Z: usize = 4;

fn filter() -> SafetyFilter {
    SafetyFilter::new(Mechanism::bundled(), &Limits::default(), TS)
}

fn reachable(pos: &[f64; 8]) -> bool {
    Mechanism::bundled()
        .violations(&Pose8::from_dofs(pos))
        .is_empty()
}

/// The bundled mechanism with every leg stroke `margin_m` shorter at both ends (the joints'
/// limits as they are).
fn shrunk(margin_m: f64) -> Mechanism {
    Mechanism::bundled().with_margins(margin_m, 0.0)
}

/// The highest pure-heave position the legs reach, by bisection on the inverse kinematics.
fn heave_top_m() -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let mut p = [0.0; 8];
        p[Z] = mid;
        if reachable(&p) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// One tick of the double integrators, as the ideal exact plant steps.
fn step(s: &mut PlatformState, a: &[f64; 8]) {
    for d in 0..8 {
        s.pos[d] += s.vel[d] * TS + 0.5 * a[d] * TS * TS;
        s.vel[d] += a[d] * TS;
    }
}

fn max_acc() -> [f64; 8] {
    Dof::ALL.map(|d| Limits::default().get(d).acceleration)
}

/// Every pose of `cmd`'s tick and of the braking after it, simulated here, is reachable on
/// `m`.
fn stops_inside_of(m: &Mechanism, state: &PlatformState, cmd: &[f64; 8]) -> bool {
    let mut s = *state;
    step(&mut s, cmd);
    for _ in 0..200 {
        if !m.violations(&Pose8::from_dofs(&s.pos)).is_empty() {
            return false;
        }
        if s.vel.iter().all(|v| v.abs() < 1e-12) {
            return true;
        }
        let b = braking_command(&s.vel, &max_acc(), TS);
        step(&mut s, &b);
    }
    false
}

fn stops_inside(state: &PlatformState, cmd: &[f64; 8]) -> bool {
    stops_inside_of(Mechanism::bundled(), state, cmd)
}

#[test]
fn a_command_the_mechanism_can_absorb_passes_bit_for_bit() {
    let f = filter();
    let state = PlatformState::default();
    let cmd = [0.3, -0.2, 0.5, 0.4, -0.3, 0.01, -0.02, 0.03];
    let (out, what) = f.admit(&state, &cmd);
    assert_eq!(what, Admission::Passed);
    assert_eq!(out, cmd);
}

#[test]
fn heading_for_the_top_of_the_strokes_is_blended_to_the_edge_of_what_stops_inside() {
    let f = filter();
    let top = heave_top_m();
    assert!(top > 0.05 && top < 0.6, "heave top {top} m");
    // 4 cm below the top, rising at 0.4 m/s: 1.6 cm to stop at 5 m/s², so a further upward
    // push cannot stop in time
    let mut state = PlatformState::default();
    state.pos[Z] = top - 0.04;
    state.vel[Z] = 0.4;
    let mut cmd = [0.0; 8];
    cmd[Z] = 20.0;
    assert!(!stops_inside(&state, &cmd), "the raw command overshoots");
    let (out, what) = f.admit(&state, &cmd);
    let Admission::Blended { kept } = what else {
        panic!("{what:?}");
    };
    assert!((0.0..1.0).contains(&kept), "kept {kept}");
    assert!(
        stops_inside(&state, &out),
        "the filtered command stops inside"
    );
    assert!(
        stops_inside_of(&shrunk(STROKE_MARGIN_M), &state, &out),
        "and keeps its margin"
    );
    // the nearest on the segment: a little more of the MCA's command breaks the margin
    let brake = braking_command(&state.vel, &max_acc(), TS);
    let more = kept + 2.0 / 4096.0;
    let bolder: [f64; 8] = std::array::from_fn(|d| brake[d] + more * (cmd[d] - brake[d]));
    assert!(
        !stops_inside_of(&shrunk(STROKE_MARGIN_M), &state, &bolder),
        "kept {kept} is not the edge"
    );
}

#[test]
fn a_state_already_past_the_margin_is_stopped_and_walked_back_towards_neutral() {
    let f = filter();
    let mut state = PlatformState::default();
    // inside the stroke, but not by the filter's margin
    state.pos[Z] = heave_top_m() - 0.2 * STROKE_MARGIN_M;
    state.vel[Z] = 0.1;
    let (out, what) = f.admit(&state, &[0.0; 8]);
    assert_eq!(what, Admission::Recovering);
    // rising at 0.1 m/s, the walk back wants −0.5/s × its height: it decelerates at the limit
    assert_eq!(out[Z], -max_acc()[Z]);
    assert!(
        out.iter().enumerate().all(|(d, a)| d == Z || *a == 0.0),
        "{out:?}"
    );
    // and once stopped, it heads back down towards half its offset per second, within the limit
    state.vel[Z] = 0.0;
    let (out, _) = f.admit(&state, &[0.0; 8]);
    let wanted = (-0.5 * state.pos[Z] / TS).clamp(-max_acc()[Z], max_acc()[Z]);
    assert_eq!(out[Z], wanted);
    // heading back in at 0.5 m/s it is 5 mm lower, inside the margin, within the tick:
    // filtered as usual
    state.vel[Z] = -0.5;
    let (out, what) = f.admit(&state, &[0.0; 8]);
    assert_eq!((out, what), ([0.0; 8], Admission::Passed));
}

#[test]
fn non_finite_commands_are_never_admitted() {
    let f = filter();
    let mut cmd = [0.0; 8];
    cmd[Dof::Roll.index()] = f64::NAN;
    let (out, what) = f.admit(&PlatformState::default(), &cmd);
    assert!(what.intervened());
    assert!(out.iter().all(|a| a.is_finite()));
}

/// A hostile MCA (seeded random accelerations up to twice Table I's, held for random spells)
/// behind the filter: every pose the platform reaches is reachable, and the walk back from
/// outside is never needed (an admitted command always leaves braking admissible).
#[test]
fn behind_the_filter_a_random_mca_never_leaves_the_workspace() {
    let f = filter();
    let acc = max_acc();
    let mut seed: u64 = 0x5eed_cafe;
    let mut uniform = || {
        // xorshift64*: fixed seed, the same sequence on every machine
        seed ^= seed >> 12;
        seed ^= seed << 25;
        seed ^= seed >> 27;
        (seed.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut interventions, mut ticks) = (0, 0);
    for _run in 0..6 {
        let mut s = PlatformState::default();
        let mut cmd = [0.0; 8];
        for k in 0..600 {
            if k % 25 == 0 {
                cmd = std::array::from_fn(|d| (2.0 * uniform() - 1.0) * 2.0 * acc[d]);
            }
            let (out, what) = f.admit(&s, &cmd);
            assert_ne!(what, Admission::Recovering, "tick {k}: {s:?}");
            interventions += usize::from(what.intervened());
            step(&mut s, &out);
            assert!(reachable(&s.pos), "tick {k}: unreachable {:?}", s.pos);
            ticks += 1;
        }
    }
    // the test means something only if the MCA did push against the limits
    assert!(interventions > ticks / 20, "{interventions} of {ticks}");
}

fn drive(name: &str) -> scenario::VehicleTrace {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/drives")
        .join(format!("{name}.toml"));
    Scenario::load(p).unwrap().trace_for(None).unwrap()
}

fn unreachable_ticks(r: &RunResult) -> usize {
    r.ticks
        .iter()
        .filter(|t| !reachable(&t.platform.pos))
        .count()
}

/// On a country road the per-axis boxes of the paper's MPC command poses past the leg strokes;
/// behind the filter none reaches the plant, and the filter counts what it changed. The
/// default, the coupled MPC, stays inside without it.
#[test]
fn the_per_axis_mpc_on_a_country_road_stays_reachable_only_behind_the_filter_and_the_default_without(
) {
    let trace = drive("country_road");
    let run = |safety_filter: bool, constraints: cueing::Constraints| {
        let cfg = CueingConfig {
            safety_filter,
            constraints,
            braking: cueing::config::BrakingLaw::paper(),
            ..CueingConfig::default()
        };
        let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
        run_on(
            &trace,
            &cfg,
            &mut plant,
            Mechanism::bundled(),
            0,
            &mut |_, _| {},
        )
        .unwrap()
        .0
    };
    let raw = run(false, cueing::Constraints::Boxes);
    let filtered = run(true, cueing::Constraints::Boxes);
    assert!(unreachable_ticks(&raw) > 50, "{}", unreachable_ticks(&raw));
    assert_eq!(unreachable_ticks(&filtered), 0);
    let counts = filtered.summary().safety_filter.unwrap();
    assert!(
        counts.interventions > 0 && counts.recovering == 0,
        "{counts:?}"
    );
    assert!(raw.summary().safety_filter.is_none());
    // the default plans inside the legs' workspace: unfiltered, every pose is reachable
    let raw_default = CueingConfig {
        safety_filter: false,
        ..CueingConfig::default()
    };
    let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
    let (default, _) = run_on(
        &trace,
        &raw_default,
        &mut plant,
        Mechanism::bundled(),
        0,
        &mut |_, _| {},
    )
    .unwrap();
    assert_eq!(unreachable_ticks(&default), 0);
}

/// A command that would drive the legs faster than their URDF speed limit is cut back until
/// the fastest leg is at most at its limit, leg speeds computed here from the pose Jacobian.
#[test]
fn a_command_that_overspeeds_the_legs_is_cut_to_their_speed_limit() {
    let f = filter();
    let m = Mechanism::bundled();
    let state = PlatformState::default();
    let mut cmd = [0.0; 8];
    cmd[Z] = 150.0; // 1.5 m/s of heave after one tick
    let (out, what) = f.admit(&state, &cmd);
    assert!(matches!(what, Admission::Blended { .. }), "{what:?}");
    let mut s = state;
    step(&mut s, &out);
    let speeds = m.leg_velocities_of_dofs(&s.pos, &s.vel);
    let limit = m.legs[0].velocity_limit_mps;
    let fastest = speeds.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(fastest <= limit, "{fastest} m/s over {limit}");
    assert!(
        fastest > 0.95 * limit,
        "{fastest} m/s: cut further than the limit needs"
    );
}
