//! A run as an MCAP recording that Foxglove opens with nothing to set up:
//!
//! - `/tf` (`foxglove.FrameTransform`): every link of the plant in the loop relative to its URDF
//!   parent link (the kinematic tree of the URDF joints; the legs' loop closures are no URDF
//!   joints, so it stays a tree), `parent⁻¹ · child` of the world poses; the root (`world`) gets
//!   no transform. The ideal plant beside the twin is a tree of its own, `ideal/<link>` in
//!   `ideal/<parent>`, its root `ideal/world` in `world` at the identity. Every frame is
//!   published every tick, the static environment included: Foxglove without transform
//!   preloading drops its transform tree on a seek back and refills it from the messages it
//!   reads next.
//! - `/robot_description` (`std_msgs/String` as JSON, `{"data": <URDF XML>}`, once at t = 0):
//!   what the 3D panel's URDF layer loads (`assets/foxglove/cuetwin.json` shows it twice, the
//!   twin and, with the frame prefix `ideal/`, the ghost).
//! - cues (`/cues/*`, `cuetwin.Cue`) and DOF states (`/dofs/*`, `cuetwin.DofState`,
//!   `cuetwin.DofCommand`) as JSON, monitor events on `/events` as `foxglove.Log`, and the
//!   configuration as metadata and attachments (`mechanism.urdf`, `cueing_config.json`,
//!   `scenario.toml`).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use cueing::{CueingConfig, PlatformState, RunResult};
use mechanism::{Mechanism, Pose8};
use record::{Isometry3, LogLevel, Recorder};
use serde_json::{json, Map, Value};
use twin::{BreachKind, TwinRun};

use crate::fidelity::{Signals, AXES};
use crate::EvalError;

use scenario::commands::DOF_NAMES as DOFS;

/// The URDF's kinematic tree: each link's parent link (by its joint) and the root link (the one
/// no joint has as its child). The loop closures (`<cuetwin:loop_joint>`) are not URDF joints,
/// so the tree stays a tree.
fn urdf_tree(mech: &Mechanism) -> (HashMap<String, String>, String) {
    let parents: HashMap<String, String> = mech
        .robot
        .joints
        .iter()
        .map(|j| (j.child.link.clone(), j.parent.link.clone()))
        .collect();
    let root = mech
        .robot
        .links
        .iter()
        .find(|l| !parents.contains_key(&l.name))
        .map_or_else(|| "world".to_string(), |l| l.name.clone());
    (parents, root)
}

/// World poses as `/tf` transforms, each link in its URDF parent (the nearest ancestor among
/// `poses`; the root for a link the URDF does not know): `(parent, child, parent⁻¹ · child)`,
/// names prefixed. The root gets no transform: it is the identity.
fn tree_frames(
    (parents, root): &(HashMap<String, String>, String),
    poses: &[(String, Isometry3<f64>)],
    prefix: &str,
) -> Vec<(String, String, Isometry3<f64>)> {
    let world: HashMap<&str, &Isometry3<f64>> =
        poses.iter().map(|(n, p)| (n.as_str(), p)).collect();
    poses
        .iter()
        .filter(|(n, _)| n != root)
        .map(|(n, p)| {
            let mut parent = parents.get(n);
            while let Some(a) = parent {
                if a == root || world.contains_key(a.as_str()) {
                    break;
                }
                parent = parents.get(a);
            }
            let parent = parent.unwrap_or(root);
            let rel = match world.get(parent.as_str()) {
                Some(w) if parent != root => w.inverse() * *p,
                _ => *p,
            };
            (format!("{prefix}{parent}"), format!("{prefix}{n}"), rel)
        })
        .collect()
}

fn named(names: &[&str], values: &[f64]) -> Value {
    Value::Object(
        names
            .iter()
            .zip(values)
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect::<Map<_, _>>(),
    )
}

fn dof_state(s: &PlatformState) -> Value {
    json!({"position": named(&DOFS, &s.pos), "velocity": named(&DOFS, &s.vel), "acceleration": named(&DOFS, &s.acc)})
}

/// A finished run, as much of it as goes into its recording.
pub struct RunRecording<'a> {
    pub scenario: &'a str,
    pub scenario_file: &'a Path,
    pub plant: &'a str,
    pub cfg: &'a CueingConfig,
    pub result: &'a RunResult,
    pub twin: Option<&'a TwinRun>,
    /// Perceived cues and the ideal plant's states, from [`crate::signals`].
    pub signals: &'a Signals,
    pub ideal_states: Option<&'a [PlatformState]>,
    pub mech: &'a Mechanism,
    /// Further JSON documents of the run, by name (a live session's packet statistics): each a
    /// metadata record `{json: …}` and an attachment `<name>.json`.
    pub documents: &'a [(&'a str, String)],
}

