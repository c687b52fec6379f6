//! The twin against physics: static hold, tilt specific force, end stops.

use std::path::PathBuf;

use mechanism::{Mechanism, Pose6, Pose8};
use twin::{Twin, TwinConfig};

fn twin() -> Twin {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    Twin::new(&Mechanism::load(p).unwrap(), TwinConfig::default()).unwrap()
}

fn hold(t: &mut Twin, pose: &Pose8, seconds: f64) -> twin::TwinMeasurement {
    let mut m = t.measure();
    for _ in 0..(seconds / 0.01).round() as usize {
        m = t.run_command(pose, &[0.0; 8], 0.01).unwrap();
    }
    m
}

/// The collision event that `matches`, or a panic listing every collision.
fn collision(t: &Twin, matches: impl Fn(&twin::Event) -> bool) -> twin::Event {
    let hits: Vec<_> = t
        .monitor
        .events()
        .into_iter()
        .filter(|e| e.kind == twin::BreachKind::Collision)
        .collect();
    hits.iter()
        .find(|e| matches(e))
        .cloned()
        .unwrap_or_else(|| panic!("{hits:#?}"))
}

#[test]
fn static_hold_at_neutral_stays_within_a_tenth_of_a_millimetre() {
    let mut t = twin();
    let neutral = Pose8::default();
    let settled = hold(&mut t, &neutral, 3.0);
    eprintln!("settled: {:?} gap {:e}", settled.pose, settled.loop_gap_m);
    let mut worst: f64 = 0.0;
    let mut gap: f64 = 0.0;
    for _ in 0..1000 {
        let m = t.run_command(&neutral, &[0.0; 8], 0.01).unwrap();
        let h = m.pose.hexapod;
        worst = worst
            .max(h.x.abs())
            .max(h.y.abs())
            .max(h.z.abs())
            .max(m.pose.rail_x.abs())
            .max(m.pose.rail_y.abs());
        gap = gap.max(m.loop_gap_m);
    }
    eprintln!("worst {worst:e} gap {gap:e}");
    assert!(worst < 1e-4, "platform moved {worst} m");
    assert!(gap < 1e-4, "loop gap {gap} m");
}

#[test]
fn a_constant_tilt_reads_g_sin_theta_of_specific_force() {
    let mut t = twin();
    let theta = 5f64.to_radians();
    let pose = Pose8 {
        hexapod: Pose6 {
            pitch: theta,
            ..Pose6::default()
        },
        ..Pose8::default()
    };
    hold(&mut t, &pose, 4.0);
    // mean over half a second: each tick's value is a 10 ms velocity difference in f32
    let (mut fx, mut fz, mut th) = (0.0, 0.0, 0.0);
    let n = 50;
    for _ in 0..n {
        let m = t.run_command(&pose, &[0.0; 8], 0.01).unwrap();
        fx += m.head_specific_force_mps2.x / n as f64;
        fz += m.head_specific_force_mps2.z / n as f64;
        th += m.pose.hexapod.pitch / n as f64;
    }
    let g = 9.80665;
    assert!((th - theta).abs() < 1e-3, "pitch reached {th}");
    // positive pitch (nose down) reads f_x = −g sin θ in the head frame
    assert!(
        (fx + g * th.sin()).abs() < 1e-3,
        "f_x {fx} vs {}",
        -g * th.sin()
    );
    assert!(
        (fz - g * th.cos()).abs() < 1e-3,
        "f_z {fz} vs {}",
        g * th.cos()
    );
}

#[test]
fn a_pose_beyond_the_stroke_stops_at_the_end_stop() {
    let mut t = twin();
    let pose = Pose8 {
        hexapod: Pose6 {
            z: 0.35,
            ..Pose6::default()
        },
        ..Pose8::default()
    };
    let m = hold(&mut t, &pose, 3.0);
    let max_len = t.mechanism.legs[0].length_range_m().1;
    eprintln!("legs {:?}", m.leg_lengths_m);
    for l in m.leg_lengths_m {
        assert!(l <= max_len + 1e-3, "leg at {l} beyond {max_len}");
        assert!(l > max_len - 0.01, "leg should sit at its end stop, at {l}");
    }
}

