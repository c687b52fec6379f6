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

pub mod bundled;
mod check;
pub mod commands;
mod csv_lines;
mod csv_trace;
mod file;
mod manoeuvre;
pub mod road;
mod toml_text;

use std::path::{Path, PathBuf};

pub use commands::{CommandForm, CommandSamples, CommandTrace};
pub use csv_lines::MAX_LINE_BYTES;
pub use file::ScenarioFile;
pub use toml_text::{
    check_name, check_nesting as check_toml_nesting, MAX_NAME_CHARS, MAX_TOML_NESTING,
};

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY_MPS2: f64 = 9.806_65;

// ---------------------------------------------------------------------------------------------
// Accepted ranges. Every number a scenario file or a CSV trace gives is checked against one of
// these before anything is allocated or generated; the bounds are those of a passenger car on a
// driving simulator, with head room a demanding user should never hit.
// ---------------------------------------------------------------------------------------------

/// Most samples a trace may have: one hour at 100 Hz, both ends included (3600 s × 100 Hz + 1).
/// At 56 bytes a sample (specific force, angular rate, speed) that is about 20 MB per trace;
/// the cueing layer solves one MPC QP per sample, so an hour is already hours of compute.
pub const MAX_SAMPLES: usize = 360_001;
/// Fewest samples a loaded trace has: two (one sample period), the least a rate can be taken of.
pub const MIN_SAMPLES: usize = 2;
/// Lowest accepted sample rate, Hz: below 10 Hz the vestibular dynamics (≈ 0.1…1 Hz corners)
/// and the MPC's 10 ms tick are no longer represented.
pub const MIN_SAMPLE_RATE_HZ: f64 = 10.0;
/// Highest accepted sample rate, Hz: beyond 1 kHz no vehicle telemetry or cueing loop runs.
pub const MAX_SAMPLE_RATE_HZ: f64 = 1000.0;
/// Longest scenario and longest single segment, s (one hour; see [`MAX_SAMPLES`]).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Highest forward speed, m/s (360 km/h). Speeds are forward speeds, 0 …  this.
pub const MAX_SPEED_MPS: f64 = 100.0;
/// Largest |acceleration| a manoeuvre may prescribe (longitudinal, braking, slalom amplitude,
/// the peak of a lane change or a bump), m/s² (≈ 3 g: beyond any tyre–road grip).
pub const MAX_ACCEL_MPS2: f64 = 30.0;
/// Highest jerk limit of a longitudinal ramp, m/s³ (a near-step: the ramp lasts ≥ 2 ms at
/// 1 m/s²; a hard ABS brake build-up is ≈ 25 m/s³).
pub const MAX_JERK_MPS3: f64 = 500.0;
/// Lowest jerk limit, m/s³: slower ramps than this are not a manoeuvre but a drift.
pub const MIN_JERK_MPS3: f64 = 0.1;
/// Smallest turn radius, m (tighter than any car's turning circle).
pub const MIN_RADIUS_M: f64 = 1.0;
/// Largest turn radius, m (100 km: a straight road for every purpose).
pub const MAX_RADIUS_M: f64 = 100_000.0;
/// Largest lane-change offset, m (five 3.5 m lanes).
pub const MAX_LANE_OFFSET_M: f64 = 20.0;
/// Largest |height| of a road bump, m.
pub const MAX_BUMP_HEIGHT_M: f64 = 0.5;
/// Shortest slalom period, s (5 Hz: beyond a car's lateral bandwidth).
pub const MIN_PERIOD_S: f64 = 0.2;
/// Largest |specific force| component of a trace (CSV or generated), m/s² (≈ 10 g).
pub const MAX_SPECIFIC_FORCE_MPS2: f64 = 100.0;
/// Largest |angular rate| component of a trace (CSV or generated), rad/s (≈ 570 °/s; a car
/// spinning out yaws at ≈ 3 rad/s).
pub const MAX_ANGULAR_RATE_RADPS: f64 = 10.0;

/// A bad scenario: every variant names the file, what is wrong and how to fix it.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    // the OS error is in the message, not also a `source`: a caller printing the chain
    // would say it twice
    #[error("{path}: cannot read: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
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
    /// A window ([`VehicleTrace::window_checked`], [`Scenario::window_checked`]) that the trace
    /// cannot give; `origin` names the scenario file when known.
    #[error("{origin}: window of {} s: {problem}; fix: {fix}", check::fmt_num(*.duration_s))]
    Window {
        origin: String,
        duration_s: f64,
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
    /// The road the drive follows, as a map would give it (`None`: not known, as for a CSV
    /// trace). What a `route` preview may read of the future: never the trace's motion.
    pub route: Option<Route>,
}

