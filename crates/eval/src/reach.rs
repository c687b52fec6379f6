//! Reachability of a run's commanded 8-DOF poses against the mechanism (leg strokes, joint
//! angles, rails): what the `unreachable_ticks` criterion counts.

use std::path::PathBuf;

use cueing::RunResult;
use mechanism::{Mechanism, ViolationKind};

/// Reachability of every tick's commanded 8-DOF pose of a run.
#[derive(Debug, serde::Serialize)]
pub struct ReachReport {
    pub urdf: PathBuf,
    pub unreachable_ticks: usize,
    pub ticks: usize,
    /// Largest leg-stroke overshoot, m (0 when none).
    pub worst_leg_overshoot_m: f64,
    pub ticks_by_kind: std::collections::BTreeMap<String, usize>,
    pub first_unreachable_t_s: Option<f64>,
}

/// Checks every tick's commanded pose (the MCA's platform state) against the mechanism.
pub fn check_reach(m: &Mechanism, result: &RunResult) -> ReachReport {
    let mut report = ReachReport {
        urdf: m.path.clone(),
        unreachable_ticks: 0,
        ticks: result.ticks.len(),
        worst_leg_overshoot_m: 0.0,
        ticks_by_kind: Default::default(),
        first_unreachable_t_s: None,
    };
    for t in &result.ticks {
        let pose = mechanism::Pose8::from_dofs(&t.platform.pos);
        let v = m.violations(&pose);
        if v.is_empty() {
            continue;
        }
        report.unreachable_ticks += 1;
        report.first_unreachable_t_s.get_or_insert(t.t_s);
        let mut kinds: Vec<String> = v
            .iter()
            .map(|x| {
                serde_json::to_value(x.kind)
                    .ok()
                    .and_then(|s| s.as_str().map(String::from))
                    .unwrap_or_default()
            })
            .collect();
        kinds.sort();
        kinds.dedup();
        for k in kinds {
            *report.ticks_by_kind.entry(k).or_insert(0) += 1;
        }
        for x in v.iter().filter(|x| x.kind == ViolationKind::LegStroke) {
            report.worst_leg_overshoot_m = report.worst_leg_overshoot_m.max(-x.margin);
        }
    }
    report
}
