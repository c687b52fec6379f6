//! Reference prediction: the perceived cues the MPC expects over its horizon.
//!
//! The MPC asks, each tick `k`, for the perceived reference `dt` seconds ahead. `constant` and
//! `decay` extend the current reference with a fixed weight per step (folded into the QP once,
//! see [`Preview::weight_at`]), so they only need tick `k`'s value. `stop` also reads the
//! vehicle's current speed and deceleration — causal, what any vehicle model hands the MCA —,
//! `manoeuvre` also the cue's slope over the last [`SLOPE_WINDOW_S`] (the manoeuvre under way:
//! an onset, a turn's exit, a brake released; causal), `route` the road ahead (stop lines and
//! bends, never the drive's motion) and `oracle` the drive's future (offline validation only).

use std::cell::RefCell;

use scenario::VehicleTrace;
use vestibular::{DiscreteStateSpace, VestibularModel};

use crate::channel::CueAxis;
use crate::config::Preview;
use crate::CueingError;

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

/// The acceleration a `route` preview expects a driver to speed up to a higher limit at when
/// not accelerating yet, m/s² (a moderate pull-away; chosen before any drive was run with it).
pub const COMFORT_ACCEL_MPS2: f64 = 1.5;

/// A car within this of the limit in force drives at it, m/s.
pub const AT_LIMIT_MPS: f64 = 0.5;

/// The phases of a [`RoutePlan`] at most, and how far ahead it is planned, s (past any horizon).
const MAX_PHASES: usize = 8;
const PLAN_S: f64 = 30.0;

/// The vehicle's longitudinal motion a `route` preview expects from now, as phases of constant
/// acceleration: a standing car stands (when it pulls away is the driver's); below the limit
/// in force it speeds up to it (at its present acceleration if it accelerates, else at
/// [`COMFORT_ACCEL_MPS2`], or harder if it accelerates harder now); at a higher limit ahead it speeds up there; for a stop line or a
/// lower limit ahead it brakes to be stopped at the line or at the limit by its sign (if it
/// brakes already, at the deceleration that does so; if not, at [`COMFORT_DECEL_MPS2`] from
/// where that braking begins); otherwise it cruises. Without limits the limit is the speed now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoutePlan {
    /// Where the car is along the road now, m, and its speed, m/s.
    pub distance_m: f64,
    pub speed_mps: f64,
    /// (start s from now, acceleration m/s²), by start; the last holds on.
    phases: [(f64, f64); MAX_PHASES],
    n_phases: usize,
}

impl RoutePlan {
    /// The phases: (start s from now, acceleration m/s²), the last holding on.
    pub fn phases(&self) -> &[(f64, f64)] {
        &self.phases[..self.n_phases]
    }

    /// Acceleration, speed and distance along the road `t` seconds from now.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let (mut v, mut s) = (self.speed_mps, self.distance_m);
        let phases = self.phases();
        for (i, &(t0, a)) in phases.iter().enumerate() {
            let t1 = phases.get(i + 1).map_or(f64::INFINITY, |p| p.0);
            let dt = (t.min(t1) - t0).max(0.0);
            // a braking phase ends at a stand (exactly: not a rounding's creep)
            let stood = a < 0.0 && dt >= v / -a;
            let dt = if stood { v / -a } else { dt };
            s += v * dt + 0.5 * a * dt * dt;
            v = if stood { 0.0 } else { (v + a * dt).max(0.0) };
            if t < t1 {
                return (if stood { 0.0 } else { a }, v, s);
            }
        }
        (0.0, v, s)
    }

    fn push(&mut self, t0: f64, a: f64) {
        if self.n_phases > 0 && self.phases[self.n_phases - 1].1 == a {
            return;
        }
        if self.n_phases < MAX_PHASES {
            self.phases[self.n_phases] = (t0, a);
            self.n_phases += 1;
        }
    }

    /// The plan from `distance_m` at `speed_mps`, accelerating now at `accel_mps2`, on `road`.
    pub fn new(road: &scenario::Route, distance_m: f64, speed_mps: f64, accel_mps2: f64) -> Self {
        let mut plan = Self {
            distance_m,
            speed_mps,
            phases: [(0.0, 0.0); MAX_PHASES],
            n_phases: 0,
        };
        let (mut t, mut s, mut v) = (0.0, distance_m, speed_mps);
        let mut now = Some(accel_mps2);
        // every pass ends a phase, or ends the plan (a phase that lasts forever); the last
        // slot is kept for the cruise or stand that ends the plan
        for _ in 0..4 * MAX_PHASES {
            if t >= PLAN_S || plan.n_phases >= MAX_PHASES - 1 || v <= STANDING_MPS {
                break;
            }
            let limit = road.limit_at(s).unwrap_or(speed_mps);
            let (a, dur) = next_phase(road, s, v, limit, now.take());
            plan.push(t, a);
            if !dur.is_finite() {
                return plan;
            }
            s += v * dur + 0.5 * a * dur * dur;
            v = (v + a * dur).max(0.0);
            t += dur;
        }
        plan.push(t, 0.0);
        plan
    }
}

