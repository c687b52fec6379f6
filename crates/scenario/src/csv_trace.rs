//! CSV telemetry: `t,f_x,f_y,f_z,w_x,w_y,w_z` in SI units, vehicle head frame, and optionally
//! `v`, the forward speed (m/s; what places the car on a `[road]` and a `stop` preview reads).
//!
//! The file is read line by line: rows are counted as they come and a file longer than
//! [`MAX_SAMPLES`] rows (or with a line longer than [`MAX_LINE_BYTES`](crate::MAX_LINE_BYTES)) is refused before it is
//! all in memory. Every value is finite and inside its documented range; the time column starts
//! at 0 and steps uniformly at the scenario's sample period (so it is strictly increasing).

use std::path::Path;

use crate::check::Range;
use crate::csv_lines::{csv_error, CsvLines};
use crate::{
    ScenarioError, VehicleTrace, MAX_ANGULAR_RATE_RADPS, MAX_DURATION_S, MAX_SAMPLES,
    MAX_SPECIFIC_FORCE_MPS2, MAX_SPEED_MPS, MIN_SAMPLES,
};

const COLUMNS: [&str; 7] = ["t", "f_x", "f_y", "f_z", "w_x", "w_y", "w_z"];
/// The optional speed column.
const SPEED: &str = "v";

/// Tolerance on the time column against `k · ts`, s.
const TIME_TOLERANCE_S: f64 = 1e-6;

fn range_of(column: usize) -> Range {
    match column {
        0 => Range::closed(0.0, MAX_DURATION_S, "s"),
        1..=3 => Range::symmetric(MAX_SPECIFIC_FORCE_MPS2, "m/s²"),
        _ => Range::symmetric(MAX_ANGULAR_RATE_RADPS, "rad/s"),
    }
}

pub(crate) fn read(
    path: &Path,
    ts_s: f64,
    duration_s: Option<f64>,
) -> Result<VehicleTrace, ScenarioError> {
    let csv_err = |line: usize, column: &str, problem: String, fix: &str| {
        csv_error(path, line, column, problem, fix)
    };
    let mut lines = CsvLines::open(path, "t", "one sample per line: t,f_x,f_y,f_z,w_x,w_y,w_z")?;
    let mut buf = String::new();
    let mut next_line = |buf: &mut String| lines.next_into(buf);

    let Some(hline) = next_line(&mut buf)? else {
        return Err(csv_err(
            1,
            "t",
            "the file is empty".into(),
            "write a header t,f_x,f_y,f_z,w_x,w_y,w_z and one row per sample",
        ));
    };
    let header = buf.clone();
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [0usize; 7];
    for (slot, col) in index.iter_mut().zip(COLUMNS) {
        *slot = names.iter().position(|n| *n == col).ok_or_else(|| {
            csv_err(
                hline,
                col,
                format!("is missing from the header `{header}`"),
                "the header must name t,f_x,f_y,f_z,w_x,w_y,w_z (SI, head frame)",
            )
        })?;
    }
    let speed_at = names.iter().position(|n| *n == SPEED);
    let mut trace = VehicleTrace {
        ts_s,
        specific_force_mps2: Vec::new(),
        angular_rate_radps: Vec::new(),
        speed_mps: Vec::new(),
        route: None,
    };
    while let Some(ln) = next_line(&mut buf)? {
        let k = trace.specific_force_mps2.len();
        if k >= MAX_SAMPLES {
            return Err(csv_err(
                ln,
                "t",
                format!("the trace has more than {MAX_SAMPLES} rows"),
                "split or resample the trace: at most one hour at 100 Hz",
            ));
        }
        let cells: Vec<&str> = buf.split(',').map(str::trim).collect();
        let mut row = [0.0; 7];
        // cell `i` of this row, a number in `range` (`units`: how it is meant)
        let value = |i: usize, name: &str, range: Range, units: &str| {
            let cell = cells.get(i).copied().unwrap_or("");
            let value: f64 = cell.parse().map_err(|_| {
                csv_err(
                    ln,
                    name,
                    format!("`{cell}` is not a number"),
                    "write plain decimal numbers",
                )
            })?;
            if !range.contains(value) {
                let fix = range.fix_for(name, value, units, "telemetry");
                return Err(csv_err(ln, name, range.problem(value), &fix));
            }
            Ok(value)
        };
        for (c, (&i, name)) in index.iter().zip(COLUMNS).enumerate() {
            row[c] = value(i, name, range_of(c), "SI units, head frame")?;
        }
        let t = row[0];
        let expected = k as f64 * ts_s;
        if k == 0 && t.abs() > 1e-9 {
            return Err(csv_err(
                ln,
                "t",
                format!("the first sample is at {t} s"),
                "start the trace at t = 0",
            ));
        }
        if (t - expected).abs() > TIME_TOLERANCE_S {
            return Err(csv_err(
                ln,
                "t",
                format!(
                    "sample at {t} s, expected {expected} s (uniform {ts_s} s steps, strictly increasing)"
                ),
                "resample the trace to the scenario's sample_rate_hz",
            ));
        }
        trace.specific_force_mps2.push([row[1], row[2], row[3]]);
        trace.angular_rate_radps.push([row[4], row[5], row[6]]);
        let speed = match speed_at {
            None => f64::NAN,
            Some(i) => value(
                i,
                SPEED,
                Range::closed(0.0, MAX_SPEED_MPS, "m/s"),
                "forward speed, m/s",
            )?,
        };
        trace.speed_mps.push(speed);
    }
    if trace.len() < MIN_SAMPLES {
        return Err(csv_err(
            hline,
            "t",
            format!("has fewer than {MIN_SAMPLES} samples"),
            "a trace needs at least two rows",
        ));
    }
    if let Some(d) = duration_s {
        let available = trace.duration_s();
        if d > available + 1e-9 {
            return Err(ScenarioError::invalid(
                path,
                "duration_s",
                format!("{d} s is longer than the CSV trace ({available} s)"),
                "shorten duration_s or extend the trace",
            ));
        }
        trace = trace.window(d);
    }
    Ok(trace)
}
