//! Cue fidelity: per axis, the perceived cue of a simulator (ideal plant, twin) against the
//! vehicle's and the twin's against the ideal plant's.

use cueing::metrics::{correlation, max_abs_error, rmse};
use serde::{Deserialize, Serialize};

/// Axis names in the order of the cue vectors: `[f_x, f_y, f_z − g, ω_x, ω_y, ω_z]`.
pub const AXES: [&str; 6] = ["fx", "fy", "fz", "wx", "wy", "wz"];

/// Perception thresholds: specific force m/s², angular rate deg/s. Defaults: 0.17 m/s²
/// surge/sway, 0.28 m/s² heave, 3.0 / 3.6 / 2.6 °/s roll / pitch / yaw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    pub surge_mps2: f64,
    pub sway_mps2: f64,
    pub heave_mps2: f64,
    pub roll_dps: f64,
    pub pitch_dps: f64,
    pub yaw_dps: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            surge_mps2: 0.17,
            sway_mps2: 0.17,
            heave_mps2: 0.28,
            roll_dps: 3.0,
            pitch_dps: 3.6,
            yaw_dps: 2.6,
        }
    }
}

impl Thresholds {
    /// Every field with its name, for validation.
    pub fn named(&self) -> [(&'static str, f64); 6] {
        [
            ("surge_mps2", self.surge_mps2),
            ("sway_mps2", self.sway_mps2),
            ("heave_mps2", self.heave_mps2),
            ("roll_dps", self.roll_dps),
            ("pitch_dps", self.pitch_dps),
            ("yaw_dps", self.yaw_dps),
        ]
    }

    /// Per axis in SI (m/s², rad/s).
    pub fn si(&self) -> [f64; 6] {
        [
            self.surge_mps2,
            self.sway_mps2,
            self.heave_mps2,
            self.roll_dps.to_radians(),
            self.pitch_dps.to_radians(),
            self.yaw_dps.to_radians(),
        ]
    }
}

/// One signal against a reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairMetrics {
    pub rmse: f64,
    pub peak_abs_error: f64,
    /// Pearson correlation; `None` when either signal is constant.
    pub correlation: Option<f64>,
    /// Lag of the maximum cross-correlation, s; positive when the signal lags the reference.
    /// `None` when either signal is constant.
    pub delay_s: Option<f64>,
    /// The maximum lies on the edge of the searched lags: the signals share no clear delay
    /// (sustained cues dominate the cross-correlation), `delay_s` is a bound, not a measurement.
    pub delay_at_search_bound: bool,
    /// Samples where signal and reference have opposite signs while either exceeds the
    /// perception threshold, and their total duration, s.
    pub false_cues: usize,
    pub false_cue_duration_s: f64,
}

/// Pair metrics of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisFidelity {
    pub axis: String,
    pub ideal_vs_vehicle: Option<PairMetrics>,
    pub twin_vs_vehicle: Option<PairMetrics>,
    pub twin_vs_ideal: Option<PairMetrics>,
}

/// Rotation perceived above threshold where the vehicle's stays below it: what tilt
/// coordination leaks into the canals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FalseRotation {
    pub roll_samples: usize,
    pub roll_duration_s: f64,
    pub pitch_samples: usize,
    pub pitch_duration_s: f64,
}

/// The `fidelity` section of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fidelity {
    /// Sample period of every signal, which is also the resolution of `delay_s`, s.
    pub delay_resolution_s: f64,
    /// Lags searched for `delay_s`: ±this, s.
    pub delay_search_s: f64,
    pub thresholds: Thresholds,
    pub axes: Vec<AxisFidelity>,
    pub ideal_false_rotation: Option<FalseRotation>,
    pub twin_false_rotation: Option<FalseRotation>,
}

/// Perceived cues per tick, `[f_x, f_y, f_z − g, ω_x, ω_y, ω_z]` (m/s², rad/s).
#[derive(Debug, Clone, Default)]
pub struct Signals {
    pub ts_s: f64,
    pub vehicle: Vec<[f64; 6]>,
    pub ideal: Option<Vec<[f64; 6]>>,
    pub twin: Option<Vec<[f64; 6]>>,
}

/// Largest lag searched for the delay, s.
pub const DELAY_SEARCH_S: f64 = 2.0;

