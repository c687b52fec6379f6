//! The active-set backend against clarabel and closed forms: degenerate cases, random QPs
//! (proptest), and the MPC's own QP sequences.

use cueing::crosscheck::{crosscheck, FIRST_MOVE_TOL, OBJECTIVE_REL_TOL};
use cueing::qp::random::{random_qp, solve_both};
use cueing::{run_logged, CueingConfig, QpProblem, QpSolution, QpStatus, Strategy};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngSeed, TestCaseError};

fn problem(h: DMatrix<f64>, a: DMatrix<f64>, lower: Vec<f64>, upper: Vec<f64>) -> QpProblem {
    QpProblem {
        h,
        a,
        lower: DVector::from_vec(lower),
        upper: DVector::from_vec(upper),
    }
}

/// Stationarity, primal feasibility and complementarity, each relative to the problem's scale.
fn kkt(p: &QpProblem, f: &[f64], s: &QpSolution) -> f64 {
    let z = DVector::from_column_slice(&s.z);
    let lam = DVector::from_column_slice(&s.dual);
    let hz = &p.h * &z;
    let atl = p.a.transpose() * &lam;
    let grad = &hz + DVector::from_column_slice(f) + &atl;
    // relative to the terms that cancel, as solvers state their own residuals
    let scale = 1.0
        + DVector::from_column_slice(f)
            .amax()
            .max(hz.amax())
            .max(atl.amax());
    let mut worst = grad.amax() / scale;
    let az = &p.a * &z;
    let mut complementarity = 0.0;
    for i in 0..p.a.nrows() {
        let (l, u) = (p.lower[i], p.upper[i]);
        worst = worst.max((l - az[i]).max(az[i] - u).max(0.0));
        if l == u {
            continue; // an equality's multiplier has no complementarity condition
        }
        let gap = if lam[i] > 0.0 {
            u - az[i]
        } else if lam[i] < 0.0 {
            az[i] - l
        } else {
            0.0
        };
        complementarity += lam[i].abs() * gap.abs();
    }
    // complementarity as a duality gap, relative to the objective (a multiplier of 1e6 on a row
    // held to 1e-9 is a gap of 1e-3 on an objective of 3e5: converged)
    worst.max(complementarity / (1.0 + s.objective.abs()))
}

#[test]
fn unconstrained_problem_gives_the_newton_step() {
    let h = DMatrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
    let p = problem(h.clone(), DMatrix::zeros(0, 2), vec![], vec![]);
    let f = [1.0, -2.0];
    let ((st, s), _) = solve_both(&p, &f);
    assert_eq!(st, QpStatus::Solved);
    let truth = -h.lu().solve(&DVector::from_column_slice(&f)).unwrap();
    assert!((DVector::from_column_slice(&s.z) - truth).amax() < 1e-12);
}

#[test]
fn an_active_box_matches_the_closed_form() {
    // min ½(z − 3)² s.t. z ≤ 1 → z = 1, multiplier 2
    let p = problem(
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::from_element(1, 1, 1.0),
        vec![-10.0],
        vec![1.0],
    );
    let ((st, s), _) = solve_both(&p, &[-3.0]);
    assert_eq!(st, QpStatus::Solved);
    assert!((s.z[0] - 1.0).abs() < 1e-12);
    assert!((s.dual[0] - 2.0).abs() < 1e-12);
    assert!((s.objective - (0.5 - 3.0)).abs() < 1e-12);
}

