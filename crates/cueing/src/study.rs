//! The paper's studies as data: which runs make up a study, and the row each run contributes.
//! Running them (in parallel, with progress) is the caller's business.

use serde::{Deserialize, Serialize};

use crate::config::{CueingConfig, Dof, HorizonSegment, Mca, Strategy};
use crate::sim::{QpCounts, RunSummary};

/// The three 50-second scenarios of the paper, by bundled file stem.
pub const PAPER_SCENARIOS: [&str; 3] = ["urban", "highway", "slalom"];

/// One run of a study.
#[derive(Debug, Clone)]
pub struct StudyCase {
    pub scenario: String,
    /// "classical" or the strategy name.
    pub label: String,
    pub config: CueingConfig,
}

/// Table III: every strategy plus the classical washout, on every paper scenario, for each plant.
pub fn feasibility_cases(base: &CueingConfig, plant_lags_s: &[f64]) -> Vec<StudyCase> {
    let mut cases = Vec::new();
    for &lag in plant_lags_s {
        for scen in PAPER_SCENARIOS {
            for strategy in Strategy::ALL {
                let config = CueingConfig {
                    mca: Mca::Mpc,
                    strategy,
                    plant_lag_s: lag,
                    ..base.clone()
                };
                cases.push(StudyCase {
                    scenario: scen.into(),
                    label: strategy.name().into(),
                    config,
                });
            }
            cases.push(StudyCase {
                scenario: scen.into(),
                label: "classical".into(),
                config: CueingConfig {
                    mca: Mca::Classical,
                    plant_lag_s: lag,
                    ..base.clone()
                },
            });
        }
    }
    cases
}

/// The move times of a configuration, mapped onto another horizon's nearest steps, so a move
/// pattern keeps its meaning in seconds when the coarse step changes.
pub fn moves_on_horizon(cfg: &CueingConfig, horizon: &[HorizonSegment]) -> Vec<usize> {
    let start_times = |h: &[HorizonSegment]| {
        let mut t = 0.0;
        let mut out = Vec::new();
        for s in h {
            for _ in 0..s.count {
                out.push(t);
                t += s.step_s;
            }
        }
        out
    };
    let from = start_times(&cfg.horizon);
    let to = start_times(horizon);
    let mut moves: Vec<usize> = cfg
        .moves
        .iter()
        .map(|&m| {
            let t = from[m];
            (0..to.len())
                .min_by(|&a, &b| (to[a] - t).abs().total_cmp(&(to[b] - t).abs()))
                .unwrap_or(0)
        })
        .collect();
    moves.dedup();
    moves
}

/// Table II: coarse steps of 0.05, 0.1, 0.15 and 0.2 s after ten 0.01 s steps, ≈ 7.1 s in all.
pub fn horizon_cases(base: &CueingConfig) -> Vec<(f64, CueingConfig)> {
    [(0.05, 140), (0.1, 70), (0.15, 47), (0.2, 35)]
        .into_iter()
        .map(|(ts2, count)| {
            let horizon = vec![
                HorizonSegment {
                    step_s: 0.01,
                    count: 10,
                },
                HorizonSegment { step_s: ts2, count },
            ];
            let moves = moves_on_horizon(base, &horizon);
            (
                ts2,
                CueingConfig {
                    horizon,
                    moves,
                    ..base.clone()
                },
            )
        })
        .collect()
}

/// Candidate move-blocking patterns for the sweep that chose the default.
pub fn move_patterns() -> Vec<(&'static str, Vec<usize>)> {
    vec![
        ("2 moves", vec![0, 10]),
        ("3 moves (default)", vec![0, 10, 30]),
        ("5 moves", vec![0, 2, 10, 20, 40]),
        ("7 moves", vec![0, 1, 3, 10, 20, 40, 60]),
        ("9 moves", vec![0, 1, 2, 5, 10, 20, 30, 45, 60]),
        ("10 moves", vec![0, 1, 2, 4, 10, 14, 20, 28, 40, 55]),
        (
            "15 moves",
            vec![0, 1, 2, 3, 4, 6, 8, 10, 12, 14, 17, 20, 28, 40, 55],
        ),
        (
            "20 moves",
            vec![
                0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12, 14, 17, 20, 25, 30, 40, 50, 60,
            ],
        ),
    ]
}

