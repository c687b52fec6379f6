//! The whole-drive optimum against independent truth: the run's own plant and perception code
//! replaying it, the closed form where no bound is active, and the dense active-set solver on
//! a drive short enough for it.

use cueing::optimum::{assemble, problems, solve_channel, ChannelProblem};
use cueing::plant::IdealPlant;
use cueing::qp::{ActiveSetQp, ActiveSetSettings};
use cueing::{replay, CueingConfig, QpProblem, QpSolution, QpSolver, QpStatus};
use nalgebra::{DMatrix, DVector};

fn surge(seconds: f64) -> scenario::VehicleTrace {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/step_surge.toml");
    scenario::Scenario::load(p)
        .unwrap()
        .window_checked(seconds)
        .unwrap()
}

#[test]
fn replaying_the_optimum_on_the_ideal_plant_reproduces_its_perceived_cue() {
    let trace = surge(3.0);
    let cfg = CueingConfig::default();
    let mut solved = Vec::new();
    for p in problems(&trace, &cfg).unwrap() {
        let (u, report) = solve_channel(&p, 1e-9).unwrap();
        assert!(report.max_equality_residual < 1e-7, "{report:?}");
        solved.push((p, u, report));
    }
    let predicted: Vec<(usize, Vec<f64>)> = solved
        .iter()
        .flat_map(|(p, u, _)| {
            let (_, cues) = p.simulate(u);
            p.channel
                .cues
                .iter()
                .enumerate()
                .map(move |(ci, c)| (c.axis.index(), cues.iter().map(|y| y[ci]).collect()))
                .collect::<Vec<_>>()
        })
        .collect();
    let opt = assemble(solved, trace.len());
    let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
    let run = replay(&trace, &cfg, &opt.commands, &mut plant).unwrap();
    for (axis, series) in predicted {
        for (k, y) in series.iter().enumerate() {
            let sim = run.ticks[k].sim_perceived[axis];
            assert!((sim - y).abs() < 1e-8, "axis {axis} tick {k}: {sim} vs {y}");
        }
    }
}

/// The optimum as a dense problem in the inputs alone: `ŷ = G U`, platform positions and
/// velocities `S U` (linear maps found by simulating unit inputs), so the cost is
/// `Σ w (M U − t)²` over stacked rows.
struct Dense {
    h: DMatrix<f64>,
    f: DVector<f64>,
    /// Rows and bounds of the platform states and inputs: `lo ≤ R U ≤ hi`.
    rows: DMatrix<f64>,
    bound: DVector<f64>,
}

fn condense(p: &ChannelProblem) -> Dense {
    let (nd, n) = (p.n_dofs(), p.reference.len());
    let nu = n * nd;
    let mut g = DMatrix::zeros(n * p.n_cues(), nu);
    let mut sp = DMatrix::zeros(n * nd, nu);
    let mut sv = DMatrix::zeros(n * nd, nu);
    for col in 0..nu {
        let mut u = vec![vec![0.0; nd]; n];
        u[col / nd][col % nd] = 1.0;
        let (states, cues) = p.simulate(&u);
        for k in 0..n {
            for i in 0..p.n_cues() {
                g[(k * p.n_cues() + i, col)] = cues[k][i];
            }
            for j in 0..nd {
                sp[(k * nd + j, col)] = states[k][2 * j];
                sv[(k * nd + j, col)] = states[k][2 * j + 1];
            }
        }
    }
    let w = &p.weights;
    let mut h = DMatrix::zeros(nu, nu);
    let mut f = DVector::zeros(nu);
    let mut add = |m: &DMatrix<f64>, t: &DVector<f64>, wt: &dyn Fn(usize) -> f64| {
        for r in 0..m.nrows() {
            let row = m.row(r);
            let wr = wt(r);
            h += row.transpose() * row * (2.0 * wr);
            f -= row.transpose() * (2.0 * wr * t[r]);
        }
    };
    let ny = p.n_cues();
    let t = DVector::from_fn(n * ny, |r, _| p.reference[r / ny][r % ny]);
    add(&g, &t, &|r| w.cues[r % ny]);
    let zero = DVector::zeros(n * nd);
    add(&sp, &zero, &|r| w.position[r % nd]);
    add(&sv, &zero, &|r| w.velocity[r % nd]);
    let eye = DMatrix::identity(nu, nu);
    add(&eye, &zero, &|r| w.acceleration[r % nd]);
    let mut diff = DMatrix::identity(nu, nu);
    for r in nd..nu {
        diff[(r, r - nd)] = -1.0;
    }
    add(&diff, &zero, &|r| w.moves[r % nd]);
    let rows = DMatrix::from_fn(3 * nu, nu, |r, c| match r / nu {
        0 => sp[(r % nu, c)],
        1 => sv[(r % nu, c)],
        _ => eye[(r % nu, c)],
    });
    let bound = DVector::from_fn(3 * nu, |r, _| p.bounds[(r % nu) % nd][r / nu]);
    Dense { h, f, rows, bound }
}

fn flat(u: &[Vec<f64>]) -> DVector<f64> {
    DVector::from_iterator(u.iter().map(Vec::len).sum(), u.iter().flatten().copied())
}

