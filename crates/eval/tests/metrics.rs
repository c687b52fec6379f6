//! Fidelity metrics and criteria against closed-form cases.

use eval::check::{Criteria, Outcome};
use eval::fidelity::{delay_samples, pair_metrics, Fidelity, Signals, Thresholds};
use eval::Workspace;

fn sine(n: usize, ts: f64, shift_s: f64) -> Vec<f64> {
    (0..n)
        .map(|i| (2.0 * std::f64::consts::PI * 0.3 * (i as f64 * ts - shift_s)).sin())
        .collect()
}

#[test]
fn delay_of_a_shifted_signal_is_its_shift_to_one_sample() {
    let ts = 0.01;
    let reference = sine(3000, ts, 0.0);
    for shift in [0.0, 0.07, 0.25, -0.12] {
        let delayed = sine(3000, ts, shift);
        let lag = delay_samples(&delayed, &reference, 100).unwrap();
        assert_eq!(lag, (shift / ts).round() as isize, "shift {shift}");
        let m = pair_metrics(&delayed, &reference, 0.17, ts);
        assert!((m.delay_s.unwrap() - shift).abs() < ts / 2.0 + 1e-12);
        assert!(!m.delay_at_search_bound);
    }
}

#[test]
fn rmse_peak_and_false_cues_of_a_sign_flipped_segment() {
    // reference 1 m/s² for 200 samples; the signal flips to −1 over 50 of them: those 50 are
    // false cues (opposite sign, above 0.17), peak error 2, RMSE √(50·4/200) = 1
    let ts = 0.01;
    let reference = vec![1.0; 200];
    let mut signal = reference.clone();
    for s in &mut signal[100..150] {
        *s = -1.0;
    }
    let m = pair_metrics(&signal, &reference, 0.17, ts);
    assert_eq!(m.false_cues, 50);
    assert!((m.false_cue_duration_s - 0.5).abs() < 1e-12);
    assert!((m.peak_abs_error - 2.0).abs() < 1e-12);
    assert!((m.rmse - 1.0).abs() < 1e-12);
    // opposite signs below the threshold are not false cues
    let small: Vec<f64> = signal.iter().map(|x| x * 0.1).collect();
    let ref_small: Vec<f64> = reference.iter().map(|x| x * 0.1).collect();
    assert_eq!(pair_metrics(&small, &ref_small, 0.17, ts).false_cues, 0);
}

#[test]
fn tilt_leaking_into_the_canals_counts_as_false_rotation() {
    // the simulator's perceived pitch rate is 5 °/s for 30 samples where the vehicle's is 0
    let ts = 0.01;
    let vehicle = vec![[0.0; 6]; 100];
    let mut sim = vehicle.clone();
    for s in &mut sim[10..40] {
        s[4] = 5f64.to_radians();
    }
    let f = Fidelity::of(
        &Signals {
            ts_s: ts,
            vehicle,
            ideal: Some(sim.clone()),
            twin: Some(sim),
        },
        Thresholds::default(),
    );
    let r = f.twin_false_rotation.unwrap();
    assert_eq!((r.pitch_samples, r.roll_samples), (30, 0));
    assert!((r.pitch_duration_s - 0.3).abs() < 1e-12);
    // twin = ideal: zero difference on every axis
    assert!(f.axes.iter().all(|a| a.twin_vs_ideal.unwrap().rmse == 0.0));
}