/// The road of a drive, as a navigation map knows it: where the car is along it at each
/// sample (its odometer), the road's curvature there, where the stop lines are and the speed
/// limits. Derived from the manoeuvre segments: turns are the road's bends, the speeds the car
/// settles at are the limits; lane changes, slaloms, how hard the driver accelerates and when a
/// stopped car pulls away are driving, not road, and are not in it.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// Per sample, the distance driven since the start, m (non-decreasing).
    pub distance_m: Vec<f64>,
    /// Per sample, the road's curvature at that distance, 1/m (positive: bending left).
    pub curvature_per_m: Vec<f64>,
    /// Where the drive's stops are, m along the road (each `brake_to_stop` ends at one).
    pub stop_lines_m: Vec<f64>,
    /// The speed limits, by where they begin (increasing `from_m`; the first from 0 m).
    pub speed_limits: Vec<SpeedLimit>,
}

/// A speed limit from `from_m` along the road on, until the next one.
///
/// Derived from a manoeuvre drive's longitudinal segments: the drive starts under a limit of
/// its initial speed; an `accelerate` segment that speeds up puts a sign, of the speed it ends
/// at, where it begins (the driver speeds up past the sign); one that slows down puts it where
/// it ends (the driver has slowed down by the sign).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimit {
    pub from_m: f64,
    pub speed_mps: f64,
}

impl Route {
    /// The road's curvature at `distance_m` along it (linear between the samples; straight
    /// beyond the last one).
    pub fn curvature_at(&self, distance_m: f64) -> f64 {
        let d = &self.distance_m;
        let i = d.partition_point(|&x| x <= distance_m);
        if i == 0 || i >= d.len() {
            return if i == 0 {
                self.curvature_per_m.first().copied().unwrap_or(0.0)
            } else {
                0.0
            };
        }
        let (d0, d1) = (d[i - 1], d[i]);
        let (k0, k1) = (self.curvature_per_m[i - 1], self.curvature_per_m[i]);
        if d1 - d0 <= 0.0 {
            return k1;
        }
        k0 + (k1 - k0) * (distance_m - d0) / (d1 - d0)
    }

    /// The first stop line strictly ahead of `distance_m` (beyond a centimetre), m along the
    /// road.
    pub fn next_stop_m(&self, distance_m: f64) -> Option<f64> {
        self.stop_lines_m
            .iter()
            .copied()
            .find(|&s| s > distance_m + 0.01)
    }

    /// The speed limit in force at `distance_m` (a sign within a centimetre ahead counts as
    /// passed), m/s; `None` on a road without limits.
    pub fn limit_at(&self, distance_m: f64) -> Option<f64> {
        let i = self
            .speed_limits
            .partition_point(|l| l.from_m <= distance_m + 0.01);
        i.checked_sub(1).map(|i| self.speed_limits[i].speed_mps)
    }

    /// The first speed limit that begins strictly ahead of `distance_m` (beyond a centimetre).
    pub fn next_limit(&self, distance_m: f64) -> Option<SpeedLimit> {
        let i = self
            .speed_limits
            .partition_point(|l| l.from_m <= distance_m + 0.01);
        self.speed_limits.get(i).copied()
    }
}

impl VehicleTrace {
    /// A vehicle standing still for `n` samples of `ts_s`: what commands without a vehicle
    /// motion are measured against (their fidelity is then not assessed).
    pub fn still(n: usize, ts_s: f64) -> Self {
        Self {
            ts_s,
            specific_force_mps2: vec![[0.0, 0.0, STANDARD_GRAVITY_MPS2]; n],
            angular_rate_radps: vec![[0.0; 3]; n],
            speed_mps: vec![0.0; n],
            route: None,
        }
    }

    pub fn len(&self) -> usize {
        self.specific_force_mps2.len()
    }

    pub fn is_empty(&self) -> bool {
        self.specific_force_mps2.is_empty()
    }

    pub fn time_s(&self, k: usize) -> f64 {
        k as f64 * self.ts_s
    }

    /// Duration from the first to the last sample, s.
    pub fn duration_s(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.ts_s
    }

    /// The first `duration_s` seconds (a shorter window for tests and previews), clamped to the
    /// trace: a request longer than the trace gives the whole trace, and a non-finite, zero or
    /// negative one gives the first sample only. It never panics and never gives an empty trace
    /// out of a non-empty one. Use [`VehicleTrace::window_checked`] to refuse such requests
    /// instead (user input, e.g. a `--duration` flag).
    pub fn window(&self, duration_s: f64) -> Self {
        let n = self.window_len(duration_s);
        self.first(n)
    }

    /// Samples of the window of `duration_s`, clamped to `1..=len` (0 for an empty trace).
    fn window_len(&self, duration_s: f64) -> usize {
        let last = self.len().saturating_sub(1);
        let steps = duration_s / self.ts_s;
        let k = if steps == f64::INFINITY {
            last
        } else if steps.is_finite() && steps > 0.0 {
            // the comparison in f64 first: `as usize` saturates, `+ 1` must not overflow
            let k = steps.round();
            if k >= last as f64 {
                last
            } else {
                k as usize
            }
        } else {
            0
        };
        (k + 1).min(self.len())
    }

