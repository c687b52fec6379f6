//! Driving scenarios: the vehicle motion that a motion-cueing run must reproduce.
//!
//! A scenario file (TOML) describes the vehicle either as manoeuvre segments on three tracks
//! (longitudinal, lateral, vertical) or as a CSV trace, and this crate turns it into a uniformly
//! sampled [`VehicleTrace`]: specific force and angular rate at the driver's head.
//!
//! Frames and signs: vehicle head frame, right-handed, x forward, y left, z up. Specific force is
//! `f = a − g_vec` with `g_vec = (0, 0, −g)`, so a car at rest reads `f = (0, 0, +g)`; a left
//! turn reads `f_y > 0` and yaw rate `ω_z > 0`; braking reads `f_x < 0`. Planar manoeuvres give
//! exact planar kinematics in the body frame: `f_x = dv/dt`, `f_y = v·r`, `ω_z = r`; the head is
//! taken at the vehicle's reference point and body roll/pitch are not modelled (use a CSV trace
//! for telemetry that has them).
//!
//! Units: SI throughout (s, m, m/s, m/s², rad/s).

mod csv_trace;
mod file;
mod manoeuvre;

use std::path::{Path, PathBuf};

pub use file::ScenarioFile;

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

/// A bad scenario: every variant names the file, what is wrong and how to fix it.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: field `{field}`: {problem}; fix: {fix}")]
    Invalid {
        path: PathBuf,
        field: String,
        problem: String,
        fix: String,
    },
    #[error("{path}:{line}: column `{column}`: {problem}; fix: {fix}")]
    Csv {
        path: PathBuf,
        line: usize,
        column: String,
        problem: String,
        fix: String,
    },
}

impl ScenarioError {
    pub(crate) fn invalid(
        path: &Path,
        field: impl Into<String>,
        problem: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            problem: problem.into(),
            fix: fix.into(),
        }
    }
}

/// Uniformly sampled vehicle motion at the driver's head.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleTrace {
    /// Sample period, s.
    pub ts_s: f64,
    /// Specific force at the head in the head frame, m/s² (includes gravity: +g on z at rest).
    pub specific_force_mps2: Vec<[f64; 3]>,
    /// Angular rate of the head frame, rad/s (roll, pitch, yaw rates about x, y, z).
    pub angular_rate_radps: Vec<[f64; 3]>,
    /// Forward speed, m/s (NaN when the source is a CSV trace without speed).
    pub speed_mps: Vec<f64>,
}

impl VehicleTrace {
    pub fn len(&self) -> usize {
        self.specific_force_mps2.len()
    }

    pub fn is_empty(&self) -> bool {
        self.specific_force_mps2.is_empty()
    }

    pub fn time_s(&self, k: usize) -> f64 {
        k as f64 * self.ts_s
    }

    /// The first `duration_s` seconds (a shorter window for tests and previews).
    pub fn window(&self, duration_s: f64) -> Self {
        let n = ((duration_s / self.ts_s).round() as usize + 1).min(self.len());
        Self {
            ts_s: self.ts_s,
            specific_force_mps2: self.specific_force_mps2[..n].to_vec(),
            angular_rate_radps: self.angular_rate_radps[..n].to_vec(),
            speed_mps: self.speed_mps[..n].to_vec(),
        }
    }
}

/// A loaded, validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// The file it came from.
    pub path: PathBuf,
    pub duration_s: f64,
    pub sample_rate_hz: f64,
    pub vehicle: VehicleTrace,
    /// The file's `[cueing]` table, passed through untouched for the cueing layer to read.
    pub cueing: toml::Table,
    /// The file's `[check]` table (safety criteria), passed through untouched.
    pub check: toml::Table,
    /// The file's `[[variant]]` tables (a name and `[cueing]` overrides each).
    pub variants: Vec<toml::Table>,
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses scenario text; `path` names the file in errors and anchors relative CSV paths.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let raw: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: e.to_string().trim_end().replace('\n', "\n  "),
        })?;
        raw.build(path)
    }
}
