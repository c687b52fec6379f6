//! The mechanism against independent truth: IK∘FK round trips, finite differences, symmetry,
//! Table I ranges, the URDF toolchain, and errors for bad models.

use std::path::{Path, PathBuf};

use mechanism::{Mechanism, MechanismError, Pose6, Pose8, Twist, ViolationKind};
use nalgebra::Vector6;

fn urdf_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/urdf/ultimate8.urdf")
}

fn mech() -> Mechanism {
    Mechanism::load(urdf_path()).unwrap()
}

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn random_reachable(m: &Mechanism, n: usize) -> Vec<Pose6> {
    let mut s = 7;
    let mut out = Vec::new();
    while out.len() < n {
        let p = Pose6 {
            x: 0.2 * lcg(&mut s),
            y: 0.2 * lcg(&mut s),
            z: 0.12 * lcg(&mut s),
            roll: 0.2 * lcg(&mut s),
            pitch: 0.2 * lcg(&mut s),
            yaw: 0.2 * lcg(&mut s),
        };
        if m.is_reachable(&p) {
            out.push(p);
        }
    }
    out
}

#[test]
fn bundled_urdf_has_six_legs_two_rails_and_a_head() {
    let m = mech();
    assert_eq!(m.legs.len(), 6);
    assert_eq!(m.loops.len(), 6);
    assert_eq!((m.rail_x.lower_m, m.rail_x.upper_m), (-2.6, 2.6));
    assert_eq!((m.rail_y.lower_m, m.rail_y.upper_m), (-2.6, 2.6));
    assert!((m.platform_neutral_m.z - 1.0).abs() < 1e-12);
    for leg in &m.legs {
        let (lo, hi) = leg.length_range_m();
        assert!(
            (lo - 1.04).abs() < 1e-9 && (hi - 1.40).abs() < 1e-9,
            "{lo} {hi}"
        );
        assert!((leg.base_point_m.norm() - 1.0).abs() < 1e-9);
        assert!((leg.platform_point_m.norm() - 0.6).abs() < 1e-9);
    }
    assert!(m.head_in_platform_m.z > 0.5);
}

#[test]
fn forward_kinematics_inverts_inverse_kinematics_to_1e9() {
    let m = mech();
    for p in random_reachable(&m, 200) {
        let legs = m.inverse(&p);
        let back = m.forward(&legs.lengths_m, None).unwrap();
        assert!(
            (back.to_vector() - p.to_vector()).amax() < 1e-9,
            "{p:?} -> {back:?}"
        );
        let again = m.inverse(&back);
        for i in 0..6 {
            assert!((again.lengths_m[i] - legs.lengths_m[i]).abs() < 1e-9);
        }
    }
}

#[test]
fn jacobians_match_central_differences() {
    let m = mech();
    for p in random_reachable(&m, 20) {
        let j = m.pose_jacobian(&p);
        let h = 1e-6;
        for c in 0..6 {
            let mut a = p.to_vector();
            let mut b = p.to_vector();
            a[c] += h;
            b[c] -= h;
            let la = m.inverse(&Pose6::from_vector(&a)).lengths_m;
            let lb = m.inverse(&Pose6::from_vector(&b)).lengths_m;
            for i in 0..6 {
                let fd = (la[i] - lb[i]) / (2.0 * h);
                assert!(
                    (fd - j[(i, c)]).abs() < 1e-7,
                    "leg {i} dof {c}: {fd} vs {}",
                    j[(i, c)]
                );
            }
        }
        // the twist Jacobian: a small rigid motion at v, ω over dt changes lengths by J·twist·dt
        let tw = Twist {
            linear: [0.1, -0.2, 0.05],
            angular: [0.3, -0.1, 0.2],
        };
        let rates = m.leg_velocities(&p, &tw);
        let dt = 1e-6;
        let r = p.rotation();
        let dr = nalgebra::Rotation3::new(
            nalgebra::Vector3::new(tw.angular[0], tw.angular[1], tw.angular[2]) * dt,
        );
        let moved = dr * r;
        let (roll, pitch, yaw) = moved.euler_angles();
        let q = Pose6 {
            x: p.x + tw.linear[0] * dt,
            y: p.y + tw.linear[1] * dt,
            z: p.z + tw.linear[2] * dt,
            roll,
            pitch,
            yaw,
        };
        let l0 = m.inverse(&p).lengths_m;
        let l1 = m.inverse(&q).lengths_m;
        for i in 0..6 {
            assert!(((l1[i] - l0[i]) / dt - rates[i]).abs() < 1e-5, "leg {i}");
        }
    }
}