    /// The first `n` samples (`n` at most [`VehicleTrace::len`]).
    pub fn first(&self, n: usize) -> Self {
        Self {
            ts_s: self.ts_s,
            specific_force_mps2: self.specific_force_mps2[..n].to_vec(),
            angular_rate_radps: self.angular_rate_radps[..n].to_vec(),
            speed_mps: self.speed_mps[..n.min(self.speed_mps.len())].to_vec(),
            // the road ahead of a shortened drive is the same road
            route: self.route.clone(),
        }
    }

    /// The first `duration_s` seconds, or an error when the request is not a finite positive
    /// number, is shorter than one sample period (the window would have fewer than
    /// [`MIN_SAMPLES`] samples) or is longer than the trace (the error says the trace's
    /// duration). For user input such as the CLI's `--duration`.
    pub fn window_checked(&self, duration_s: f64) -> Result<VehicleTrace, ScenarioError> {
        self.window_checked_for("vehicle trace", duration_s)
    }

    fn window_checked_for(&self, origin: &str, d: f64) -> Result<VehicleTrace, ScenarioError> {
        let available = self.duration_s();
        let err = |problem: String, fix: String| ScenarioError::Window {
            origin: origin.to_string(),
            duration_s: d,
            problem,
            fix,
        };
        if !(d.is_finite() && d > 0.0) {
            return Err(err(
                "the duration must be a finite number of seconds > 0".into(),
                format!("give a duration in 0 < d <= {available} s (the trace's length)"),
            ));
        }
        if d > available + 1e-9 * available.max(1.0) {
            return Err(err(
                format!(
                    "is longer than the trace ({available} s, {} samples)",
                    self.len()
                ),
                format!(
                    "give at most {available} s, or leave the duration out for the whole trace"
                ),
            ));
        }
        let n = self.window_len(d);
        if n < MIN_SAMPLES {
            return Err(err(
                format!(
                    "is shorter than one sample period ({} s): the window would hold {n} sample",
                    self.ts_s
                ),
                format!("give at least {} s", self.ts_s),
            ));
        }
        Ok(self.first(n))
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
    /// `commands = "file"`: an external MCA's command file (CSV or `.mcap`, relative to the
    /// scenario file) that drives the platforms instead of cuetwin's MCA, judged against this
    /// scenario's vehicle motion and `[check]` criteria.
    pub commands: Option<std::path::PathBuf>,
}

/// The sample rate of a bare vehicle CSV and of a scenario built without a file, Hz.
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 100.0;

impl Scenario {
    /// A scenario of `vehicle` motion alone, sampled at [`DEFAULT_SAMPLE_RATE_HZ`], with
    /// the default `[cueing]` and no `[check]`: for commands and sessions that bring no
    /// scenario file (`path` names where they came from).
    pub fn bare(name: String, path: &Path, description: &str, vehicle: VehicleTrace) -> Self {
        Self {
            name,
            description: description.into(),
            path: path.to_path_buf(),
            duration_s: vehicle.duration_s(),
            sample_rate_hz: DEFAULT_SAMPLE_RATE_HZ,
            vehicle,
            cueing: toml::Table::new(),
            check: toml::Table::new(),
            variants: Vec::new(),
            commands: None,
        }
    }

    /// Vehicle motion from a scenario file, or from a bare vehicle CSV (`.csv`: the format of
    /// a scenario's `vehicle.csv`, at [`DEFAULT_SAMPLE_RATE_HZ`]) as a [`Scenario::bare`].
    pub fn load_vehicle(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let is_csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if !is_csv {
            return Self::load(path);
        }
        let trace = csv_trace::read(path, 1.0 / DEFAULT_SAMPLE_RATE_HZ, None)?;
        let name = path
            .file_stem()
            .map_or("vehicle".into(), |s| s.to_string_lossy().into_owned());
        Ok(Self::bare(
            name,
            path,
            "vehicle motion from a CSV trace",
            trace,
        ))
    }

    /// Reads and validates a scenario file (a path under [`bundled::ROOT`] reads the
    /// bundled copy).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ScenarioError> {
        let path = path.as_ref();
        let text = bundled::read_to_string(path).map_err(|error| ScenarioError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Parses scenario text; `path` names the file in errors and anchors relative CSV paths.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        // the nesting before the parser, which recurses once per level
        toml_text::check_nesting(text, path)?;
        let raw: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: toml_text::parse_message(&e, text),
        })?;
        raw.build(path)
    }

    /// The trace a run with an optional `--duration` uses: all of it for `None` or a duration
    /// at least as long as the scenario, else [`Scenario::window_checked`].
    pub fn trace_for(&self, duration_s: Option<f64>) -> Result<VehicleTrace, ScenarioError> {
        match duration_s {
            Some(d) if !(d >= self.vehicle.duration_s()) => self.window_checked(d),
            _ => Ok(self.vehicle.clone()),
        }
    }

    /// The first `duration_s` seconds of the vehicle trace, or an error naming this scenario's
    /// file (see [`VehicleTrace::window_checked`]).
    pub fn window_checked(&self, duration_s: f64) -> Result<VehicleTrace, ScenarioError> {
        self.vehicle
            .window_checked_for(&self.path.display().to_string(), duration_s)
    }
}
