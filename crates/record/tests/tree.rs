//! `/tf` as a tree: transforms relative to their parents, composed back into world poses on
//! reading; flat recordings (every frame in `world`, `world` in itself) read as before.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use record::{Playback, RecordError, Recorder, FRAME_TRANSFORM_SCHEMA};
use serde_json::json;

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    )
}

fn t3(p: &Isometry3<f64>) -> Vector3<f64> {
    p.translation.vector
}

#[test]
fn playback_composes_parent_chains_into_world_poses() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    // the child before its parent within the tick: composed once the tick is complete
    let frames = [
        (
            "arm".to_string(),
            "hand".to_string(),
            pose(1.0, 0.0, 0.0, 0.0),
        ),
        (
            "world".to_string(),
            "arm".to_string(),
            pose(1.0, 0.0, 0.5, FRAC_PI_2),
        ),
    ];
    r.tree_transforms(0.0, &frames).unwrap();
    r.finish().unwrap();
    let p = Playback::read(&path).unwrap();
    let w = p.frames_at(0, "");
    // the arm turned a quarter about z: its x is the world's y
    assert!((t3(&w["hand"]) - Vector3::new(1.0, 1.0, 0.5)).norm() < 1e-7);
    assert!(
        w["hand"]
            .rotation
            .angle_to(&UnitQuaternion::from_euler_angles(0.0, 0.0, FRAC_PI_2))
            < 1e-7
    );
    // the root is a frame too, at the identity
    assert_eq!(w["world"], Isometry3::identity());
}

#[test]
fn a_transform_recorded_once_holds_while_its_parent_moves() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    for k in 0..3 {
        let t = k as f64 * 0.01;
        r.frame_transforms(t, "world", &[("car".into(), pose(k as f64, 0.0, 0.0, 0.0))])
            .unwrap();
        if k == 0 {
            r.frame_transforms(t, "car", &[("seat".into(), pose(0.0, 0.5, 0.0, 0.0))])
                .unwrap();
        }
    }
    r.finish().unwrap();
    let p = Playback::read(&path).unwrap();
    assert_eq!(p.times_s.len(), 3);
    for k in 0..3 {
        let w = p.frames_at(k, "");
        assert!(
            (t3(&w["seat"]) - Vector3::new(k as f64, 0.5, 0.0)).norm() < 1e-9,
            "tick {k}"
        );
    }
}

#[test]
fn flat_recordings_with_world_in_itself_read_as_before() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    // as the recorder wrote them before /tf was a tree: `world → world` and every link in world
    let msg = |parent: &str, child: &str, x: f64| {
        json!({
            "timestamp": {"sec": 0, "nsec": 0},
            "parent_frame_id": parent,
            "child_frame_id": child,
            "translation": {"x": x, "y": 0.0, "z": 0.0},
            "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        })
    };
    for (parent, child, x) in [
        ("world", "world", 0.0),
        ("world", "platform", 2.0),
        ("world", "ideal/platform", 3.0),
    ] {
        r.json(
            "/tf",
            "foxglove.FrameTransform",
            FRAME_TRANSFORM_SCHEMA,
            0.0,
            &msg(parent, child, x),
        )
        .unwrap();
    }
    r.finish().unwrap();
    let p = Playback::read(&path).unwrap();
    let twin = p.frames_at(0, "");
    assert_eq!(twin.len(), 2, "{twin:?}");
    assert_eq!(twin["world"], Isometry3::identity());
    assert_eq!(t3(&twin["platform"]), Vector3::new(2.0, 0.0, 0.0));
    let ghost = p.frames_at(0, "ideal/");
    assert_eq!(t3(&ghost["platform"]), Vector3::new(3.0, 0.0, 0.0));
}

#[test]
fn a_frame_as_its_own_parent_is_refused_when_recording() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    let e = r
        .frame_transforms(0.0, "world", &[("world".into(), Isometry3::identity())])
        .unwrap_err();
    assert!(
        matches!(&e, RecordError::SelfParent { frame, .. } if frame == "world"),
        "{e}"
    );
    assert!(e.to_string().contains("own parent"), "{e}");
}

#[test]
fn a_cycle_of_parents_is_refused_when_reading() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    let frames = [
        ("a".to_string(), "b".to_string(), Isometry3::identity()),
        ("b".to_string(), "a".to_string(), Isometry3::identity()),
    ];
    r.tree_transforms(0.0, &frames).unwrap();
    r.finish().unwrap();
    let e = Playback::read(&path).unwrap_err();
    assert!(matches!(e, RecordError::Invalid { .. }), "{e}");
    assert!(e.to_string().contains("cycle"), "{e}");
}

#[test]
fn the_robot_description_is_a_std_msgs_string_with_the_xml_in_data() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let mut r = Recorder::create(&path).unwrap();
    let urdf = "<robot name=\"r\"><link name=\"world\"/></robot>";
    r.robot_description(0.0, urdf).unwrap();
    r.finish().unwrap();
    let m = record::messages(&path).unwrap();
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].topic, "/robot_description");
    assert_eq!(m[0].schema, "std_msgs/String");
    assert_eq!(m[0].value, json!({ "data": urdf }));
    let i = record::inspect(&path).unwrap();
    assert_eq!(i.channels[0].encoding, "json");
}
