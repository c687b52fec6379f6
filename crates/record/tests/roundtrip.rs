//! Recordings read back by the mcap crate: values, summary, chunk indices, failure modes.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use record::{inspect, LogLevel, Recorder};
use serde_json::{json, Value};

fn write_sample(path: &std::path::Path, ticks: usize) {
    let mut r = Recorder::create(path).unwrap();
    let schema = record::number_fields_schema("cuetwin.Cue", &[("", &["fx", "fy"])]);
    for k in 0..ticks {
        let t = k as f64 * 0.01;
        let p = Isometry3::from_parts(
            Translation3::new(t, -2.0 * t, 1.0),
            UnitQuaternion::from_euler_angles(0.0, 0.1 * t, 0.0),
        );
        r.frame_transforms(t, "world", &[("platform".into(), p)])
            .unwrap();
        r.json(
            "/cues/twin",
            "cuetwin.Cue",
            &schema,
            t,
            &json!({"fx": t.sin(), "fy": t}),
        )
        .unwrap();
    }
    r.log(
        0.5,
        LogLevel::Warning,
        "monitor",
        "leg_stroke leg3_actuator",
    )
    .unwrap();
    r.metadata(
        "config",
        BTreeMap::from([("strategy".into(), "braking".into())]),
    )
    .unwrap();
    r.attach("scenario.toml", "application/toml", b"name = \"x\"")
        .unwrap();
    r.finish().unwrap();
}

#[test]
fn written_values_read_back_equal() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_sample(&path, 100);
    let buf = std::fs::read(&path).unwrap();
    let mut tf = 0;
    let mut cues = 0;
    let mut logs = Vec::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        let t = m.log_time as f64 * 1e-9;
        match m.channel.topic.as_str() {
            "/tf" => {
                assert_eq!(
                    m.channel.schema.as_ref().unwrap().name,
                    "foxglove.FrameTransform"
                );
                assert_eq!(v["child_frame_id"], "platform");
                // recorded to 1 µm
                assert!((v["translation"]["y"].as_f64().unwrap() + 2.0 * t).abs() < 1e-6);
                let qy = v["rotation"]["y"].as_f64().unwrap();
                assert!(
                    (qy - (0.05 * t).sin()).abs() < 1e-7,
                    "quaternion of a pitch"
                );
                assert_eq!(
                    v["timestamp"]["nsec"].as_u64().unwrap(),
                    m.log_time % 1_000_000_000
                );
                tf += 1;
            }
            "/cues/twin" => {
                assert!((v["fx"].as_f64().unwrap() - t.sin()).abs() < 1e-12);
                cues += 1;
            }
            "/events" => logs.push(v),
            other => panic!("unexpected topic {other}"),
        }
    }
    assert_eq!((tf, cues), (100, 100));
    assert_eq!(logs.len(), 1);
    assert_eq!(logs[0]["level"], 3);
    assert_eq!(logs[0]["message"], "leg_stroke leg3_actuator");
}

#[test]
fn summary_statistics_and_chunk_indices_are_valid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_sample(&path, 3000);
    let i = inspect(&path).unwrap();
    let topics: Vec<(&str, u64)> = i
        .channels
        .iter()
        .map(|c| (c.topic.as_str(), c.messages))
        .collect();
    assert_eq!(
        topics,
        [("/cues/twin", 3000), ("/events", 1), ("/tf", 3000)]
    );
    assert!(i.chunks >= 1);
    assert_eq!((i.start_ns, i.end_ns), (0, 29_990_000_000));
    assert_eq!(i.attachments, ["scenario.toml"]);
    assert_eq!(i.metadata, ["config"]);
    // a truncated file has no valid summary: inspect refuses it
    let buf = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &buf[..buf.len() / 2]).unwrap();
    assert!(inspect(&cut).is_err());
}

#[test]
fn an_unwritable_folder_is_a_clear_error_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("not_a_folder");
    std::fs::write(&blocker, b"x").unwrap();
    let path = blocker.join("run.mcap");
    let e = Recorder::create(&path)
        .err()
        .expect("cannot create under a file")
        .to_string();
    assert!(e.contains("not_a_folder") && e.contains("fix"), "{e}");
    assert!(!path.exists());
    // an abandoned recording leaves neither the file nor its partial twin
    let ok = dir.path().join("run.mcap");
    {
        let mut r = Recorder::create(&ok).unwrap();
        r.log(0.0, LogLevel::Info, "x", "started").unwrap();
    }
    assert!(!ok.exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "only the blocker is left"
    );
    let missing = inspect(&dir.path().join("nope.mcap"))
        .unwrap_err()
        .to_string();
    assert!(
        missing.contains("nope.mcap") && missing.contains("fix"),
        "{missing}"
    );
}
