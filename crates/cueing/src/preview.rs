//! Reference prediction: the perceived cues the MPC expects over its horizon.
//!
//! The MPC asks, each tick `k`, for the perceived reference `dt` seconds ahead. `constant` and
//! `decay` extend the current reference with a fixed weight per step (folded into the QP once,
//! see [`Preview::weight_at`]), so they only need tick `k`'s value. `stop` also reads the
//! vehicle's current speed and deceleration — causal, what any vehicle model hands the MCA —,
//! `manoeuvre` also the cue's slope over the last [`SLOPE_WINDOW_S`] (the manoeuvre under way:
//! an onset, a turn's exit, a brake released; causal), `route` the road ahead (stop lines and
//! bends, never the drive's motion) and `oracle` the drive's future (offline validation only).

use scenario::VehicleTrace;

use crate::channel::CueAxis;
use crate::config::Preview;

/// Below this deceleration the vehicle is not braking to a stop, m/s² (coasting, rolling
/// resistance: stopping would take longer than any horizon).
pub const MIN_BRAKING_MPS2: f64 = 0.3;

/// Below this speed the vehicle is taken as standing, m/s.
pub const STANDING_MPS: f64 = 0.1;

/// The deceleration a `route` preview expects a driver to stop at when not braking yet, m/s²:
/// a comfortable service brake (chosen before any drive was run with it, not fitted to one).
pub const COMFORT_DECEL_MPS2: f64 = 2.0;

/// How long a cue ramping away from zero (a manoeuvre's onset) is expected to go on ramping
/// before it holds, s: a brake applied at the jerks drivers use reaches its level in 0.3–0.5 s,
/// a turn entered along a clothoid or a lane change's first quarter takes 1–3 s (0.5 and 1 s
/// were measured: 1 s cues better on 19 of 20 scenario-axes, README "Reference prediction").
pub const ONSET_RAMP_S: f64 = 1.0;

/// The window a `manoeuvre` preview reads the cue's slope over, s (long enough that a sampled
/// trace's noise does not read as a manoeuvre, short against an onset).
pub const SLOPE_WINDOW_S: f64 = 0.2;

/// Below this slope a cue is taken as steady, m/s³.
pub const STEADY_SLOPE_MPS3: f64 = 0.5;

/// The vehicle's longitudinal motion a `route` preview expects from now: cruising at the
/// present speed, braking to the next stop line (if it brakes already, at the deceleration that
/// stops it at the line; if not, at [`COMFORT_DECEL_MPS2`] from where that stop begins),
/// standing after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoutePlan {
    /// Where the car is along the road now, m, and its speed, m/s.
    pub distance_m: f64,
    pub speed_mps: f64,
    /// When braking starts and the deceleration it brakes with (`None`: no stop ahead).
    pub brake: Option<(f64, f64)>,
}

