//! A run's recording as Foxglove reads it: `/tf` is a tree of URDF parent links whose walk gives
//! back the poses the plants had, the robot description is on `/robot_description`, and the
//! shipped layout (`assets/foxglove/cuetwin.json`) names only topics and fields the recording
//! writes.

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use cueing::CueingConfig;
use mechanism::{Mechanism, Pose8};
use record::nalgebra;
use record::Isometry3;
use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A short run on both plants (the twin in the loop, the ideal plant beside it) with a fault,
/// recorded.
struct Recorded {
    path: PathBuf,
    twin: twin::TwinRun,
    ideal: Vec<cueing::PlatformState>,
    messages: Vec<record::Message>,
}

const SECONDS: f64 = 0.4;

fn recorded() -> &'static Recorded {
    static R: OnceLock<Recorded> = OnceLock::new();
    R.get_or_init(|| {
        let mech = Mechanism::bundled();
        let file = root().join("scenarios/urban.toml");
        let scen = scenario::Scenario::load(&file).unwrap();
        let cfg = CueingConfig::from_table(&scen.cueing).unwrap();
        let trace = scen.window_checked(SECONDS).unwrap();
        // a leg running away: the monitor logs events (what the layout's log panel shows)
        let faults = [twin::parse_fault("leg_runaway:2@0.05").unwrap()];
        let (result, run) =
            twin::run_closed_loop(&trace, &cfg, mech, &faults, true, &mut |_, _| {}).unwrap();
        assert!(!run.events.is_empty(), "the runaway is logged");
        let (signals, ideal) = eval::signals(&result, Some(&run), &cfg).unwrap();
        // under the target folder, overwritten by the next run
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("foxglove");
        let path = eval::recording::record_run(
            &dir.join("run.mcap"),
            &eval::recording::RunRecording {
                scenario: "urban",
                scenario_file: &file,
                plant: "both",
                cfg: &cfg,
                result: &result,
                twin: Some(&run),
                signals: &signals,
                ideal_states: ideal.as_deref(),
                mech,
                documents: &[],
            },
        )
        .unwrap();
        let messages = record::messages(&path).unwrap();
        Recorded {
            path,
            twin: run,
            ideal: ideal.unwrap(),
            messages,
        }
    })
}

fn number(v: &Value, path: &[&str]) -> f64 {
    let mut v = v;
    for k in path {
        v = &v[*k];
    }
    v.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is no number"))
}

/// One tick of `/tf`: child → (parent, pose in parent).
type Tf = HashMap<String, (String, Isometry3<f64>)>;

/// `/tf` per tick (log time), read from the raw messages.
fn tf_by_tick(r: &Recorded) -> Vec<(u64, Tf)> {
    let mut ticks: Vec<(u64, Tf)> = Vec::new();
    for m in r.messages.iter().filter(|m| m.topic == "/tf") {
        assert_eq!(m.schema, "foxglove.FrameTransform");
        let v = &m.value;
        let parent = v["parent_frame_id"].as_str().unwrap().to_string();
        let child = v["child_frame_id"].as_str().unwrap().to_string();
        let n = |p: &[&str]| number(v, p);
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(
                n(&["translation", "x"]),
                n(&["translation", "y"]),
                n(&["translation", "z"]),
            ),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                n(&["rotation", "w"]),
                n(&["rotation", "x"]),
                n(&["rotation", "y"]),
                n(&["rotation", "z"]),
            )),
        );
        // the stamp is the log time
        let stamp =
            n(&["timestamp", "sec"]) as u64 * 1_000_000_000 + n(&["timestamp", "nsec"]) as u64;
        assert_eq!(stamp, m.log_time_ns, "{child}");
        if ticks.last().map(|(t, _)| *t) != Some(m.log_time_ns) {
            ticks.push((m.log_time_ns, HashMap::new()));
        }
        let tick = &mut ticks.last_mut().unwrap().1;
        assert!(
            tick.insert(child.clone(), (parent, pose)).is_none(),
            "{child} twice in a tick"
        );
    }
    ticks
}