/// One row of a study table (also the JSON record).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StudyRow {
    pub strategy: String,
    pub scenario: String,
    /// "ideal" or "twin".
    pub plant: String,
    pub plant_lag_s: f64,
    /// The run's QP outcome counts, flattened into the row (`infeasible` is Table III's count:
    /// four channel QPs per tick).
    #[serde(flatten)]
    pub qp: QpCounts,
    /// Ticks at which the platform was outside a Table I limit.
    pub limit_violation_ticks: usize,
    pub rmse_fx: f64,
    pub rmse_fy: f64,
    pub rmse_fz: f64,
    pub corr_fx: Option<f64>,
    pub corr_fy: Option<f64>,
    pub max_abs_x_m: f64,
    pub max_abs_y_m: f64,
    pub max_abs_rail_x_m: f64,
    pub max_abs_rail_y_m: f64,
    /// Peak |position| / limit per DOF, in `Dof::ALL` order.
    pub peak_position_use: Vec<f64>,
    pub solve_median_ms: f64,
    pub solve_p99_ms: f64,
    pub solve_max_ms: f64,
}

impl StudyRow {
    pub fn from_summary(strategy: &str, scenario: &str, s: &RunSummary) -> Self {
        let fid = |a: crate::CueAxis| s.fidelity.iter().find(|f| f.axis == a).expect("all axes");
        let pos = |d: Dof| s.workspace[d.index()].max_abs_position;
        Self {
            strategy: strategy.into(),
            scenario: scenario.into(),
            plant: s.plant.clone(),
            plant_lag_s: s.plant_lag_s,
            qp: s.qp.clone(),
            limit_violation_ticks: s.limit_violation_ticks,
            rmse_fx: fid(crate::CueAxis::Fx).rmse,
            rmse_fy: fid(crate::CueAxis::Fy).rmse,
            rmse_fz: fid(crate::CueAxis::Fz).rmse,
            corr_fx: fid(crate::CueAxis::Fx).correlation,
            corr_fy: fid(crate::CueAxis::Fy).correlation,
            max_abs_x_m: pos(Dof::X),
            max_abs_y_m: pos(Dof::Y),
            max_abs_rail_x_m: pos(Dof::RailX),
            max_abs_rail_y_m: pos(Dof::RailY),
            peak_position_use: s.workspace.iter().map(|w| w.position_fraction).collect(),
            solve_median_ms: s.tick_solve_time_ms.median,
            solve_p99_ms: s.tick_solve_time_ms.p99,
            solve_max_ms: s.tick_solve_time_ms.max,
        }
    }
}

fn opt(c: Option<f64>) -> String {
    c.map_or("-".into(), |c| format!("{c:.3}"))
}

/// Markdown for the feasibility study: one table per plant, Table III's counts first.
pub fn feasibility_markdown(rows: &[StudyRow]) -> String {
    let mut lags: Vec<f64> = rows.iter().map(|r| r.plant_lag_s).collect();
    lags.sort_by(f64::total_cmp);
    lags.dedup();
    let mut out = String::new();
    for lag in lags {
        let plant = if rows.iter().any(|r| r.plant == "twin") {
            "twin (URDF mechanism in Rapier)".to_string()
        } else if lag == 0.0 {
            "exact plant".to_string()
        } else {
            format!("plant with a {lag} s actuator lag")
        };
        out += &format!("\n### Infeasible QPs, {plant} (Table III)\n\n| strategy |");
        for s in crate::study::PAPER_SCENARIOS {
            out += &format!(" {s} |");
        }
        out += "\n|---|---|---|---|\n";
        let mut labels: Vec<&str> = Vec::new();
        for r in rows.iter().filter(|r| r.plant_lag_s == lag) {
            if !labels.contains(&r.strategy.as_str()) {
                labels.push(&r.strategy);
            }
        }
        for label in &labels {
            out += &format!("| {label} |");
            for s in PAPER_SCENARIOS {
                let cell = rows
                    .iter()
                    .find(|r| r.plant_lag_s == lag && r.strategy == *label && r.scenario == s)
                    .map_or("-".into(), |r| {
                        if r.strategy == "classical" {
                            "n/a".into()
                        } else {
                            r.qp.infeasible.to_string()
                        }
                    });
                out += &format!(" {cell} |");
            }
            out += "\n";
        }
        out += &format!(
            "\n### Cueing quality, {plant}\n\n| strategy | scenario | infeasible | fallbacks (plan/brake) | limit-violation ticks | RMSE f̂x | RMSE f̂y | corr f̂x | corr f̂y | max x [m] | max y [m] | max rail x [m] | max rail y [m] | peak use (x, y, z, roll, pitch, yaw, rail x, rail y) | solve median / p99 / max [ms] |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
        );
        for r in rows.iter().filter(|r| r.plant_lag_s == lag) {
            let u = &r.peak_position_use;
            let order = [
                Dof::X,
                Dof::Y,
                Dof::Z,
                Dof::Roll,
                Dof::Pitch,
                Dof::Yaw,
                Dof::RailX,
                Dof::RailY,
            ];
            let uses: Vec<String> = order
                .iter()
                .map(|d| format!("{:.2}", u[d.index()]))
                .collect();
            out += &format!(
                "| {} | {} | {} | {}/{} | {} | {:.3} | {:.3} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.2} / {:.2} / {:.2} |\n",
                r.strategy,
                r.scenario,
                r.qp.infeasible,
                r.qp.fallback_shifted_plan,
                r.qp.fallback_braking,
                r.limit_violation_ticks,
                r.rmse_fx,
                r.rmse_fy,
                opt(r.corr_fx),
                opt(r.corr_fy),
                r.max_abs_x_m,
                r.max_abs_y_m,
                r.max_abs_rail_x_m,
                r.max_abs_rail_y_m,
                uses.join(", "),
                r.solve_median_ms,
                r.solve_p99_ms,
                r.solve_max_ms
            );
        }
    }
    out
}

