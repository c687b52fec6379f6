//! Every breach kind of the monitor, provoked on the twin by a pose, a motion or a fault the
//! physics makes unavoidable, and flagged under its own kind: a check that stopped firing
//! fails here.

use std::path::PathBuf;

use mechanism::{Mechanism, Pose6, Pose8, ViolationKind};
use twin::{BreachKind, Fault, Twin, TwinConfig};

fn mech() -> Mechanism {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    Mechanism::load(p).unwrap()
}

fn twin_with(config: TwinConfig) -> Twin {
    Twin::new(&mech(), config).unwrap()
}

/// The bundled mechanism with every U-joint axis and spherical-joint cone limited to
/// ±`limit_rad` (35° in the machine): joint angles a tilt reaches within the leg strokes.
fn tight_joints(limit_rad: f64) -> Mechanism {
    let text = mechanism::BUNDLED_URDF
        .replace(
            "lower=\"-0.610865238\" upper=\"0.610865238\"",
            &format!("lower=\"{}\" upper=\"{limit_rad}\"", -limit_rad),
        )
        .replace(
            "cone_limit=\"0.610865238\"",
            &format!("cone_limit=\"{limit_rad}\""),
        );
    assert!(!text.contains("0.610865238"), "every joint limit replaced");
    Mechanism::from_str(&text, std::path::Path::new("tight.urdf")).unwrap()
}

/// Holds `pose` for `seconds` in 10 ms commands.
fn hold(t: &mut Twin, pose: &Pose8, seconds: f64) {
    for _ in 0..(seconds / 0.01).round() as usize {
        t.run_command(pose, &[0.0; 8], 0.01).unwrap();
    }
}

/// The kinds flagged so far.
fn kinds(t: &Twin) -> Vec<BreachKind> {
    let mut k: Vec<BreachKind> = t.monitor.events().iter().map(|e| e.kind).collect();
    k.sort_by_key(|k| k.name());
    k.dedup();
    k
}

/// A settled twin, `fault` injected half a second later, then `seconds` at neutral.
fn after_fault(fault: Fault, seconds: f64) -> Twin {
    let mut t = twin_with(TwinConfig::default());
    hold(&mut t, &Pose8::default(), 0.5);
    let at = t.time_s() + 0.5;
    t.inject(fault, at);
    hold(&mut t, &Pose8::default(), seconds);
    t
}

/// A hexapod pose within every leg stroke that violates `kind`, found on a grid of tilts and
/// offsets.
fn pose_violating(m: &Mechanism, kind: ViolationKind) -> Pose8 {
    for step in 1..40 {
        let a = step as f64 * 0.02;
        for (x, y, roll, pitch) in [
            (0.0, 0.0, a, 0.0),
            (0.0, 0.0, 0.0, a),
            (0.0, 0.0, a, a),
            (0.4 * a, 0.0, 0.0, a),
            (0.0, 0.4 * a, a, 0.0),
        ] {
            let pose = Pose8 {
                hexapod: Pose6 {
                    x,
                    y,
                    roll,
                    pitch,
                    ..Pose6::default()
                },
                ..Pose8::default()
            };
            let v = m.violations(&pose);
            if v.iter().any(|v| v.kind == kind)
                && !v.iter().any(|v| v.kind == ViolationKind::LegStroke)
            {
                return pose;
            }
        }
    }
    panic!("no pose of the grid violates {kind:?} alone");
}

#[test]
fn a_runaway_leg_overshooting_its_drives_speed_limit_is_flagged() {
    // the runaway drive chases a target moving at the limit with the full servo stiffness
    let t = after_fault(Fault::LegRunaway(2), 2.0);
    let k = kinds(&t);
    assert!(k.contains(&BreachKind::LegSpeed), "{k:?}");
    let e = t
        .monitor
        .events()
        .into_iter()
        .find(|e| e.kind == BreachKind::LegSpeed)
        .unwrap();
    assert!(e.worst.abs() > e.limit * 1.05, "{e:?}");
}

#[test]
fn a_runaway_leg_hitting_its_end_stop_at_full_speed_overloads_it() {
    let t = after_fault(Fault::LegRunaway(2), 2.0);
    let k = kinds(&t);
    assert!(
        k.contains(&BreachKind::LegForce) && k.contains(&BreachKind::LegStroke),
        "{k:?}"
    );
    let e = t
        .monitor
        .events()
        .into_iter()
        .find(|e| e.kind == BreachKind::LegForce)
        .unwrap();
    assert!(e.worst.abs() > e.limit * 1.02, "{e:?}");
}