/// The next phase from `s` at `v` under `limit`: (acceleration, duration); `now` is the
/// vehicle's present acceleration on the first phase (None after).
fn next_phase(road: &scenario::Route, s: f64, v: f64, limit: f64, now: Option<f64>) -> (f64, f64) {
    // what is ahead to slow down for: (distance, speed to have there), the most demanding; a
    // sign slower than where the car is heading counts, if not yet slower than it is
    let stop = road.next_stop_m(s).map(|line| (line - s, 0.0));
    let slower = road
        .next_limit(s)
        .filter(|l| l.speed_mps < v.max(limit))
        .map(|l| (l.from_m - s, l.speed_mps));
    let needed = |(d, to): (f64, f64)| (v * v - to * to) / (2.0 * d.max(1e-6));
    let targets = [stop, slower];
    let target = targets
        .into_iter()
        .flatten()
        .max_by(|a, b| needed(*a).total_cmp(&needed(*b)));
    let braking_now = now.is_some_and(|a| a < -MIN_BRAKING_MPS2);
    let c = COMFORT_DECEL_MPS2;
    if let Some((d, to)) = target {
        let n = needed((d, to));
        // (the phase before ends where the comfortable braking begins, to rounding)
        if (braking_now && n >= MIN_BRAKING_MPS2) || n >= c * (1.0 - 1e-9) {
            return (-n, (v - to) / n);
        }
    }
    if v < limit - AT_LIMIT_MPS {
        // an acceleration under way may still be ramping up to where it goes: at least the
        // comfortable one
        let a = now.unwrap_or(0.0).max(COMFORT_ACCEL_MPS2);
        // up to the limit, or to the speed from which a comfortable braking just makes what
        // is ahead, if that comes first: (v_m² − v²)/2a + (v_m² − to²)/2c = d
        let peak = targets
            .into_iter()
            .flatten()
            .map(|(d, to)| {
                let vm2 = (d + v * v / (2.0 * a) + to * to / (2.0 * c)) / (0.5 / a + 0.5 / c);
                vm2.max(0.0).sqrt()
            })
            .fold(limit, f64::min);
        return (a, (peak - v).max(0.0) / a);
    }
    // cruise: to where braking for what is ahead begins, or to the next sign (to plan anew
    // under it, whatever it says)
    let sign = road.next_limit(s).map(|l| l.from_m - s);
    let brake_from = target
        .filter(|&(_, to)| to < v)
        .map(|(d, to)| d - (v * v - to * to) / (2.0 * c));
    let d = [brake_from, sign]
        .into_iter()
        .flatten()
        .fold(f64::INFINITY, f64::min);
    (0.0, d.max(0.0) / v)
}

/// The perceived reference and the vehicle motion behind it, and how to extend them.
pub struct Predictor<'a> {
    preview: Preview,
    reference: &'a [[f64; 6]],
    trace: &'a VehicleTrace,
    /// For `route` on a drive with a road: how the forecast is perceived.
    road: Option<RoadPerception>,
}

