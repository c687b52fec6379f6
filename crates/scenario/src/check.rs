//! Range checks at the boundary: every number is finite and inside a documented range.

use std::path::Path;

use crate::ScenarioError;

/// A closed or half-open interval of accepted values, with its unit, for error messages.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Range {
    pub lo: f64,
    /// `lo` itself is refused (`lo < x`).
    pub lo_open: bool,
    pub hi: f64,
    pub unit: &'static str,
}

impl Range {
    /// The fix for `value` of `column` outside this range: keep it inside (`units`: how the
    /// numbers are meant, e.g. "SI units"), or repair a non-finite sample of `what`.
    pub(crate) fn fix_for(&self, column: &str, value: f64, units: &str, what: &str) -> String {
        if value.is_finite() {
            format!(
                "keep {column} in {} ({units}); repair or remove the sample",
                self.describe()
            )
        } else {
            format!("remove or repair the sample: {what} must be finite")
        }
    }

    /// `lo <= x <= hi`.
    pub const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            lo_open: false,
            hi,
            unit,
        }
    }

    /// `lo < x <= hi`.
    pub const fn above(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            lo_open: true,
            hi,
            unit,
        }
    }

    /// `-m <= x <= m`.
    pub const fn symmetric(m: f64, unit: &'static str) -> Self {
        Self::closed(-m, m, unit)
    }

    pub fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_open {
                x > self.lo
            } else {
                x >= self.lo
            })
            && x <= self.hi
    }

    /// The range as text, e.g. `0 < x <= 3600 s`.
    pub fn describe(&self) -> String {
        let op = if self.lo_open { "<" } else { "<=" };
        format!("{} {op} x <= {} {}", self.lo, self.hi, self.unit)
            .trim_end()
            .to_string()
    }

    /// What is wrong with `x` (call only when `!contains(x)`).
    pub fn problem(&self, x: f64) -> String {
        let shown = fmt_num(x);
        if x.is_finite() {
            format!("{shown} is outside the accepted range {}", self.describe())
        } else {
            format!(
                "{shown} is not a finite number (accepted: {})",
                self.describe()
            )
        }
    }
}

/// A number as a person reads it: plain for everyday magnitudes, `1e300` rather than three
/// hundred digits for the absurd ones.
pub(crate) fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// `Ok` when `value` is in `range`, else an [`ScenarioError::Invalid`] naming file, field,
/// value and range; `hint` is appended to the fix.
pub(crate) fn field(
    path: &Path,
    field: &str,
    value: f64,
    range: Range,
    hint: &str,
) -> Result<(), ScenarioError> {
    if range.contains(value) {
        return Ok(());
    }
    let fix = if hint.is_empty() {
        format!("use a value in {}", range.describe())
    } else {
        format!("use a value in {}; {hint}", range.describe())
    };
    Err(ScenarioError::invalid(
        path,
        field,
        range.problem(value),
        fix,
    ))
}
