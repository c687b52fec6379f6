//! Workspace use: how much of every DOF's Table I range and every leg's stroke a run used.

use cueing::{CueingConfig, Dof, PlatformState};
use mechanism::{Mechanism, Pose6, Pose8};
use serde::{Deserialize, Serialize};

/// Use of one DOF or leg: peak and RMS of the excursion from neutral as a fraction of the room
/// to the limit on that side (1 = at the limit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Use {
    pub name: String,
    pub peak_fraction: f64,
    pub rms_fraction: f64,
}

/// The `workspace` section of `summary.json`: the 8 DOFs against Table I, then the six leg
/// strokes, per plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    pub ideal: Option<Vec<Use>>,
    pub twin: Option<Vec<Use>>,
}

fn summarise(name: String, fractions: impl Iterator<Item = f64>) -> Use {
    let (mut peak, mut sq, mut n) = (0.0f64, 0.0, 0usize);
    for f in fractions {
        peak = peak.max(f);
        sq += f * f;
        n += 1;
    }
    Use {
        name,
        peak_fraction: peak,
        rms_fraction: if n == 0 { 0.0 } else { (sq / n as f64).sqrt() },
    }
}

/// Excursion of `q` from `neutral` as a fraction of the room to `lower` or `upper`.
pub fn stroke_fraction(q: f64, neutral: f64, lower: f64, upper: f64) -> f64 {
    if q >= neutral {
        (q - neutral) / (upper - neutral).max(1e-12)
    } else {
        (neutral - q) / (neutral - lower).max(1e-12)
    }
}

/// Use of a run's states: DOFs from `states`, legs from `actuators_m` (actuator positions per
/// tick, m) or, when absent, from the inverse kinematics of the states' hexapod poses.
pub fn usage(
    states: &[PlatformState],
    actuators_m: Option<&[[f64; 6]]>,
    cfg: &CueingConfig,
    mech: &Mechanism,
) -> Vec<Use> {
    let mut out: Vec<Use> = Dof::ALL
        .iter()
        .map(|&dof| {
            let l = cfg.limits.get(dof).position;
            summarise(
                dof.name().to_string(),
                states.iter().map(|s| s.pos[dof.index()].abs() / l),
            )
        })
        .collect();
    let ik: Vec<[f64; 6]> = match actuators_m {
        Some(a) => a.to_vec(),
        None => states
            .iter()
            .map(|s| mech.inverse(&Pose8::from_dofs(&s.pos).hexapod).actuator_m)
            .collect(),
    };
    let neutral = mech.inverse(&Pose6::default()).actuator_m;
    for (i, leg) in mech.legs.iter().enumerate() {
        let (lo, hi) = leg.stroke_m;
        out.push(summarise(
            format!("{}_stroke", leg.name),
            ik.iter().map(|a| stroke_fraction(a[i], neutral[i], lo, hi)),
        ));
    }
    out
}