#[test]
fn with_no_bound_active_the_optimum_is_the_closed_form_least_squares_solution() {
    let trace = surge(3.0);
    let cfg = CueingConfig::default();
    let mut p = problems(&trace, &cfg).unwrap().remove(0);
    // a gentle drive: a hundredth of the step keeps every bound far away
    for r in &mut p.reference {
        r.iter_mut().for_each(|x| *x *= 0.01);
    }
    let (u, report) = solve_channel(&p, 1e-10).unwrap();
    let d = condense(&p);
    let truth = d.h.clone().cholesky().unwrap().solve(&(-&d.f));
    let got = flat(&u);
    let scale = truth.amax();
    assert!(scale > 1e-4, "the drive moves the platform");
    assert!(
        (&got - &truth).amax() < 1e-5 * scale,
        "{} of {scale}",
        (&got - &truth).amax()
    );
    let active = (&d.rows * &truth)
        .iter()
        .zip(d.bound.iter())
        .any(|(x, b)| x.abs() > 0.5 * b);
    assert!(!active, "no bound is near");
    assert!(report.max_violation == 0.0);
}

#[test]
fn with_bounds_active_the_optimum_agrees_with_the_dense_active_set_solver() {
    let trace = surge(3.0);
    let cfg = CueingConfig::default();
    let mut p = problems(&trace, &cfg).unwrap().remove(0);
    // a stronger drive than the step: positions and accelerations hit their bounds
    for r in &mut p.reference {
        r.iter_mut().for_each(|x| *x *= 3.0);
    }
    let (u, report) = solve_channel(&p, 1e-10).unwrap();
    let d = condense(&p);
    let qp = QpProblem {
        h: d.h.clone(),
        a: d.rows.clone(),
        lower: -d.bound.clone(),
        upper: d.bound.clone(),
    };
    let mut solver = ActiveSetQp::new(&qp, ActiveSetSettings::default()).unwrap();
    let mut sol = QpSolution::default();
    let lo: Vec<f64> = qp.lower.iter().copied().collect();
    let hi: Vec<f64> = qp.upper.iter().copied().collect();
    let f: Vec<f64> = d.f.iter().copied().collect();
    assert_eq!(solver.solve(&f, &lo, &hi, &mut sol), QpStatus::Solved);
    assert!(
        sol.active.len() >= 3,
        "bounds are active: {:?}",
        sol.active.len()
    );
    // the same cost: the active set's objective plus the constant, against the simulated cost
    let dense_u: Vec<Vec<f64>> = sol.z.chunks(p.n_dofs()).map(<[f64]>::to_vec).collect();
    let (a, b) = (p.cost(&dense_u), report.cost);
    assert!((a - b).abs() < 1e-6 * a.abs().max(1.0), "cost {a} vs {b}");
    let diff = (flat(&u) - DVector::from_column_slice(&sol.z)).amax();
    assert!(diff < 1e-3, "inputs differ by {diff}");
    assert!(report.max_violation < 1e-7, "{report:?}");
}

/// A round workspace for the hexapod's surge and sway: x² + y² ≤ r² (nonlinear, coupling the
/// longitudinal and lateral channels).
struct Disc(f64);

impl cueing::optimum::WorkspaceModel for Disc {
    fn limits(&self, p: &[f64; 6]) -> Vec<cueing::optimum::NonlinearLimit> {
        vec![cueing::optimum::NonlinearLimit {
            value: p[0] * p[0] + p[1] * p[1],
            gradient: [2.0 * p[0], 2.0 * p[1], 0.0, 0.0, 0.0, 0.0],
            lo: f64::NEG_INFINITY,
            hi: self.0 * self.0,
            margin: 0.1 * self.0 * self.0,
        }]
    }
}

#[test]
fn the_workspace_optimum_keeps_a_nonlinear_coupled_limit_that_the_box_optimum_crosses() {
    let trace = surge(6.0);
    let cfg = CueingConfig::default();
    let mut ps = problems(&trace, &cfg).unwrap();
    // a braking-and-turning drive: surge from the step, sway from a copy of it
    let fx: Vec<f64> = ps[0].reference.iter().map(|r| r[0]).collect();
    for (r, f) in ps[1].reference.iter_mut().zip(&fx) {
        r[0] = 0.8 * f;
    }
    // the rails carry most of the translation: the hexapod itself moves millimetres
    let r = 0.002;
    let hex = |opt: &cueing::optimum::Optimum| -> Vec<(f64, f64)> {
        let mut plant = IdealPlant::new(0.0, trace.ts_s).unwrap();
        let run = replay(&trace, &cfg, &opt.commands, &mut plant).unwrap();
        run.ticks
            .iter()
            .map(|t| {
                (
                    t.platform.pos[cueing::Dof::X.index()],
                    t.platform.pos[cueing::Dof::Y.index()],
                )
            })
            .collect()
    };
    let mut solved = Vec::new();
    for p in &ps {
        let (u, rep) = solve_channel(p, 1e-9).unwrap();
        solved.push((p.clone(), u, rep));
    }
    let boxes = assemble(solved, trace.len());
    let box_reach = hex(&boxes)
        .iter()
        .map(|(x, y)| (x * x + y * y).sqrt())
        .fold(0.0, f64::max);
    assert!(
        box_reach > 1.5 * r,
        "the box optimum leaves the disc: {box_reach}"
    );
    let (inside, log) = cueing::optimum::solve_in_workspace(&ps, &Disc(r), 1e-9, 10).unwrap();
    assert_eq!(*log.ticks_outside.last().unwrap(), 0, "{log:?}");
    // the replayed poses (states s_{k+1} are next tick's platform) stay in the disc
    let worst = hex(&inside)
        .iter()
        .map(|(x, y)| (x * x + y * y).sqrt())
        .fold(0.0, f64::max);
    assert!(worst <= r + 1e-6, "{worst} > {r}");
    // more constrained, so no cheaper
    let cost = |o: &cueing::optimum::Optimum| o.channels.iter().map(|c| c.cost).sum::<f64>();
    assert!(cost(&inside) >= cost(&boxes) - 1e-6 * cost(&boxes).abs());
}