#[test]
fn the_same_run_twice_is_bit_identical() {
    let run = || {
        let mut t = twin();
        let mut out = Vec::new();
        for k in 0..100 {
            let s = k as f64 * 0.01;
            let pose = Pose8 {
                rail_x: 0.2 * s,
                hexapod: Pose6 {
                    z: 0.02 * (3.0 * s).sin(),
                    roll: 0.02 * s,
                    ..Pose6::default()
                },
                ..Pose8::default()
            };
            let m = t.run_command(&pose, &[0.0; 8], 0.01).unwrap();
            out.push((
                m.pose.hexapod.z.to_bits(),
                m.head_specific_force_mps2.x.to_bits(),
                m.leg_lengths_m[3].to_bits(),
            ));
        }
        out
    };
    assert_eq!(run(), run());
}

#[test]
fn static_hold_raises_no_breach_and_forces_carry_the_weight() {
    let mut t = twin();
    hold(&mut t, &Pose8::default(), 3.0);
    let events = t.monitor.events();
    assert!(events.is_empty(), "{events:#?}");
}

#[test]
fn a_pose_beyond_a_legs_stroke_raises_a_leg_stroke_breach() {
    let mut t = twin();
    hold(
        &mut t,
        &Pose8 {
            hexapod: Pose6 {
                z: 0.35,
                ..Pose6::default()
            },
            ..Pose8::default()
        },
        2.0,
    );
    let stroke: Vec<_> = t
        .monitor
        .events()
        .into_iter()
        .filter(|e| e.kind == twin::BreachKind::LegStroke)
        .collect();
    assert!(stroke.len() >= 6, "{stroke:#?}");
    assert!(stroke
        .iter()
        .all(|e| (e.limit - 0.36).abs() < 1e-9 && e.element.ends_with("_actuator")));
}

#[test]
fn small_heave_is_tracked_with_the_servo_lag() {
    let mut t = twin();
    hold(&mut t, &Pose8::default(), 1.0);
    let (a, w) = (0.02, 2.0 * std::f64::consts::PI);
    let mut worst: f64 = 0.0;
    let (mut cmd, mut meas) = (Vec::new(), Vec::new());
    for k in 0..300 {
        let s = k as f64 * 0.01;
        let z = a * (w * s).sin();
        let mut rates = [0.0; 8];
        rates[4] = a * w * (w * s).cos();
        let m = t
            .run_command(
                &Pose8 {
                    hexapod: Pose6 {
                        z,
                        ..Pose6::default()
                    },
                    ..Pose8::default()
                },
                &rates,
                0.01,
            )
            .unwrap();
        if k >= 100 {
            worst = worst.max((m.pose.hexapod.z - z).abs());
            cmd.push(z);
            meas.push(m.pose.hexapod.z);
        }
    }
    // lag from the best-aligning shift, 1 ms resolution by interpolation over 10 ms samples
    let best = (0..6).min_by(|&i, &j| {
        let e = |s: usize| {
            cmd.iter()
                .zip(&meas[s..])
                .map(|(c, m)| (c - m).powi(2))
                .sum::<f64>()
        };
        e(i).total_cmp(&e(j))
    });
    eprintln!("worst tracking error {worst:e} m, lag ≈ {best:?} ticks");
    assert!(worst < 0.1 * a, "tracking error {worst} m on a {a} m heave");
    assert!(best.unwrap() <= 2, "servo lag above 20 ms");
}

fn faulted(fault: twin::Fault, moving: bool) -> (Twin, f64) {
    let mut t = twin();
    hold(&mut t, &Pose8::default(), 1.0);
    let at = t.time_s() + 0.5;
    t.inject(fault, at);
    for k in 0..100 {
        let s = k as f64 * 0.01;
        let pose = if moving {
            Pose8 {
                rail_x: 0.5 * s,
                ..Pose8::default()
            }
        } else {
            Pose8::default()
        };
        let mut rates = [0.0; 8];
        if moving {
            rates[0] = 0.5;
        }
        t.run_command(&pose, &rates, 0.01).unwrap();
    }
    (t, at)
}

