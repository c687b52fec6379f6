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
        "collisions = 0\nbreaches = [\"tracking_error\"]\nmin_correlation_fx = 0.9\nmax_rmse_twin_vs_ideal_fy = 0.1",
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
        ("breaches = \"all\"", "breaches"),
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
