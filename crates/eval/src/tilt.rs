//! Perceptible tilt: the roll and pitch rates at the driver's head (head frame, the run's
//! cue) against the tilt-rate threshold the MCA plans with.

use cueing::RunResult;

use crate::check::{TILT_RATE_RIPPLE_DPS, TILT_RATE_THRESHOLD_DPS};

/// The tilt rates of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tilt {
    /// Time with |roll rate| or |pitch rate| above the threshold plus the ripple tolerance, s.
    pub above_threshold_s: f64,
    /// Ticks counted in `above_threshold_s`.
    pub ticks_above: usize,
    /// Largest |roll rate| or |pitch rate|, deg/s.
    pub max_dps: f64,
}

/// The head's roll and pitch rates per tick, deg/s.
pub fn rates_dps(result: &RunResult) -> Vec<[f64; 2]> {
    result
        .ticks
        .iter()
        .map(|t| [t.sim_cue[3].to_degrees(), t.sim_cue[4].to_degrees()])
        .collect()
}

/// The tilt rates of `result` against [`TILT_RATE_THRESHOLD_DPS`] + [`TILT_RATE_RIPPLE_DPS`].
pub fn of(result: &RunResult) -> Tilt {
    let ts = result.config.horizon.first().map_or(0.01, |h| h.step_s);
    let limit = TILT_RATE_THRESHOLD_DPS + TILT_RATE_RIPPLE_DPS;
    let mut t = Tilt::default();
    let mut undefined = false;
    for [r, p] in rates_dps(result) {
        // an undefined rate counts as above: it is no tilt within the threshold
        undefined |= r.is_nan() || p.is_nan();
        let worst = r.abs().max(p.abs());
        if r.is_nan() || p.is_nan() || worst > limit {
            t.ticks_above += 1;
        }
        t.max_dps = t.max_dps.max(worst);
    }
    if undefined {
        t.max_dps = f64::NAN;
    }
    t.above_threshold_s = t.ticks_above as f64 * ts;
    t
}
