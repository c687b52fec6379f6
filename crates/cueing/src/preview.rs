//! Reference prediction: the perceived cues the MPC expects over its horizon.
//!
//! The MPC asks, each tick `k`, for the perceived reference `dt` seconds ahead. `constant` and
//! `decay` extend the current reference with a fixed weight per step (folded into the QP once,
//! see [`Preview::weight_at`]), so they only need tick `k`'s value. `stop` also reads the
//! vehicle's current speed and deceleration — causal, what any vehicle model hands the MCA — and
//! `oracle` reads the drive's future (offline validation only).

use scenario::VehicleTrace;

use crate::channel::CueAxis;
use crate::config::Preview;

/// Below this deceleration the vehicle is not braking to a stop, m/s² (coasting, rolling
/// resistance: stopping would take longer than any horizon).
pub const MIN_BRAKING_MPS2: f64 = 0.3;

/// Below this speed the vehicle is taken as standing, m/s.
pub const STANDING_MPS: f64 = 0.1;

/// The perceived reference and the vehicle motion behind it, and how to extend them.
pub struct Predictor<'a> {
    preview: Preview,
    reference: &'a [[f64; 6]],
    trace: &'a VehicleTrace,
}

impl<'a> Predictor<'a> {
    /// `reference[k]`: the perceived vehicle cues of tick `k` (see `sim::perceive_vehicle`).
    pub fn new(preview: Preview, reference: &'a [[f64; 6]], trace: &'a VehicleTrace) -> Self {
        Self {
            preview,
            reference,
            trace,
        }
    }

    /// The predicted perceived cue `axis`, `dt_s` seconds after tick `k` (for `constant` and
    /// `decay` the current value: the MPC applies their weights).
    pub fn at(&self, k: usize, dt_s: f64, axis: CueAxis) -> f64 {
        let now = self.reference[k][axis.index()];
        match self.preview {
            Preview::Constant | Preview::Decay { .. } => now,
            Preview::Oracle => {
                let ahead = (dt_s / self.trace.ts_s).round() as usize;
                self.reference[(k + ahead).min(self.reference.len() - 1)][axis.index()]
            }
            Preview::Stop { tau_s } => match (axis, self.time_to_stop_s(k)) {
                // a braking car stands still after its time to stop and then cues nothing
                (CueAxis::Fx, Some(t_stop)) if dt_s >= t_stop => 0.0,
                _ => now * (-dt_s / tau_s).exp(),
            },
        }
    }

    /// How long until the vehicle stands still if it keeps braking as it does at tick `k`, s;
    /// `None` when it is not braking (or its speed is unknown, as in a CSV trace without it).
    pub fn time_to_stop_s(&self, k: usize) -> Option<f64> {
        let speed = self.trace.speed_mps[k];
        let accel = self.trace.specific_force_mps2[k][0];
        (speed.is_finite() && speed > STANDING_MPS && accel < -MIN_BRAKING_MPS2)
            .then(|| speed / -accel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 10 s at 10 ms of a car braking at `decel` from `speed0` (to a stop, then standing),
    /// steering at a constant 1 m/s² lateral; `speed_known` false: a CSV trace without speed.
    fn braking(speed0: f64, decel: f64, speed_known: bool) -> VehicleTrace {
        let ts = 0.01;
        let n = 1000;
        let speed: Vec<f64> = (0..n)
            .map(|k| (speed0 - decel * k as f64 * ts).max(0.0))
            .collect();
        VehicleTrace {
            ts_s: ts,
            specific_force_mps2: speed
                .iter()
                .map(|&v| [if v > 0.0 { -decel } else { 0.0 }, 1.0, 9.81])
                .collect(),
            angular_rate_radps: vec![[0.0; 3]; n],
            speed_mps: if speed_known {
                speed
            } else {
                vec![f64::NAN; n]
            },
        }
    }

    fn perceived(trace: &VehicleTrace) -> Vec<[f64; 6]> {
        // a stand-in perceived reference: the vehicle cue itself (the predictor only extends it)
        trace
            .specific_force_mps2
            .iter()
            .map(|f| [f[0], f[1], 0.0, 0.0, 0.0, 0.0])
            .collect()
    }

    #[test]
    fn a_braking_cue_decays_until_the_car_would_stand_and_is_zero_after() {
        let trace = braking(10.0, 2.5, true);
        let r = perceived(&trace);
        let p = Predictor::new(Preview::Stop { tau_s: 2.5 }, &r, &trace);
        // at 1 s the car runs at 7.5 m/s: it stands 3 s later
        let k = 100;
        let t_stop = p.time_to_stop_s(k).unwrap();
        assert!((t_stop - 3.0).abs() < 1e-9, "{t_stop}");
        let decayed = -2.5 * (-2.9f64 / 2.5).exp();
        assert!((p.at(k, 2.9, CueAxis::Fx) - decayed).abs() < 1e-12);
        assert_eq!(p.at(k, 3.1, CueAxis::Fx), 0.0);
        // the lateral cue is not the brake's: it decays as with `decay`
        let fy = p.at(k, 3.1, CueAxis::Fy);
        assert!((fy - (-3.1f64 / 2.5).exp()).abs() < 1e-12, "{fy}");
        // standing: nothing to stop
        assert_eq!(p.time_to_stop_s(900), None);
    }

    #[test]
    fn without_a_known_speed_or_a_brake_the_stop_preview_is_the_decay_preview() {
        for trace in [braking(10.0, 2.5, false), braking(10.0, 0.1, true)] {
            let r = perceived(&trace);
            let p = Predictor::new(Preview::Stop { tau_s: 2.0 }, &r, &trace);
            assert_eq!(p.time_to_stop_s(100), None);
            for dt in [0.0, 1.0, 5.0] {
                let want = r[100][0] * (-dt / 2.0f64).exp();
                assert!((p.at(100, dt, CueAxis::Fx) - want).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn the_oracle_reads_the_drive_ahead_and_holds_its_last_tick() {
        let trace = braking(10.0, 2.5, true);
        let r = perceived(&trace);
        let p = Predictor::new(Preview::Oracle, &r, &trace);
        // the car stands from 4 s on
        assert_eq!(p.at(100, 2.0, CueAxis::Fx), -2.5);
        assert_eq!(p.at(100, 3.5, CueAxis::Fx), 0.0);
        assert_eq!(p.at(990, 5.0, CueAxis::Fx), r[999][0]);
    }
}
