//! A run as an MCAP recording: link transforms of the plant in the loop (`/tf`, bare link
//! names; the ideal plant beside the twin as `ideal/<link>`), cues and DOF states as JSON,
//! monitor events as `foxglove.Log`, and the configuration as metadata and attachments.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cueing::{CueingConfig, PlatformState, RunResult};
use mechanism::{urdf_rs, Mechanism, Pose8};
use record::{LogLevel, Recorder};
use serde_json::{json, Map, Value};
use twin::{BreachKind, TwinRun};

use crate::fidelity::{Signals, AXES};
use crate::EvalError;

use scenario::commands::DOF_NAMES as DOFS;

/// Links whose every joint up to the root is fixed: recorded once, at the start.
fn static_links(mech: &Mechanism) -> Vec<String> {
    let parent = |link: &str| mech.robot.joints.iter().find(|j| j.child.link == link);
    mech.robot
        .links
        .iter()
        .filter(|l| {
            let mut name = l.name.clone();
            while let Some(j) = parent(&name) {
                if j.joint_type != urdf_rs::JointType::Fixed {
                    return false;
                }
                name = j.parent.link.clone();
            }
            true
        })
        .map(|l| l.name.clone())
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
    let fixed = static_links(mech);
    let ts = signals.ts_s;
    let ideal_prefix = if twin.is_some() { "ideal/" } else { "" };
    for (k, tick) in result.ticks.iter().enumerate() {
        let t = tick.t_s;
        let first = k == 0;
        let keep = |name: &str| first || !fixed.iter().any(|f| f == name);
        if let Some(run) = twin {
            if let Some(poses) = run.link_log.get(k) {
                let frames: Vec<_> = run
                    .link_names
                    .iter()
                    .zip(poses)
                    .filter(|(n, _)| keep(n))
                    .map(|(n, p)| (n.clone(), *p))
                    .collect();
                r.frame_transforms(t, "world", &frames)?;
            }
        }
        if let Some(s) = ideal_states.and_then(|s| s.get(k)) {
            let frames: Vec<_> = mech
                .link_poses(&Pose8::from_dofs(&s.pos))
                .into_iter()
                .filter(|(n, _)| keep(n))
                .map(|(n, p)| (format!("{ideal_prefix}{n}"), p))
                .collect();
            r.frame_transforms(t, "world", &frames)?;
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
                    "{} {}: worst {:.6} against limit {:.6}, until {until}",
                    e.kind.name(),
                    e.element,
                    e.worst,
                    e.limit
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
    // the bundled mechanism is compiled in: its text is there when its file is not (a command
    // run outside the repository)
    let urdf = std::fs::read(&mech.path).ok().or_else(|| {
        (mech.path == Path::new(mechanism::BUNDLED_URDF_PATH))
            .then(|| mechanism::BUNDLED_URDF.as_bytes().to_vec())
    });
    if let Some(urdf) = urdf {
        r.attach("mechanism.urdf", "application/xml", &urdf)?;
    }
    Ok(r.finish()?)
}
