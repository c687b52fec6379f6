//! `study tune`: a reproducible sweep of the causal MPC's constraints, strategy, braking law and
//! reference prediction, scored against the classical washout (the worst ratio of f̂x / f̂y
//! RMSE over the drives). The grid is numbered once, so a sweep splits into shards that run
//! anywhere (`--shard I/N`: configurations `k ≥ 1` with `(k − 1) mod N = I − 1`, an array
//! job's task each) and merge into the same table as one run: every configuration's figures are its own,
//! the scores need only the classical washout's (configuration 0, in every shard).

use cueing::{Constraints, CueingConfig, Mca, Preview, RunResult, Strategy};
use mechanism::Mechanism;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::fidelity_study::StudyDrive;
use crate::suite::Shard;
use crate::EvalError;

/// The format name of a shard's file.
pub const FORMAT: &str = "cuetwin-tune-shard/1";

/// The grid: constraints and strategy (per-axis normal would leave the workspace, so only
/// with the legs), braking-law horizon T (s) and c_v (c_a = c_v / 2; in `legs` mode the leg
/// braking rows use them too), and the preview.
const MODES: [(Constraints, Strategy); 3] = [
    (Constraints::Boxes, Strategy::Braking),
    (Constraints::Legs, Strategy::Braking),
    (Constraints::Legs, Strategy::Normal),
];
const T_S: [f64; 3] = [0.6, 0.8, 1.2];
const C_V: [f64; 2] = [2.0, 4.0];
const PREVIEWS: [Preview; 5] = [
    Preview::Constant,
    Preview::Decay { tau_s: 1.0 },
    Preview::Decay { tau_s: 2.5 },
    Preview::Stop { tau_s: 2.5 },
    Preview::Manoeuvre {
        tau_s: 2.5,
        confidence_tau_s: None,
    },
];

/// Every configuration of the sweep over `base`, numbered: 0 is the classical washout.
pub fn grid(base: &CueingConfig) -> Vec<CueingConfig> {
    let mut configs = vec![CueingConfig {
        mca: Mca::Classical,
        ..base.clone()
    }];
    for (constraints, strategy) in MODES {
        for t_s in T_S {
            for c_v in C_V {
                for preview in PREVIEWS {
                    let mut c = base.clone();
                    c.mca = Mca::Mpc;
                    c.constraints = constraints;
                    c.strategy = strategy;
                    c.braking.t_s = t_s;
                    c.braking.c_v = c_v;
                    c.braking.c_a = c_v / 2.0;
                    c.preview = preview;
                    configs.push(c);
                }
            }
        }
    }
    configs
}

/// One configuration's figures over the drives.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ConfigResult {
    /// Its number in [`grid`].
    pub index: usize,
    pub constraints: String,
    pub strategy: String,
    pub t_s: f64,
    pub c_v: f64,
    pub c_a: f64,
    pub preview: String,
    /// Per drive: [f̂x, f̂y] RMSE, m/s².
    pub rmse: Vec<(String, [f64; 2])>,
    pub unreachable_ticks: usize,
    pub infeasible_qps: usize,
}

/// What one shard ran: its configurations' figures, and what it must merge with.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ShardFile {
    pub format: String,
    /// `[I, N]`.
    pub shard: [usize; 2],
    pub configurations: usize,
    pub drives: Vec<String>,
    /// The classical washout's figures (configuration 0), in every shard.
    pub classical: ConfigResult,
    pub results: Vec<ConfigResult>,
}

/// A scored configuration, as the table shows it.
#[derive(Debug, Clone, Serialize)]
pub struct TuneRow {
    #[serde(flatten)]
    pub config: ConfigResult,
    /// The largest RMSE / classical RMSE over the drives' f̂x and f̂y (the score; lower is
    /// better).
    pub worst_ratio_to_classical: f64,
    pub is_default: bool,
}

fn describe(
    index: usize,
    c: &CueingConfig,
    runs: &[RunResult],
    mech: &Mechanism,
    drives: &[StudyDrive],
) -> ConfigResult {
    let summaries: Vec<_> = runs.iter().map(RunResult::summary).collect();
    ConfigResult {
        index,
        constraints: c.constraints.name().into(),
        strategy: c.strategy.name().into(),
        t_s: c.braking.t_s,
        c_v: c.braking.c_v,
        c_a: c.braking.c_a,
        preview: c.preview.to_string(),
        rmse: drives
            .iter()
            .zip(&summaries)
            .map(|(d, s)| (d.name.clone(), [s.fidelity[0].rmse, s.fidelity[1].rmse]))
            .collect(),
        unreachable_ticks: runs
            .iter()
            .map(|r| crate::reach::check_reach(mech, r).unreachable_ticks)
            .sum(),
        infeasible_qps: summaries.iter().map(|s| s.qp.infeasible).sum(),
    }
}