/// The world pose of `frame` by walking its parents up to `world`, which has no transform.
fn walk(tf: &Tf, frame: &str) -> Isometry3<f64> {
    let mut pose = Isometry3::identity();
    let mut at = frame.to_string();
    for _ in 0..=tf.len() {
        if at == "world" {
            return pose;
        }
        let (parent, rel) = tf
            .get(&at)
            .unwrap_or_else(|| panic!("{at} (an ancestor of {frame}) has no transform"));
        pose = rel * pose;
        at = parent.clone();
    }
    panic!("the parents of {frame} never reach world");
}

fn assert_close(got: &Isometry3<f64>, want: &Isometry3<f64>, what: &str) {
    let dt = (got.translation.vector - want.translation.vector).norm();
    let dr = got.rotation.angle_to(&want.rotation);
    assert!(dt < 1e-6, "{what}: {dt} m off");
    assert!(dr < 1e-6, "{what}: {dr} rad off");
}

/// Joints of the URDF: child link → parent link.
fn urdf_parents() -> HashMap<String, String> {
    Mechanism::bundled()
        .robot
        .joints
        .iter()
        .map(|j| (j.child.link.clone(), j.parent.link.clone()))
        .collect()
}

#[test]
fn tf_is_a_tree_of_urdf_parents_with_no_self_transforms() {
    let r = recorded();
    let ticks = tf_by_tick(r);
    let parents = urdf_parents();
    let links: BTreeSet<String> = Mechanism::bundled()
        .robot
        .links
        .iter()
        .map(|l| l.name.clone())
        .collect();
    assert_eq!(ticks.len(), r.ideal.len(), "one /tf set per tick");
    for (t, tf) in &ticks {
        for (child, (parent, _)) in tf {
            assert_ne!(child, parent, "at {t} ns");
            // every parent is a recorded frame or the root
            assert!(
                parent == "world" || tf.contains_key(parent),
                "{parent} of {child} unknown"
            );
            // the ghost's links in the ghost's tree, the twin's in the URDF's
            let (bare, prefix) = match child.strip_prefix("ideal/") {
                Some(bare) => (bare, "ideal/"),
                None => (child.as_str(), ""),
            };
            if bare == "world" {
                assert_eq!((prefix, parent.as_str()), ("ideal/", "world"));
                assert_eq!(tf[child].1, Isometry3::identity());
            } else {
                assert_eq!(*parent, format!("{prefix}{}", parents[bare]), "{child}");
            }
            // no cycles: walking up ends at the root
            walk(tf, child);
        }
        // every link of both plants, but the root itself
        let twin: BTreeSet<_> = tf
            .keys()
            .filter(|c| !c.starts_with("ideal/"))
            .cloned()
            .collect();
        let ideal: BTreeSet<_> = tf
            .keys()
            .filter_map(|c| c.strip_prefix("ideal/").map(str::to_string))
            .collect();
        let mut without_root = links.clone();
        without_root.remove("world");
        assert_eq!(twin, without_root, "at {t} ns");
        assert_eq!(ideal, links, "at {t} ns");
    }
}

#[test]
fn walking_tf_parents_gives_the_ideal_plants_forward_kinematics() {
    let r = recorded();
    let mech = Mechanism::bundled();
    let ticks = tf_by_tick(r);
    let n = ticks.len();
    for k in [0, 1, n / 3, n / 2, n - 1] {
        let tf = &ticks[k].1;
        let fk = mech.link_poses(&Pose8::from_dofs(&r.ideal[k].pos));
        assert_eq!(fk.len(), mech.robot.links.len());
        for (link, want) in &fk {
            assert_close(
                &walk(tf, &format!("ideal/{link}")),
                want,
                &format!("tick {k} ideal/{link}"),
            );
        }
    }
}