/// Lag (in samples) in `−max..=max` of the largest normalised cross-correlation of `signal`
/// against `reference`; positive when `signal` lags.
pub fn delay_samples(signal: &[f64], reference: &[f64], max: usize) -> Option<isize> {
    let n = signal.len().min(reference.len());
    let mut best: Option<(isize, f64)> = None;
    let max = max.min(n.saturating_sub(2));
    for lag in -(max as isize)..=(max as isize) {
        // signal[i + lag] against reference[i]
        let (s, r) = if lag >= 0 {
            (&signal[lag as usize..n], &reference[..n - lag as usize])
        } else {
            (
                &signal[..n - (-lag) as usize],
                &reference[(-lag) as usize..n],
            )
        };
        if let Some(c) = correlation(s, r) {
            if best.is_none_or(|(_, b)| c > b + 1e-12) {
                best = Some((lag, c));
            }
        }
    }
    best.map(|(l, _)| l)
}

/// Metrics of `signal` against `reference` on one axis with perception threshold `threshold`.
pub fn pair_metrics(signal: &[f64], reference: &[f64], threshold: f64, ts_s: f64) -> PairMetrics {
    let false_cues = signal
        .iter()
        .zip(reference)
        .filter(|(s, r)| **s * **r < 0.0 && (s.abs() > threshold || r.abs() > threshold))
        .count();
    let max_lag = (DELAY_SEARCH_S / ts_s).round() as usize;
    let lag = delay_samples(signal, reference, max_lag);
    PairMetrics {
        rmse: rmse(signal, reference),
        peak_abs_error: max_abs_error(signal, reference),
        correlation: correlation(signal, reference),
        delay_s: lag.map(|l| l as f64 * ts_s),
        delay_at_search_bound: lag.is_some_and(|l| l.unsigned_abs() >= max_lag),
        false_cues,
        false_cue_duration_s: false_cues as f64 * ts_s,
    }
}

fn false_rotation(sim: &[[f64; 6]], vehicle: &[[f64; 6]], th: &[f64; 6], ts: f64) -> FalseRotation {
    let count = |a: usize| {
        sim.iter()
            .zip(vehicle)
            .filter(|(s, v)| s[a].abs() > th[a] && v[a].abs() <= th[a])
            .count()
    };
    let (roll, pitch) = (count(3), count(4));
    FalseRotation {
        roll_samples: roll,
        roll_duration_s: roll as f64 * ts,
        pitch_samples: pitch,
        pitch_duration_s: pitch as f64 * ts,
    }
}

impl Fidelity {
    pub fn of(signals: &Signals, thresholds: Thresholds) -> Self {
        let th = thresholds.si();
        let ts = signals.ts_s;
        let column = |v: &[[f64; 6]], a: usize| v.iter().map(|x| x[a]).collect::<Vec<f64>>();
        let axes = (0..6)
            .map(|a| {
                let veh = column(&signals.vehicle, a);
                let ideal = signals.ideal.as_ref().map(|v| column(v, a));
                let twin = signals.twin.as_ref().map(|v| column(v, a));
                AxisFidelity {
                    axis: AXES[a].to_string(),
                    ideal_vs_vehicle: ideal.as_ref().map(|s| pair_metrics(s, &veh, th[a], ts)),
                    twin_vs_vehicle: twin.as_ref().map(|s| pair_metrics(s, &veh, th[a], ts)),
                    twin_vs_ideal: match (&twin, &ideal) {
                        (Some(t), Some(i)) => Some(pair_metrics(t, i, th[a], ts)),
                        _ => None,
                    },
                }
            })
            .collect();
        Self {
            delay_resolution_s: ts,
            delay_search_s: DELAY_SEARCH_S,
            thresholds,
            axes,
            ideal_false_rotation: signals
                .ideal
                .as_ref()
                .map(|s| false_rotation(s, &signals.vehicle, &th, ts)),
            twin_false_rotation: signals
                .twin
                .as_ref()
                .map(|s| false_rotation(s, &signals.vehicle, &th, ts)),
        }
    }

    /// The axis named `axis` ("fx" … "wz").
    pub fn axis(&self, axis: &str) -> Option<&AxisFidelity> {
        self.axes.iter().find(|a| a.axis == axis)
    }
}
