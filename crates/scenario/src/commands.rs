//! External motion-cueing commands: an 8-DOF trajectory that another motion-cueing algorithm
//! computed, replayed on the twin instead of cuetwin's own cueing.
//!
//! The trajectory comes from a CSV file ([`CommandTrace::load_csv`]) or as samples from a caller
//! that read them elsewhere, e.g. an MCAP recording ([`CommandTrace::from_samples`]). Either way
//! it is resampled to the simulation tick and turned into one acceleration per DOF and tick, the
//! command the plants execute: each plant is an exact double integrator (or a servo tracking
//! one) that starts at rest in neutral and holds the tick's acceleration over the tick.
//!
//! # CSV format
//!
//! One header line, then one row per sample; blank lines and lines starting with `#` are
//! skipped. Cells are separated by commas; every line is at most [`MAX_LINE_BYTES`](crate::MAX_LINE_BYTES) bytes and
//! every row has exactly as many cells as the header. Columns are found by name, in any order:
//!
//! - `t_s`: sample time, s, in `0 <= t <= 3600` ([`MAX_DURATION_S`]), strictly increasing; the
//!   sample rate may be anything, even uneven.
//! - per DOF (`rail_x`, `rail_y`, `x`, `y`, `z`, `roll`, `pitch`, `yaw`), any of
//!   - `<dof>_pos_m` (rails, x, y, z) or `<dof>_pos_rad` (roll, pitch, yaw): position,
//!     `|p| <= 100 m` ([`MAX_COMMAND_POSITION_M`]) or `|p| <= 10 rad` ([`MAX_COMMAND_ANGLE_RAD`]);
//!   - `<dof>_vel_mps` or `<dof>_vel_radps`: velocity, `|v| <= 100 m/s` or `100 rad/s`
//!     ([`MAX_COMMAND_VELOCITY_MPS`], [`MAX_COMMAND_RATE_RADPS`]);
//!   - `<dof>_acc_mps2` or `<dof>_acc_radps2`: acceleration, `|a| <= 1000 m/s²` or
//!     `1000 rad/s²` ([`MAX_COMMAND_ACCEL_MPS2`], [`MAX_COMMAND_ANGULAR_ACCEL_RADPS2`]).
//!
//! A DOF column with the wrong unit suffix (`roll_pos_m`, `x_pos_mm`) is refused, naming the
//! right one; a column named twice, or a column without a name, is refused. Any other column is
//! ignored (its cells are not read). A cuetwin `timeseries.csv` is read by its acceleration
//! columns: the commands on the ideal plant, but the measured accelerations on the twin, and its
//! `t_s` has two decimals (a tick under 10 ms would repeat times) — replay a run's `run.mcap`
//! for its exact commands.
//!
//! The form of the commands follows from the header: **accelerations** when all 8 `_acc_`
//! columns are there; else **positions and velocities** when all 8 `_pos_` and all 8 `_vel_`
//! columns are; else **positions** when all 8 `_pos_` columns are; anything else is refused,
//! listing the missing columns. Only `t_s` and the columns of the chosen form are read, and every
//! one of their cells must be a finite number inside its range.
//!
//! The platform starts at rest in neutral, so the first sample must be at `t_s <= ts` (one
//! tick), and for the two position forms with every `|position| <= 1e-6` (and, with
//! velocities, every `|velocity| <= 1e-6`). A file needs at least 2 and at most [`MAX_SAMPLES`] rows; longer files
//! are refused while they are read, before they are in memory.
//!
//! # Resampling
//!
//! Tick times are `t_k = k·ts` for `k = 0 ..= floor(t_last/ts + 1e-9)`, `t_last` the last sample
//! time; at most [`MAX_SAMPLES`] and at least 2 ticks. Every column is interpolated linearly at
//! `t_k` between the two samples around it (before the first sample: the first sample's value;
//! a sample within [`ON_TICK_S`] = 1 µs of `t_k` is taken as it is). Then, per form:
//!
//! - accelerations: `a_k` is the interpolated acceleration at `t_k`;
//! - positions and velocities: `v_k` is the interpolated velocity, `a_k = (v_{k+1} − v_k)/ts`
//!   and the last tick's `a = 0`, so a double integrator started at rest follows the velocities
//!   exactly at the ticks and the positions as their integral (the trapezoidal rule);
//! - positions: `p_k` is the interpolated position, `v_k = (p_{k+1} − p_{k−1})/(2·ts)` with
//!   `v_0 = 0` and the last `v` one-sided backward, `(p_last − p_{last−1})/ts`; then `a_k` as for
//!   positions and velocities.
//!
//! A derived acceleration outside the acceleration range above (positions that jump within a
//! tick) is refused.

use std::path::Path;

use crate::check::{fmt_num, Range};
use crate::csv_lines::{csv_error, CsvLines};
use crate::{ScenarioError, MAX_DURATION_S, MAX_SAMPLES, MIN_SAMPLES};

/// DOF order of every 8-array: the order and names of `cueing::Dof::ALL` (rails, then the
/// hexapod pose x, y, z, roll, pitch, yaw). The cueing crate depends on this one, so that crate
/// is where the two can be compared.
pub const DOF_NAMES: [&str; 8] = ["rail_x", "rail_y", "x", "y", "z", "roll", "pitch", "yaw"];

/// DOFs `0..LINEAR_DOFS` are translations (m); the rest are rotations (rad).
const LINEAR_DOFS: usize = 5;

/// Largest |position| of a linear DOF, m (rails of a large simulator are ≈ 10 m).
pub const MAX_COMMAND_POSITION_M: f64 = 100.0;
/// Largest |angle| of a rotational DOF, rad (more than a turn and a half: yaw tables may spin).
pub const MAX_COMMAND_ANGLE_RAD: f64 = 10.0;
/// Largest |velocity| of a linear DOF, m/s.
pub const MAX_COMMAND_VELOCITY_MPS: f64 = 100.0;
/// Largest |angular velocity| of a rotational DOF, rad/s.
pub const MAX_COMMAND_RATE_RADPS: f64 = 100.0;
/// Largest |acceleration| of a linear DOF, m/s² (≈ 100 g: no platform comes near it, so only
/// broken files or wrong units reach it).
pub const MAX_COMMAND_ACCEL_MPS2: f64 = 1000.0;
/// Largest |angular acceleration| of a rotational DOF, rad/s².
pub const MAX_COMMAND_ANGULAR_ACCEL_RADPS2: f64 = 1000.0;
/// Largest |position| (m or rad) and, with velocities, |velocity| (m/s or rad/s) of the first
/// sample of a position form: the plants start there at rest in neutral, so anything more would
/// be a jump at the first tick.
pub const NEUTRAL_TOLERANCE: f64 = 1e-6;

/// Relative slack on the last tick, so that a file ending at `n·ts` (give or take rounding)
/// gets its tick `n`.
const TICK_SLACK: f64 = 1e-9;

const TIME_COLUMN: &str = "t_s";

const FORMATS_FIX: &str = "name all 8 columns of one set: accelerations `<dof>_acc_mps2` / \
     `<dof>_acc_radps2`; or positions and velocities `<dof>_pos_m` / `<dof>_pos_rad` and \
     `<dof>_vel_mps` / `<dof>_vel_radps`; or positions `<dof>_pos_m` / `<dof>_pos_rad` \
     (DOFs rail_x, rail_y, x, y, z in m; roll, pitch, yaw in rad)";

const NEUTRAL_FIX: &str = "start the file at the neutral pose at rest (subtract the neutral \
     offset, or prepend a ramp from neutral)";

/// Which quantity the external algorithm gave; the accelerations are derived from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandForm {
    Positions,
    PositionsVelocities,
    Accelerations,
}