#[test]
fn walking_tf_parents_gives_the_twins_simulated_link_poses() {
    let r = recorded();
    let ticks = tf_by_tick(r);
    assert_eq!(ticks.len(), r.twin.link_log.len());
    for (k, (_, tf)) in ticks.iter().enumerate() {
        for (link, want) in r.twin.link_names.iter().zip(&r.twin.link_log[k]) {
            if link == "world" {
                // the root: the identity, no transform
                assert_close(want, &Isometry3::identity(), "the twin's world");
                continue;
            }
            assert_close(&walk(tf, link), want, &format!("tick {k} {link}"));
        }
    }
}

#[test]
fn playback_composes_the_tree_back_into_the_world_poses() {
    let r = recorded();
    let play = record::Playback::read(&r.path).unwrap();
    let mech = Mechanism::bundled();
    let k = play.times_s.len() / 2;
    let twin = play.frames_at(k, "");
    for (link, want) in r.twin.link_names.iter().zip(&r.twin.link_log[k]) {
        assert_close(&twin[link], want, link);
    }
    let ghost = play.frames_at(k, "ideal/");
    for (link, want) in mech.link_poses(&Pose8::from_dofs(&r.ideal[k].pos)) {
        assert_close(&ghost[&link], &want, &link);
    }
}

#[test]
fn the_robot_description_is_the_urdf_as_std_msgs_string_at_the_start() {
    let r = recorded();
    let desc: Vec<_> = r
        .messages
        .iter()
        .filter(|m| m.topic == "/robot_description")
        .collect();
    assert_eq!(desc.len(), 1);
    assert_eq!(desc[0].schema, "std_msgs/String");
    assert_eq!(desc[0].log_time_ns, 0);
    let urdf = std::fs::read_to_string(root().join(mechanism::BUNDLED_URDF_PATH)).unwrap();
    assert_eq!(desc[0].value["data"].as_str(), Some(urdf.as_str()));
}

/// Every panel id of a layout's mosaic tree.
fn mosaic_ids(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(id) => out.push(id.clone()),
        Value::Object(o) => {
            mosaic_ids(&o["first"], out);
            mosaic_ids(&o["second"], out);
        }
        other => panic!("not a mosaic node: {other}"),
    }
}