#[test]
fn redundant_duplicated_and_equality_rows_agree_with_clarabel() {
    let h = DMatrix::from_row_slice(3, 3, &[2.0, 0.5, 0.0, 0.5, 1.0, 0.1, 0.0, 0.1, 3.0]);
    let a = DMatrix::from_row_slice(
        5,
        3,
        &[
            1.0, 1.0, 1.0, // equality: z0 + z1 + z2 = 1
            1.0, 0.0, 0.0, // z0 ≤ 0.2
            1.0, 0.0, 0.0, // the same row again
            2.0, 0.0, 0.0, // the same half-space, scaled
            0.0, 1.0, -1.0, // inactive
        ],
    );
    let p = problem(
        h,
        a,
        vec![1.0, -5.0, -5.0, -10.0, -9.0],
        vec![1.0, 0.2, 0.2, 0.4, 9.0],
    );
    let f = [-3.0, 1.0, 0.5];
    let ((sa, a), (sc, c)) = solve_both(&p, &f);
    assert_eq!((sa, sc), (QpStatus::Solved, QpStatus::Solved));
    for i in 0..3 {
        assert!((a.z[i] - c.z[i]).abs() < 1e-7, "{:?} vs {:?}", a.z, c.z);
    }
    assert!((a.z[0] - 0.2).abs() < 1e-12);
    assert!(kkt(&p, &f, &a) < 1e-9);
}

#[test]
fn a_single_conflicting_pair_is_infeasible_with_that_pair_as_certificate() {
    // z0 ≥ 1 and z0 + 0·z1 ≤ 0, plus an unrelated row
    let a = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 0.0]);
    let p = problem(
        DMatrix::identity(2, 2),
        a,
        vec![1.0, -1.0, f64::NEG_INFINITY],
        vec![f64::INFINITY, 1.0, 0.0],
    );
    let ((sa, s), (sc, _)) = solve_both(&p, &[0.0, 0.0]);
    assert_eq!(sa, QpStatus::Infeasible);
    assert_eq!(sc, QpStatus::Infeasible);
    // y: −1 on row 0's lower side, +1 on row 2's upper side; Aᵀy = 0 and the bounds conflict
    assert!(
        s.dual[1].abs() < 1e-12,
        "the unrelated row is not part of the conflict"
    );
    assert!(s.dual[0] < 0.0 && s.dual[2] > 0.0, "{:?}", s.dual);
    let aty = p.a.transpose() * DVector::from_column_slice(&s.dual);
    assert!(aty.amax() < 1e-12);
}

#[test]
fn equality_rows_outside_the_working_set_stay_consistent() {
    // two copies of an equality with different right-hand sides: infeasible
    let a = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0]);
    let p = problem(DMatrix::identity(2, 2), a, vec![1.0, 2.0], vec![1.0, 2.0]);
    let ((sa, _), (sc, _)) = solve_both(&p, &[0.0, 0.0]);
    assert_eq!((sa, sc), (QpStatus::Infeasible, QpStatus::Infeasible));
}

/// Property tests run a fixed seed set (the same cases on every run and machine); failures are
/// kept in `tests/qp_backends.proptest-regressions` (this crate) and replayed first. `CUETWIN_PROPTEST_FRESH=1` explores with
/// fresh seeds, `PROPTEST_CASES=N` changes the count.
fn proptest_config(default_cases: u32) -> ProptestConfig {
    let fresh = std::env::var_os("CUETWIN_PROPTEST_FRESH").is_some();
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(default_cases),
        rng_seed: if fresh {
            RngSeed::Random
        } else {
            RngSeed::Fixed(0x00C0_E7A1_5EED)
        },
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(REGRESSIONS))),
        ..ProptestConfig::default()
    }
}

/// A random feasible QP: both backends solve it, to the same objective, and the active set
/// satisfies KKT.
fn feasible_case(n: usize, m: usize, seed: &[f64]) -> Result<(), TestCaseError> {
    let (p, f) = random_qp(n, m, &seed, true);
    let ((sa, a), (sc, c)) = solve_both(&p, &f);
    prop_assert_eq!(sa, QpStatus::Solved);
    prop_assert_eq!(sc, QpStatus::Solved);
    prop_assume!(c.dual.iter().all(|d| d.abs() < 1e4)); // well-posed (see below)
    let scale = 1.0 + c.objective.abs();
    prop_assert!(
        (a.objective - c.objective).abs() / scale < 1e-7,
        "objective {} vs {}",
        a.objective,
        c.objective
    );
    for i in 0..n {
        // a sanity bound: KKT below is the exact test, clarabel's z is itself approximate
        prop_assert!(
            (a.z[i] - c.z[i]).abs() < 1e-3 * (1.0 + c.z[i].abs()),
            "z {:?} vs {:?}",
            a.z,
            c.z
        );
    }
    prop_assert!(kkt(&p, &f, &a) < 1e-8, "KKT {}", kkt(&p, &f, &a));
    Ok(())
}