#[test]
fn heave_lengthens_all_legs_equally_and_yaw_keeps_pairs_symmetric() {
    let m = mech();
    let l = m
        .inverse(&Pose6 {
            z: 0.1,
            ..Pose6::default()
        })
        .lengths_m;
    assert!(l.iter().all(|x| (x - l[0]).abs() < 1e-12), "{l:?}");
    let l0 = m.inverse(&Pose6::default()).lengths_m[0];
    assert!(l[0] > l0);
    let y = m
        .inverse(&Pose6 {
            yaw: 0.1,
            ..Pose6::default()
        })
        .lengths_m;
    for k in 0..3 {
        // legs 2k and 2k+1 mirror each other: yaw lengthens one and shortens the other
        assert!(
            (y[2 * k] - y[0]).abs() < 1e-12 && (y[2 * k + 1] - y[1]).abs() < 1e-12,
            "{y:?}"
        );
    }
    assert!((y[0] - l0) * (y[1] - l0) < 0.0);
}

#[test]
fn single_dof_ranges_meet_table_i() {
    let m = mech();
    let table_i = [
        0.28,
        0.26,
        0.20,
        15f64.to_radians(),
        15f64.to_radians(),
        15f64.to_radians(),
    ];
    for (r, need) in m.single_dof_ranges().iter().zip(table_i) {
        assert!(
            r.min <= -need && r.max >= need,
            "{}: {:.4} .. {:.4} < ±{need:.4} ({:?})",
            r.dof,
            r.min,
            r.max,
            r.limited_by
        );
        assert!(!r.limited_by[0].is_empty() && !r.limited_by[1].is_empty());
    }
}

#[test]
fn the_full_table_i_box_is_only_partly_reachable_and_its_corners_not_at_all() {
    let m = mech();
    let half = Pose6 {
        x: 0.28,
        y: 0.26,
        z: 0.20,
        roll: 15f64.to_radians(),
        pitch: 15f64.to_radians(),
        yaw: 15f64.to_radians(),
    };
    let f = m.box_reachable_fraction(&half, 20_000, 42);
    assert!(f > 0.01 && f < 0.5, "reachable fraction {f}");
    let h = half.to_vector();
    for corner in 0..64u32 {
        let v = Vector6::from_fn(|i, _| if corner >> i & 1 == 1 { h[i] } else { -h[i] });
        assert!(
            !m.is_reachable(&Pose6::from_vector(&v)),
            "corner {corner} reachable"
        );
    }
}

#[test]
fn violations_report_leg_stroke_and_rail_travel_with_margins() {
    let m = mech();
    let v = m.violations(&Pose8 {
        rail_x: 2.7,
        rail_y: 0.0,
        hexapod: Pose6 {
            z: 0.3,
            ..Pose6::default()
        },
    });
    let stroke: Vec<_> = v
        .iter()
        .filter(|x| x.kind == ViolationKind::LegStroke)
        .collect();
    assert_eq!(stroke.len(), 6);
    assert!(stroke.iter().all(|x| x.margin < 0.0 && x.value > x.limit));
    let rail = v
        .iter()
        .find(|x| x.kind == ViolationKind::RailTravel)
        .unwrap();
    assert!((rail.margin + 0.1).abs() < 1e-12);
    assert!(m.violations(&Pose8::default()).is_empty());
}

#[test]
fn forward_kinematics_of_impossible_lengths_is_an_error() {
    let m = mech();
    let e = m
        .forward(&[3.0, 1.0, 3.0, 1.0, 3.0, 1.0], None)
        .unwrap_err();
    assert!(matches!(e, MechanismError::ForwardKinematics(_)), "{e}");
}

