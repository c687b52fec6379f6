//! `[road]`: the road a CSV trace drives, as a map would give it — where its stop lines and
//! speed limits are and how it bends, against the distance along it. A manoeuvre drive derives
//! its road from its segments instead. The car's place on the road is the odometer of the
//! trace's speed column, so a road needs one.

use std::path::Path;

use serde::Deserialize;

use crate::check::{self, Range};
use crate::{
    Route, ScenarioError, SpeedLimit, VehicleTrace, MAX_DURATION_S, MAX_SPEED_MPS, MIN_RADIUS_M,
};

/// The longest road, m: the fastest car for the longest drive.
pub const MAX_ROAD_M: f64 = MAX_SPEED_MPS * MAX_DURATION_S;

/// `[road]` as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadSection {
    /// Where the stops are, m along the road, increasing.
    #[serde(default)]
    pub stop_lines_m: Vec<f64>,
    /// The speed limits, by where they begin, increasing.
    #[serde(default)]
    pub speed_limits: Vec<SpeedLimitEntry>,
    /// The road's curvature, 1/m (positive: bending left), at distances along it, increasing:
    /// linear between the points, the first before them and straight after the last.
    #[serde(default)]
    pub curvature: Vec<CurvaturePoint>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedLimitEntry {
    pub from_m: f64,
    pub speed_mps: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurvaturePoint {
    pub at_m: f64,
    pub per_m: f64,
}

impl RoadSection {
    /// The route of `trace` on this road: its odometer from the speed column, the curvature
    /// there; every field checked first.
    pub(crate) fn route(&self, path: &Path, trace: &VehicleTrace) -> Result<Route, ScenarioError> {
        self.validate(path)?;
        if trace.speed_mps.iter().any(|v| !v.is_finite()) {
            return Err(ScenarioError::invalid(
                path,
                "road",
                "needs the car's speed to place it on the road, and the CSV trace has none",
                "add a column v (forward speed, m/s) to the CSV, or remove [road]",
            ));
        }
        let mut distance_m = Vec::with_capacity(trace.len());
        let mut d = 0.0;
        for (k, v) in trace.speed_mps.iter().enumerate() {
            if k > 0 {
                // the manoeuvre drives' odometer: trapezoids over the samples
                d += 0.5 * (trace.speed_mps[k - 1] + v) * trace.ts_s;
            }
            distance_m.push(d);
        }
        let curvature_per_m = distance_m.iter().map(|&s| self.curvature_at(s)).collect();
        Ok(Route {
            distance_m,
            curvature_per_m,
            stop_lines_m: self.stop_lines_m.clone(),
            speed_limits: self
                .speed_limits
                .iter()
                .map(|l| SpeedLimit {
                    from_m: l.from_m,
                    speed_mps: l.speed_mps,
                })
                .collect(),
        })
    }

    fn curvature_at(&self, s: f64) -> f64 {
        let pts = &self.curvature;
        let i = pts.partition_point(|p| p.at_m <= s);
        match (i.checked_sub(1).map(|j| pts[j]), pts.get(i)) {
            (None, Some(first)) => first.per_m,
            (Some(a), Some(b)) => a.per_m + (b.per_m - a.per_m) * (s - a.at_m) / (b.at_m - a.at_m),
            (Some(last), None) if s <= last.at_m => last.per_m,
            _ => 0.0,
        }
    }

    fn validate(&self, path: &Path) -> Result<(), ScenarioError> {
        let along = Range::closed(0.0, MAX_ROAD_M, "m");
        let increasing = |field: &str, suffix: &str, xs: &mut dyn Iterator<Item = f64>| {
            let mut last = f64::NEG_INFINITY;
            for (i, x) in xs.enumerate() {
                let name = format!("{field}[{i}]{suffix}");
                check::field(path, &name, x, along, "distance along the road")?;
                if x <= last {
                    return Err(ScenarioError::invalid(
                        path,
                        name,
                        format!(
                            "{} m is not beyond the one before ({} m)",
                            check::fmt_num(x),
                            check::fmt_num(last)
                        ),
                        "list them in increasing distance along the road",
                    ));
                }
                last = x;
            }
            Ok(())
        };
        increasing(
            "road.stop_lines_m",
            "",
            &mut self.stop_lines_m.iter().copied(),
        )?;
        increasing(
            "road.speed_limits",
            ".from_m",
            &mut self.speed_limits.iter().map(|l| l.from_m),
        )?;
        for (i, l) in self.speed_limits.iter().enumerate() {
            check::field(
                path,
                &format!("road.speed_limits[{i}].speed_mps"),
                l.speed_mps,
                Range::closed(0.0, MAX_SPEED_MPS, "m/s"),
                "a forward speed",
            )?;
        }
        increasing(
            "road.curvature",
            ".at_m",
            &mut self.curvature.iter().map(|p| p.at_m),
        )?;
        for (i, p) in self.curvature.iter().enumerate() {
            check::field(
                path,
                &format!("road.curvature[{i}].per_m"),
                p.per_m,
                Range::symmetric(1.0 / MIN_RADIUS_M, "1/m"),
                "1 / radius, positive bending left",
            )?;
        }
        Ok(())
    }
}