/// A random possibly infeasible QP: both backends agree on the status; a solution satisfies
/// KKT, an infeasibility comes with a certificate.
fn status_case(n: usize, m: usize, seed: &[f64]) -> Result<(), TestCaseError> {
    let (p, f) = random_qp(n, m, &seed, false);
    let ((sa, a), (sc, c)) = solve_both(&p, &f);
    // clarabel at 1e-10 can call a nearly-empty set either way; skip its near-ties
    prop_assume!(matches!(sc, QpStatus::Solved | QpStatus::Infeasible));
    // and ill-posed problems: nearly parallel active rows (multipliers beyond 1e4, which
    // shrinking towards zero seeds produces) leave neither solver more than a few digits
    prop_assume!(sc != QpStatus::Solved || c.dual.iter().all(|d| d.abs() < 1e4));
    prop_assert_eq!(sa, sc);
    if sa == QpStatus::Solved {
        // two points feasible to the solvers' tolerances (1e-9) differ in objective by up to
        // Σ|λ|·1e-9 to first order: on nearly parallel active rows λ reaches 1e4–1e5
        let slack: f64 = a.dual.iter().map(|d| d.abs()).sum::<f64>() * 1e-9;
        prop_assert!(
            (a.objective - c.objective).abs() < 1e-6 * (1.0 + c.objective.abs()) + slack,
            "objective {} vs {}",
            a.objective,
            c.objective
        );
        prop_assert!(kkt(&p, &f, &a) < 1e-8);
    } else {
        // the certificate: y with Aᵀy = 0 whose bounds contradict
        let y = DVector::from_column_slice(&a.dual);
        let aty = p.a.transpose() * &y;
        // a row enters as dependent when its pivot is below dependence_tol = 1e-10 (unit
        // rows), so the certificate's residual is up to √1e-10 = 1e-5 by construction
        prop_assert!(
            aty.amax() < 1e-5 * (1.0 + y.amax()),
            "Aᵀy = {}, max y {}",
            aty.amax(),
            y.amax()
        );
        let bound = certificate_bound(&p, &y);
        prop_assert!(bound < 0.0, "uᵀy⁺ − lᵀy⁻ = {bound} must be negative");
    }
    Ok(())
}

proptest! {
    #![proptest_config(proptest_config(1000))]

    #[test]
    fn random_feasible_qps_agree_with_clarabel_and_satisfy_kkt(
        n in 1usize..8, m in 0usize..24, seed in proptest::collection::vec(-1.0f64..1.0, 64..200)
    ) {
        feasible_case(n, m, &seed)?;
    }

    #[test]
    fn random_possibly_infeasible_qps_agree_on_status(
        n in 1usize..5, m in 1usize..16, seed in proptest::collection::vec(-1.0f64..1.0, 64..200)
    ) {
        status_case(n, m, &seed)?;
    }
}

/// The committed regressions file, beside this test.
const REGRESSIONS: &str = "tests/qp_backends.proptest-regressions";

/// Every committed regression's inputs (`# shrinks to n = …, m = …, seed = […]`).
fn regressions() -> Vec<(usize, usize, Vec<f64>)> {
    let text =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(REGRESSIONS))
            .unwrap();
    text.lines()
        .filter_map(|l| l.split_once("# shrinks to ").map(|(_, r)| r))
        .map(|r| {
            let field = |name: &str| r.split(&format!("{name} = ")).nth(1).unwrap();
            let int = |name: &str| {
                field(name)
                    .split(',')
                    .next()
                    .unwrap()
                    .trim()
                    .parse()
                    .unwrap()
            };
            let list = field("seed")
                .trim()
                .trim_start_matches('[')
                .trim_end_matches(']');
            let seed = list.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (int("n"), int("m"), seed)
        })
        .collect()
}