/// Writes `path` (an `.mcap`) for a finished run.
pub fn record_run(path: &Path, run: &RunRecording) -> Result<PathBuf, EvalError> {
    let RunRecording {
        cfg,
        result,
        twin,
        signals,
        ideal_states,
        mech,
        ..
    } = *run;
    let info = run;
    let mut r = Recorder::create(path)?;
    let cue_schema = record::number_fields_schema("cuetwin.Cue", &[("", &AXES)]);
    let dof_schema = record::number_fields_schema(
        "cuetwin.DofState",
        &[
            ("position", &DOFS),
            ("velocity", &DOFS),
            ("acceleration", &DOFS),
        ],
    );
    let cmd_schema = record::number_fields_schema("cuetwin.DofCommand", &[("", &DOFS)]);
    let tree = urdf_tree(mech);
    let ts = signals.ts_s;
    let ideal_prefix = if twin.is_some() { "ideal/" } else { "" };
    // the bundled mechanism is compiled in: its text is there when its file is not (a command
    // run outside the repository)
    let urdf = std::fs::read(&mech.path).ok().or_else(|| {
        (mech.path == Path::new(mechanism::BUNDLED_URDF_PATH))
            .then(|| mechanism::BUNDLED_URDF.as_bytes().to_vec())
    });
    if let Some(text) = urdf.as_deref().and_then(|u| std::str::from_utf8(u).ok()) {
        r.robot_description(0.0, text)?;
    }
    for (k, tick) in result.ticks.iter().enumerate() {
        let t = tick.t_s;
        // every frame every tick, the static ones too: a player that drops its transforms on a
        // seek back (Foxglove without transform preloading) gets them again at the next tick
        if let Some(run) = twin {
            if let Some(poses) = run.link_log.get(k) {
                let world: Vec<_> = run
                    .link_names
                    .iter()
                    .cloned()
                    .zip(poses.iter().copied())
                    .collect();
                r.tree_transforms(t, &tree_frames(&tree, &world, ""))?;
            }
        }
        if let Some(s) = ideal_states.and_then(|s| s.get(k)) {
            let mut frames = tree_frames(
                &tree,
                &mech.link_poses(&Pose8::from_dofs(&s.pos)),
                ideal_prefix,
            );
            if !ideal_prefix.is_empty() {
                // the ghost's tree hangs from the twin's root, so both show in one scene
                frames.push((
                    tree.1.clone(),
                    format!("{ideal_prefix}{}", tree.1),
                    Isometry3::identity(),
                ));
            }
            r.tree_transforms(t, &frames)?;
            r.json(
                "/dofs/ideal",
                "cuetwin.DofState",
                &dof_schema,
                t,
                &dof_state(s),
            )?;
        }
        if twin.is_some() {
            r.json(
                "/dofs/twin",
                "cuetwin.DofState",
                &dof_schema,
                t,
                &dof_state(&tick.platform),
            )?;
        }
        r.json(
            "/dofs/command",
            "cuetwin.DofCommand",
            &cmd_schema,
            t,
            &named(&DOFS, &tick.command),
        )?;
        r.json(
            "/cues/vehicle",
            "cuetwin.Cue",
            &cue_schema,
            t,
            &named(&AXES, &tick.vehicle_cue),
        )?;
        let perceived = [
            ("/cues/vehicle_perceived", Some(&signals.vehicle)),
            ("/cues/ideal_perceived", signals.ideal.as_ref()),
            ("/cues/twin_perceived", signals.twin.as_ref()),
        ];
        for (topic, sig) in perceived {
            if let Some(v) = sig.and_then(|s| s.get(k)) {
                r.json(topic, "cuetwin.Cue", &cue_schema, t, &named(&AXES, v))?;
            }
        }
    }
    if let Some(run) = twin {
        for e in &run.events {
            let level = if e.kind == BreachKind::Collision {
                LogLevel::Error
            } else {
                LogLevel::Warning
            };
            let until = e
                .end_s
                .map_or("the end".to_string(), |t| format!("{t:.3} s"));
            r.log(
                e.start_s.max(0.0),
                level,
                "monitor",
                &format!(
                    "{} {}: worst {:.6} {unit} against limit {:.6} {unit}, until {until}",
                    e.kind.name(),
                    e.element,
                    e.worst,
                    e.limit,
                    unit = e.unit,
                ),
            )?;
        }
    }
    let config = serde_json::to_string_pretty(cfg).expect("config serialises");
    r.metadata(
        "run",
        BTreeMap::from([
            ("scenario".into(), info.scenario.to_string()),
            (
                "scenario_file".into(),
                info.scenario_file.display().to_string(),
            ),
            ("plant".into(), info.plant.to_string()),
            ("strategy".into(), cfg.strategy.name().to_string()),
            ("tick_s".into(), ts.to_string()),
            (
                "frames".into(),
                "world: x forward, y left, z up; SI units".into(),
            ),
        ]),
    )?;
    r.metadata(
        "cueing_config",
        BTreeMap::from([("json".into(), config.clone())]),
    )?;
    r.attach("cueing_config.json", "application/json", config.as_bytes())?;
    for (name, json) in info.documents {
        r.metadata(name, BTreeMap::from([("json".into(), json.clone())]))?;
        r.attach(&format!("{name}.json"), "application/json", json.as_bytes())?;
    }
    if let Ok(text) = std::fs::read(info.scenario_file) {
        r.attach("scenario.toml", "application/toml", &text)?;
    }
    if let Some(urdf) = urdf {
        r.attach("mechanism.urdf", "application/xml", &urdf)?;
    }
    Ok(r.finish()?)
}