#[test]
fn a_braked_rail_under_a_moving_setpoint_overloads_the_rail() {
    let mut t = twin_with(TwinConfig::default());
    hold(&mut t, &Pose8::default(), 0.5);
    t.inject(Fault::RailBrake(0), t.time_s() + 0.2);
    for k in 0..100 {
        let s = k as f64 * 0.01;
        let pose = Pose8 {
            rail_x: 0.5 * s,
            ..Pose8::default()
        };
        let mut rates = [0.0; 8];
        rates[0] = 0.5;
        t.run_command(&pose, &rates, 0.01).unwrap();
    }
    assert!(
        kinds(&t).contains(&BreachKind::RailForce),
        "{:?}",
        kinds(&t)
    );
}

#[test]
fn a_rail_commanded_past_its_travel_stops_at_its_end_and_is_flagged() {
    let m = mech();
    let mut t = twin_with(TwinConfig::default());
    let beyond = Pose8 {
        rail_y: m.rail_y.upper_m + 0.3,
        ..Pose8::default()
    };
    hold(&mut t, &beyond, 6.0);
    let k = kinds(&t);
    assert!(k.contains(&BreachKind::RailTravel), "{k:?}");
    let e = t
        .monitor
        .events()
        .into_iter()
        .find(|e| e.kind == BreachKind::RailTravel)
        .unwrap();
    assert_eq!(e.element, "rail_y");
}

#[test]
fn a_rail_stepped_to_the_end_of_its_travel_overshoots_its_speed_limit_and_is_flagged() {
    // the servo never plans over the limit; a step far beyond it overshoots the 3 Hz loop
    let m = mech();
    let mut t = twin_with(TwinConfig::default());
    hold(
        &mut t,
        &Pose8 {
            rail_x: m.rail_x.upper_m,
            ..Pose8::default()
        },
        8.0,
    );
    let k = kinds(&t);
    assert!(k.contains(&BreachKind::RailSpeed), "{k:?}");
}

#[test]
fn a_tilt_past_the_universal_joints_limit_is_flagged_as_such() {
    let m = tight_joints(0.08);
    let pose = pose_violating(&m, ViolationKind::UniversalJoint);
    let mut t = Twin::new(&m, TwinConfig::default()).unwrap();
    hold(&mut t, &pose, 1.5);
    assert!(
        kinds(&t).contains(&BreachKind::UniversalJoint),
        "{pose:?}: {:?}",
        kinds(&t)
    );
}

#[test]
fn a_tilt_past_the_spherical_joints_cone_is_flagged_as_such() {
    let m = tight_joints(0.08);
    let pose = pose_violating(&m, ViolationKind::SphericalJoint);
    let mut t = Twin::new(&m, TwinConfig::default()).unwrap();
    hold(&mut t, &pose, 1.5);
    assert!(
        kinds(&t).contains(&BreachKind::SphericalJoint),
        "{pose:?}: {:?}",
        kinds(&t)
    );
}

#[test]
fn a_pose_outside_the_table_i_box_is_flagged_as_a_dof_limit() {
    let config = TwinConfig {
        dof_limits: Some([0.28, 0.28, 0.22, 0.3, 0.3, 0.4]),
        ..TwinConfig::default()
    };
    let mut t = twin_with(config);
    let pose = Pose8 {
        hexapod: Pose6 {
            x: 0.30,
            ..Pose6::default()
        },
        ..Pose8::default()
    };
    hold(&mut t, &pose, 2.0);
    let e = t
        .monitor
        .events()
        .into_iter()
        .find(|e| e.kind == BreachKind::DofLimit);
    let e = e.unwrap_or_else(|| panic!("{:?}", kinds(&t)));
    assert_eq!(e.element, "x");
    assert!(e.worst > 0.28 && (e.limit - 0.28).abs() < 1e-12, "{e:?}");
}

#[test]
fn a_step_the_servos_cannot_follow_is_flagged_as_a_tracking_error() {
    let mut t = twin_with(TwinConfig::default());
    hold(&mut t, &Pose8::default(), 0.5);
    let step = Pose8 {
        hexapod: Pose6 {
            z: 0.1,
            ..Pose6::default()
        },
        ..Pose8::default()
    };
    hold(&mut t, &step, 0.3);
    let e = t
        .monitor
        .events()
        .into_iter()
        .find(|e| e.kind == BreachKind::TrackingError);
    let e = e.unwrap_or_else(|| panic!("{:?}", kinds(&t)));
    assert!(e.worst.abs() > e.limit, "{e:?}");
}

#[test]
fn holding_neutral_flags_nothing_while_a_stroke_past_the_end_flags_it() {
    // the two sides of one monitor: a quiet hold is quiet because nothing happened, not
    // because the monitor is deaf
    let mut quiet = twin_with(TwinConfig::default());
    hold(&mut quiet, &Pose8::default(), 1.0);
    assert!(quiet.monitor.events().is_empty());
    let mut loud = twin_with(TwinConfig::default());
    hold(
        &mut loud,
        &Pose8 {
            hexapod: Pose6 {
                z: 0.35,
                ..Pose6::default()
            },
            ..Pose8::default()
        },
        1.0,
    );
    assert!(kinds(&loud).contains(&BreachKind::LegStroke));
}