impl CommandForm {
    pub fn name(self) -> &'static str {
        match self {
            CommandForm::Positions => "positions",
            CommandForm::PositionsVelocities => "positions_velocities",
            CommandForm::Accelerations => "accelerations",
        }
    }

    /// The quantities the form reads, in the order its sample arrays hold them.
    fn quantities(self) -> &'static [Quantity] {
        match self {
            CommandForm::Positions => &[Quantity::Position],
            CommandForm::PositionsVelocities => &[Quantity::Position, Quantity::Velocity],
            CommandForm::Accelerations => &[Quantity::Acceleration],
        }
    }
}

/// Command samples at the caller's sample times, one 8-array per sample in [`DOF_NAMES`] order:
/// positions in m / rad, velocities in m/s / rad/s, accelerations in m/s² / rad/s².
#[derive(Debug, Clone, PartialEq)]
pub enum CommandSamples {
    Positions(Vec<[f64; 8]>),
    /// Positions and velocities, two vectors of the same length.
    PositionsVelocities(Vec<[f64; 8]>, Vec<[f64; 8]>),
    Accelerations(Vec<[f64; 8]>),
}

impl CommandSamples {
    fn form(&self) -> CommandForm {
        match self {
            CommandSamples::Positions(_) => CommandForm::Positions,
            CommandSamples::PositionsVelocities(..) => CommandForm::PositionsVelocities,
            CommandSamples::Accelerations(_) => CommandForm::Accelerations,
        }
    }

    /// The sample vectors, in the order of [`CommandForm::quantities`].
    fn columns(&self) -> Vec<&[[f64; 8]]> {
        match self {
            CommandSamples::Positions(p) => vec![p.as_slice()],
            CommandSamples::PositionsVelocities(p, v) => vec![p.as_slice(), v.as_slice()],
            CommandSamples::Accelerations(a) => vec![a.as_slice()],
        }
    }
}

/// An external algorithm's commands, resampled to the simulation tick.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandTrace {
    /// Tick period, s.
    pub ts_s: f64,
    /// Per tick k (t = k·ts), the acceleration of every DOF held over the tick, m/s² or rad/s²
    /// ([`DOF_NAMES`] order).
    pub accel: Vec<[f64; 8]>,
    /// What the source gave (the accelerations are derived from it).
    pub form: CommandForm,
    /// Header columns that are neither `t_s` nor a DOF column (ignored, so a cuetwin
    /// timeseries.csv can be replayed); empty for [`CommandTrace::from_samples`].
    pub ignored_columns: Vec<String>,
}

impl CommandTrace {
    /// Reads a command CSV (format in the module docs) and resamples it to ticks of `ts_s` s.
    pub fn load_csv(path: &Path, ts_s: f64) -> Result<Self, ScenarioError> {
        check_tick(path, ts_s)?;
        let (times, samples, ignored) = read_csv(path, ts_s)?;
        let mut trace = build(path, &times, &samples, ts_s)?;
        trace.ignored_columns = ignored;
        Ok(trace)
    }

    /// Resamples commands given at `times_s` (s) to ticks of `ts_s` s; the samples are checked
    /// as a CSV file's are, with errors naming `origin` (e.g. the MCAP file and topic) and the
    /// field as `<column>[<index>]`, e.g. `x_pos_m[0]`, `t_s[12]`.
    pub fn from_samples(
        origin: &Path,
        times_s: &[f64],
        samples: CommandSamples,
        ts_s: f64,
    ) -> Result<Self, ScenarioError> {
        check_tick(origin, ts_s)?;
        check_samples(origin, times_s, &samples, ts_s)?;
        build(origin, times_s, &samples, ts_s)
    }

    /// Number of ticks.
    pub fn len(&self) -> usize {
        self.accel.len()
    }

    pub fn is_empty(&self) -> bool {
        self.accel.is_empty()
    }

    /// Duration from the first to the last tick, s.
    pub fn duration_s(&self) -> f64 {
        self.len().saturating_sub(1) as f64 * self.ts_s
    }
}

// ---------------------------------------------------------------------------------------------
// columns and their ranges
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quantity {
    Position,
    Velocity,
    Acceleration,
}

impl Quantity {
    const ALL: [Quantity; 3] = [
        Quantity::Position,
        Quantity::Velocity,
        Quantity::Acceleration,
    ];

    fn index(self) -> usize {
        self as usize
    }

    fn word(self) -> &'static str {
        match self {
            Quantity::Position => "pos",
            Quantity::Velocity => "vel",
            Quantity::Acceleration => "acc",
        }
    }

    /// Unit suffix of the column name.
    fn suffix(self, dof: usize) -> &'static str {
        let linear = dof < LINEAR_DOFS;
        match (self, linear) {
            (Quantity::Position, true) => "m",
            (Quantity::Position, false) => "rad",
            (Quantity::Velocity, true) => "mps",
            (Quantity::Velocity, false) => "radps",
            (Quantity::Acceleration, true) => "mps2",
            (Quantity::Acceleration, false) => "radps2",
        }
    }

    fn range(self, dof: usize) -> Range {
        let linear = dof < LINEAR_DOFS;
        match (self, linear) {
            (Quantity::Position, true) => Range::symmetric(MAX_COMMAND_POSITION_M, "m"),
            (Quantity::Position, false) => Range::symmetric(MAX_COMMAND_ANGLE_RAD, "rad"),
            (Quantity::Velocity, true) => Range::symmetric(MAX_COMMAND_VELOCITY_MPS, "m/s"),
            (Quantity::Velocity, false) => Range::symmetric(MAX_COMMAND_RATE_RADPS, "rad/s"),
            (Quantity::Acceleration, true) => Range::symmetric(MAX_COMMAND_ACCEL_MPS2, "m/s²"),
            (Quantity::Acceleration, false) => {
                Range::symmetric(MAX_COMMAND_ANGULAR_ACCEL_RADPS2, "rad/s²")
            }
        }
    }
}

fn column_name(dof: usize, q: Quantity) -> String {
    format!("{}_{}_{}", DOF_NAMES[dof], q.word(), q.suffix(dof))
}

fn time_range() -> Range {
    Range::closed(0.0, MAX_DURATION_S, "s")
}

/// What is wrong with one value, before the caller places it (a file's line or a slice's index).
struct Fault {
    column: String,
    problem: String,
    fix: String,
}

fn check_value(column: &str, range: Range, value: f64) -> Result<(), Fault> {
    if range.contains(value) {
        return Ok(());
    }
    let fix = range.fix_for(column, value, "SI units", "commands");
    Err(Fault {
        column: column.to_string(),
        problem: range.problem(value),
        fix,
    })
}

fn check_time(t: f64, previous: Option<f64>) -> Result<(), Fault> {
    check_value(TIME_COLUMN, time_range(), t)?;
    match previous {
        Some(p) if !(t > p) => Err(Fault {
            column: TIME_COLUMN.to_string(),
            problem: format!(
                "{} s is not after the previous sample's {} s (time must strictly increase)",
                fmt_num(t),
                fmt_num(p)
            ),
            fix: "sort the samples by time and remove repeated time stamps".to_string(),
        }),
        _ => Ok(()),
    }
}

/// The plants start at rest in neutral: every form starts within one tick (before its first
/// sample the first value is held, which for accelerations would move the platform before the
/// file begins), and a position form starts there.
/// `columns` are the first sample's arrays in the order of [`CommandForm::quantities`].
fn check_start(form: CommandForm, t0: f64, columns: &[&[f64; 8]], ts_s: f64) -> Result<(), Fault> {
    if t0 > ts_s + ON_TICK_S {
        return Err(Fault {
            column: TIME_COLUMN.to_string(),
            problem: format!(
                "the first sample is at {} s, later than one tick ({} s): the platform starts \
                 at rest in neutral at t = 0",
                fmt_num(t0),
                fmt_num(ts_s)
            ),
            fix: format!("{NEUTRAL_FIX}, from t_s = 0"),
        });
    }
    if form == CommandForm::Accelerations {
        return Ok(());
    }
    for (&q, values) in form.quantities().iter().zip(columns) {
        for (dof, &x) in values.iter().enumerate() {
            if !(x.abs() <= NEUTRAL_TOLERANCE) {
                let what = match q {
                    Quantity::Velocity => "at rest",
                    _ => "at the neutral pose",
                };
                return Err(Fault {
                    column: column_name(dof, q),
                    problem: format!(
                        "the first sample is not {what}: {} (the platform starts at rest in \
                         neutral; accepted: |x| <= {NEUTRAL_TOLERANCE})",
                        fmt_num(x)
                    ),
                    fix: NEUTRAL_FIX.to_string(),
                });
            }
        }
    }
    Ok(())
}