/// Runs the shard's configurations (and the classical washout) on every drive, ideal plant,
/// on the caller's threads (`done` after each run).
pub fn run_shard(
    drives: &[StudyDrive],
    mech: &Mechanism,
    base: &CueingConfig,
    shard: Shard,
    done: &(dyn Fn() + Sync),
) -> Result<ShardFile, EvalError> {
    let configs = grid(base);
    let mine: Vec<usize> = shard.select((1..configs.len()).collect());
    let wanted: Vec<usize> = std::iter::once(0).chain(mine.iter().copied()).collect();
    let jobs: Vec<(usize, usize)> = wanted
        .iter()
        .flat_map(|&c| (0..drives.len()).map(move |d| (c, d)))
        .collect();
    let runs = jobs
        .par_iter()
        .map(|&(c, d)| {
            let mut plant =
                cueing::plant::IdealPlant::new(configs[c].plant_lag_s, drives[d].trace.ts_s)?;
            let r = cueing::run_on(
                &drives[d].trace,
                &configs[c],
                &mut plant,
                mech,
                0,
                &mut |_, _| {},
            )?
            .0;
            done();
            Ok(r)
        })
        .collect::<Result<Vec<_>, EvalError>>()?;
    let n = drives.len();
    let mut results: Vec<ConfigResult> = wanted
        .iter()
        .enumerate()
        .map(|(j, &c)| describe(c, &configs[c], &runs[j * n..(j + 1) * n], mech, drives))
        .collect();
    let classical = results.remove(0);
    Ok(ShardFile {
        format: FORMAT.into(),
        shard: [shard.index, shard.count],
        configurations: configs.len(),
        drives: drives.iter().map(|d| d.name.clone()).collect(),
        classical,
        results,
    })
}

/// An RMSE over the classical washout's: a diverged run (NaN) ranks last, never first; an
/// axis neither moves (both 0, a drive cut short before its first cue) does not count.
fn ratio(mine: f64, classical: f64) -> f64 {
    match (mine, classical) {
        (m, _) if m.is_nan() => f64::INFINITY,
        (m, k) if k == 0.0 => {
            if m == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        }
        (m, k) => m / k,
    }
}

fn merge_error(problem: String, fix: &str) -> EvalError {
    EvalError::Merge {
        path: "tune shards".into(),
        problem,
        fix: fix.into(),
    }
}

/// The scored table of a whole sweep from its shards (any order): every configuration exactly
/// once, over the same drives and grid, scored against the same classical figures, sorted by
/// score (ties by configuration number, so the table is the same however it was split).
pub fn merge(shards: &[ShardFile], base: &CueingConfig) -> Result<Vec<TuneRow>, EvalError> {
    let first = shards
        .first()
        .ok_or_else(|| merge_error("no shard given".into(), "pass every shard's file"))?;
    let configs = grid(base);
    let mut seen = vec![false; configs.len()];
    let mut rows = Vec::new();
    for s in shards {
        if s.format != FORMAT {
            return Err(merge_error(
                format!("format `{}`, not {FORMAT}", s.format),
                "merge the files `study tune --shard I/N --out FILE` wrote",
            ));
        }
        if s.configurations != configs.len()
            || s.drives != first.drives
            || s.classical != first.classical
        {
            return Err(merge_error(
                format!("shard {}/{} ran another sweep ({} configurations over {:?}) than shard {}/{} ({} over {:?})", s.shard[0], s.shard[1], s.configurations, s.drives, first.shard[0], first.shard[1], first.configurations, first.drives),
                "run every shard from the same build, drives and --duration",
            ));
        }
        for r in &s.results {
            if r.index == 0
                || r.index >= configs.len()
                || std::mem::replace(&mut seen[r.index], true)
            {
                return Err(merge_error(
                    format!(
                        "configuration {} appears twice or is not in the grid",
                        r.index
                    ),
                    "merge each shard's file once",
                ));
            }
            let worst = r
                .rmse
                .iter()
                .zip(&first.classical.rmse)
                .flat_map(|((_, m), (_, k))| [ratio(m[0], k[0]), ratio(m[1], k[1])])
                .fold(0.0, f64::max);
            let c = &configs[r.index];
            let d = CueingConfig::default();
            rows.push(TuneRow {
                config: r.clone(),
                worst_ratio_to_classical: worst,
                is_default: c.braking == d.braking
                    && c.preview == d.preview
                    && c.constraints == d.constraints
                    && c.strategy == d.strategy,
            });
        }
    }
    if let Some(missing) = (1..configs.len()).find(|&k| !seen[k]) {
        return Err(merge_error(
            format!(
                "configuration {missing} of {} is in no shard",
                configs.len() - 1
            ),
            &format!("merge all {} shards' files", first.shard[1]),
        ));
    }
    rows.sort_by(|a, b| {
        a.worst_ratio_to_classical
            .total_cmp(&b.worst_ratio_to_classical)
            .then(a.config.index.cmp(&b.config.index))
    });
    Ok(rows)
}
