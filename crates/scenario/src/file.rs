//! The scenario file format (serde) and its validation.

use std::path::Path;

use serde::Deserialize;

use crate::check::{self, Range};
use crate::manoeuvre::{LateralSegment, LongitudinalSegment, VerticalSegment};
use crate::road::RoadSection;
use crate::{
    csv_trace, manoeuvre, Scenario, ScenarioError, MAX_DURATION_S, MAX_SAMPLES, MAX_SAMPLE_RATE_HZ,
    MAX_SPEED_MPS, MIN_SAMPLES, MIN_SAMPLE_RATE_HZ,
};

/// Samples of a trace of `duration_s` at `rate_hz`, both ends included; saturates (never
/// overflows) for absurd inputs, so the caller can compare it with [`MAX_SAMPLES`].
pub(crate) fn samples_for(duration_s: f64, rate_hz: f64) -> usize {
    let steps = (duration_s * rate_hz).round();
    if !(steps >= 0.0) {
        0
    } else if steps >= (usize::MAX - 1) as f64 {
        usize::MAX
    } else {
        steps as usize + 1
    }
}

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
    /// An external MCA's command file, relative to the scenario file (see [`Scenario::commands`]).
    pub commands: Option<String>,
    /// The road a CSV trace drives (a manoeuvre drive derives its own).
    pub road: Option<RoadSection>,
}

fn default_rate() -> f64 {
    100.0
}

/// `[vehicle]`: either `csv = "file.csv"` or manoeuvre tracks.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSection {
    /// CSV with columns `t,f_x,f_y,f_z,w_x,w_y,w_z` (and optionally `v`, the forward speed),
    /// relative to the scenario file.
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
        crate::toml_text::check_name(path, "name", &self.name)?;
        check::field(
            path,
            "sample_rate_hz",
            self.sample_rate_hz,
            Range::closed(MIN_SAMPLE_RATE_HZ, MAX_SAMPLE_RATE_HZ, "Hz"),
            "the cueing runs at sample_rate_hz = 100",
        )?;
        if let Some(d) = self.duration_s {
            check::field(
                path,
                "duration_s",
                d,
                Range::above(0.0, MAX_DURATION_S, "s"),
                "e.g. duration_s = 50",
            )?;
            // the size of the trace, refused before anything is allocated or generated
            let n = samples_for(d, self.sample_rate_hz);
            if n > MAX_SAMPLES {
                return Err(ScenarioError::invalid(
                    path,
                    "duration_s",
                    format!(
                        "{} s at sample_rate_hz = {} makes {} samples, more than the {MAX_SAMPLES} accepted",
                        check::fmt_num(d),
                        check::fmt_num(self.sample_rate_hz),
                        check::fmt_num(n as f64)
                    ),
                    format!(
                        "keep duration_s × sample_rate_hz <= {} (e.g. one hour at 100 Hz)",
                        MAX_SAMPLES - 1
                    ),
                ));
            }
            if n < MIN_SAMPLES {
                return Err(ScenarioError::invalid(
                    path,
                    "duration_s",
                    format!(
                        "{d} s is shorter than one sample period ({} s at {} Hz)",
                        1.0 / self.sample_rate_hz,
                        self.sample_rate_hz
                    ),
                    format!("give at least {} s", 1.0 / self.sample_rate_hz),
                ));
            }
        }
        let ts_s = 1.0 / self.sample_rate_hz;
        let v = &self.vehicle;
        check::field(
            path,
            "vehicle.initial_speed_mps",
            v.initial_speed_mps,
            Range::closed(0.0, MAX_SPEED_MPS, "m/s"),
            "speeds are forward speeds",
        )?;
        let has_tracks =
            !(v.longitudinal.is_empty() && v.lateral.is_empty() && v.vertical.is_empty());
        if has_tracks && self.road.is_some() {
            return Err(ScenarioError::invalid(
                path,
                "road",
                "is given for a manoeuvre drive, whose road comes from its segments",
                "remove [road] (it is for CSV traces), or drive the CSV trace it describes",
            ));
        }
        let mut vehicle = match (&v.csv, has_tracks) {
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
        if let Some(road) = &self.road {
            vehicle.route = Some(road.route(path, &vehicle)?);
        }
        // whatever the source, the trace the rest of the workspace sees has a usable size
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&vehicle.len()) {
            return Err(ScenarioError::invalid(
                path,
                "vehicle",
                format!(
                    "gives a trace of {} samples, outside {MIN_SAMPLES}…{MAX_SAMPLES}",
                    vehicle.len()
                ),
                "give a duration of at least one sample period and at most one hour at 100 Hz",
            ));
        }
        let duration_s = (vehicle.len() - 1) as f64 * ts_s;
        let commands = match self.commands {
            Some(c) if c.trim().is_empty() => {
                return Err(ScenarioError::invalid(
                    path,
                    "commands",
                    "is empty",
                    "name the command file, e.g. commands = \"replay/mca_output.csv\"",
                ))
            }
            Some(c) => Some(path.parent().unwrap_or(Path::new(".")).join(c)),
            None => None,
        };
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
            commands,
        })
    }
}