fn check_tick(origin: &Path, ts_s: f64) -> Result<(), ScenarioError> {
    if ts_s.is_finite() && ts_s > 0.0 {
        return Ok(());
    }
    Err(ScenarioError::invalid(
        origin,
        "ts_s",
        format!("{} s is not a finite tick period > 0", fmt_num(ts_s)),
        "give the simulation tick in seconds, e.g. 0.01",
    ))
}

// ---------------------------------------------------------------------------------------------
// samples from a caller
// ---------------------------------------------------------------------------------------------

fn check_samples(
    origin: &Path,
    times_s: &[f64],
    samples: &CommandSamples,
    ts_s: f64,
) -> Result<(), ScenarioError> {
    let form = samples.form();
    let columns = samples.columns();
    let n = times_s.len();
    if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&n) {
        return Err(ScenarioError::invalid(
            origin,
            TIME_COLUMN,
            format!("{n} samples (accepted: {MIN_SAMPLES} ..= {MAX_SAMPLES})"),
            "give at least two samples and at most one hour at 100 Hz",
        ));
    }
    for (&q, values) in form.quantities().iter().zip(&columns) {
        if values.len() != n {
            return Err(ScenarioError::invalid(
                origin,
                q.word(),
                format!("{} samples for {n} times", values.len()),
                "give one sample of every quantity per time",
            ));
        }
    }
    let placed = |k: usize, f: Fault| {
        ScenarioError::invalid(origin, format!("{}[{k}]", f.column), f.problem, f.fix)
    };
    for (k, &t) in times_s.iter().enumerate() {
        check_time(t, k.checked_sub(1).map(|p| times_s[p])).map_err(|f| placed(k, f))?;
        for (&q, values) in form.quantities().iter().zip(&columns) {
            for (dof, &x) in values[k].iter().enumerate() {
                check_value(&column_name(dof, q), q.range(dof), x).map_err(|f| placed(k, f))?;
            }
        }
    }
    let first: Vec<&[f64; 8]> = columns.iter().map(|c| &c[0]).collect();
    check_start(form, times_s[0], &first, ts_s).map_err(|f| placed(0, f))
}

// ---------------------------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------------------------

/// Where the header puts every column.
struct Header {
    names: Vec<String>,
    time: usize,
    /// Column index of every DOF's position, velocity and acceleration, when named.
    dof: [[Option<usize>; 3]; 8],
    ignored: Vec<String>,
}

/// What a header name is.
enum ColumnKind {
    Time,
    Dof(usize, Quantity),
    /// A DOF column with the wrong unit suffix; the right name.
    WrongUnit(String),
    Other,
}

fn classify(name: &str) -> ColumnKind {
    if name == TIME_COLUMN {
        return ColumnKind::Time;
    }
    for (dof, d) in DOF_NAMES.iter().enumerate() {
        for q in Quantity::ALL {
            // no DOF name is a prefix of another followed by `_pos_` etc., so one match is the
            // only match
            let Some(unit) = name
                .strip_prefix(*d)
                .and_then(|r| r.strip_prefix('_'))
                .and_then(|r| r.strip_prefix(q.word()))
                .and_then(|r| r.strip_prefix('_'))
            else {
                continue;
            };
            return if unit == q.suffix(dof) {
                ColumnKind::Dof(dof, q)
            } else {
                ColumnKind::WrongUnit(column_name(dof, q))
            };
        }
    }
    ColumnKind::Other
}

type CsvSamples = (Vec<f64>, CommandSamples, Vec<String>);

fn read_csv(path: &Path, ts_s: f64) -> Result<CsvSamples, ScenarioError> {
    let csv_err = |line: usize, column: &str, problem: String, fix: &str| {
        csv_error(path, line, column, problem, fix)
    };
    let placed = |line: usize, f: Fault| csv_err(line, &f.column, f.problem, &f.fix);
    let mut lines = CsvLines::open(path, TIME_COLUMN, "one sample per line, comma-separated")?;
    let mut buf = String::new();
    let mut next_line = |buf: &mut String| lines.next_into(buf);

    let Some(hline) = next_line(&mut buf)? else {
        return Err(csv_err(
            1,
            TIME_COLUMN,
            "the file is empty".into(),
            "write a header naming t_s and the DOF columns, then one row per sample",
        ));
    };
    let header = parse_header(hline, &buf, &csv_err)?;
    let form = choose_form(&header).map_err(|f| placed(hline, f))?;
    let quantities = form.quantities();
    let width = header.names.len();

    let mut times = Vec::new();
    let mut columns: Vec<Vec<[f64; 8]>> = vec![Vec::new(); quantities.len()];
    while let Some(ln) = next_line(&mut buf)? {
        let k = times.len();
        if k >= MAX_SAMPLES {
            return Err(csv_err(
                ln,
                TIME_COLUMN,
                format!("the file has more than {MAX_SAMPLES} rows"),
                "split or resample the commands: at most one hour at 100 Hz",
            ));
        }
        let cells: Vec<&str> = buf.split(',').map(str::trim).collect();
        if cells.len() != width {
            let column = match header.names.get(cells.len()) {
                Some(missing) => missing.clone(),
                None => format!("(cell {})", width + 1),
            };
            return Err(csv_err(
                ln,
                &column,
                format!("the row has {} cells, the header {width}", cells.len()),
                "write one cell per header column in every row",
            ));
        }
        let parse = |index: usize| -> Result<f64, ScenarioError> {
            let cell = cells[index];
            cell.parse().map_err(|_| {
                csv_err(
                    ln,
                    &header.names[index],
                    format!("`{cell}` is not a number"),
                    "write plain decimal numbers (SI units)",
                )
            })
        };
        let t = parse(header.time)?;
        check_time(t, times.last().copied()).map_err(|f| placed(ln, f))?;
        let mut row = [[0.0; 8]; 2];
        for (slot, &q) in row.iter_mut().zip(quantities) {
            for (dof, x) in slot.iter_mut().enumerate() {
                // `choose_form` picked a form whose columns are all named
                let Some(index) = header.dof[dof][q.index()] else {
                    continue;
                };
                *x = parse(index)?;
                check_value(&header.names[index], q.range(dof), *x).map_err(|f| placed(ln, f))?;
            }
        }
        if k == 0 {
            let first: Vec<&[f64; 8]> = row.iter().take(quantities.len()).collect();
            check_start(form, t, &first, ts_s).map_err(|f| placed(ln, f))?;
        }
        times.push(t);
        for (c, r) in columns.iter_mut().zip(row) {
            c.push(r);
        }
    }
    if times.len() < MIN_SAMPLES {
        return Err(csv_err(
            hline,
            TIME_COLUMN,
            format!("has fewer than {MIN_SAMPLES} samples"),
            "the commands need at least two rows",
        ));
    }
    let mut columns = columns.into_iter();
    let mut next = || columns.next().unwrap_or_default();
    let samples = match form {
        CommandForm::Positions => CommandSamples::Positions(next()),
        CommandForm::PositionsVelocities => {
            let p = next();
            CommandSamples::PositionsVelocities(p, next())
        }
        CommandForm::Accelerations => CommandSamples::Accelerations(next()),
    };
    Ok((times, samples, header.ignored))
}

