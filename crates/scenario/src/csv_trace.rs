//! CSV telemetry: `t,f_x,f_y,f_z,w_x,w_y,w_z` in SI units, vehicle head frame.

use std::path::Path;

use crate::{ScenarioError, VehicleTrace};

const COLUMNS: [&str; 7] = ["t", "f_x", "f_y", "f_z", "w_x", "w_y", "w_z"];

pub(crate) fn read(
    path: &Path,
    ts_s: f64,
    duration_s: Option<f64>,
) -> Result<VehicleTrace, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let csv_err = |line: usize, column: &str, problem: String, fix: &str| ScenarioError::Csv {
        path: path.to_path_buf(),
        line,
        column: column.to_string(),
        problem,
        fix: fix.to_string(),
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let Some((hline, header)) = lines.next() else {
        return Err(csv_err(
            1,
            "t",
            "the file is empty".into(),
            "write a header t,f_x,f_y,f_z,w_x,w_y,w_z and one row per sample",
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [0usize; 7];
    for (slot, col) in index.iter_mut().zip(COLUMNS) {
        *slot = names.iter().position(|n| *n == col).ok_or_else(|| {
            csv_err(
                hline + 1,
                col,
                format!("is missing from the header `{header}`"),
                "the header must name t,f_x,f_y,f_z,w_x,w_y,w_z (SI, head frame)",
            )
        })?;
    }
    let mut trace = VehicleTrace {
        ts_s,
        specific_force_mps2: Vec::new(),
        angular_rate_radps: Vec::new(),
        speed_mps: Vec::new(),
    };
    let mut t_prev: Option<f64> = None;
    for (ln, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut row = [0.0; 7];
        for (c, (&i, name)) in index.iter().zip(COLUMNS).enumerate() {
            let cell = cells.get(i).copied().unwrap_or("");
            let value: f64 = cell.parse().map_err(|_| {
                csv_err(
                    ln + 1,
                    name,
                    format!("`{cell}` is not a number"),
                    "write plain decimal numbers",
                )
            })?;
            if !value.is_finite() {
                return Err(csv_err(
                    ln + 1,
                    name,
                    format!("is {value}"),
                    "remove or repair the sample: telemetry must be finite",
                ));
            }
            row[c] = value;
        }
        let t = row[0];
        let k = trace.specific_force_mps2.len();
        let expected = t_prev.map_or(t, |_| k as f64 * ts_s);
        if k == 0 && t.abs() > 1e-9 {
            return Err(csv_err(
                ln + 1,
                "t",
                format!("the first sample is at {t} s"),
                "start the trace at t = 0",
            ));
        }
        if (t - expected).abs() > 1e-6 {
            return Err(csv_err(
                ln + 1,
                "t",
                format!("sample at {t} s, expected {expected} s (uniform {ts_s} s steps)"),
                "resample the trace to the scenario's sample_rate_hz",
            ));
        }
        t_prev = Some(t);
        trace.specific_force_mps2.push([row[1], row[2], row[3]]);
        trace.angular_rate_radps.push([row[4], row[5], row[6]]);
        trace.speed_mps.push(f64::NAN);
    }
    if trace.len() < 2 {
        return Err(csv_err(
            hline + 1,
            "t",
            "has fewer than two samples".into(),
            "a trace needs at least two rows",
        ));
    }
    if let Some(d) = duration_s {
        let available = (trace.len() - 1) as f64 * ts_s;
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