fn outcome(breaches: &[(&str, usize)], collisions: usize) -> Outcome {
    let vehicle: Vec<[f64; 6]> = (0..100).map(|i| [(i as f64 * 0.1).sin(); 6]).collect();
    Outcome {
        twin: true,
        unreachable_ticks: 0,
        filter_interventions: Some(0),
        tilt_above_threshold_s: 0.0,
        max_tilt_rate_dps: 1.0,
        collisions,
        breaches: breaches.iter().map(|(k, n)| (k.to_string(), *n)).collect(),
        solver_budget_misses: 0,
        wall_clock_deadline_misses: 0,
        infeasible_qps: 0,
        max_tracking_error_m: 0.002,
        max_loop_closure_error_m: 1e-6,
        realtime_factor: 10.0,
        fidelity: Fidelity::of(
            &Signals {
                ts_s: 0.01,
                vehicle: vehicle.clone(),
                ideal: Some(vehicle.clone()),
                twin: Some(vehicle.iter().map(|v| v.map(|x| 0.5 * x)).collect()),
            },
            Thresholds::default(),
        ),
        workspace: Workspace {
            ideal: None,
            twin: None,
        },
    }
}

#[test]
fn criteria_fail_with_their_figures_and_pass_within_bounds() {
    let table: toml::Table = toml::from_str(
        "collisions = 0\nallow_breaches = [\"tracking_error\"]\nmin_correlation_fx = 0.9\nmax_rmse_twin_vs_ideal_fy = 0.1",
    )
    .unwrap();
    let c = Criteria::parse(&table, "t.toml").unwrap();
    // twin = half the vehicle: correlation 1, RMSE of half a unit sine ≈ 0.35 > 0.1
    let f = c.failures(&outcome(&[("tracking_error", 3), ("leg_stroke", 1)], 1));
    let ids: Vec<&str> = f.iter().map(|x| x.criterion.as_str()).collect();
    assert_eq!(
        ids,
        [
            "breaches.leg_stroke",
            "collisions",
            "max_rmse_twin_vs_ideal_fy"
        ]
    );
    let rmse = f[2].measured;
    assert!(rmse > 0.3 && rmse < 0.4 && f[2].bound == 0.1, "{f:?}");
    assert!(c.failures(&outcome(&[("tracking_error", 3)], 0)).len() == 1);
}

#[test]
fn a_bad_check_table_names_the_file_the_field_and_the_fix() {
    for (text, field) in [
        ("min_correlation_fq = 0.8", "min_correlation_fq"),
        ("collisions = -1", "collisions"),
        ("allow_breaches = \"all\"", "allow_breaches"),
        ("allow_breaches = [\"no_such_kind\"]", "allow_breaches"),
        ("breaches = []", "breaches"),
        (
            "collisions = 0\nexpect_fail = \"bogus.criterion\"",
            "expect_fail",
        ),
        (
            "collisions = 0\nexpect_fail = \"collisions\"\nalso_fails = [\"nope\"]",
            "also_fails",
        ),
        (
            "collisions = 0\nalso_fails = [\"collisions\"]",
            "also_fails",
        ),
        ("", "criteria"),
        ("faults = [\"leg_stall:9@1\"]", "faults"),
    ] {
        let table: toml::Table = toml::from_str(text).unwrap();
        let e = Criteria::parse(&table, "scenarios/x.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("scenarios/x.toml") && e.contains(field) && e.contains("fix"),
            "{e}"
        );
    }
}

#[test]
fn an_undefined_figure_survives_the_json_round_trip_of_a_shard() {
    // the correlation of a constant signal is undefined: JSON writes the NaN as null, and the
    // shard file must still read back for `check merge`
    let c = eval::CaseResult {
        id: "flat".into(),
        folder: "flat".into(),
        file: "flat.toml".into(),
        variant: None,
        passed: false,
        expect_fail: None,
        also_fails: Vec::new(),
        not_assessed: Vec::new(),
        failures: vec![eval::Failure {
            criterion: "min_correlation_fx".into(),
            measured: f64::NAN,
            bound: 0.8,
            message: "min_correlation_fx: undefined (a constant signal) < 0.8".into(),
        }],
        error: None,
        wall_s: 0.1,
        outcome: None,
    };
    let shard = eval::SuiteResult {
        schema: eval::suite::SCHEMA.into(),
        shard: Some(eval::Shard { index: 1, count: 1 }),
        total_cases: 1,
        cases: vec![c],
    };
    let text = serde_json::to_string(&shard).unwrap();
    let back: eval::SuiteResult = serde_json::from_str(&text).unwrap();
    assert!(back.cases[0].failures[0].measured.is_nan());
    let merged = eval::SuiteResult::merge(vec![("s1.json".into(), back)]).unwrap();
    assert!(!merged.passed());
    assert!(merged.junit().contains("undefined (a constant signal)"));
}

