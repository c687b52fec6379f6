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
