//! Manoeuvre segments and their conversion into consistent head-frame motion.
//!
//! Each track is a sequence of segments played one after the other; a track that ends early
//! holds its last state (cruise, straight, flat). Longitudinal acceleration profiles are
//! jerk-limited trapezoids; turns are clothoid-like curvature trapezoids, so `a_y = v²κ` and
//! `r = vκ` stay consistent at every speed; lane changes and slaloms prescribe lateral
//! acceleration and derive `r = a_y / v`, which needs the car to be moving.

use std::f64::consts::PI;
use std::path::Path;

use serde::Deserialize;

use crate::check::{self, Range};
use crate::file::{samples_for, VehicleSection};
use crate::{Route, SpeedLimit};
use crate::{
    ScenarioError, VehicleTrace, MAX_ACCEL_MPS2, MAX_ANGULAR_RATE_RADPS, MAX_BUMP_HEIGHT_M,
    MAX_DURATION_S, MAX_JERK_MPS3, MAX_LANE_OFFSET_M, MAX_RADIUS_M, MAX_SAMPLES,
    MAX_SPECIFIC_FORCE_MPS2, MAX_SPEED_MPS, MIN_JERK_MPS3, MIN_PERIOD_S, MIN_RADIUS_M,
    STANDARD_GRAVITY_MPS2,
};

const DURATION: Range = Range::above(0.0, MAX_DURATION_S, "s");
const JERK: Range = Range::closed(MIN_JERK_MPS3, MAX_JERK_MPS3, "m/s³");
const ACCEL: Range = Range::symmetric(MAX_ACCEL_MPS2, "m/s²");
const DECEL: Range = Range::above(0.0, MAX_ACCEL_MPS2, "m/s²");
const RADIUS: Range = Range::closed(MIN_RADIUS_M, MAX_RADIUS_M, "m");
const OFFSET: Range = Range::above(0.0, MAX_LANE_OFFSET_M, "m");
const HEIGHT: Range = Range::symmetric(MAX_BUMP_HEIGHT_M, "m");
const PERIOD: Range = Range::closed(MIN_PERIOD_S, MAX_DURATION_S, "s");