fn parse_header(
    line: usize,
    text: &str,
    csv_err: &dyn Fn(usize, &str, String, &str) -> ScenarioError,
) -> Result<Header, ScenarioError> {
    let names: Vec<String> = text.split(',').map(|n| n.trim().to_string()).collect();
    let mut time = None;
    let mut dof = [[None; 3]; 8];
    let mut ignored = Vec::new();
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(csv_err(
                line,
                &format!("(column {})", i + 1),
                "the header column has no name".into(),
                "name every column, or remove the stray comma",
            ));
        }
        if let Some(first) = names[..i].iter().position(|n| n == name) {
            return Err(csv_err(
                line,
                name,
                format!(
                    "is named twice in the header (columns {} and {})",
                    first + 1,
                    i + 1
                ),
                "name every column once",
            ));
        }
        match classify(name) {
            ColumnKind::Time => time = Some(i),
            ColumnKind::Dof(d, q) => dof[d][q.index()] = Some(i),
            ColumnKind::WrongUnit(right) => {
                return Err(csv_err(
                    line,
                    name,
                    format!("has the wrong unit suffix: the column is `{right}`"),
                    &format!(
                        "rename it `{right}` (SI units: m, m/s, m/s² for rail_x, rail_y, x, y, \
                         z; rad, rad/s, rad/s² for roll, pitch, yaw)"
                    ),
                ));
            }
            ColumnKind::Other => ignored.push(name.clone()),
        }
    }
    let Some(time) = time else {
        return Err(csv_err(
            line,
            TIME_COLUMN,
            "is missing from the header".into(),
            "the first line that is neither blank nor a comment must be the header, naming t_s \
             (sample time, s) and the DOF columns",
        ));
    };
    Ok(Header {
        names,
        time,
        dof,
        ignored,
    })
}

/// The form the header names completely, or a fault listing what the nearest form misses.
fn choose_form(header: &Header) -> Result<CommandForm, Fault> {
    let missing = |form: CommandForm| -> Vec<String> {
        let mut m = Vec::new();
        for &q in form.quantities() {
            for (d, cols) in header.dof.iter().enumerate() {
                if cols[q.index()].is_none() {
                    m.push(column_name(d, q));
                }
            }
        }
        m
    };
    let order = [
        CommandForm::Accelerations,
        CommandForm::PositionsVelocities,
        CommandForm::Positions,
    ];
    let mut nearest: Option<(CommandForm, Vec<String>)> = None;
    for form in order {
        let m = missing(form);
        if m.is_empty() {
            return Ok(form);
        }
        if nearest
            .as_ref()
            .is_none_or(|(_, best)| m.len() < best.len())
        {
            nearest = Some((form, m));
        }
    }
    let (form, m) = nearest.unwrap_or((CommandForm::Positions, Vec::new()));
    Err(Fault {
        column: m.first().cloned().unwrap_or_default(),
        problem: format!(
            "the header names no complete command set; nearest is {}, missing {}",
            form.name(),
            m.join(", ")
        ),
        fix: FORMATS_FIX.to_string(),
    })
}

// ---------------------------------------------------------------------------------------------
// resampling
// ---------------------------------------------------------------------------------------------

/// Resamples checked samples (strictly increasing times, at least two) to ticks of `ts_s`.
fn build(
    origin: &Path,
    times: &[f64],
    samples: &CommandSamples,
    ts_s: f64,
) -> Result<CommandTrace, ScenarioError> {
    let t_last = times.last().copied().unwrap_or(0.0);
    // compared in f64 first: `as usize` saturates and a tiny tick gives an absurd count
    // a last sample within ON_TICK_S of a tick is on it (7-digit or f32 time stamps)
    let steps = ((t_last + ON_TICK_S) / ts_s + TICK_SLACK).floor();
    if !(steps < MAX_SAMPLES as f64) {
        return Err(ScenarioError::invalid(
            origin,
            "ts_s",
            format!(
                "the commands span {} s: more than {MAX_SAMPLES} ticks of {} s",
                fmt_num(t_last),
                fmt_num(ts_s)
            ),
            "use a longer tick, or split the commands into shorter files",
        ));
    }
    let ticks = steps as usize + 1;
    if ticks < MIN_SAMPLES {
        return Err(ScenarioError::invalid(
            origin,
            "ts_s",
            format!(
                "the commands span {} s, less than one tick of {} s",
                fmt_num(t_last),
                fmt_num(ts_s)
            ),
            "give a tick no longer than the commands, or longer commands",
        ));
    }
    let accel = match samples {
        CommandSamples::Accelerations(a) => interpolate(times, a, ts_s, ticks),
        CommandSamples::PositionsVelocities(_, v) => {
            difference(&interpolate(times, v, ts_s, ticks), ts_s)
        }
        CommandSamples::Positions(p) => {
            let p = interpolate(times, p, ts_s, ticks);
            difference(&central_velocity(&p, ts_s), ts_s)
        }
    };
    for (k, a) in accel.iter().enumerate() {
        for (dof, &x) in a.iter().enumerate() {
            let q = Quantity::Acceleration;
            let range = q.range(dof);
            if !range.contains(x) {
                return Err(ScenarioError::invalid(
                    origin,
                    column_name(dof, q),
                    format!(
                        "the acceleration at tick {k} (t = {} s) is {} (accepted: {})",
                        fmt_num(k as f64 * ts_s),
                        fmt_num(x),
                        range.describe()
                    ),
                    format!(
                        "check the units and the time column: the {} change too fast for one \
                         tick of {} s; smooth them, or give accelerations",
                        samples.form().name(),
                        fmt_num(ts_s)
                    ),
                ));
            }
        }
    }
    Ok(CommandTrace {
        ts_s,
        accel,
        form: samples.form(),
        ignored_columns: Vec::new(),
    })
}

/// `values` (at `times`) interpolated linearly at `k·ts` for `k < ticks`; before the first
/// sample the first value, after the last (only within the tick slack) the last.
/// A sample this close to a tick is on it, s: recordings stamp integer nanoseconds and CSV
/// files print a few decimals, so a command logged at a tick comes back a hair off it — and
/// interpolating there would replay a command a rounding error away from the one logged.
pub const ON_TICK_S: f64 = 1e-6;

fn interpolate(times: &[f64], values: &[[f64; 8]], ts_s: f64, ticks: usize) -> Vec<[f64; 8]> {
    let mut out = Vec::with_capacity(ticks);
    let mut j = 0;
    for k in 0..ticks {
        let t = k as f64 * ts_s;
        while j + 1 < times.len() && times[j + 1] <= t + ON_TICK_S {
            j += 1;
        }
        // a tick on a sample takes the sample as it is (bit for bit), not `a + (b − a)·0`
        let row = if t <= times[j] + ON_TICK_S || j + 1 >= times.len() {
            values[j]
        } else {
            let w = (t - times[j]) / (times[j + 1] - times[j]);
            let (a, b) = (&values[j], &values[j + 1]);
            std::array::from_fn(|d| a[d] + (b[d] - a[d]) * w)
        };
        out.push(row);
    }
    out
}

/// Velocities at the ticks from positions at the ticks: central differences, `v_0 = 0` (the
/// plants start at rest) and the last one-sided backward (no position after it).
fn central_velocity(p: &[[f64; 8]], ts_s: f64) -> Vec<[f64; 8]> {
    let n = p.len();
    (0..n)
        .map(|k| {
            if k == 0 {
                [0.0; 8]
            } else if k + 1 == n {
                std::array::from_fn(|d| (p[k][d] - p[k - 1][d]) / ts_s)
            } else {
                std::array::from_fn(|d| (p[k + 1][d] - p[k - 1][d]) / (2.0 * ts_s))
            }
        })
        .collect()
}