impl RoutePlan {
    /// Acceleration, speed and distance along the road `t` seconds from now.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let (v0, s0) = (self.speed_mps, self.distance_m);
        match self.brake {
            Some((t_b, decel)) if t >= t_b => {
                let s_b = s0 + v0 * t_b;
                let tt = (t - t_b).min(v0 / decel);
                let a = if t - t_b < v0 / decel { -decel } else { 0.0 };
                (a, v0 - decel * tt, s_b + v0 * tt - 0.5 * decel * tt * tt)
            }
            _ => (0.0, v0, s0 + v0 * t),
        }
    }
}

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
            Preview::Stop { tau_s } => self.stop_at(k, dt_s, axis, tau_s),
            Preview::Manoeuvre { tau_s, .. } => self.manoeuvre_at(k, dt_s, axis, tau_s),
            Preview::Route { tau_s } => match (axis, self.route_plan(k)) {
                (CueAxis::Fx | CueAxis::Fy, Some(plan)) => {
                    let road = |t: f64| {
                        let (a, v, s) = plan.at(t);
                        let kappa = self.route().map_or(0.0, |r| r.curvature_at(s));
                        if axis == CueAxis::Fx {
                            a
                        } else {
                            v * v * kappa
                        }
                    };
                    // what the road explains follows the road; the rest fades
                    road(dt_s) + (now - road(0.0)) * (-dt_s / tau_s).exp()
                }
                _ => self.stop_at(k, dt_s, axis, tau_s),
            },
        }
    }

    fn stop_at(&self, k: usize, dt_s: f64, axis: CueAxis, tau_s: f64) -> f64 {
        let now = self.reference[k][axis.index()];
        match (axis, self.time_to_stop_s(k)) {
            // a braking car stands still after its time to stop and then cues nothing
            (CueAxis::Fx, Some(t_stop)) if dt_s >= t_stop => 0.0,
            _ => now * (-dt_s / tau_s).exp(),
        }
    }

    /// The `manoeuvre` forecast: see [`Preview::Manoeuvre`].
    fn manoeuvre_at(&self, k: usize, dt_s: f64, axis: CueAxis, tau_s: f64) -> f64 {
        let now = self.reference[k][axis.index()];
        let slope = self.slope(k, axis);
        if !matches!(axis, CueAxis::Fx | CueAxis::Fy) || slope.abs() < STEADY_SLOPE_MPS3 {
            return self.stop_at(k, dt_s, axis, tau_s);
        }
        if axis == CueAxis::Fx && self.time_to_stop_s(k).is_some_and(|t| dt_s >= t) {
            return 0.0;
        }
        if now * slope < 0.0 {
            // ramping out: the cue ends where its ramp reaches zero
            let t_end = -now / slope;
            return if dt_s < t_end {
                now + slope * dt_s
            } else {
                0.0
            };
        }
        // ramping in: the onset goes on for a while, then what it reached is held and fades
        let t_ramp = dt_s.min(ONSET_RAMP_S);
        (now + slope * t_ramp) * (-(dt_s - t_ramp) / tau_s).exp()
    }

    /// The slope of the perceived cue `axis` over the last [`SLOPE_WINDOW_S`] up to tick `k`,
    /// per second (causal: ticks before `k` only).
    pub fn slope(&self, k: usize, axis: CueAxis) -> f64 {
        let window = ((SLOPE_WINDOW_S / self.trace.ts_s).round() as usize).clamp(1, k.max(1));
        if k == 0 {
            return 0.0;
        }
        let i = axis.index();
        (self.reference[k][i] - self.reference[k - window][i]) / (window as f64 * self.trace.ts_s)
    }

    fn route(&self) -> Option<&scenario::Route> {
        self.trace.route.as_ref()
    }

    /// What a `route` preview expects of the vehicle from tick `k`: from the road (its stop
    /// lines) and the speed and deceleration now only. `None` without a road or a speed.
    pub fn route_plan(&self, k: usize) -> Option<RoutePlan> {
        let route = self.route()?;
        let distance_m = *route.distance_m.get(k)?;
        let speed_mps = self.trace.speed_mps[k];
        if !speed_mps.is_finite() {
            return None;
        }
        let brake = route
            .next_stop_m(distance_m)
            .filter(|_| speed_mps > STANDING_MPS)
            .map(|line| {
                let d = line - distance_m;
                let needed = speed_mps * speed_mps / (2.0 * d);
                // braking now, and for this line (not for a bend with the line far off)
                let braking = self.trace.specific_force_mps2[k][0] < -MIN_BRAKING_MPS2
                    && needed >= MIN_BRAKING_MPS2;
                if braking || needed >= COMFORT_DECEL_MPS2 {
                    (0.0, needed)
                } else {
                    // cruise to where a comfortable stop begins
                    let d_brake = speed_mps * speed_mps / (2.0 * COMFORT_DECEL_MPS2);
                    ((d - d_brake) / speed_mps, COMFORT_DECEL_MPS2)
                }
            });
        Some(RoutePlan {
            distance_m,
            speed_mps,
            brake,
        })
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
            route: None,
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

    /// A straight road with a stop line 100 m ahead of a car cruising at 10 m/s, then a left
    /// bend of radius 50 m beyond it: closed forms of the `route` forecast.
    fn road(stop_m: Option<f64>, bend_from_m: f64) -> VehicleTrace {
        let mut t = braking(10.0, 0.0, true);
        let n = t.len();
        t.speed_mps = vec![10.0; n];
        t.specific_force_mps2 = vec![[0.0, 0.0, 9.81]; n];
        let distance_m: Vec<f64> = (0..n).map(|k| k as f64 * 0.1).collect();
        let curvature_per_m = distance_m
            .iter()
            .map(|&d| if d >= bend_from_m { 1.0 / 50.0 } else { 0.0 })
            .collect();
        t.route = Some(scenario::Route {
            distance_m,
            curvature_per_m,
            stop_lines_m: stop_m.into_iter().collect(),
        });
        t
    }

    #[test]
    fn the_route_forecasts_a_comfortable_stop_at_the_line_ahead() {
        let trace = road(Some(100.0), 1e9);
        let r = vec![[0.0; 6]; trace.len()];
        let p = Predictor::new(Preview::Route { tau_s: 2.5 }, &r, &trace);
        // 100 m at 10 m/s, braking at 2 m/s² takes 25 m: cruise 7.5 s, brake 5 s, stand
        let plan = p.route_plan(0).unwrap();
        let (t_b, decel) = plan.brake.unwrap();
        assert!(
            (t_b - 7.5).abs() < 1e-12 && decel == COMFORT_DECEL_MPS2,
            "{plan:?}"
        );
        assert_eq!(p.at(0, 7.0, CueAxis::Fx), 0.0);
        assert_eq!(p.at(0, 8.0, CueAxis::Fx), -2.0);
        assert_eq!(p.at(0, 13.0, CueAxis::Fx), 0.0);
        let (_, v, s) = plan.at(12.5);
        assert!(v.abs() < 1e-12 && (s - 100.0).abs() < 1e-9, "{v} {s}");
        // already braking, it keeps the deceleration that stops at the line: 10²/(2·100)
        let mut braking = trace.clone();
        braking.specific_force_mps2[0][0] = -1.0;
        let p = Predictor::new(Preview::Route { tau_s: 2.5 }, &r, &braking);
        assert_eq!(p.route_plan(0).unwrap().brake, Some((0.0, 0.5)));
        // a perceived cue that is that braking is forecast as it, once, not twice
        let mut felt = r.clone();
        felt[0][0] = -0.5;
        let p = Predictor::new(Preview::Route { tau_s: 2.5 }, &felt, &braking);
        for dt in [0.0, 1.0, 10.0, 19.0] {
            assert!((p.at(0, dt, CueAxis::Fx) + 0.5).abs() < 1e-12, "{dt}");
        }
        // 10 m/s at 0.5 m/s² stands after 20 s, at the line
        assert_eq!(p.at(0, 21.0, CueAxis::Fx), 0.0);
    }

    #[test]
    fn the_route_forecasts_the_bend_ahead_and_fades_what_the_road_does_not_explain() {
        let trace = road(None, 30.0);
        // the driver is swerving now (1 m/s² the straight road does not explain)
        let mut r = vec![[0.0; 6]; trace.len()];
        r[0][1] = 1.0;
        let p = Predictor::new(Preview::Route { tau_s: 2.5 }, &r, &trace);
        assert_eq!(p.at(0, 0.0, CueAxis::Fy), 1.0);
        // the bend starts 3 s ahead at 10 m/s: v²/R = 2 m/s² there, plus the faded swerve
        let fade = (-4.0f64 / 2.5).exp();
        assert!((p.at(0, 4.0, CueAxis::Fy) - (2.0 + fade)).abs() < 1e-12);
        assert!((p.at(0, 2.0, CueAxis::Fy) - (-2.0f64 / 2.5).exp()).abs() < 1e-12);
        // without a road it is the stop preview
        let mut no_road = trace.clone();
        no_road.route = None;
        let q = Predictor::new(Preview::Route { tau_s: 2.5 }, &r, &no_road);
        assert!((q.at(0, 4.0, CueAxis::Fy) - fade).abs() < 1e-12);
    }

    const MANOEUVRE: Preview = Preview::Manoeuvre {
        tau_s: 2.5,
        confidence_tau_s: None,
    };

    /// A perceived lateral cue that ramps at `slope` m/s³ from `from` m/s² for 1 s, then holds:
    /// a turn's entry (away from zero) or exit (towards zero), on a car cruising at 20 m/s.
    fn ramp(from: f64, slope: f64) -> (VehicleTrace, Vec<[f64; 6]>) {
        let mut trace = braking(20.0, 0.0, true);
        trace.specific_force_mps2 = vec![[0.0, 0.0, 9.81]; trace.len()];
        let r = (0..trace.len())
            .map(|k| {
                let t = (k as f64 * trace.ts_s).min(1.0);
                [0.0, from + slope * t, 0.0, 0.0, 0.0, 0.0]
            })
            .collect();
        (trace, r)
    }

    #[test]
    fn a_cue_ramping_towards_zero_is_forecast_to_end_where_its_ramp_reaches_zero() {
        // a turn's exit: 3 m/s² falling at 3 m/s³, read 0.5 s in (1.5 m/s² left, 0.5 s to go)
        let (trace, r) = ramp(3.0, -3.0);
        let p = Predictor::new(MANOEUVRE, &r, &trace);
        let k = 50;
        assert!((p.slope(k, CueAxis::Fy) + 3.0).abs() < 1e-9);
        for dt in [0.0, 0.1, 0.3, 0.49] {
            let want = 1.5 - 3.0 * dt;
            assert!((p.at(k, dt, CueAxis::Fy) - want).abs() < 1e-9, "{dt}");
        }
        for dt in [0.5, 1.0, 5.0] {
            assert_eq!(p.at(k, dt, CueAxis::Fy), 0.0, "{dt}");
        }
    }

    #[test]
    fn a_cue_ramping_away_from_zero_ramps_for_the_onset_then_holds_and_fades() {
        // a turn's entry at 4 m/s³, read 0.3 s in (1.2 m/s²)
        let (trace, r) = ramp(0.0, 4.0);
        let p = Predictor::new(MANOEUVRE, &r, &trace);
        let k = 30;
        assert!((p.at(k, 0.25, CueAxis::Fy) - 2.2).abs() < 1e-9);
        let peak = 1.2 + 4.0 * ONSET_RAMP_S;
        assert!((p.at(k, ONSET_RAMP_S, CueAxis::Fy) - peak).abs() < 1e-9);
        let later = peak * (-(2.0 - ONSET_RAMP_S) / 2.5f64).exp();
        assert!((p.at(k, 2.0, CueAxis::Fy) - later).abs() < 1e-9);
        // mirrored: a turn the other way is forecast mirrored
        let (trace_m, r_m) = ramp(0.0, -4.0);
        let q = Predictor::new(MANOEUVRE, &r_m, &trace_m);
        for dt in [0.0, 0.25, 0.5, 2.0, 6.0] {
            assert_eq!(q.at(k, dt, CueAxis::Fy), -p.at(k, dt, CueAxis::Fy));
        }
    }

    #[test]
    fn a_steady_cue_and_a_braking_car_are_forecast_as_by_the_stop_preview() {
        // the ramp ended at 1 s: from 1.2 s on the cue is steady
        let (trace, r) = ramp(0.0, 4.0);
        let m = Predictor::new(MANOEUVRE, &r, &trace);
        let s = Predictor::new(Preview::Stop { tau_s: 2.5 }, &r, &trace);
        for dt in [0.0, 1.0, 4.0] {
            assert_eq!(m.at(150, dt, CueAxis::Fy), s.at(150, dt, CueAxis::Fy));
        }
        // braking at a steady 2.5 m/s²: the car stands 3 s after 1 s, nothing after
        let trace = braking(10.0, 2.5, true);
        let r = perceived(&trace);
        let m = Predictor::new(MANOEUVRE, &r, &trace);
        let s = Predictor::new(Preview::Stop { tau_s: 2.5 }, &r, &trace);
        for dt in [0.0, 2.9, 3.1] {
            assert_eq!(m.at(100, dt, CueAxis::Fx), s.at(100, dt, CueAxis::Fx));
        }
    }

    #[test]
    fn only_a_manoeuvre_forecast_given_a_confidence_fades_the_cue_weight_along_the_horizon() {
        for p in [
            Preview::Constant,
            Preview::Decay { tau_s: 1.0 },
            Preview::Stop { tau_s: 2.5 },
            Preview::Route { tau_s: 2.5 },
            Preview::Oracle,
        ] {
            assert_eq!(p.confidence_at(5.0), 1.0, "{p}");
        }
        assert_eq!(MANOEUVRE.confidence_at(5.0), 1.0);
        let m: Preview = "manoeuvre:2.5:3".parse().unwrap();
        assert_eq!(m.confidence_at(0.0), 1.0);
        let c = m.confidence_at(3.0);
        assert!((c - (-1.0f64).exp()).abs() < 1e-12, "{c}");
        assert!(m.confidence_at(7.1) < m.confidence_at(1.0));
        assert_eq!(m.to_string().parse::<Preview>(), Ok(m));
        assert_eq!(MANOEUVRE.to_string().parse::<Preview>(), Ok(MANOEUVRE));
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
