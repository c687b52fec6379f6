//! The scenario file format (serde) and its validation.

use std::path::Path;

use serde::Deserialize;

use crate::manoeuvre::{LateralSegment, LongitudinalSegment, VerticalSegment};
use crate::{csv_trace, manoeuvre, Scenario, ScenarioError};

/// The TOML layout of a scenario file, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Length of the run, s. Optional for CSV traces (default: the trace's length).
    pub duration_s: Option<f64>,
    #[serde(default = "default_rate")]
    pub sample_rate_hz: f64,
    pub vehicle: VehicleSection,
    #[serde(default)]
    pub cueing: toml::Table,
    #[serde(default)]
    pub check: toml::Table,
    /// `[[variant]]` tables: a name and `[cueing]` overrides each (a tuning sweep).
    #[serde(default)]
    pub variant: Vec<toml::Table>,
}

fn default_rate() -> f64 {
    100.0
}

/// `[vehicle]`: either `csv = "file.csv"` or manoeuvre tracks.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSection {
    /// CSV with columns `t,f_x,f_y,f_z,w_x,w_y,w_z`, relative to the scenario file.
    pub csv: Option<String>,
    #[serde(default)]
    pub initial_speed_mps: f64,
    #[serde(default)]
    pub longitudinal: Vec<LongitudinalSegment>,
    #[serde(default)]
    pub lateral: Vec<LateralSegment>,
    #[serde(default)]
    pub vertical: Vec<VerticalSegment>,
}

impl ScenarioFile {
    pub(crate) fn build(self, path: &Path) -> Result<Scenario, ScenarioError> {
        if self.name.trim().is_empty() {
            return Err(ScenarioError::invalid(
                path,
                "name",
                "is empty",
                "give the scenario a name, e.g. name = \"urban\"",
            ));
        }
        if !(self.sample_rate_hz.is_finite() && self.sample_rate_hz > 0.0) {
            return Err(ScenarioError::invalid(
                path,
                "sample_rate_hz",
                format!("must be a positive number, got {}", self.sample_rate_hz),
                "use the cueing rate, sample_rate_hz = 100",
            ));
        }
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0) {
                return Err(ScenarioError::invalid(
                    path,
                    "duration_s",
                    format!("must be a positive number of seconds, got {d}"),
                    "set e.g. duration_s = 50",
                ));
            }
        }
        let ts_s = 1.0 / self.sample_rate_hz;
        let v = &self.vehicle;
        let has_tracks =
            !(v.longitudinal.is_empty() && v.lateral.is_empty() && v.vertical.is_empty());
        let vehicle = match (&v.csv, has_tracks) {
            (Some(_), true) => {
                return Err(ScenarioError::invalid(
                    path,
                    "vehicle.csv",
                    "is given together with manoeuvre segments",
                    "use either a CSV trace or [[vehicle.*]] segments, not both",
                ))
            }
            (None, false) => {
                return Err(ScenarioError::invalid(
                    path,
                    "vehicle",
                    "has neither a CSV trace nor manoeuvre segments",
                    "add vehicle.csv = \"trace.csv\" or [[vehicle.longitudinal]] segments",
                ))
            }
            (Some(csv), false) => {
                let csv_path = path.parent().unwrap_or(Path::new(".")).join(csv);
                csv_trace::read(&csv_path, ts_s, self.duration_s)?
            }
            (None, true) => {
                let Some(duration_s) = self.duration_s else {
                    return Err(ScenarioError::invalid(
                        path,
                        "duration_s",
                        "is missing",
                        "a manoeuvre scenario needs its length, e.g. duration_s = 50",
                    ));
                };
                manoeuvre::generate(path, v, duration_s, ts_s)?
            }
        };
        let duration_s = (vehicle.len() - 1) as f64 * ts_s;
        Ok(Scenario {
            name: self.name,
            description: self.description,
            path: path.to_path_buf(),
            duration_s,
            sample_rate_hz: self.sample_rate_hz,
            vehicle,
            cueing: self.cueing,
            check: self.check,
            variants: self.variant,
        })
    }
}