/// Accelerations that take an exact double integrator from `v_k` to `v_{k+1}` over each tick;
/// the last tick holds 0 (nothing after it to reach).
fn difference(v: &[[f64; 8]], ts_s: f64) -> Vec<[f64; 8]> {
    let n = v.len();
    (0..n)
        .map(|k| {
            if k + 1 == n {
                [0.0; 8]
            } else {
                std::array::from_fn(|d| (v[k + 1][d] - v[k][d]) / ts_s)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MAX_LINE_BYTES;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicUsize, Ordering};

    const TS: f64 = 0.01;

    /// A CSV under the system temp dir, removed when dropped.
    struct TempCsv(PathBuf);

    impl TempCsv {
        fn new(tag: &str, text: &str) -> Self {
            static COUNT: AtomicUsize = AtomicUsize::new(0);
            let n = COUNT.fetch_add(1, Ordering::Relaxed);
            let path = std::env::temp_dir().join(format!(
                "cuetwin-commands-{}-{n}-{tag}.csv",
                std::process::id()
            ));
            std::fs::write(&path, text).unwrap();
            Self(path)
        }
    }

    impl Drop for TempCsv {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }

    fn load(tag: &str, text: &str, ts: f64) -> Result<CommandTrace, ScenarioError> {
        let f = TempCsv::new(tag, text);
        CommandTrace::load_csv(&f.0, ts)
    }

    fn names(q: Quantity) -> Vec<String> {
        (0..8).map(|d| column_name(d, q)).collect()
    }

    /// A CSV with `t_s` and the columns of `qs`, one row per time.
    fn csv_text(times: &[f64], qs: &[Quantity], rows: &[Vec<[f64; 8]>]) -> String {
        let mut header = vec![TIME_COLUMN.to_string()];
        for &q in qs {
            header.extend(names(q));
        }
        let mut text = header.join(",") + "\n";
        for (k, t) in times.iter().enumerate() {
            let mut cells = vec![format!("{t}")];
            for r in rows {
                cells.extend(r[k].iter().map(|x| format!("{x}")));
            }
            text += &cells.join(",");
            text.push('\n');
        }
        text
    }

    /// A valid positions file of `n` rows at 100 Hz (rest in neutral, then a slow ramp).
    fn position_rows(n: usize) -> Vec<Vec<String>> {
        (0..n)
            .map(|k| {
                let t = k as f64 * TS;
                let mut r = vec![format!("{t}")];
                r.extend((0..8).map(|d| format!("{}", 1e-3 * (d as f64 + 1.0) * t * t)));
                r
            })
            .collect()
    }

    fn position_text(rows: &[Vec<String>]) -> String {
        let mut text = format!("{TIME_COLUMN},{}\n", names(Quantity::Position).join(","));
        for r in rows {
            text += &r.join(",");
            text.push('\n');
        }
        text
    }

    /// The error must be a CSV error at `line`, in `column`, with a fix; returns its message.
    fn assert_csv_error(
        r: Result<CommandTrace, ScenarioError>,
        line: usize,
        column: &str,
    ) -> String {
        let e = r.expect_err("the input must be refused");
        let msg = e.to_string();
        match &e {
            ScenarioError::Csv {
                line: l, column: c, ..
            } => assert!(*l == line && c == column, "want {line}/{column}: {msg}"),
            other => panic!("want a CSV error, got {other}"),
        }
        assert!(msg.contains("fix"), "{msg}");
        msg
    }

    /// The exact double integrator the plants are, from rest in neutral: positions and
    /// velocities at every tick (before the tick's acceleration is applied).
    fn integrate(trace: &CommandTrace) -> (Vec<[f64; 8]>, Vec<[f64; 8]>) {
        let ts = trace.ts_s;
        let (mut p, mut v) = ([0.0; 8], [0.0; 8]);
        let (mut ps, mut vs) = (Vec::new(), Vec::new());
        for a in &trace.accel {
            ps.push(p);
            vs.push(v);
            for d in 0..8 {
                p[d] += v[d] * ts + a[d] * ts * ts / 2.0;
                v[d] += a[d] * ts;
            }
        }
        (ps, vs)
    }

    // the closed form p(t) = A(1 − cos ωt): at rest in neutral at t = 0
    const OMEGA: f64 = 2.0 * std::f64::consts::PI * 0.5;
    const AMPLITUDE: [f64; 8] = [0.10, 0.08, 0.06, 0.05, 0.04, 0.05, 0.04, 0.03];
    const SPAN_S: f64 = 4.0;
    /// 250 Hz.
    const DT: f64 = 0.004;

    fn closed_pos(t: f64) -> [f64; 8] {
        std::array::from_fn(|d| AMPLITUDE[d] * (1.0 - (OMEGA * t).cos()))
    }

    fn closed_vel(t: f64) -> [f64; 8] {
        std::array::from_fn(|d| AMPLITUDE[d] * OMEGA * (OMEGA * t).sin())
    }

    fn max_position_error(trace: &CommandTrace) -> f64 {
        let (ps, _) = integrate(trace);
        let mut worst: f64 = 0.0;
        for (k, p) in ps.iter().enumerate() {
            let want = closed_pos(k as f64 * trace.ts_s);
            for d in 0..8 {
                worst = worst.max((p[d] - want[d]).abs());
            }
        }
        worst
    }

    fn even_times() -> Vec<f64> {
        let n = (SPAN_S / DT).round() as usize;
        (0..=n).map(|i| i as f64 * DT).collect()
    }

    /// Sample times jittered by up to ±30 % of the 250 Hz period (a fixed pseudo-random draw),
    /// with the ends kept at 0 and the span.
    fn jittered_times() -> Vec<f64> {
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut times = even_times();
        let n = times.len();
        for t in &mut times[1..n - 1] {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 11) as f64 / (1u64 << 53) as f64; // 0 ≤ u < 1
            *t += (u - 0.5) * 0.6 * DT;
        }
        times
    }

    // Tolerances, from the resampling rule. Positions only: with p_k the tick positions, the
    // integrator's position at tick k is the trapezoidal sum of the central-difference
    // velocities, which telescopes to p_k + (p_{k+1} − 2p_k + p_{k−1})/4 − p_1/2, an error of
    // ts²/4·(p''(t_k) − p''(0)), at most ts²·A·ω²/2 = 4.9e-5 m for A = 0.1 m (and half that at
    // the last tick, whose velocity is one-sided). Linear interpolation of the 250 Hz samples
    // adds at most dt²·A·ω²/8 = 2e-6 m at a tick, entering with weights ≤ 1 + 1/2: the bound is
    // 5.2e-5 m (the test gives 5.13e-5 m); 6e-5 m leaves rounding room. Positions and
    // velocities: the integrator's position is the trapezoidal integral of the velocities at the
    // ticks, an error of ts²/12·(v'(t) − v'(0)), at most ts²·A·ω²/6 = 1.64e-5 m, plus half the
    // integral of the velocities' interpolation error at the odd ticks (mid-sample), at most
    // dt²·A·ω²/8 = 2e-6 m: 1.84e-5 m, which the test gives; 2e-5 m.
    const POSITIONS_TOLERANCE_M: f64 = 6e-5;
    const POSITIONS_VELOCITIES_TOLERANCE_M: f64 = 2e-5;
    // Jitter stretches a sample interval to at most 1.6·dt, so an interpolation error grows to
    // 1.6² · 2e-6 = 5.1e-6 m (m/s · s) and every tick has one: positions 4.9e-5 + 1.5 · 5.1e-6
    // = 5.7e-5 m (the test gives 5.24e-5 m); positions and velocities 1.64e-5 m + the integral
    // over half a period, 2 · 5.1e-6 m, = 2.7e-5 m (the test gives 1.94e-5 m).
    const JITTERED_POSITIONS_TOLERANCE_M: f64 = 7e-5;
    const JITTERED_POSITIONS_VELOCITIES_TOLERANCE_M: f64 = 3e-5;

    #[test]
    fn dof_names_are_the_column_prefixes_in_cueing_order() {
        assert_eq!(
            DOF_NAMES,
            ["rail_x", "rail_y", "x", "y", "z", "roll", "pitch", "yaw"]
        );
        assert_eq!(column_name(0, Quantity::Position), "rail_x_pos_m");
        assert_eq!(column_name(4, Quantity::Velocity), "z_vel_mps");
        assert_eq!(column_name(5, Quantity::Position), "roll_pos_rad");
        assert_eq!(column_name(7, Quantity::Acceleration), "yaw_acc_radps2");
    }

    #[test]
    fn accelerations_sampled_at_the_ticks_come_back_bit_for_bit() {
        let n = 301;
        let times: Vec<f64> = (0..n).map(|k| k as f64 * TS).collect();
        let acc: Vec<[f64; 8]> = (0..n)
            .map(|k| std::array::from_fn(|d| 3.7 * ((k * (d + 1)) as f64 * 0.173).sin() + 0.1))
            .collect();
        // an extra text column, as a cuetwin timeseries.csv has, is ignored
        let mut text = format!(
            "{TIME_COLUMN},status,{}\n",
            names(Quantity::Acceleration).join(",")
        );
        for (t, a) in times.iter().zip(&acc) {
            let cells: Vec<String> = a.iter().map(|x| format!("{x}")).collect();
            text += &format!("{t},ok,{}\n", cells.join(","));
        }
        let trace = load("bits", &text, TS).unwrap();
        assert_eq!(trace.form, CommandForm::Accelerations);
        assert_eq!(trace.ignored_columns, vec!["status".to_string()]);
        assert_eq!(trace.len(), n);
        assert!((trace.duration_s() - 3.0).abs() < 1e-12);
        for (k, (got, want)) in trace.accel.iter().zip(&acc).enumerate() {
            for d in 0..8 {
                assert_eq!(got[d].to_bits(), want[d].to_bits(), "tick {k} dof {d}");
            }
        }
    }

    #[test]
    fn positions_at_250_hz_integrate_to_the_closed_form_within_6e_5_m() {
        let times = even_times();
        let pos: Vec<[f64; 8]> = times.iter().map(|&t| closed_pos(t)).collect();
        let text = csv_text(&times, &[Quantity::Position], &[pos]);
        let trace = load("closed_pos", &text, TS).unwrap();
        assert_eq!(trace.form, CommandForm::Positions);
        assert_eq!(trace.len(), 401);
        let err = max_position_error(&trace);
        assert!(err <= POSITIONS_TOLERANCE_M, "max error {err:e} m");
    }

    #[test]
    fn positions_and_velocities_at_250_hz_integrate_to_the_closed_form_within_2e_5_m() {
        let times = even_times();
        let pos: Vec<[f64; 8]> = times.iter().map(|&t| closed_pos(t)).collect();
        let vel: Vec<[f64; 8]> = times.iter().map(|&t| closed_vel(t)).collect();
        let text = csv_text(
            &times,
            &[Quantity::Position, Quantity::Velocity],
            &[pos, vel],
        );
        let trace = load("closed_posvel", &text, TS).unwrap();
        assert_eq!(trace.form, CommandForm::PositionsVelocities);
        let err = max_position_error(&trace);
        assert!(
            err <= POSITIONS_VELOCITIES_TOLERANCE_M,
            "max error {err:e} m"
        );
        // and the velocities themselves at every tick, within the interpolation error
        // dt²·A·ω³/8 = 6.2e-6 m/s
        let (_, vs) = integrate(&trace);
        for (k, v) in vs.iter().enumerate() {
            let want = closed_vel(k as f64 * TS);
            for d in 0..8 {
                assert!((v[d] - want[d]).abs() <= 7e-6, "tick {k} dof {d}: {}", v[d]);
            }
        }
    }

    #[test]
    fn jittered_sample_times_resample_to_the_same_closed_form() {
        let times = jittered_times();
        assert!(times.windows(2).all(|w| w[1] - w[0] > 0.39 * DT));
        let pos: Vec<[f64; 8]> = times.iter().map(|&t| closed_pos(t)).collect();
        let vel: Vec<[f64; 8]> = times.iter().map(|&t| closed_vel(t)).collect();
        let origin = Path::new("jittered.mcap");

        let samples = CommandSamples::Positions(pos.clone());
        let trace = CommandTrace::from_samples(origin, &times, samples, TS).unwrap();
        let err = max_position_error(&trace);
        assert!(
            err <= JITTERED_POSITIONS_TOLERANCE_M,
            "positions: {err:e} m"
        );

        let samples = CommandSamples::PositionsVelocities(pos.clone(), vel.clone());
        let trace = CommandTrace::from_samples(origin, &times, samples, TS).unwrap();
        let err = max_position_error(&trace);
        assert!(
            err <= JITTERED_POSITIONS_VELOCITIES_TOLERANCE_M,
            "positions and velocities: {err:e} m"
        );

        // and through a file, the same numbers
        let text = csv_text(
            &times,
            &[Quantity::Position, Quantity::Velocity],
            &[pos, vel],
        );
        assert_eq!(load("jitter", &text, TS).unwrap().accel, trace.accel);
    }

    #[test]
    fn from_samples_with_accelerations_equals_the_csv_path() {
        let times: Vec<f64> = (0..=500).map(|i| i as f64 * 0.0037).collect();
        let acc: Vec<[f64; 8]> = times
            .iter()
            .map(|&t| std::array::from_fn(|d| (t * (d as f64 + 1.0)).sin() * 2.0))
            .collect();
        let text = csv_text(
            &times,
            &[Quantity::Acceleration],
            std::slice::from_ref(&acc),
        );
        let from_file = load("same", &text, TS).unwrap();
        let from_samples = CommandTrace::from_samples(
            Path::new("run.mcap"),
            &times,
            CommandSamples::Accelerations(acc),
            TS,
        )
        .unwrap();
        assert_eq!(from_file.accel, from_samples.accel);
        assert_eq!(from_file.form, from_samples.form);
        assert_eq!(
            from_file.len(),
            (500.0f64 * 0.0037 / TS + 1e-9) as usize + 1
        );
    }

    #[test]
    fn interpolation_holds_the_first_value_before_the_first_sample() {
        let times = [0.01, 0.05];
        let acc = vec![[1.0; 8], [3.0; 8]];
        let trace = CommandTrace::from_samples(
            Path::new("x"),
            &times,
            CommandSamples::Accelerations(acc),
            TS,
        )
        .unwrap();
        let a0: Vec<f64> = trace.accel.iter().map(|a| a[0]).collect();
        // tick 0 before the first sample, 0.01 on it, 0.02–0.04 in between, 0.05 on the last
        let want = [1.0, 1.0, 1.5, 2.0, 2.5, 3.0];
        assert_eq!(a0.len(), want.len());
        for (g, w) in a0.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{a0:?}");
        }
    }

    #[test]
    fn the_form_prefers_accelerations_then_positions_with_velocities() {
        let times: Vec<f64> = (0..3).map(|k| k as f64 * TS).collect();
        let zero = vec![[0.0; 8]; 3];
        let all = [
            Quantity::Position,
            Quantity::Velocity,
            Quantity::Acceleration,
        ];
        let three = [zero.clone(), zero.clone(), zero.clone()];
        let t = load("all", &csv_text(&times, &all, &three), TS).unwrap();
        assert_eq!(t.form, CommandForm::Accelerations);
        let two = [zero.clone(), zero.clone()];
        let t = load("pv", &csv_text(&times, &all[..2], &two), TS).unwrap();
        assert_eq!(t.form, CommandForm::PositionsVelocities);
        let t = load("p", &csv_text(&times, &all[..1], &two[..1]), TS).unwrap();
        assert_eq!(t.form, CommandForm::Positions);
        assert_eq!(
            CommandForm::PositionsVelocities.name(),
            "positions_velocities"
        );
    }

    #[test]
    fn a_byte_order_mark_before_the_header_is_skipped() {
        let times = [0.0, 0.01, 0.02];
        let acc = vec![[0.5; 8]; 3];
        let text = csv_text(&times, &[Quantity::Acceleration], &[acc]);
        let with_bom = format!("\u{feff}{text}");
        assert_eq!(
            load("bom", &with_bom, TS).unwrap(),
            load("no_bom", &text, TS).unwrap()
        );
    }

    #[test]
    fn an_acceleration_file_that_starts_after_the_first_tick_is_refused() {
        // held from t = 0, its first value would move the platform before the file begins
        let times = [0.5, 0.51, 0.52];
        let text = csv_text(&times, &[Quantity::Acceleration], &[vec![[0.5; 8]; 3]]);
        match load("late", &text, TS) {
            Err(ScenarioError::Csv { column, .. }) => assert_eq!(column, TIME_COLUMN),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_cuetwin_timeseries_header_replays_as_accelerations_ignoring_other_columns() {
        let mut header = vec!["t_s".to_string(), "vehicle_fx_mps2".to_string()];
        for d in 0..8 {
            for q in Quantity::ALL {
                header.push(column_name(d, q));
            }
        }
        header.push("longitudinal_status".to_string());
        let mut text = header.join(",") + "\n";
        for k in 0..5 {
            let mut row = vec![format!("{:.2}", k as f64 * TS), "NaN".to_string()];
            row.extend((0..24).map(|_| format!("{:.6e}", 0.5)));
            row.push("solved".to_string());
            text += &(row.join(",") + "\n");
        }
        let t = load("timeseries", &text, TS).unwrap();
        assert_eq!(t.form, CommandForm::Accelerations);
        assert_eq!(
            t.ignored_columns,
            ["vehicle_fx_mps2", "longitudinal_status"]
        );
        assert!(t.accel.iter().all(|a| a.iter().all(|&x| x == 0.5)));
    }

    // ---- malformed inputs ------------------------------------------------------------------

    #[test]
    fn text_in_a_cell_is_refused_naming_line_and_column() {
        let mut rows = position_rows(20);
        rows[7][3] = "abc".into(); // column 3 is the third DOF, x
        let msg = assert_csv_error(load("text", &position_text(&rows), TS), 9, "x_pos_m");
        assert!(msg.contains("`abc` is not a number"), "{msg}");
    }

    #[test]
    fn nan_inf_and_1e300_are_refused_naming_line_column_and_value() {
        for (i, (row, col, value, column)) in [
            (4, 6, "NaN", "roll_pos_rad"),
            (5, 1, "inf", "rail_x_pos_m"),
            (6, 8, "-inf", "yaw_pos_rad"),
            (10, 5, "1e300", "z_pos_m"),
            (11, 0, "1e300", "t_s"),
            (12, 6, "10.5", "roll_pos_rad"),
        ]
        .into_iter()
        .enumerate()
        {
            let mut rows = position_rows(20);
            rows[row][col] = value.into();
            let text = position_text(&rows);
            let msg = assert_csv_error(load(&format!("bad{i}"), &text, TS), row + 2, column);
            let shown = fmt_num(value.parse().unwrap());
            assert!(msg.contains(&shown), "{value}: {msg}");
        }
        // accelerations are checked against their own range
        let times = [0.0, TS];
        let mut acc = vec![[0.0; 8]; 2];
        acc[1][2] = 1000.5;
        let text = csv_text(&times, &[Quantity::Acceleration], &[acc]);
        assert_csv_error(load("acc_range", &text, TS), 3, "x_acc_mps2");
    }

    #[test]
    fn a_row_with_too_few_or_too_many_cells_is_refused() {
        let mut rows = position_rows(20);
        rows[3].truncate(7); // t_s and six of the eight DOFs
        let msg = assert_csv_error(load("few", &position_text(&rows), TS), 5, "pitch_pos_rad");
        assert!(msg.contains("7 cells, the header 9"), "{msg}");
        let mut rows = position_rows(20);
        rows[3].push("0".into());
        assert_csv_error(load("many", &position_text(&rows), TS), 5, "(cell 10)");
    }

    #[test]
    fn time_that_does_not_strictly_increase_is_refused() {
        let mut rows = position_rows(20);
        rows[9][0] = rows[8][0].clone();
        let msg = assert_csv_error(load("repeat", &position_text(&rows), TS), 11, "t_s");
        assert!(msg.contains("strictly increase"), "{msg}");
        let mut rows = position_rows(20);
        rows.swap(12, 13);
        assert_csv_error(load("swap", &position_text(&rows), TS), 15, "t_s");
    }

    #[test]
    fn a_header_without_t_s_is_refused() {
        let text = position_text(&position_rows(5)).replacen("t_s", "time", 1);
        let msg = assert_csv_error(load("no_t", &text, TS), 1, "t_s");
        assert!(msg.contains("missing"), "{msg}");
    }

    #[test]
    fn a_missing_dof_column_set_lists_the_missing_columns_and_the_accepted_sets() {
        let text = position_text(&position_rows(5))
            .replacen(",pitch_pos_rad", "", 1)
            .replacen(",z_pos_m", ",z_height", 1);
        // the rows keep their cells: the header check comes first
        let msg = assert_csv_error(load("set", &text, TS), 1, "z_pos_m");
        assert!(msg.contains("missing z_pos_m, pitch_pos_rad"), "{msg}");
        assert!(
            msg.contains("accelerations") && msg.contains("positions and velocities"),
            "{msg}"
        );
    }

    #[test]
    fn a_wrong_unit_suffix_is_refused_naming_the_right_column() {
        let text = position_text(&position_rows(5)).replacen("roll_pos_rad", "roll_pos_m", 1);
        let msg = assert_csv_error(load("unit", &text, TS), 1, "roll_pos_m");
        assert!(msg.contains("`roll_pos_rad`"), "{msg}");
        let text = "# commands\n\nt_s,x_acc_g\n0,0\n";
        let msg = assert_csv_error(load("unit2", text, TS), 3, "x_acc_g");
        assert!(msg.contains("`x_acc_mps2`"), "{msg}");
    }

    #[test]
    fn a_duplicate_column_is_refused() {
        let text = position_text(&position_rows(5)).replacen("t_s,", "t_s,yaw_pos_rad,", 1);
        let msg = assert_csv_error(load("dup", &text, TS), 1, "yaw_pos_rad");
        assert!(msg.contains("named twice"), "{msg}");
        let text = "t_s,note,note\n";
        assert_csv_error(load("dup2", text, TS), 1, "note");
    }

    #[test]
    fn a_first_sample_away_from_neutral_or_late_is_refused() {
        let mut rows = position_rows(20);
        rows[0][4] = "0.001".into(); // y
        let msg = assert_csv_error(load("offset", &position_text(&rows), TS), 2, "y_pos_m");
        assert!(msg.contains("neutral offset"), "{msg}");
        // a first sample later than one tick
        let rows = position_rows(20);
        let msg = assert_csv_error(load("late", &position_text(&rows[2..]), TS), 2, "t_s");
        assert!(msg.contains("neutral pose at rest"), "{msg}");
        // a velocity at the first sample
        let times = [0.0, TS];
        let mut vel = vec![[0.0; 8]; 2];
        vel[0][6] = 0.01;
        let zero = vec![[0.0; 8]; 2];
        let text = csv_text(
            &times,
            &[Quantity::Position, Quantity::Velocity],
            &[zero, vel],
        );
        let msg = assert_csv_error(load("moving", &text, TS), 2, "pitch_vel_radps");
        assert!(msg.contains("at rest"), "{msg}");
        // accelerations may start at any value, within one tick
        let acc = vec![[5.0; 8]; 2];
        let text = csv_text(&[TS, 0.6], &[Quantity::Acceleration], &[acc]);
        assert!(load("acc_start", &text, TS).is_ok());
    }

    #[test]
    fn an_empty_file_and_a_header_only_file_are_refused() {
        assert_csv_error(load("empty", "", TS), 1, "t_s");
        assert_csv_error(load("blank", "\n# only a comment\n\n", TS), 1, "t_s");
        let header_only = format!("\n{TIME_COLUMN},{}\n", names(Quantity::Position).join(","));
        let msg = assert_csv_error(load("header", &header_only, TS), 2, "t_s");
        assert!(msg.contains("fewer than 2"), "{msg}");
        let one = position_text(&position_rows(1));
        assert_csv_error(load("one", &one, TS), 1, "t_s");
    }

    #[test]
    fn a_too_long_line_is_refused_without_reading_it_all() {
        let mut text = position_text(&position_rows(3));
        text += "0.03,";
        text += &"0".repeat(1 << 20);
        let msg = assert_csv_error(load("long", &text, TS), 5, "t_s");
        assert!(msg.contains("longer than"), "{msg}");
        // a line of exactly the limit, with a CRLF end, is accepted up to its content
        let pad = MAX_LINE_BYTES - "0.03".len() - 8 * 2;
        let line = format!("0.03{},0,0,0,0,0,0,0,0\r\n", " ".repeat(pad));
        assert_eq!(line.len(), MAX_LINE_BYTES + 2);
        let mut text = position_text(&position_rows(3));
        text += &line;
        assert!(load("limit", &text, TS).is_ok());
    }

    #[test]
    fn a_line_that_is_not_utf8_is_refused_naming_it() {
        let f = TempCsv::new("utf8", "");
        let mut bytes = position_text(&position_rows(3)).into_bytes();
        bytes.extend_from_slice(b"0.03,\xff\xfe,0,0,0,0,0,0,0\n");
        std::fs::write(&f.0, bytes).unwrap();
        assert_csv_error(CommandTrace::load_csv(&f.0, TS), 5, "t_s");
    }

    #[test]
    fn a_file_longer_than_max_samples_is_refused_at_the_first_extra_row() {
        let mut text = String::with_capacity(24 * (MAX_SAMPLES + 10));
        text += &format!(
            "{TIME_COLUMN},{}\n",
            names(Quantity::Acceleration).join(",")
        );
        for k in 0..MAX_SAMPLES + 5 {
            text += &format!("{},0,0,0,0,0,0,0,0\n", k as f64 * 1e-3);
        }
        let msg = assert_csv_error(load("rows", &text, TS), MAX_SAMPLES + 2, "t_s");
        assert!(msg.contains(&MAX_SAMPLES.to_string()), "{msg}");
    }

    #[test]
    fn a_bad_tick_or_too_many_ticks_is_an_invalid_error() {
        let text = position_text(&position_rows(5));
        for ts in [0.0, -0.01, f64::NAN, f64::INFINITY] {
            let e = load("ts", &text, ts).unwrap_err();
            assert!(
                matches!(&e, ScenarioError::Invalid { field, .. } if field == "ts_s"),
                "{e}"
            );
        }
        // one hour at a 1 ms tick is 3.6 million ticks
        let acc = vec![[0.0; 8]; 2];
        let e = CommandTrace::from_samples(
            Path::new("x"),
            &[0.0, MAX_DURATION_S],
            CommandSamples::Accelerations(acc.clone()),
            1e-3,
        )
        .unwrap_err();
        assert!(
            matches!(&e, ScenarioError::Invalid { field, .. } if field == "ts_s"),
            "{e}"
        );
        // a tick longer than the commands
        let e = CommandTrace::from_samples(
            Path::new("x"),
            &[0.0, 0.005],
            CommandSamples::Accelerations(acc),
            TS,
        )
        .unwrap_err();
        assert!(e.to_string().contains("less than one tick"), "{e}");
    }

    #[test]
    fn from_samples_refuses_what_a_file_would_naming_the_index() {
        let origin = Path::new("run.mcap:/mca/commands");
        let field_of = |r: Result<CommandTrace, ScenarioError>| match r.unwrap_err() {
            ScenarioError::Invalid { field, fix, .. } => {
                assert!(!fix.is_empty());
                field
            }
            other => panic!("want an Invalid error, got {other}"),
        };
        let times = [0.0, 0.01, 0.02];
        let mut acc = vec![[0.0; 8]; 3];
        acc[2][5] = f64::NAN;
        let r = CommandTrace::from_samples(origin, &times, CommandSamples::Accelerations(acc), TS);
        assert_eq!(field_of(r), "roll_acc_radps2[2]");
        let r = CommandTrace::from_samples(
            origin,
            &[0.0, 0.02, 0.01],
            CommandSamples::Positions(vec![[0.0; 8]; 3]),
            TS,
        );
        assert_eq!(field_of(r), "t_s[2]");
        let r = CommandTrace::from_samples(
            origin,
            &times,
            CommandSamples::PositionsVelocities(vec![[0.0; 8]; 3], vec![[0.0; 8]; 2]),
            TS,
        );
        assert_eq!(field_of(r), "vel");
        let mut pos = vec![[0.0; 8]; 3];
        pos[0][1] = 0.5;
        let r = CommandTrace::from_samples(origin, &times, CommandSamples::Positions(pos), TS);
        assert_eq!(field_of(r), "rail_y_pos_m[0]");
        let r = CommandTrace::from_samples(
            origin,
            &[0.0],
            CommandSamples::Accelerations(vec![[0.0; 8]]),
            TS,
        );
        assert_eq!(field_of(r), "t_s");
    }

    #[test]
    fn positions_that_jump_within_a_tick_are_refused() {
        let times = [0.0, 0.01, 0.02];
        let mut pos = vec![[0.0; 8]; 3];
        pos[2][0] = 50.0;
        let r =
            CommandTrace::from_samples(Path::new("x"), &times, CommandSamples::Positions(pos), TS);
        let e = r.unwrap_err();
        assert!(
            matches!(&e, ScenarioError::Invalid { field, .. } if field == "rail_x_acc_mps2"),
            "{e}"
        );
    }

    mod hostile {
        use super::*;
        use proptest::prelude::*;

        const TOKENS: &[&str] = &[
            "t_s",
            "x_pos_m",
            "roll_pos_m",
            "yaw_acc_radps2",
            "0",
            "-0",
            "1e300",
            "NaN",
            "inf",
            "abc",
            "",
            ",",
            ",,",
            "\n",
            "\r\n",
            "#",
            " ",
            "0.01",
            "1e-320",
            "-5",
            "\u{e9}",
        ];

        proptest! {
            // a fixed seed: the same cases on every run and machine (as the QP property tests)
            #![proptest_config(ProptestConfig {
                cases: 128,
                rng_seed: proptest::test_runner::RngSeed::Fixed(0x00C0_3A4D_5EED),
                failure_persistence: None,
                ..ProptestConfig::default()
            })]
            #[test]
            fn any_token_soup_gives_a_trace_or_an_error_never_a_panic(
                picks in proptest::collection::vec(0..TOKENS.len(), 0..200),
                ts in prop_oneof![Just(0.01), Just(1e-300), Just(1e300)],
            ) {
                let mut text = position_text(&position_rows(3));
                for i in picks {
                    text += TOKENS[i];
                }
                if let Ok(t) = load("soup", &text, ts) {
                    prop_assert!(t.len() >= MIN_SAMPLES && t.len() <= MAX_SAMPLES);
                    prop_assert!(t.accel.iter().flatten().all(|x| x.is_finite()));
                }
            }
        }
    }
}