#[test]
fn the_committed_proptest_regressions_are_replayed_and_hold() {
    let cases = regressions();
    assert_eq!(cases.len(), 6, "the file's six regressions parse");
    let mut ran = 0;
    for (n, m, seed) in &cases {
        // each regression, through every property whose domain holds it; a rejection by
        // prop_assume is an ill-posed draw, not a pass or a failure
        let mut checks: Vec<(&str, fn(usize, usize, &[f64]) -> Result<(), TestCaseError>)> =
            Vec::new();
        if (1..8).contains(n) && (0..24).contains(m) {
            checks.push(("feasible", feasible_case));
        }
        if (1..5).contains(n) && (1..16).contains(m) {
            checks.push(("status", status_case));
        }
        for (name, check) in checks {
            match check(*n, *m, seed) {
                Ok(()) => ran += 1,
                Err(TestCaseError::Reject(_)) => {}
                Err(e) => panic!("{name} regression n = {n}, m = {m}: {e}"),
            }
        }
    }
    assert!(ran >= 6, "{ran} regressions held");
    // and proptest itself replays the same file before its fresh cases
    assert!(format!("{:?}", proptest_config(1).failure_persistence).contains(REGRESSIONS));
}

#[test]
fn mpc_qps_of_the_paper_scenarios_agree_with_clarabel() {
    // a decimated subset; `cuetwin bench --crosscheck` checks every QP
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut total = cueing::crosscheck::CrosscheckReport::default();
    for name in ["urban", "highway", "slalom"] {
        let scen = scenario::Scenario::load(dir.join(format!("{name}.toml"))).unwrap();
        for strategy in Strategy::ALL {
            for lag in [0.0, 0.1] {
                let cfg = CueingConfig {
                    strategy,
                    plant_lag_s: lag,
                    constraints: cueing::Constraints::Boxes,
                    // the previous default preview: with `manoeuvre` no QP of this decimated
                    // subset is infeasible, and the infeasible side goes unchecked
                    preview: cueing::Preview::Stop {
                        tau_s: cueing::config::DEFAULT_PREVIEW_TAU_S,
                    },
                    ..CueingConfig::default()
                };
                let (_, log) = run_logged(&scen.vehicle, &cfg, 250, &mut |_, _| {}).unwrap();
                total.merge(crosscheck(&log).unwrap());
            }
        }
    }
    assert!(total.qps >= 3 * 6 * 2 * 20 * 4, "{} QPs", total.qps);
    assert!(
        total.infeasible_both > 0,
        "the lagged runs exercise infeasible QPs"
    );
    let hard: Vec<_> = total
        .disagreements
        .iter()
        .filter(|d| !d.borderline)
        .collect();
    assert!(
        hard.is_empty(),
        "{} of {} QPs disagree (objective tol {OBJECTIVE_REL_TOL}, first move tol {FIRST_MOVE_TOL}): {:#?}",
        hard.len(),
        total.qps,
        &hard[..hard.len().min(10)]
    );
    // borderline first-move differences stay rare
    assert!(
        total.disagreements.len() * 20 < total.qps,
        "{} borderline of {}",
        total.disagreements.len(),
        total.qps
    );
}

/// uᵀy⁺ − lᵀy⁻ of a candidate Farkas certificate y of `p` (negative: the bounds contradict).
fn certificate_bound(p: &QpProblem, y: &DVector<f64>) -> f64 {
    (0..p.n_rows())
        .map(|i| {
            if y[i] > 0.0 {
                y[i] * p.upper[i]
            } else if y[i] < 0.0 {
                y[i] * p.lower[i]
            } else {
                0.0
            }
        })
        .sum()
}

/// Checks a Farkas certificate y of `p`: Aᵀy ≈ 0 (to the dependence tolerance) and bounds that
/// contradict (uᵀy⁺ − lᵀy⁻ < 0).
fn assert_certificate(p: &QpProblem, y: &[f64]) {
    let y = DVector::from_column_slice(y);
    let aty = p.a.transpose() * &y;
    assert!(aty.amax() < 1e-5 * (1.0 + y.amax()), "Aᵀy = {}", aty.amax());
    let bound = certificate_bound(p, &y);
    assert!(bound < 0.0, "uᵀy⁺ − lᵀy⁻ = {bound} must be negative");
}