fn layout() -> Value {
    let text = std::fs::read_to_string(root().join("assets/foxglove/cuetwin.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn the_layout_parses_and_names_only_topics_and_fields_the_recording_writes() {
    let l = layout();
    for key in [
        "configById",
        "layout",
        "globalVariables",
        "userNodes",
        "playbackConfig",
    ] {
        assert!(l.get(key).is_some(), "layout has no {key}");
    }
    let configs = l["configById"].as_object().unwrap();
    let mut ids = Vec::new();
    mosaic_ids(&l["layout"], &mut ids);
    assert_eq!(
        ids.iter().collect::<BTreeSet<_>>(),
        configs.keys().collect::<BTreeSet<_>>(),
        "the mosaic and configById name the same panels"
    );
    // the recording's first message per topic, to resolve message paths in
    let r = recorded();
    let mut first: HashMap<&str, &Value> = HashMap::new();
    for m in &r.messages {
        first.entry(m.topic.as_str()).or_insert(&m.value);
    }
    let mut topics = BTreeSet::new();
    let mut plotted = 0;
    for (id, c) in configs {
        let kind = id.split('!').next().unwrap();
        match kind {
            "Plot" => {
                for p in c["paths"].as_array().unwrap() {
                    let value = p["value"].as_str().unwrap();
                    if value.parse::<f64>().is_ok() {
                        continue; // a reference line
                    }
                    let (topic, fields) = value.split_once('.').unwrap();
                    let msg = first
                        .get(topic)
                        .unwrap_or_else(|| panic!("{id} plots {topic}, never recorded"));
                    let fields: Vec<&str> = fields.split('.').collect();
                    number(msg, &fields);
                    topics.insert(topic.to_string());
                    plotted += 1;
                }
            }
            "3D" => {
                for layer in c["layers"].as_object().unwrap().values() {
                    if let Some(t) = layer.get("topic").and_then(Value::as_str) {
                        topics.insert(t.to_string());
                    }
                }
                for t in c["topics"].as_object().unwrap().keys() {
                    topics.insert(t.clone());
                }
                topics.insert(c["followTf"].as_str().unwrap().to_string());
            }
            "RosOut" => {
                topics.insert(c["topicToRender"].as_str().unwrap().to_string());
            }
            _ => panic!("{id}: a panel this test does not know"),
        }
    }
    assert!(
        plotted >= 3 * 2 + 2 * 8,
        "fx, fy of three and eight DOFs of two"
    );
    let written: BTreeSet<String> = record::inspect(&r.path)
        .unwrap()
        .channels
        .into_iter()
        .map(|c| c.topic)
        .collect();
    for t in &topics {
        // followTf names a frame: the root of the tree
        assert!(
            written.contains(t) || t == "world",
            "the layout names {t}, never recorded"
        );
    }
    for t in [
        "/cues/vehicle_perceived",
        "/cues/ideal_perceived",
        "/cues/twin_perceived",
        "/dofs/twin",
        "/dofs/ideal",
        "/events",
        "/robot_description",
    ] {
        assert!(topics.contains(t), "the layout shows no {t}");
    }
}

#[test]
fn the_layouts_ghost_is_the_urdf_under_the_ideal_prefix_and_the_twin_bare() {
    let l = layout();
    let (_, three_d) = l["configById"]
        .as_object()
        .unwrap()
        .iter()
        .find(|(id, _)| id.starts_with("3D!"))
        .unwrap();
    let urdfs: Vec<&Value> = three_d["layers"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(_, v)| v["layerId"] == "foxglove.Urdf")
        .map(|(k, v)| {
            assert_eq!(v["instanceId"].as_str(), Some(k.as_str()));
            v
        })
        .collect();
    let mut prefixes: Vec<&str> = urdfs
        .iter()
        .map(|v| {
            assert_eq!(v["sourceType"], "topic");
            assert_eq!(v["topic"], "/robot_description");
            assert_eq!(v["visible"], true);
            v["framePrefix"].as_str().unwrap()
        })
        .collect();
    prefixes.sort();
    assert_eq!(prefixes, ["", "ideal/"]);
    // the automatic /robot_description model stays off: the twin's layer draws it
    assert_eq!(three_d["topics"]["/robot_description"]["visible"], false);
}

#[test]
fn the_layouts_dof_limits_are_table_i() {
    let limits = CueingConfig::default().limits;
    let want = |dof: &str| -> f64 {
        let v = serde_json::to_value(limits).unwrap();
        v[dof]["position"].as_f64().unwrap()
    };
    let l = layout();
    let mut checked = 0;
    for (id, c) in l["configById"].as_object().unwrap() {
        if !id.starts_with("Plot!") {
            continue;
        }
        let paths = c["paths"].as_array().unwrap();
        let dof = paths.iter().find_map(|p| {
            p["value"]
                .as_str()
                .unwrap()
                .strip_prefix("/dofs/twin.position.")
        });
        let Some(dof) = dof else { continue };
        let mut lines: Vec<f64> = paths
            .iter()
            .filter_map(|p| p["value"].as_str().unwrap().parse().ok())
            .collect();
        lines.sort_by(f64::total_cmp);
        let l = want(dof);
        assert_eq!(lines.len(), 2, "{id}");
        assert!(
            (lines[0] + l).abs() < 1e-9 && (lines[1] - l).abs() < 1e-9,
            "{id}: {lines:?} against ±{l}"
        );
        checked += 1;
    }
    assert_eq!(checked, 8, "a plot per DOF");
}