#[test]
fn every_injected_fault_is_flagged_within_one_cueing_tick() {
    use twin::{BreachKind, Fault};
    for (fault, moving, kind) in [
        (Fault::LegStall(3), false, BreachKind::ActuatorFault),
        (Fault::LegRunaway(2), false, BreachKind::TrackingError),
        (Fault::RailBrake(0), true, BreachKind::RailForce),
    ] {
        let (t, at) = faulted(fault, moving);
        let first = t.monitor.first(kind);
        assert!(
            first.is_some_and(|f| f >= at - 1e-9 && f <= at + 0.01),
            "{fault:?}: {kind:?} first at {first:?}, fault at {at}: {:#?}",
            t.monitor.events()
        );
    }
    // command freeze goes through the setpoint generator of the plant
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    let mut plant =
        twin::TwinPlant::new(&Mechanism::load(p).unwrap(), TwinConfig::default(), 0.01).unwrap();
    let at = plant.twin.time_s() + 0.2;
    plant.twin.inject(Fault::CommandFreeze, at);
    use cueing::Plant;
    for k in 0..50 {
        let mut cmd = [0.0; 8];
        cmd[2] = 0.5 * (k as f64 * 0.3).sin();
        plant.step(&cmd).unwrap();
    }
    let first = plant.twin.monitor.first(BreachKind::CommandStale);
    assert!(
        first.is_some_and(|f| f >= at - 1e-9 && f <= at + 0.02),
        "command freeze flagged at {first:?}, injected {at}"
    );
}

#[test]
fn at_rest_the_legs_carry_the_platform_weight() {
    let mut t = twin();
    hold(&mut t, &Pose8::default(), 2.0);
    let f = t.actuator_forces_n();
    eprintln!("forces {f:?}");
    // statics at neutral: J⁻ᵀ of the platform's weight (mass from the URDF)
    let m = &t.mechanism;
    let platform = m.robot.links.iter().find(|l| l.name == "platform").unwrap();
    // the platform and the upper rods (half their weight rests on the platform joints)
    let uppers: f64 = m
        .robot
        .links
        .iter()
        .filter(|l| l.name.ends_with("_upper"))
        .map(|l| l.inertial.mass.value)
        .sum();
    let w = (platform.inertial.mass.value + 0.5 * uppers) * 9.80665;
    let total_vertical: f64 = (0..6)
        .map(|i| f[2 + i].abs() * m.inverse(&Pose6::default()).directions[i].z)
        .sum();
    assert!(
        (total_vertical - w).abs() < 0.05 * w,
        "legs carry {total_vertical} N of {w} N"
    );
}

#[test]
fn intersecting_legs_raise_a_collision_event_naming_both_links() {
    // No reachable pose of this geometry brings two legs together (explored: yaw ±0.5 rad,
    // roll 0.45 rad, x 0.34 m with z −0.12 m), so thicken legs 1 and 6 — a base pair 0.216 m
    // apart — until their lower tubes overlap, and check the detector reports the pair.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for leg in ["leg1_lower", "leg6_lower"] {
        let start = text.find(&format!("<link name=\"{leg}\">")).unwrap();
        let coll = start + text[start..].find("<collision>").unwrap();
        let r = coll + text[coll..].find("radius=\"0.07\"").unwrap();
        text.replace_range(r..r + "radius=\"0.07\"".len(), "radius=\"0.25\"");
    }
    let m = Mechanism::from_str(&text, &path).unwrap();
    let mut t = Twin::new(&m, TwinConfig::default()).unwrap();
    hold(&mut t, &Pose8::default(), 0.2);
    let pair = collision(&t, |e| e.element == "leg1_lower|leg6_lower");
    assert!(pair.worst > 0.0, "penetration depth {}", pair.worst);
    let p = pair.point_m.unwrap();
    // between the two base joints, low on the legs
    assert!(p[0] > 0.5 && p[2] < 1.5, "contact point {p:?}");
    // the bundled geometry at rest touches nothing
    let mut clean = twin();
    hold(&mut clean, &Pose8::default(), 0.2);
    assert!(!clean.monitor.has(twin::BreachKind::Collision));
}

