//! `cuetwin study margin`: how far the leg lengths of the MPC's plans stray from their
//! linearisation about the previous plan shifted by one tick — the margin a real-time-iteration
//! MPC with linearised leg constraints must keep for linearisation error.

use anyhow::Result;
use cueing::mpc::ChannelMpc;
use cueing::CueingConfig;
use serde::Serialize;

use crate::cli_optimum::pose6;

#[derive(clap::Args)]
pub struct MarginArgs {
    #[command(flatten)]
    opts: crate::cli_study::StudyOptions,
    /// The MPC whose plans are measured: `boxes` (per-channel) or `legs` (the coupled MPC,
    /// whose leg rows are this linearisation: the margin it keeps must cover the error).
    #[arg(long, default_value = "boxes")]
    constraints: String,
}

#[derive(Serialize)]
struct Row {
    scenario: String,
    /// Ticks whose plans were compared (both this tick's and the previous one solved).
    ticks: usize,
    /// Largest |ℓ_lin − ℓ| over ticks, prediction steps and legs, m.
    max_error_m: f64,
    /// The 99th percentile over ticks of each tick's largest error, m.
    p99_error_m: f64,
    /// The same within the first second of the horizon, m.
    max_error_first_s_m: f64,
}

/// A plan: absolute times (s) and the hexapod pose `[x, y, z, roll, pitch, yaw]` at each.
type Plan = Vec<(f64, [f64; 6])>;

fn plan_of(t_s: f64, mpcs: &[ChannelMpc]) -> Option<Plan> {
    let steps = mpcs.first()?.step_end_s.clone();
    let mut plan: Plan = steps.iter().map(|e| (t_s + e, [0.0; 6])).collect();
    for m in mpcs {
        if !m.last_solution.objective.is_finite() {
            return None; // not solved: the applied command was a fallback, not this plan
        }
        let pos = m.predicted_positions();
        for (j, d) in m.channel.dofs.iter().enumerate() {
            let Some(i) = d.hexapod_index() else {
                continue;
            };
            for (s, p) in plan.iter_mut().zip(&pos) {
                s.1[i] = p[j];
            }
        }
    }
    Some(plan)
}

/// The plan's pose at time `t` (linear between its points, held past its ends).
fn at(plan: &Plan, t: f64) -> [f64; 6] {
    let k = plan.partition_point(|(s, _)| *s <= t);
    if k == 0 {
        return plan[0].1;
    }
    if k == plan.len() {
        return plan[k - 1].1;
    }
    let ((t0, a), (t1, b)) = (plan[k - 1], plan[k]);
    let w = (t - t0) / (t1 - t0);
    std::array::from_fn(|i| a[i] + w * (b[i] - a[i]))
}

pub fn run(args: MarginArgs) -> Result<()> {
    let opts = &args.opts;
    let mech = crate::cli_mechanism::load(opts.urdf.as_deref())?;
    let mut rows = Vec::new();
    for scen in opts.paper_scenarios()? {
        let trace = opts.trace(&scen)?;
        let mut cfg = CueingConfig::from_table(&scen.cueing)?;
        cfg.constraints = cueing::Constraints::from_name(&args.constraints).ok_or_else(|| {
            anyhow::anyhow!("--constraints `{}`: use boxes or legs", args.constraints)
        })?;
        let mut prev: Option<Plan> = None;
        let mut per_tick: Vec<f64> = Vec::new();
        let (mut worst, mut worst_first) = (0.0_f64, 0.0_f64);
        let mut plant = cueing::plant::IdealPlant::new(0.0, trace.ts_s)?;
        cueing::run_observed(
            &trace,
            &cfg,
            &mut plant,
            &mech,
            0,
            &mut |_, _| {},
            &mut |k, mpcs| {
                let now = plan_of(k as f64 * trace.ts_s, mpcs);
                if let (Some(p), Some(c)) = (&prev, &now) {
                    let mut tick_worst: f64 = 0.0;
                    for &(t, pose) in c {
                        let bar = at(p, t);
                        let (l0, j) = (
                            mech.inverse(&pose6(&bar)).lengths_m,
                            mech.pose_jacobian(&pose6(&bar)),
                        );
                        let exact = mech.inverse(&pose6(&pose)).lengths_m;
                        for leg in 0..6 {
                            let lin = l0[leg]
                                + (0..6)
                                    .map(|c| j[(leg, c)] * (pose[c] - bar[c]))
                                    .sum::<f64>();
                            let e = (lin - exact[leg]).abs();
                            tick_worst = tick_worst.max(e);
                            if t - k as f64 * trace.ts_s <= 1.0 + 1e-9 {
                                worst_first = worst_first.max(e);
                            }
                        }
                    }
                    worst = worst.max(tick_worst);
                    per_tick.push(tick_worst);
                }
                prev = now;
            },
        )?;
        let p99 = cueing::metrics::Percentiles::of(&per_tick).p99;
        rows.push(Row {
            scenario: scen.name.clone(),
            ticks: per_tick.len(),
            max_error_m: worst,
            p99_error_m: p99,
            max_error_first_s_m: worst_first,
        });
    }
    if opts.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    println!("Leg-length linearisation error of the default MPC's plans ({}) about the previous plan shifted by one tick (ideal plant)\n", args.constraints);
    println!("| scenario | ticks | max error [mm] | p99 per tick [mm] | max within the first 1 s of the horizon [mm] |");
    println!("|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.3} |",
            r.scenario,
            r.ticks,
            r.max_error_m * 1e3,
            r.p99_error_m * 1e3,
            r.max_error_first_s_m * 1e3
        );
    }
    Ok(())
}