/// Every key of the built-in and the bundled suite's criteria, and every fidelity bound, with
/// a mutation of a passing outcome that must fail it.
fn mutations() -> Vec<(&'static str, &'static str, fn(&mut Outcome))> {
    vec![
        ("collisions = 0", "collisions", |o| o.collisions = 1),
        ("infeasible_qps = 0", "infeasible_qps", |o| {
            o.infeasible_qps = 1
        }),
        ("unreachable_ticks = 0", "unreachable_ticks", |o| {
            o.unreachable_ticks = 1
        }),
        ("filter_interventions = 0", "filter_interventions", |o| {
            o.filter_interventions = Some(1)
        }),
        ("solver_budget_misses = 0", "solver_budget_misses", |o| {
            o.solver_budget_misses = 1
        }),
        (
            "wall_clock_deadline_misses = 0",
            "wall_clock_deadline_misses",
            |o| o.wall_clock_deadline_misses = 1,
        ),
        ("max_tracking_error_m = 0.01", "max_tracking_error_m", |o| {
            o.max_tracking_error_m = 0.02
        }),
        (
            "max_loop_closure_error_m = 1e-4",
            "max_loop_closure_error_m",
            |o| o.max_loop_closure_error_m = 2e-4,
        ),
        (
            "max_tilt_above_threshold_s = 0.0",
            "max_tilt_above_threshold_s",
            |o| o.tilt_above_threshold_s = 0.01,
        ),
        ("max_peak_use = 1.0", "max_peak_use", |o| {
            o.workspace.twin = Some(vec![eval::Use {
                name: "leg1_stroke".into(),
                peak_fraction: 1.2,
                rms_fraction: 0.3,
            }])
        }),
        ("min_correlation_fx = 0.9", "min_correlation_fx", |o| {
            flatten_twin(o)
        }),
        ("max_rmse_fy = 0.1", "max_rmse_fy", |o| flatten_twin(o)),
        (
            "max_rmse_twin_vs_ideal_fx = 0.1",
            "max_rmse_twin_vs_ideal_fx",
            |o| flatten_twin(o),
        ),
        ("max_false_cue_s_fx = 0.0", "max_false_cue_s_fx", |o| {
            invert_twin(o)
        }),
    ]
}

fn refidelity(o: &mut Outcome, twin: impl Fn(f64) -> f64) {
    let vehicle: Vec<[f64; 6]> = (0..100).map(|i| [(i as f64 * 0.1).sin(); 6]).collect();
    o.fidelity = Fidelity::of(
        &Signals {
            ts_s: 0.01,
            vehicle: vehicle.clone(),
            ideal: Some(vehicle.clone()),
            twin: Some(vehicle.iter().map(|v| v.map(&twin)).collect()),
        },
        Thresholds::default(),
    );
}

/// The twin's cue constant: correlation undefined, RMSE large.
fn flatten_twin(o: &mut Outcome) {
    refidelity(o, |_| 0.0)
}

/// The twin's cue of opposite sign: false cues.
fn invert_twin(o: &mut Outcome) {
    refidelity(o, |x| -x)
}

/// A passing outcome: the twin's cue equals the vehicle's.
fn clean() -> Outcome {
    let mut o = outcome(&[], 0);
    refidelity(&mut o, |x| x);
    o.workspace.twin = Some(vec![eval::Use {
        name: "leg1_stroke".into(),
        peak_fraction: 0.5,
        rms_fraction: 0.2,
    }]);
    o
}