/// Every number of every segment, in range, and what the segments derive from them (the peak
/// of a lane change or a bump, the length of a braking) in range too.
fn validate(path: &Path, v: &VehicleSection) -> Result<(), ScenarioError> {
    let seg_len = "give the segment a length in seconds";
    for (i, s) in v.longitudinal.iter().enumerate() {
        let f = |name: &str| format!("vehicle.longitudinal[{i}].{name}");
        match *s {
            LongitudinalSegment::Cruise { duration_s } => {
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?
            }
            LongitudinalSegment::Accelerate {
                accel_mps2,
                duration_s,
                jerk_mps3,
            } => {
                check::field(
                    path,
                    &f("accel_mps2"),
                    accel_mps2,
                    ACCEL,
                    "negative values brake",
                )?;
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?;
                check::field(path, &f("jerk_mps3"), jerk_mps3, JERK, "e.g. 10 m/s³")?;
            }
            LongitudinalSegment::BrakeToStop {
                decel_mps2,
                jerk_mps3,
            } => {
                check::field(
                    path,
                    &f("decel_mps2"),
                    decel_mps2,
                    DECEL,
                    "deceleration is a positive magnitude, e.g. 3 m/s²",
                )?;
                check::field(path, &f("jerk_mps3"), jerk_mps3, JERK, "e.g. 10 m/s³")?;
                // from the fastest possible speed, the stop must fit in a scenario
                let (len, _, _) = brake_profile(MAX_SPEED_MPS, decel_mps2, jerk_mps3);
                if len > MAX_DURATION_S {
                    return Err(ScenarioError::invalid(
                        path,
                        f("decel_mps2"),
                        format!(
                            "{} m/s² with jerk_mps3 = {} may take {} s to stop from {MAX_SPEED_MPS} m/s (longer than {MAX_DURATION_S} s)",
                            check::fmt_num(decel_mps2),
                            check::fmt_num(jerk_mps3),
                            check::fmt_num(len.round())
                        ),
                        "brake harder, e.g. decel_mps2 = 3",
                    ));
                }
            }
        }
    }
    for (i, s) in v.lateral.iter().enumerate() {
        let f = |name: &str| format!("vehicle.lateral[{i}].{name}");
        match *s {
            LateralSegment::Straight { duration_s } => {
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?
            }
            LateralSegment::Turn {
                radius_m,
                duration_s,
                entry_s,
                ..
            } => {
                check::field(
                    path,
                    &f("radius_m"),
                    radius_m,
                    RADIUS,
                    "a turn radius is positive; pick the side with direction",
                )?;
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?;
                if !(entry_s.is_finite() && entry_s >= 0.0 && 2.0 * entry_s <= duration_s) {
                    return Err(ScenarioError::invalid(
                        path,
                        f("entry_s"),
                        format!(
                            "{} s does not fit twice in duration_s = {} s",
                            check::fmt_num(entry_s),
                            check::fmt_num(duration_s)
                        ),
                        "use 0 <= entry_s <= duration_s / 2",
                    ));
                }
            }
            LateralSegment::LaneChange {
                offset_m,
                duration_s,
                ..
            } => {
                check::field(
                    path,
                    &f("offset_m"),
                    offset_m,
                    OFFSET,
                    "the lateral offset is a positive distance; pick the side with direction",
                )?;
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?;
                let peak = lane_change_peak(offset_m, duration_s);
                if !(peak <= MAX_ACCEL_MPS2) {
                    return Err(ScenarioError::invalid(
                        path,
                        f("duration_s"),
                        format!(
                            "{} s for {} m needs a peak lateral acceleration of {peak:.3e} m/s², more than {MAX_ACCEL_MPS2} m/s²",
                            check::fmt_num(duration_s),
                            check::fmt_num(offset_m)
                        ),
                        format!(
                            "give the lane change at least {:.3} s",
                            (2.0 * PI * offset_m / MAX_ACCEL_MPS2).sqrt()
                        ),
                    ));
                }
            }
            LateralSegment::Slalom {
                amplitude_mps2,
                period_s,
                duration_s,
            } => {
                check::field(path, &f("amplitude_mps2"), amplitude_mps2, ACCEL, "")?;
                check::field(
                    path,
                    &f("period_s"),
                    period_s,
                    PERIOD,
                    "give the slalom period in seconds",
                )?;
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?;
            }
        }
    }
    for (i, s) in v.vertical.iter().enumerate() {
        let f = |name: &str| format!("vehicle.vertical[{i}].{name}");
        match *s {
            VerticalSegment::Flat { duration_s } => {
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?
            }
            VerticalSegment::Bump {
                height_m,
                duration_s,
            } => {
                check::field(
                    path,
                    &f("height_m"),
                    height_m,
                    HEIGHT,
                    "negative values dip",
                )?;
                check::field(path, &f("duration_s"), duration_s, DURATION, seg_len)?;
                let peak = bump_peak(height_m, duration_s);
                if !(peak <= MAX_ACCEL_MPS2) {
                    return Err(ScenarioError::invalid(
                        path,
                        f("duration_s"),
                        format!(
                            "{} s for a {} m bump needs a peak vertical acceleration of {peak:.3e} m/s², more than {MAX_ACCEL_MPS2} m/s²",
                            check::fmt_num(duration_s),
                            check::fmt_num(height_m)
                        ),
                        format!(
                            "cross it in at least {:.3} s",
                            2.0 * PI * (0.5 * height_m.abs() / MAX_ACCEL_MPS2).sqrt()
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Peak lateral acceleration of a lane change (one sine period that displaces by `offset`).
fn lane_change_peak(offset_m: f64, duration_s: f64) -> f64 {
    2.0 * PI * offset_m / (duration_s * duration_s)
}

/// Peak vertical acceleration of a raised-cosine bump.
fn bump_peak(height_m: f64, duration_s: f64) -> f64 {
    let w = 2.0 * PI / duration_s;
    0.5 * height_m.abs() * w * w
}

/// Lowest speed at which a lateral-acceleration segment can derive its yaw rate, m/s.
const MIN_SPEED_FOR_LATERAL_MPS: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Left,
    Right,
}

impl Direction {
    fn sign(self) -> f64 {
        match self {
            Self::Left => 1.0,
            Self::Right => -1.0,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LongitudinalSegment {
    /// Constant speed.
    Cruise { duration_s: f64 },
    /// A jerk-limited acceleration pulse of `accel_mps2` (negative brakes) lasting `duration_s`.
    Accelerate {
        accel_mps2: f64,
        duration_s: f64,
        #[serde(default = "default_jerk")]
        jerk_mps3: f64,
    },
    /// Jerk-limited braking at `decel_mps2` (> 0) until the car stands still.
    BrakeToStop {
        decel_mps2: f64,
        #[serde(default = "default_jerk")]
        jerk_mps3: f64,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LateralSegment {
    Straight {
        duration_s: f64,
    },
    /// Steady turn of `radius_m`, entered and left along linear curvature ramps of `entry_s`.
    Turn {
        direction: Direction,
        radius_m: f64,
        duration_s: f64,
        #[serde(default = "default_entry")]
        entry_s: f64,
    },
    /// One full sine period of lateral acceleration that shifts the car by `offset_m`.
    LaneChange {
        direction: Direction,
        offset_m: f64,
        duration_s: f64,
    },
    /// Sinusoidal lateral acceleration, starting to the left.
    Slalom {
        amplitude_mps2: f64,
        period_s: f64,
        duration_s: f64,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum VerticalSegment {
    Flat {
        duration_s: f64,
    },
    /// A raised-cosine road bump of `height_m` crossed in `duration_s`.
    Bump {
        height_m: f64,
        duration_s: f64,
    },
}

fn default_jerk() -> f64 {
    10.0
}

fn default_entry() -> f64 {
    1.0
}

/// Trapezoidal pulse of amplitude `amp`, length `len`, linear ramps of `ramp` at both ends.
fn trapezoid(t: f64, amp: f64, len: f64, ramp: f64) -> f64 {
    if t < 0.0 || t > len {
        return 0.0;
    }
    let ramp = ramp.min(len / 2.0);
    if ramp <= 0.0 {
        return amp;
    }
    amp * (t / ramp).min(1.0).min((len - t) / ramp)
}

/// A segment placed on the time line: starts at `t0`, lasts `len`.
struct Placed<T> {
    t0: f64,
    len: f64,
    seg: T,
}

fn place<T: Clone>(
    segs: &[T],
    len_of: impl Fn(&T, f64) -> f64,
    mut speed_after: impl FnMut(&T, f64) -> f64,
    v0: f64,
) -> Vec<Placed<T>> {
    let mut t = 0.0;
    let mut v = v0;
    segs.iter()
        .map(|s| {
            let len = len_of(s, v);
            v = speed_after(s, v);
            let p = Placed {
                t0: t,
                len,
                seg: s.clone(),
            };
            t += len;
            p
        })
        .collect()
}

/// Pulse length and effective ramp for braking from `v` at `decel` with jerk `jerk`.
fn brake_profile(v: f64, decel: f64, jerk: f64) -> (f64, f64, f64) {
    let ramp = decel / jerk;
    if v >= decel * ramp {
        // trapezoid: Δv = decel·(len − ramp)
        (v / decel + ramp, decel, ramp)
    } else {
        // triangle that never reaches `decel`: Δv = peak²/jerk
        let peak = (v * jerk).sqrt();
        let ramp = peak / jerk;
        (2.0 * ramp, peak, ramp)
    }
}

fn longitudinal_accel(
    placed: &[Placed<LongitudinalSegment>],
    speeds_at_start: &[f64],
    t: f64,
) -> f64 {
    if let Some(i) = active_index(placed, t) {
        let (p, v) = (&placed[i], speeds_at_start[i]);
        {
            let tl = t - p.t0;
            return match p.seg {
                LongitudinalSegment::Cruise { .. } => 0.0,
                LongitudinalSegment::Accelerate {
                    accel_mps2,
                    duration_s,
                    jerk_mps3,
                } => trapezoid(tl, accel_mps2, duration_s, accel_mps2.abs() / jerk_mps3),
                LongitudinalSegment::BrakeToStop {
                    decel_mps2,
                    jerk_mps3,
                } => {
                    let (len, peak, ramp) = brake_profile(v, decel_mps2, jerk_mps3);
                    -trapezoid(tl, peak, len, ramp)
                }
            };
        }
    }
    0.0
}

pub(crate) fn generate(
    path: &Path,
    v: &VehicleSection,
    duration_s: f64,
    ts_s: f64,
) -> Result<VehicleTrace, ScenarioError> {
    validate(path, v)?;

    // Longitudinal: segment lengths depend on the speed at their start (braking to a stop).
    let mut speeds_at_start = Vec::with_capacity(v.longitudinal.len());
    let mut vs = v.initial_speed_mps;
    for s in &v.longitudinal {
        speeds_at_start.push(vs);
        vs = speed_after(s, vs);
    }
    let long = place(
        &v.longitudinal,
        |s, v| match *s {
            LongitudinalSegment::Cruise { duration_s }
            | LongitudinalSegment::Accelerate { duration_s, .. } => duration_s,
            LongitudinalSegment::BrakeToStop {
                decel_mps2,
                jerk_mps3,
            } => brake_profile(v, decel_mps2, jerk_mps3).0,
        },
        speed_after,
        v.initial_speed_mps,
    );
    let lat = place(
        &v.lateral,
        |s, _| match *s {
            LateralSegment::Straight { duration_s }
            | LateralSegment::Turn { duration_s, .. }
            | LateralSegment::LaneChange { duration_s, .. }
            | LateralSegment::Slalom { duration_s, .. } => duration_s,
        },
        |_, v| v,
        0.0,
    );
    let vert = place(
        &v.vertical,
        |s, _| match *s {
            VerticalSegment::Flat { duration_s } | VerticalSegment::Bump { duration_s, .. } => {
                duration_s
            }
        },
        |_, v| v,
        0.0,
    );

    let n = samples_for(duration_s, 1.0 / ts_s);
    if n > MAX_SAMPLES {
        // the caller refuses this up front; never allocate for it here either
        return Err(ScenarioError::invalid(
            path,
            "duration_s",
            format!("{duration_s} s makes {n} samples, more than the {MAX_SAMPLES} accepted"),
            "shorten duration_s or lower sample_rate_hz",
        ));
    }
    let mut trace = VehicleTrace {
        ts_s,
        specific_force_mps2: Vec::with_capacity(n),
        angular_rate_radps: Vec::with_capacity(n),
        speed_mps: Vec::with_capacity(n),
        route: None,
    };
    let mut route = Route {
        distance_m: Vec::with_capacity(n),
        curvature_per_m: Vec::with_capacity(n),
        stop_lines_m: Vec::new(),
        speed_limits: Vec::new(),
    };
    let mut distance = 0.0;
    let mut speed = v.initial_speed_mps;
    let mut a_prev = longitudinal_accel(&long, &speeds_at_start, 0.0);
    for k in 0..n {
        let t = k as f64 * ts_s;
        let a_x = longitudinal_accel(&long, &speeds_at_start, t);
        if k > 0 {
            // trapezoidal integration is exact on the piecewise-linear acceleration profiles
            speed += 0.5 * (a_prev + a_x) * ts_s;
        }
        a_prev = a_x;
        // a stop rarely falls on a sample: the trapezoid then misses the kinks of the
        // acceleration profile between samples by up to jerk·ts²/8 each, which leaves a
        // standing car a few 1e-5 m/s below zero once it no longer decelerates; that is a
        // car at rest, not reversing (a deceleration that goes on still fails below)
        let kink_residue = 0.25 * MAX_JERK_MPS3 * ts_s * ts_s;
        if speed < 0.0 && a_x >= 0.0 && speed >= -kink_residue {
            speed = 0.0;
        }
        if speed < -1e-6 {
            let i = long.iter().rposition(|p| p.t0 <= t).unwrap_or(0);
            return Err(ScenarioError::invalid(
                path,
                format!("vehicle.longitudinal[{i}]"),
                format!("drives the car backwards (speed {speed:.3} m/s at t = {t:.2} s)"),
                "shorten the deceleration or use kind = \"brake_to_stop\"",
            ));
        }
        if speed > MAX_SPEED_MPS * (1.0 + 1e-9) {
            let i = long.iter().rposition(|p| p.t0 <= t).unwrap_or(0);
            return Err(ScenarioError::invalid(
                path,
                format!("vehicle.longitudinal[{i}]"),
                format!(
                    "drives the car faster than {MAX_SPEED_MPS} m/s (speed {speed:.3} m/s at t = {t:.2} s)"
                ),
                "accelerate less or for a shorter time",
            ));
        }
        let speed_c = speed.max(0.0);
        if k > 0 {
            let before = trace.speed_mps[k - 1];
            distance += 0.5 * (before + speed_c) * ts_s;
            // where the car comes to a stand (the integration may leave it creeping at a few
            // 1e-5 m/s instead of exactly 0)
            if before > STOPPED_MPS && speed_c <= STOPPED_MPS {
                route.stop_lines_m.push(distance);
            }
        }
        route.distance_m.push(distance);
        route.curvature_per_m.push(road_curvature(&lat, t));
        let (a_y, r) = lateral_motion(path, &lat, t, speed_c)?;
        let a_z = vertical_accel(&vert, t);
        trace
            .specific_force_mps2
            .push([a_x, a_y, STANDARD_GRAVITY_MPS2 + a_z]);
        trace.angular_rate_radps.push([0.0, 0.0, r]);
        trace.speed_mps.push(speed_c);
    }
    check_generated(path, &trace, &long, &lat, &vert)?;
    route.speed_limits = speed_limits(&long, &speeds_at_start, v.initial_speed_mps, &route, ts_s);
    trace.route = Some(route);
    Ok(trace)
}

/// The road's speed limits (see [`SpeedLimit`]) from the placed longitudinal segments and the
/// odometer: the initial speed from 0 m, then a sign per `accelerate` segment that changes the
/// speed, where it begins if it speeds up, where it ends if it slows down; of two signs at one
/// place the later holds.
fn speed_limits(
    long: &[Placed<LongitudinalSegment>],
    speeds_at_start: &[f64],
    initial_speed_mps: f64,
    route: &Route,
    ts_s: f64,
) -> Vec<SpeedLimit> {
    let n = route.distance_m.len();
    let odometer = |t: f64| {
        let k = ((t / ts_s).round().max(0.0) as usize).min(n.saturating_sub(1));
        route.distance_m.get(k).copied().unwrap_or(0.0)
    };
    let mut limits = vec![SpeedLimit {
        from_m: 0.0,
        speed_mps: initial_speed_mps,
    }];
    for (i, p) in long.iter().enumerate() {
        if p.t0 >= n as f64 * ts_s {
            break;
        }
        let LongitudinalSegment::Accelerate { accel_mps2, .. } = p.seg else {
            continue;
        };
        let (from, to) = (speeds_at_start[i], speed_after(&p.seg, speeds_at_start[i]));
        if (to - from).abs() < 1e-9 {
            continue;
        }
        let at = if accel_mps2 > 0.0 { p.t0 } else { p.t0 + p.len };
        let from_m = odometer(at);
        limits.retain(|l| l.from_m < from_m);
        limits.push(SpeedLimit {
            from_m,
            speed_mps: to.max(0.0),
        });
    }
    limits
}

/// The speed at the end of a longitudinal segment that starts at `v`.
fn speed_after(s: &LongitudinalSegment, v: f64) -> f64 {
    match *s {
        LongitudinalSegment::Cruise { .. } => v,
        LongitudinalSegment::Accelerate {
            accel_mps2,
            duration_s,
            jerk_mps3,
        } => {
            let ramp = (accel_mps2.abs() / jerk_mps3).min(duration_s / 2.0);
            v + accel_mps2 * (duration_s - ramp)
        }
        LongitudinalSegment::BrakeToStop { .. } => 0.0,
    }
}

/// Below this speed a car has come to its stop, for the road's stop lines, m/s.
const STOPPED_MPS: f64 = 1e-3;

/// The road's curvature at `t`: a turn's, 0 anywhere else (lane changes and slaloms are
/// driving on a straight road).
fn road_curvature(lat: &[Placed<LateralSegment>], t: f64) -> f64 {
    match active_index(lat, t).map(|i| (&lat[i], t - lat[i].t0)) {
        Some((
            Placed {
                seg:
                    LateralSegment::Turn {
                        direction,
                        radius_m,
                        duration_s,
                        entry_s,
                    },
                ..
            },
            tl,
        )) => trapezoid(tl, direction.sign() / radius_m, *duration_s, *entry_s),
        _ => 0.0,
    }
}

/// Safety net over the generated trace: every sample finite and within the bounds a CSV trace
/// must meet ([`MAX_SPECIFIC_FORCE_MPS2`], [`MAX_ANGULAR_RATE_RADPS`]). The segment checks keep
/// every input in range; this catches what their combination makes (a tight turn at speed, a
/// lane change at walking pace).
fn check_generated(
    path: &Path,
    trace: &VehicleTrace,
    long: &[Placed<LongitudinalSegment>],
    lat: &[Placed<LateralSegment>],
    vert: &[Placed<VerticalSegment>],
) -> Result<(), ScenarioError> {
    const F: [&str; 3] = ["f_x", "f_y", "f_z"];
    const W: [&str; 3] = ["w_x", "w_y", "w_z"];
    let f_range = Range::symmetric(MAX_SPECIFIC_FORCE_MPS2, "m/s²");
    let w_range = Range::symmetric(MAX_ANGULAR_RATE_RADPS, "rad/s");
    for k in 0..trace.len() {
        let f = trace.specific_force_mps2[k];
        let w = trace.angular_rate_radps[k];
        let bad = (0..3)
            .find(|&c| !f_range.contains(f[c]))
            .map(|c| (F[c], f[c], f_range))
            .or_else(|| {
                (0..3)
                    .find(|&c| !w_range.contains(w[c]))
                    .map(|c| (W[c], w[c], w_range))
            })
            .or_else(|| {
                let v = trace.speed_mps[k];
                (!v.is_finite()).then_some(("speed", v, Range::closed(0.0, MAX_SPEED_MPS, "m/s")))
            });
        if let Some((signal, value, range)) = bad {
            let t = trace.time_s(k);
            let mut active = Vec::new();
            if let Some(i) = active_index(long, t) {
                active.push(format!("vehicle.longitudinal[{i}]"));
            }
            if let Some(i) = active_index(lat, t) {
                active.push(format!("vehicle.lateral[{i}]"));
            }
            if let Some(i) = active_index(vert, t) {
                active.push(format!("vehicle.vertical[{i}]"));
            }
            let field = if active.is_empty() {
                "vehicle".to_string()
            } else {
                active.join(" + ")
            };
            return Err(ScenarioError::invalid(
                path,
                field,
                format!(
                    "generates {signal} = {value:.6e} at t = {t:.2} s, outside {}",
                    range.describe()
                ),
                "make the manoeuvre gentler there (a larger radius, a slower speed, a longer segment)",
            ));
        }
    }
    Ok(())
}

/// Index of the segment that covers `t` (segments are contiguous and sorted by start).
fn active_index<T>(placed: &[Placed<T>], t: f64) -> Option<usize> {
    let i = placed.partition_point(|p| p.t0 <= t).checked_sub(1)?;
    let p = &placed[i];
    (t >= p.t0 && t < p.t0 + p.len).then_some(i)
}

fn lateral_motion(
    path: &Path,
    lat: &[Placed<LateralSegment>],
    t: f64,
    v: f64,
) -> Result<(f64, f64), ScenarioError> {
    if let Some(i) = active_index(lat, t) {
        let p = &lat[i];
        let tl = t - p.t0;
        let a_y = match p.seg {
            LateralSegment::Straight { .. } => return Ok((0.0, 0.0)),
            LateralSegment::Turn {
                direction,
                radius_m,
                duration_s,
                entry_s,
            } => {
                let kappa = trapezoid(tl, direction.sign() / radius_m, duration_s, entry_s);
                return Ok((v * v * kappa, v * kappa));
            }
            LateralSegment::LaneChange {
                direction,
                offset_m,
                duration_s,
            } => {
                // one sine period of a_y displaces by A T² / (2π)
                let amp = lane_change_peak(offset_m, duration_s);
                direction.sign() * amp * (2.0 * PI * tl / duration_s).sin()
            }
            LateralSegment::Slalom {
                amplitude_mps2,
                period_s,
                ..
            } => amplitude_mps2 * (2.0 * PI * tl / period_s).sin(),
        };
        if v < MIN_SPEED_FOR_LATERAL_MPS {
            return Err(ScenarioError::invalid(
                path,
                format!("vehicle.lateral[{i}]"),
                format!("asks for lateral acceleration at t = {t:.2} s while the car moves at {v:.2} m/s"),
                format!("schedule it while the car moves faster than {MIN_SPEED_FOR_LATERAL_MPS} m/s, or use kind = \"turn\""),
            ));
        }
        return Ok((a_y, a_y / v));
    }
    Ok((0.0, 0.0))
}

fn vertical_accel(vert: &[Placed<VerticalSegment>], t: f64) -> f64 {
    if let Some(i) = active_index(vert, t) {
        let p = &vert[i];
        {
            return match p.seg {
                VerticalSegment::Flat { .. } => 0.0,
                VerticalSegment::Bump {
                    height_m,
                    duration_s,
                } => {
                    // z = h/2 (1 − cos(2πt/T))
                    let w = 2.0 * PI / duration_s;
                    0.5 * height_m * w * w * (w * (t - p.t0)).cos()
                }
            };
        }
    }
    0.0
}