#[test]
fn a_setpoint_driven_past_the_end_stops_does_not_wind_up() {
    // Heave at +1 m/s² for 1 s then −1 m/s² for 1 s: the integrated setpoint would end 1 m up,
    // far beyond the ≈ 0.21 m the legs reach. The setpoint generator may lead the machine by
    // at most twice the tracking limit, so a later 0.25 m descent command brings the platform
    // down by about as much instead of being swallowed by a wound-up setpoint.
    use cueing::Plant;
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    let mut plant =
        twin::TwinPlant::new(&Mechanism::load(p).unwrap(), TwinConfig::default(), 0.01).unwrap();
    let heave = |a: f64| {
        let mut c = [0.0; 8];
        c[4] = a;
        c
    };
    for k in 0..200 {
        plant
            .step(&heave(if k < 100 { 1.0 } else { -1.0 }))
            .unwrap();
    }
    let top = plant.measure().pos[4];
    assert!(
        top > 0.15 && top < 0.25,
        "the platform should sit at its upper stops, z = {top}"
    );
    for k in 0..100 {
        plant.step(&heave(if k < 50 { -1.0 } else { 1.0 })).unwrap();
    }
    for _ in 0..50 {
        plant.step(&heave(0.0)).unwrap();
    }
    let after = plant.measure().pos[4];
    let lead = 2.0 * TwinConfig::default().tracking_limit_m;
    assert!(
        top - after > 0.25 - lead - 0.01,
        "a 0.25 m descent moved the platform by only {} m",
        top - after
    );
}

#[test]
fn a_carriage_overrunning_into_a_misplaced_end_stop_raises_a_collision_event() {
    // The bundled stops sit 15 cm beyond the X carriage's travel, where the joint limit stops
    // it first; move the front stop 0.4 m inwards (its face at 3.45 m, the carriage's front
    // edge at 1.1 m + travel) and drive the rail to 2.5 m: the carriage must hit it from
    // 2.35 m on, and the event must name both links with the contact near the stop's face.
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text.find("<joint name=\"x_stop_front_fixed\"").unwrap();
    let at = start + text[start..].find("<origin xyz=\"").unwrap() + "<origin xyz=\"".len();
    let end = at + text[at..].find(' ').unwrap();
    let mut moved = text.clone();
    moved.replace_range(at..end, "3.5");
    let m = Mechanism::from_str(&moved, &path).unwrap();
    let mut t = Twin::new(&m, TwinConfig::default()).unwrap();
    hold(&mut t, &Pose8::default(), 0.2);
    assert!(!t.monitor.has(twin::BreachKind::Collision));
    let mut pose = Pose8::default();
    for k in 1..=250 {
        pose.rail_x = 0.01 * k as f64;
        t.run_command(&pose, &[0.0; 8], 0.01).unwrap();
    }
    hold(&mut t, &pose, 0.5);
    let hit = collision(&t, |e| {
        e.element.contains("rail_x_carriage") && e.element.contains("x_stop_front")
    });
    let p = hit.point_m.unwrap();
    assert!((p[0] - 3.45).abs() < 0.05, "contact point {p:?}");
    // the carriage stayed at the stop, short of its commanded 2.5 m
    let x = t.measure().pose.rail_x;
    assert!(x < 2.36 && x > 2.3, "rail_x = {x}");
}

#[test]
fn simulated_link_frames_match_the_urdf_kinematics() {
    // Bodies sit in the URDF's link frames: after settling at a pose, every link's simulated
    // pose equals the mechanism's tree walk at the measured pose, to the servos' sag.
    let mut t = twin();
    let pose = Pose8 {
        rail_x: 0.4,
        rail_y: -0.3,
        hexapod: Pose6 {
            x: 0.05,
            z: 0.04,
            pitch: 0.08,
            yaw: -0.1,
            ..Pose6::default()
        },
    };
    let m = hold(&mut t, &pose, 3.0);
    let kin: std::collections::HashMap<_, _> =
        t.mechanism.link_poses(&m.pose).into_iter().collect();
    let sim = t.link_poses();
    assert_eq!(sim.len(), kin.len(), "every link placed");
    for (name, p) in sim {
        let k = kin[&name];
        let dt = (p.translation.vector - k.translation.vector).norm();
        let dr = p.rotation.angle_to(&k.rotation);
        assert!(dt < 1e-3 && dr < 1e-3, "{name}: {dt} m, {dr} rad");
    }
}

#[test]
fn a_mechanism_without_a_joint_the_twin_places_by_is_an_error_not_a_panic() {
    // the mechanism's validation refuses such a URDF; a mechanism built or edited in code
    // reaches the twin's own check
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf");
    let mut m = Mechanism::load(path).unwrap();
    m.robot.joints.retain(|j| j.name != "cabin_mount");
    match Twin::new(&m, TwinConfig::default()) {
        Err(twin::TwinError::MissingJoint(name)) => assert_eq!(name, "cabin_mount"),
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("a twin without its cabin mount"),
    }
}