fn bad(edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(urdf_path()).unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "the edit must change the file");
    Mechanism::from_str(&edited, Path::new("bad.urdf"))
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_models_get_errors_naming_file_element_and_fix() {
    // a missing leg
    let e = bad(|t| t.replace("leg6_ujoint_x", "legX_ujoint_x"));
    assert!(
        e.contains("bad.urdf") && e.contains("leg6") && e.contains("fix:"),
        "{e}"
    );
    // an actuated joint without <limit>
    let e = bad(|t| {
        let start = t.find("<joint name=\"leg3_actuator\"").unwrap();
        let lim = start + t[start..].find("<limit").unwrap();
        let end = lim + t[lim..].find("/>").unwrap() + 2;
        format!("{}{}", &t[..lim], &t[end..])
    });
    assert!(e.contains("leg3_actuator") && e.contains("<limit>"), "{e}");
    // a loop closure naming an unknown link
    let e = bad(|t| {
        t.replacen(
            "<parent link=\"leg2_upper\" xyz",
            "<parent link=\"leg2_uper\" xyz",
            1,
        )
    });
    assert!(e.contains("leg2_uper") && e.contains("unknown link"), "{e}");
    // a non-positive inertia
    let e = bad(|t| t.replacen("<mass value=\"2500\"/>", "<mass value=\"-5\"/>", 1));
    assert!(
        e.contains("rail_x_carriage") && e.contains("inertial"),
        "{e}"
    );
    // not XML at all
    let e = Mechanism::from_str("<robot", Path::new("bad.urdf"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.urdf"), "{e}");
}

#[test]
fn urdf_passes_check_urdf() {
    let out = std::process::Command::new("check_urdf")
        .arg(urdf_path())
        .output();
    match out {
        Ok(o) => assert!(
            o.status.success()
                && String::from_utf8_lossy(&o.stdout).contains("Successfully Parsed"),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        ),
        // CI installs liburdfdom-tools; elsewhere say what is missing instead of failing
        Err(_) if std::env::var_os("CI").is_none() => {
            eprintln!("check_urdf not installed (apt-get install liburdfdom-tools): skipped")
        }
        Err(e) => panic!("check_urdf must run in CI: {e}"),
    }
}

#[test]
fn leg_speed_and_force_limits_allow_table_i_motion_with_the_cabin_mass() {
    // Table I velocities and accelerations, one DOF at a time at neutral, with the platform's
    // mass and inertia from the URDF against gravity: leg rates from the Jacobian, leg forces
    // from the statics f = J⁻ᵀ W.
    let m = mech();
    let platform = m.robot.links.iter().find(|l| l.name == "platform").unwrap();
    let mass = platform.inertial.mass.value;
    let com = nalgebra::Vector3::new(
        platform.inertial.origin.xyz[0],
        platform.inertial.origin.xyz[1],
        platform.inertial.origin.xyz[2],
    );
    let i = &platform.inertial.inertia;
    let inertia = nalgebra::Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    assert!(mass >= 1400.0, "platform + cabin ≈ 1.5 t, got {mass}");
    let vel = [
        0.7,
        0.7,
        0.4,
        40f64.to_radians(),
        40f64.to_radians(),
        60f64.to_radians(),
    ];
    let acc = [
        7.5,
        7.5,
        5.0,
        300f64.to_radians(),
        300f64.to_radians(),
        600f64.to_radians(),
    ];
    let j = m.jacobian(&Pose6::default());
    let jt_inv = j.transpose().try_inverse().unwrap();
    for d in 0..6 {
        let mut tw = [0.0; 6];
        tw[d] = vel[d];
        let rates = j * Vector6::from_column_slice(&tw);
        for (k, leg) in m.legs.iter().enumerate() {
            assert!(
                rates[k].abs() <= leg.velocity_limit_mps,
                "dof {d}: leg {k} at {:.3} m/s",
                rates[k]
            );
        }
        for sign in [-1.0, 1.0] {
            let mut lin = nalgebra::Vector3::new(0.0, 0.0, 9.80665);
            let mut ang = nalgebra::Vector3::zeros();
            if d < 3 {
                lin[d] += sign * acc[d];
            } else {
                ang[d - 3] = sign * acc[d];
            }
            // wrench about the platform origin that the legs must supply
            let force = lin * mass + (ang.cross(&com)) * mass;
            let moment = com.cross(&force) + inertia * ang;
            let w = Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
            let legs = jt_inv * w;
            for (k, leg) in m.legs.iter().enumerate() {
                assert!(
                    legs[k].abs() <= leg.force_limit_n,
                    "dof {d} {sign}: leg {k} needs {:.0} N",
                    legs[k]
                );
            }
        }
    }
}

#[test]
fn link_poses_close_every_leg_loop_and_place_the_head() {
    // The tree walk places each upper leg from its U-joint angles and stroke; its spherical
    // anchor must land on the platform's (the loop closes) at any reachable pose.
    let m = mech();
    let poses = [
        Pose8::default(),
        Pose8 {
            rail_x: 1.2,
            rail_y: -0.7,
            hexapod: Pose6 {
                x: 0.1,
                y: -0.08,
                z: 0.05,
                roll: 0.1,
                pitch: -0.12,
                yaw: 0.2,
            },
        },
    ];
    for pose in poses {
        let links: std::collections::HashMap<_, _> = m.link_poses(&pose).into_iter().collect();
        assert_eq!(links.len(), m.robot.links.len(), "every link placed once");
        for lp in &m.loops {
            let a = links[&lp.parent_link] * nalgebra::Point3::from(lp.parent_xyz_m);
            let b = links[&lp.child_link] * nalgebra::Point3::from(lp.child_xyz_m);
            assert!((a - b).norm() < 1e-9, "{}: gap {}", lp.name, (a - b).norm());
        }
        let base = links["hexapod_base"].translation.vector;
        let h = pose.hexapod;
        let head = base
            + m.platform_neutral_m
            + nalgebra::Vector3::new(h.x, h.y, h.z)
            + h.rotation() * m.head_in_platform_m;
        assert!((links["head"].translation.vector - head).norm() < 1e-12);
    }
}

#[test]
fn a_rail_on_its_stop_with_float_overshoot_is_reachable_and_a_real_overshoot_is_not() {
    let m = mech();
    let at = |rail_x: f64| {
        m.violations(&Pose8 {
            rail_x,
            ..Pose8::default()
        })
    };
    let stop = m.rail_x.upper_m;
    // what the README's urban/normal run commanded: the QP's bound plus rounding
    assert!(at(stop + 4.8e-14).is_empty());
    assert!(at(stop + 0.5 * mechanism::REACH_TOLERANCE).is_empty());
    let v = at(stop + 1e-5);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!((v[0].margin + 1e-5).abs() < 1e-12, "{v:?}");
}