#[test]
fn every_criterion_fails_the_verdict_naming_it_when_its_figure_is_over_the_bound() {
    for (line, id, mutate) in mutations() {
        let table: toml::Table = toml::from_str(line).unwrap();
        let c = Criteria::parse(&table, "t.toml").unwrap();
        let scope = eval::Scope::default();
        assert!(
            c.verdict(&clean(), &scope).passed,
            "{line}: the clean outcome passes"
        );
        let mut o = clean();
        mutate(&mut o);
        let v = c.verdict(&o, &scope);
        assert!(!v.passed, "{line}: must fail");
        assert_eq!(
            v.failures
                .iter()
                .map(|f| f.criterion.as_str())
                .collect::<Vec<_>>(),
            [id],
            "{line}"
        );
    }
}

#[test]
fn every_breach_kind_fails_the_built_in_criteria_unless_allowed_by_name() {
    let builtin = Criteria::parse(&eval::check::builtin(), "builtin").unwrap();
    let scope = eval::Scope::default();
    assert!(builtin.verdict(&clean(), &scope).passed);
    for kind in eval::check::breach_kinds() {
        let o = outcome(&[(kind, 1)], 0);
        let v = builtin.verdict(&o, &scope);
        assert!(!v.passed, "{kind}");
        assert_eq!(v.failures[0].criterion, format!("breaches.{kind}"));
        let mut t = eval::check::builtin();
        t.insert(
            "allow_breaches".into(),
            toml::Value::Array(vec![kind.into()]),
        );
        assert!(
            Criteria::parse(&t, "t").unwrap().verdict(&o, &scope).passed,
            "{kind} allowed"
        );
    }
}

#[test]
fn the_built_in_criteria_judge_collisions_breaches_qps_reach_tilt_and_loop_closure() {
    let c = Criteria::parse(&eval::check::builtin(), "builtin").unwrap();
    let mut ids = c.ids();
    ids.retain(|i| !i.starts_with("breaches."));
    assert_eq!(
        ids,
        [
            "collisions",
            "filter_interventions",
            "infeasible_qps",
            "max_loop_closure_error_m",
            "max_tilt_above_threshold_s",
            "unreachable_ticks"
        ]
    );
    assert_eq!(c.ids().len(), ids.len() + eval::check::breach_kinds().len());
}

#[test]
fn expect_fail_passes_only_when_the_named_criterion_fails_and_no_undeclared_other() {
    let table: toml::Table = toml::from_str(
        "collisions = 0\ninfeasible_qps = 0\nmax_tracking_error_m = 0.01\nexpect_fail = \"collisions\"\nalso_fails = [\"max_tracking_error_m\"]",
    )
    .unwrap();
    let c = Criteria::parse(&table, "t").unwrap();
    let scope = eval::Scope::default();
    let with = |f: &dyn Fn(&mut Outcome)| {
        let mut o = clean();
        f(&mut o);
        c.verdict(&o, &scope).passed
    };
    assert!(!with(&|_| {}), "the expected failure did not happen");
    assert!(with(&|o| o.collisions = 1));
    assert!(
        with(&|o| {
            o.collisions = 1;
            o.max_tracking_error_m = 0.5
        }),
        "a declared consequence"
    );
    assert!(
        !with(&|o| {
            o.collisions = 1;
            o.infeasible_qps = 3
        }),
        "an undeclared other failure hides behind expect_fail no more"
    );
    // each bundled fault case under the suite's criteria: an added collision fails it
    for f in ["leg_stall", "leg_runaway", "rail_brake", "command_freeze"] {
        let path = std::path::PathBuf::from(format!(
            "{}/../../scenarios/faults/{f}.toml",
            env!("CARGO_MANIFEST_DIR")
        ));
        let scen = scenario::Scenario::load(&path).unwrap();
        let c = eval::suite::criteria_for(&scen).unwrap();
        let want = c.expect_fail.clone().unwrap();
        let mut o = clean();
        let kind = want.strip_prefix("breaches.").unwrap();
        o.breaches.insert(kind.into(), 1);
        assert!(
            c.verdict(&o, &scope).passed,
            "{f}: its expected failure alone passes"
        );
        o.collisions = 1;
        let v = c.verdict(&o, &scope);
        assert!(!v.passed && v.why().contains("collisions"), "{f}: {v:?}");
    }
}