#[test]
fn dependent_rows_with_a_spurious_blocker_end_infeasible_not_at_the_iteration_limit() {
    // the QPs of `bench --random-qps 1000000` (seed 1) that cycled to the iteration limit:
    // a dependent row, a blocker with c = 1.8e-6 against others of 6, dropped, the row still
    // dependent, and the next λ* re-adding the blocker
    for k in [100_793, 383_628, 827_579, 940_399] {
        let (p, f) = cueing::qp::random::family_qp(1, k);
        let ((sa, a), (sc, _)) = solve_both(&p, &f);
        assert_eq!(sc, QpStatus::Infeasible, "QP {k}");
        assert_eq!(
            sa,
            QpStatus::Infeasible,
            "QP {k}: {} iterations",
            a.iterations
        );
        assert!(a.iterations < 20, "QP {k}: {} iterations", a.iterations);
        assert_certificate(&p, &a.dual);
    }
}

#[test]
fn replaced_rows_solve_like_a_solver_built_on_them() {
    use cueing::qp::{ActiveSetQp, ActiveSetSettings};
    use cueing::QpSolver;
    let seed: Vec<f64> = (0..997)
        .map(|i| ((i as f64) * 0.618_034).fract() * 2.0 - 1.0)
        .collect();
    let (mut p, f) = random_qp(4, 10, &seed, true);
    // rows 6..10 start as zero placeholders (no bounds), as the coupled MPC's leg rows do
    for i in 6..10 {
        p.a.row_mut(i).fill(0.0);
        p.lower[i] = f64::NEG_INFINITY;
        p.upper[i] = f64::INFINITY;
    }
    let mut solver = ActiveSetQp::new(&p, ActiveSetSettings::default()).unwrap();
    let mut first = QpSolution::default();
    assert_eq!(
        solver.solve(&f, p.lower.as_slice(), p.upper.as_slice(), &mut first),
        QpStatus::Solved
    );
    // new rows through the point the first solve found, so two of them bind
    let rows: Vec<f64> = (0..16).map(|k| seed[(7 * k + 3) % seed.len()]).collect();
    let mut q = p.clone();
    for r in 0..4 {
        let a = &rows[r * 4..(r + 1) * 4];
        q.a.row_mut(6 + r).copy_from_slice(a);
        let at: f64 = a.iter().zip(&first.z).map(|(x, z)| x * z).sum();
        q.lower[6 + r] = at - if r < 2 { -0.05 } else { 1.0 };
        q.upper[6 + r] = at + 1.0;
    }
    solver.replace_rows(6, &rows).unwrap();
    let mut replaced = QpSolution::default();
    let s1 = solver.solve(&f, q.lower.as_slice(), q.upper.as_slice(), &mut replaced);
    let mut fresh = QpSolution::default();
    let s2 = ActiveSetQp::new(&q, ActiveSetSettings::default())
        .unwrap()
        .solve(&f, q.lower.as_slice(), q.upper.as_slice(), &mut fresh);
    assert_eq!((s1, s2), (QpStatus::Solved, QpStatus::Solved));
    for (a, b) in replaced.z.iter().zip(&fresh.z) {
        assert!((a - b).abs() < 1e-9, "{:?} vs {:?}", replaced.z, fresh.z);
    }
    assert!(kkt(&q, &f, &replaced) < 1e-8);
    // and rows back to zero placeholders give the first solution again
    solver.replace_rows(6, &[0.0; 16]).unwrap();
    let mut back = QpSolution::default();
    solver.solve(&f, p.lower.as_slice(), p.upper.as_slice(), &mut back);
    for (a, b) in back.z.iter().zip(&first.z) {
        assert!((a - b).abs() < 1e-9);
    }
    // a whole-row count is required
    assert!(solver.replace_rows(6, &[1.0; 3]).is_err());
}