/// A row of the horizon (Table II) or move-blocking sweep.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct HorizonRow {
    pub label: String,
    pub prediction_steps: usize,
    pub prediction_time_s: f64,
    pub moves: usize,
    /// Variables and rows of the largest channel QP.
    pub max_variables: usize,
    pub max_rows: usize,
    pub rmse_fx: f64,
    pub rmse_fy: f64,
    pub corr_fx: Option<f64>,
    pub corr_fy: Option<f64>,
    pub infeasible: usize,
    pub solve_median_ms: f64,
    pub solve_p99_ms: f64,
    pub solve_max_ms: f64,
}

impl HorizonRow {
    pub fn from_summary(label: &str, cfg: &CueingConfig, s: &RunSummary) -> Self {
        let fid = |a: crate::CueAxis| s.fidelity[a.index()].clone();
        Self {
            label: label.into(),
            prediction_steps: cfg.prediction_steps(),
            prediction_time_s: cfg.step_lengths_s().iter().sum(),
            moves: cfg.moves.len(),
            max_variables: s.qp_sizes.iter().map(|q| q.variables).max().unwrap_or(0),
            max_rows: s.qp_sizes.iter().map(|q| q.rows).max().unwrap_or(0),
            rmse_fx: fid(crate::CueAxis::Fx).rmse,
            rmse_fy: fid(crate::CueAxis::Fy).rmse,
            corr_fx: fid(crate::CueAxis::Fx).correlation,
            corr_fy: fid(crate::CueAxis::Fy).correlation,
            infeasible: s.qp.infeasible,
            solve_median_ms: s.tick_solve_time_ms.median,
            solve_p99_ms: s.tick_solve_time_ms.p99,
            solve_max_ms: s.tick_solve_time_ms.max,
        }
    }
}

pub fn horizon_markdown(title: &str, rows: &[HorizonRow]) -> String {
    let mut out = format!(
        "\n### {title}\n\n| case | Np | prediction [s] | moves | largest QP (vars × rows) | RMSE f̂x | RMSE f̂y | corr f̂x | corr f̂y | infeasible | tick solve median / p99 / max [ms] |\n|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        out += &format!(
            "| {} | {} | {:.2} | {} | {} × {} | {:.3} | {:.3} | {} | {} | {} | {:.2} / {:.2} / {:.2} |\n",
            r.label,
            r.prediction_steps,
            r.prediction_time_s,
            r.moves,
            r.max_variables,
            r.max_rows,
            r.rmse_fx,
            r.rmse_fy,
            opt(r.corr_fx),
            opt(r.corr_fy),
            r.infeasible,
            r.solve_median_ms,
            r.solve_p99_ms,
            r.solve_max_ms
        );
    }
    out
}