#[test]
fn a_shortened_run_leaves_undefined_figures_and_dropped_faults_not_assessed() {
    let table: toml::Table = toml::from_str(
        "collisions = 0\nmin_correlation_fx = 0.9\nexpect_fail = \"collisions\"\nfaults = [\"leg_stall:3@4\"]",
    )
    .unwrap();
    let c = Criteria::parse(&table, "t").unwrap();
    let mut o = clean();
    flatten_twin(&mut o);
    // an undefined figure not bound to the whole drive, on a shortened run
    let t_cue: toml::Table = toml::from_str("max_peak_use = 1.0").unwrap();
    let mut unmeasured = clean();
    unmeasured.workspace.twin = None;
    let short_only = eval::Scope {
        shortened: true,
        ..Default::default()
    };
    let v = Criteria::parse(&t_cue, "t")
        .unwrap()
        .verdict(&unmeasured, &short_only);
    assert!(
        v.passed
            && v.not_assessed[0]
                .reason
                .contains("undefined over the shortened run"),
        "{v:?}"
    );
    // a whole run: an undefined correlation fails, and the fault's failure is missing
    let whole = c.verdict(&o, &eval::Scope::default());
    assert!(!whole.passed && whole.not_assessed.is_empty());
    let short = eval::Scope {
        shortened: true,
        dropped_faults: vec!["leg_stall:3@4".into()],
        dropped_because: "it starts after the shortened run ends".into(),
    };
    let v = c.verdict(&o, &short);
    let skipped: Vec<&str> = v
        .not_assessed
        .iter()
        .map(|n| n.criterion.as_str())
        .collect();
    assert_eq!(skipped, ["min_correlation_fx", "collisions"]);
    assert!(v.not_assessed[0].reason.contains("whole drive"), "{v:?}");
    assert!(v.passed && v.failures.is_empty(), "{v:?}");
    // a defined figure over its bound still fails a shortened run
    let mut bad = o.clone();
    bad.infeasible_qps = 1;
    let t2: toml::Table = toml::from_str("infeasible_qps = 0").unwrap();
    assert!(
        !Criteria::parse(&t2, "t")
            .unwrap()
            .verdict(&bad, &short)
            .passed
    );
}

#[test]
fn twin_figures_are_not_assessed_on_the_ideal_plant_never_passed() {
    let c = Criteria::parse(&eval::check::builtin(), "builtin").unwrap();
    let mut o = clean();
    o.twin = false;
    let v = c.verdict(&o, &eval::Scope::default());
    assert!(v.passed);
    assert!(v.not_assessed.iter().any(|n| n.criterion == "collisions"));
    assert!(v
        .not_assessed
        .iter()
        .any(|n| n.criterion == "breaches.leg_force"));
    assert!(v
        .not_assessed
        .iter()
        .any(|n| n.criterion == "max_loop_closure_error_m"));
    assert!(!v
        .not_assessed
        .iter()
        .any(|n| n.criterion == "unreachable_ticks"));
}

/// Where no safety filter judged the commands (an external MCA's), `filter_interventions` is
/// not assessed: neither a pass nor a failure.
#[test]
fn filter_interventions_without_a_filter_are_not_assessed() {
    let c = Criteria::parse(&eval::check::builtin(), "builtin").unwrap();
    let mut o = outcome(&[], 0);
    o.filter_interventions = None;
    let a = c.assess(&o, false);
    assert!(a.failures.is_empty(), "{:?}", a.failures);
    assert!(
        a.not_assessed
            .iter()
            .any(|n| n.criterion == "filter_interventions" && n.reason.contains("no safety filter")),
        "{:?}",
        a.not_assessed
    );
}
