//! Structured fuzzing of every input boundary, through the real parsers and validators.
//!
//! Each [`Target`] starts from a well-formed input (the bundled scenarios, the bundled URDF, a
//! CSV trace made from a bundled scenario, a `[check]` table with variants, CLI strings, a real
//! recording) and feeds [`mutate`]d copies to the code that reads it. An input passes when it is
//! refused with an error that says something, or accepted with every number it produces finite;
//! a panic or a non-finite output is a finding. An abort cannot be caught in-process: it ends
//! the command, which is the finding; `cuetwin fuzz` times every input with a watchdog and
//! reports one that runs past a limit as a hang. Input k of a seed is the same on every
//! machine (one [`mutate::SplitMix64`] stream per input), so a finding is reproduced by
//! `cuetwin fuzz TARGET --seed S --start K --count 1`.

pub mod mutate;
mod targets;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use serde::Serialize;

pub use targets::Harness;

/// What is fuzzed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    /// Scenario TOML: `Scenario::from_toml_str`, the cueing config it carries, the trace.
    Scenario,
    /// A CSV vehicle trace named by a scenario.
    CsvTrace,
    /// The URDF: the mechanism's parser and validation, its kinematics, the twin's world.
    Urdf,
    /// `[check]` criteria and `[[variant]]` sweeps: suite discovery, criteria, variant configs.
    Check,
    /// CLI strings: `--fault`, `--shard`, `--camera`, `--size`.
    Cli,
    /// MCAP recordings: the verifying reader.
    Mcap,
    /// An external MCA's command CSV: the reader and the resampling to the tick.
    Commands,
    /// Live-loop datagrams: the packet decoder (binary and JSON), as `serve` receives them.
    Packet,
}

impl Target {
    pub const ALL: [Target; 8] = [
        Target::Scenario,
        Target::CsvTrace,
        Target::Urdf,
        Target::Check,
        Target::Cli,
        Target::Mcap,
        Target::Commands,
        Target::Packet,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Target::Scenario => "scenario",
            Target::CsvTrace => "csv_trace",
            Target::Urdf => "urdf",
            Target::Check => "check",
            Target::Cli => "cli",
            Target::Mcap => "mcap",
            Target::Commands => "commands",
            Target::Packet => "packet",
        }
    }

    pub fn from_name(s: &str) -> Option<Target> {
        Target::ALL.into_iter().find(|t| t.name() == s)
    }
}

/// What one input did.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Read, and every number it produced is finite.
    Accepted,
    /// Refused with this error.
    Refused(String),
    /// Accepted, but this output is not finite (a finding).
    NonFinite(String),
    /// Refused with an empty message (a finding: an error must say what is wrong).
    Mute,
    /// Panicked (a finding), with the panic's message.
    Panic(String),
}

/// The counts of one target's run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FuzzReport {
    pub target: String,
    pub seed: u64,
    pub inputs: u64,
    pub accepted: u64,
    pub refused: u64,
    pub panics: u64,
    pub non_finite: u64,
    pub mute_errors: u64,
    /// Wall clock of the slowest input, s (information: a hang would stall the run instead).
    pub slowest_input_s: f64,
    pub wall_s: f64,
    /// The first findings: (input index, what happened).
    pub findings: Vec<(u64, String)>,
}

impl FuzzReport {
    /// Panics, non-finite outputs and mute errors.
    pub fn findings_count(&self) -> u64 {
        self.panics + self.non_finite + self.mute_errors
    }

    fn add(&mut self, k: u64, v: Verdict, s: f64) {
        self.inputs += 1;
        self.slowest_input_s = self.slowest_input_s.max(s);
        let finding = match v {
            Verdict::Accepted => {
                self.accepted += 1;
                None
            }
            Verdict::Refused(_) => {
                self.refused += 1;
                None
            }
            Verdict::NonFinite(w) => {
                self.non_finite += 1;
                Some(format!("non-finite output: {w}"))
            }
            Verdict::Mute => {
                self.mute_errors += 1;
                Some("refused with an empty message".into())
            }
            Verdict::Panic(m) => {
                self.panics += 1;
                Some(format!("panic: {m}"))
            }
        };
        if let Some(f) = finding {
            if self.findings.len() < 20 {
                self.findings.push((k, f));
            }
        }
    }

    fn merge(&mut self, o: FuzzReport) {
        self.inputs += o.inputs;
        self.accepted += o.accepted;
        self.refused += o.refused;
        self.panics += o.panics;
        self.non_finite += o.non_finite;
        self.mute_errors += o.mute_errors;
        self.slowest_input_s = self.slowest_input_s.max(o.slowest_input_s);
        self.findings.extend(o.findings);
        self.findings.sort_by_key(|f| f.0);
        self.findings.truncate(20);
    }
}

/// Inputs `range` of `target` under `seed`, on the calling thread. Panics inside the code under
/// test are caught and counted (the caller may silence the default panic hook meanwhile).
pub fn run_range(
    harness: &Harness,
    target: Target,
    seed: u64,
    range: std::ops::Range<u64>,
) -> FuzzReport {
    run_range_watched(harness, target, seed, range, &|_, _| {})
}

/// [`run_range`], telling `watch(k, true)` before input k and `watch(k, false)` after it, so a
/// caller can time each input (a watchdog that reports a hang).
pub fn run_range_watched(
    harness: &Harness,
    target: Target,
    seed: u64,
    range: std::ops::Range<u64>,
    watch: &(dyn Fn(u64, bool) + Sync),
) -> FuzzReport {
    let mut r = FuzzReport {
        target: target.name().into(),
        seed,
        ..FuzzReport::default()
    };
    for k in range {
        let mut rng =
            mutate::SplitMix64(seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ target as u64);
        let start = Instant::now();
        watch(k, true);
        let v = match catch_unwind(AssertUnwindSafe(|| harness.one(target, &mut rng, k))) {
            Ok(Ok(v)) => v,
            Ok(Err(e)) if e.trim().is_empty() => Verdict::Mute,
            Ok(Err(e)) => Verdict::Refused(e),
            Err(p) => Verdict::Panic(
                p.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "(no message)".into()),
            ),
        };
        watch(k, false);
        r.add(k, v, start.elapsed().as_secs_f64());
    }
    r
}

/// Joins the reports of ranges of one target.
pub fn merge(parts: Vec<FuzzReport>) -> FuzzReport {
    let mut it = parts.into_iter();
    let mut total = it.next().unwrap_or_default();
    for p in it {
        total.merge(p);
    }
    total
}