/// The otoliths a `route` forecast of the vehicle's specific force is perceived through: the
/// discrete otolith model, the vehicle's otolith states (x, y) after every tick of the drive,
/// and the last tick's forecast, perceived, at every tick ahead.
struct RoadPerception {
    otolith: DiscreteStateSpace,
    /// `[tick][axis][state]`, flat.
    states: Vec<f64>,
    forecast: RefCell<Forecast>,
}

/// Perceived f̂x, f̂y forecast from tick `k`, one value per tick ahead from 0.
#[derive(Default)]
struct Forecast {
    k: Option<usize>,
    fx: Vec<f64>,
    fy: Vec<f64>,
}

impl<'a> Predictor<'a> {
    /// `reference[k]`: the perceived vehicle cues of tick `k` (see `sim::perceive_vehicle`).
    pub fn new(preview: Preview, reference: &'a [[f64; 6]], trace: &'a VehicleTrace) -> Self {
        Self {
            preview,
            reference,
            trace,
            road: None,
        }
    }

    /// A `route` forecast of the vehicle's motion perceived through `model`'s otoliths (the
    /// model `reference` was perceived with), from the vehicle's own otolith state at each
    /// tick. Without it a `route` forecast is the vehicle's specific force itself, which the
    /// otoliths pass at unit gain only when it is steady.
    pub fn perceiving_road(mut self, model: &VestibularModel) -> Result<Self, CueingError> {
        if matches!(self.preview, Preview::Route { .. }) && self.trace.route.is_some() {
            self.road = Some(RoadPerception::new(self.trace, model)?);
        }
        Ok(self)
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
            Preview::Route { tau_s } => match (axis, &self.road) {
                (CueAxis::Fx | CueAxis::Fy, Some(road)) => road
                    .perceived(self, k, dt_s, axis, tau_s)
                    .unwrap_or_else(|| self.stop_at(k, dt_s, axis, tau_s)),
                (CueAxis::Fx | CueAxis::Fy, None) => match self.route_plan(k) {
                    Some(plan) => {
                        // the road's forecast as the vehicle's specific force; the perceived
                        // difference of now fading as the rest does
                        let vehicle = self.trace.specific_force_mps2[k][axis.index()];
                        self.road_specific_force(k, &plan, dt_s, axis, tau_s)
                            + (now - vehicle) * (-dt_s / tau_s).exp()
                    }
                    None => self.stop_at(k, dt_s, axis, tau_s),
                },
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
        if k == 0 {
            return 0.0;
        }
        // a window reaching back before the drive starts is cut at its first tick
        let window = ((SLOPE_WINDOW_S / self.trace.ts_s).round() as usize).clamp(1, k);
        let i = axis.index();
        (self.reference[k][i] - self.reference[k - window][i]) / (window as f64 * self.trace.ts_s)
    }

    fn route(&self) -> Option<&scenario::Route> {
        self.trace.route.as_ref()
    }

    /// The vehicle's specific force `axis` (x, y) the road explains `t` s after tick `k`
    /// (`plan`: [`Predictor::route_plan`]'s), and the rest of the present one fading with
    /// `tau_s`: what the driver does that the road does not explain.
    pub fn road_specific_force(
        &self,
        k: usize,
        plan: &RoutePlan,
        t: f64,
        axis: CueAxis,
        tau_s: f64,
    ) -> f64 {
        let road = |t: f64| {
            let (a, v, s) = plan.at(t);
            match axis {
                CueAxis::Fx => a,
                _ => v * v * self.route().map_or(0.0, |r| r.curvature_at(s)),
            }
        };
        let now = self.trace.specific_force_mps2[k][axis.index()];
        road(t) + (now - road(0.0)) * (-t / tau_s).exp()
    }

    /// What a `route` preview expects of the vehicle from tick `k`: from the road (its stop
    /// lines and speed limits) and the speed and acceleration now only. `None` without a road
    /// or a speed.
    pub fn route_plan(&self, k: usize) -> Option<RoutePlan> {
        let route = self.route()?;
        let distance_m = *route.distance_m.get(k)?;
        let speed_mps = self.trace.speed_mps[k];
        if !speed_mps.is_finite() {
            return None;
        }
        let accel = self.trace.specific_force_mps2[k][0];
        Some(RoutePlan::new(route, distance_m, speed_mps, accel))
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

impl RoadPerception {
    fn new(trace: &VehicleTrace, model: &VestibularModel) -> Result<Self, CueingError> {
        let lti = |e: vestibular::LtiError| CueingError::Model(format!("otolith: {e}"));
        let otolith = model
            .organ_models()
            .map_err(lti)?
            .otolith
            .discretize(trace.ts_s)
            .map_err(lti)?;
        let ns = otolith.a.nrows();
        if ns > 4 {
            return Err(CueingError::Model(format!(
                "otolith model of {ns} states: a route forecast perceives through at most 4"
            )));
        }
        // the vehicle's perception as the reference is made, keeping the x and y states
        let mut states = Vec::with_capacity(trace.len() * 2 * ns);
        crate::sim::perceive_each(trace, model, |_, state| {
            for axis in 0..2 {
                states.extend(state.otolith[axis].iter());
            }
        })?;
        Ok(Self {
            otolith,
            states,
            forecast: RefCell::new(Forecast::default()),
        })
    }

    /// The perceived forecast of `axis` `dt_s` after tick `k`: the road's specific force
    /// ([`Predictor::road_specific_force`]) through the otoliths from the vehicle's state;
    /// `None` where the plan is (no speed). The plan is made once per tick.
    fn perceived(
        &self,
        p: &Predictor,
        k: usize,
        dt_s: f64,
        axis: CueAxis,
        tau_s: f64,
    ) -> Option<f64> {
        let ts = p.trace.ts_s;
        // (a non-finite or far ask is the plan's end: it holds from there)
        let dt_s = if dt_s.is_finite() {
            dt_s.clamp(0.0, PLAN_S)
        } else {
            PLAN_S
        };
        let j = (dt_s / ts).round() as usize;
        let mut fc = self.forecast.borrow_mut();
        if fc.k != Some(k) || fc.fx.len() <= j {
            let plan = p.route_plan(k)?;
            // the whole horizon once per tick: the MPC asks step by step
            let len = (j + 1).max(fc.fx.len()).max((HORIZON_HINT_S / ts) as usize);
            let fc = &mut *fc;
            fc.k = Some(k);
            self.simulate(p, k, &plan, CueAxis::Fx, tau_s, len, &mut fc.fx);
            self.simulate(p, k, &plan, CueAxis::Fy, tau_s, len, &mut fc.fy);
        }
        let series = if axis == CueAxis::Fx { &fc.fx } else { &fc.fy };
        Some(series[j])
    }

    /// `out[j]`: the perceived `axis` j ticks after `k` (j = 0: the reference itself).
    #[allow(clippy::too_many_arguments)]
    fn simulate(
        &self,
        p: &Predictor,
        k: usize,
        plan: &RoutePlan,
        axis: CueAxis,
        tau_s: f64,
        len: usize,
        out: &mut Vec<f64>,
    ) {
        let (ss, ns) = (&self.otolith, self.otolith.a.nrows());
        let a_i = axis.index();
        let mut x = [0.0; 4];
        let mut next = [0.0; 4];
        let at = (k * 2 + a_i) * ns;
        x[..ns].copy_from_slice(&self.states[at..at + ns]);
        out.clear();
        out.push(p.reference[k][a_i]);
        for j in 1..len {
            let u = p.road_specific_force(k, plan, j as f64 * p.trace.ts_s, axis, tau_s);
            let mut y = ss.d[(0, 0)] * u;
            for r in 0..ns {
                y += ss.c[(0, r)] * x[r];
                next[r] = ss.b[(r, 0)] * u + (0..ns).map(|c| ss.a[(r, c)] * x[c]).sum::<f64>();
            }
            x[..ns].copy_from_slice(&next[..ns]);
            out.push(y);
        }
    }
}

/// How far ahead a `route` forecast is perceived at once, s (the default horizon's 7.1 s and
/// more; a longer ask extends it).
const HORIZON_HINT_S: f64 = 7.2;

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
            speed_limits: Vec::new(),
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
        let phases = plan.phases();
        assert_eq!(phases.len(), 3, "{plan:?}");
        assert_eq!(phases[0], (0.0, 0.0));
        assert!((phases[1].0 - 7.5).abs() < 1e-12, "{plan:?}");
        assert!((phases[1].1 + COMFORT_DECEL_MPS2).abs() < 1e-12, "{plan:?}");
        assert!(
            (phases[2].0 - 12.5).abs() < 1e-9 && phases[2].1 == 0.0,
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
        assert_eq!(p.route_plan(0).unwrap().phases()[0], (0.0, -0.5));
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

    /// The straight road of [`road`] with speed limits `(from m, m/s)`, the car at `speed`.
    fn limited(limits: &[(f64, f64)], stop_m: Option<f64>, speed: f64) -> VehicleTrace {
        let mut t = road(stop_m, 1e9);
        t.speed_mps = vec![speed; t.len()];
        t.route.as_mut().unwrap().speed_limits = limits
            .iter()
            .map(|&(from_m, speed_mps)| scenario::SpeedLimit { from_m, speed_mps })
            .collect();
        t
    }

    fn close(a: (f64, f64), b: (f64, f64)) -> bool {
        (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9
    }

    #[test]
    fn the_route_forecasts_speeding_up_past_a_higher_limit_and_slowing_to_a_lower_one_by_its_sign()
    {
        let r = vec![[0.0; 6]; 1000];
        let plan = |t: &VehicleTrace| {
            Predictor::new(Preview::Route { tau_s: 2.5 }, &r, t)
                .route_plan(0)
                .unwrap()
        };
        // 10 m/s, 15 m/s from 50 m: cruise 5 s, speed up at 1.5 m/s² for 10/3 s, cruise
        let up = plan(&limited(&[(0.0, 10.0), (50.0, 15.0)], None, 10.0));
        let want = [
            (0.0, 0.0),
            (5.0, COMFORT_ACCEL_MPS2),
            (5.0 + 5.0 / 1.5, 0.0),
        ];
        assert_eq!(up.phases().len(), 3, "{up:?}");
        assert!(
            up.phases().iter().zip(&want).all(|(a, b)| close(*a, *b)),
            "{up:?}"
        );
        let (a, v, _) = up.at(20.0);
        assert!(a == 0.0 && (v - 15.0).abs() < 1e-9);
        // 5 m/s from 100 m: braking from 10 to 5 at 2 m/s² takes (100 − 25)/4 = 18.75 m, so
        // cruise 8.125 s, brake 2.5 s, and pass the sign at 5 m/s
        let down = plan(&limited(&[(0.0, 10.0), (100.0, 5.0)], None, 10.0));
        let want = [(0.0, 0.0), (8.125, -COMFORT_DECEL_MPS2), (10.625, 0.0)];
        assert!(
            down.phases().iter().zip(&want).all(|(a, b)| close(*a, *b)),
            "{down:?}"
        );
        let (_, v, s) = down.at(10.625);
        assert!(
            (v - 5.0).abs() < 1e-9 && (s - 100.0).abs() < 1e-9,
            "{v} {s}"
        );
        // under a 20 m/s limit with a stop line 60 m ahead it speeds up only as far as a
        // comfortable stop at the line allows: (v² − 100)/3 + v²/4 = 60, v = √160
        let short = plan(&limited(&[(0.0, 20.0)], Some(60.0), 10.0));
        let peak = 160f64.sqrt();
        let t_up = (peak - 10.0) / COMFORT_ACCEL_MPS2;
        let want = [(0.0, COMFORT_ACCEL_MPS2), (t_up, -COMFORT_DECEL_MPS2)];
        assert!(
            short.phases().iter().zip(&want).all(|(a, b)| close(*a, *b)),
            "{short:?}"
        );
        let (a, v, s) = short.at(30.0);
        assert!(
            a == 0.0 && v == 0.0 && (s - 60.0).abs() < 1e-9,
            "{a} {v} {s}"
        );
        // a sign that changes nothing is passed, and the plan goes on to the next one
        let same = plan(&limited(
            &[(0.0, 10.0), (100.0, 10.3), (200.0, 20.0)],
            None,
            10.0,
        ));
        let want = [
            (0.0, 0.0),
            (20.0, COMFORT_ACCEL_MPS2),
            (20.0 + 10.0 / 1.5, 0.0),
        ];
        assert!(
            same.phases().iter().zip(&want).all(|(a, b)| close(*a, *b)),
            "{same:?}"
        );
        // speeding up towards a 20 m/s limit with a 15 m/s sign 50 m ahead, it reaches the sign
        // at 15 m/s, braking comfortably from the peak, and goes on at 15
        let capped = plan(&limited(&[(0.0, 20.0), (50.0, 15.0)], None, 10.0));
        let p = capped.phases();
        assert!(
            p[0].1 == COMFORT_ACCEL_MPS2 && (p[1].1 + COMFORT_DECEL_MPS2).abs() < 1e-9,
            "{capped:?}"
        );
        let (_, v_sign, s_sign) = capped.at(p[2].0);
        assert!(
            (v_sign - 15.0).abs() < 1e-9 && (s_sign - 50.0).abs() < 1e-9,
            "{capped:?}"
        );
        let (a, v, _) = capped.at(29.0);
        assert!(a == 0.0 && (v - 15.0).abs() < 1e-9, "{capped:?}");
        // a car standing under a limit stands: when it pulls away is the driver's
        let stand = plan(&limited(&[(0.0, 20.0)], None, 0.0));
        assert_eq!(stand.phases(), &[(0.0, 0.0)]);
        assert_eq!(stand.at(5.0), (0.0, 0.0, 0.0));
    }

    #[test]
    fn the_route_forecast_is_perceived_through_the_otoliths_from_the_vehicles_own_state() {
        // accelerating at 1 m/s² towards a 15 m/s limit from 10 m/s, for 3 s of the trace
        let mut trace = limited(&[(0.0, 15.0)], None, 10.0);
        for k in 0..trace.len() {
            let t = k as f64 * trace.ts_s;
            trace.specific_force_mps2[k][0] = (t / 2.0).min(1.0);
            trace.speed_mps[k] = 10.0 + 0.25 * t.min(2.0) * t.min(2.0) + (t - 2.0).max(0.0);
        }
        let cfg = crate::CueingConfig::default();
        let model = cfg.vestibular.model();
        let reference = crate::sim::perceive_vehicle(&trace, &cfg).unwrap();
        let p = Predictor::new(Preview::Route { tau_s: 2.5 }, &reference, &trace)
            .perceiving_road(&model)
            .unwrap();
        let k = 300;
        let plan = p.route_plan(k).unwrap();
        // a second method: the organs' own filter, run over the drive to k, then fed the
        // forecast vehicle motion
        let mut per = vestibular::Perception::new(&model, trace.ts_s).unwrap();
        per.settle([0.0, 0.0, 0.0], [0.0; 3]);
        for k0 in 0..=k {
            per.step(
                crate::sim::vehicle_cue(&trace, k0)[..3].try_into().unwrap(),
                [0.0; 3],
            );
        }
        assert_eq!(p.at(k, 0.0, CueAxis::Fx), reference[k][0]);
        for j in 1..=700 {
            let t = j as f64 * trace.ts_s;
            let u = p.road_specific_force(k, &plan, t, CueAxis::Fx, 2.5);
            let (f, _) = per.step([u, 0.0, 0.0], [0.0; 3]);
            assert!((p.at(k, t, CueAxis::Fx) - f[0]).abs() < 1e-12, "{t}");
        }
        // the otoliths adapt: the 1.5 m/s² the plan expects is felt as less, and it is the
        // speed-up to the limit the plan forecasts, not the present 1 m/s²
        assert!((plan.phases()[0].1 - COMFORT_ACCEL_MPS2).abs() < 1e-12);
        assert!(p.at(k, 2.0, CueAxis::Fx) < COMFORT_ACCEL_MPS2);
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
