//! Hostile inputs: every number a scenario file, a CSV trace or a window request can carry is
//! refused with an error naming the file, the field (or line and column) and the value, before
//! anything is allocated; whatever is accepted gives a finite trace of bounded size.

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, FileFailurePersistence, RngSeed};
use scenario::{
    Scenario, ScenarioError, MAX_ACCEL_MPS2, MAX_SAMPLES, MIN_SAMPLES, STANDARD_GRAVITY_MPS2,
};
use toml::Value;

/// A manoeuvre scenario with one segment of every kind, so every field has a path to mutate.
const EVERY_KIND: &str = r#"
name = "every_kind"
duration_s = 20.0
sample_rate_hz = 100.0

[vehicle]
initial_speed_mps = 10.0

[[vehicle.longitudinal]]
kind = "cruise"
duration_s = 2.0

[[vehicle.longitudinal]]
kind = "accelerate"
accel_mps2 = 1.0
duration_s = 3.0
jerk_mps3 = 10.0

[[vehicle.longitudinal]]
kind = "accelerate"
accel_mps2 = -0.5
duration_s = 2.0
jerk_mps3 = 5.0

[[vehicle.longitudinal]]
kind = "brake_to_stop"
decel_mps2 = 3.0
jerk_mps3 = 10.0

[[vehicle.lateral]]
kind = "straight"
duration_s = 1.0

[[vehicle.lateral]]
kind = "turn"
direction = "left"
radius_m = 50.0
duration_s = 2.0
entry_s = 0.5

[[vehicle.lateral]]
kind = "lane_change"
direction = "right"
offset_m = 3.5
duration_s = 3.0

[[vehicle.lateral]]
kind = "slalom"
amplitude_mps2 = 2.0
period_s = 2.0
duration_s = 2.0

[[vehicle.vertical]]
kind = "flat"
duration_s = 1.0

[[vehicle.vertical]]
kind = "bump"
height_m = 0.05
duration_s = 0.5
"#;

/// `a.b[2].c` → the value there.
fn slot<'a>(t: &'a mut toml::Table, field: &str) -> &'a mut Value {
    let mut parts = field.split('.');
    let first = parts.next().unwrap();
    let mut v = t.get_mut(first).unwrap_or_else(|| panic!("no {first}"));
    for p in parts {
        let (key, index) = match p.split_once('[') {
            Some((k, i)) => (k, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
            None => (p, None),
        };
        v = v
            .as_table_mut()
            .unwrap()
            .get_mut(key)
            .unwrap_or_else(|| panic!("no {key} in {field}"));
        if let Some(i) = index {
            v = &mut v.as_array_mut().unwrap()[i];
        }
    }
    v
}

fn with(base: &str, field: &str, value: Value) -> String {
    let mut t: toml::Table = toml::from_str(base).unwrap();
    *slot(&mut t, field) = value;
    toml::to_string(&t).unwrap()
}

fn load(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::from_toml_str(text, Path::new("hostile.toml"))
}

/// How a value is written in an error (plain, or in exponent form when absurd).
fn shown(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

#[test]
fn every_kind_base_scenario_loads() {
    let s = load(EVERY_KIND).unwrap();
    assert_eq!(s.vehicle.len(), 2001);
}

#[test]
fn hostile_numbers_are_refused_naming_file_field_value_and_range() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let cases: &[(&str, f64)] = &[
        // the measured crashes and hangs
        ("duration_s", 1e300),
        ("duration_s", 1e7),
        ("duration_s", 3.15e7),
        ("duration_s", 1e12),
        ("sample_rate_hz", 1e9),
        ("sample_rate_hz", f64::MAX),
        ("sample_rate_hz", 1e6),
        ("vehicle.longitudinal[1].accel_mps2", 1e300),
        ("vehicle.longitudinal[1].accel_mps2", f64::MAX),
        // every other field, with a value out of its range
        ("duration_s", nan),
        ("duration_s", -1.0),
        ("duration_s", 0.0),
        ("sample_rate_hz", 0.0),
        ("sample_rate_hz", -inf),
        ("sample_rate_hz", 1.0),
        ("vehicle.initial_speed_mps", -1.0),
        ("vehicle.initial_speed_mps", 1e300),
        ("vehicle.initial_speed_mps", nan),
        ("vehicle.longitudinal[0].duration_s", inf),
        ("vehicle.longitudinal[0].duration_s", 1e-300 * -1.0),
        ("vehicle.longitudinal[1].accel_mps2", -31.0),
        ("vehicle.longitudinal[1].duration_s", 1e7),
        ("vehicle.longitudinal[1].jerk_mps3", 0.0),
        ("vehicle.longitudinal[1].jerk_mps3", 1e9),
        ("vehicle.longitudinal[2].accel_mps2", nan),
        ("vehicle.longitudinal[2].jerk_mps3", -1.0),
        ("vehicle.longitudinal[3].decel_mps2", 0.0),
        ("vehicle.longitudinal[3].decel_mps2", 1e300),
        ("vehicle.longitudinal[3].jerk_mps3", inf),
        ("vehicle.lateral[0].duration_s", -inf),
        ("vehicle.lateral[1].radius_m", 0.5),
        ("vehicle.lateral[1].radius_m", 1e300),
        ("vehicle.lateral[1].duration_s", nan),
        ("vehicle.lateral[2].offset_m", 1e15),
        ("vehicle.lateral[2].offset_m", 0.0),
        ("vehicle.lateral[2].duration_s", 1e-300),
        ("vehicle.lateral[3].amplitude_mps2", 1e300),
        ("vehicle.lateral[3].period_s", 1e-300),
        ("vehicle.lateral[3].duration_s", 1e12),
        ("vehicle.vertical[0].duration_s", 0.0),
        ("vehicle.vertical[1].height_m", 1e300),
        ("vehicle.vertical[1].duration_s", 1e-300),
    ];
    for &(field, value) in cases {
        let e = load(&with(EVERY_KIND, field, Value::Float(value)))
            .err()
            .unwrap_or_else(|| panic!("{field} = {value} was accepted"));
        assert!(
            matches!(&e, ScenarioError::Invalid { field: f, .. } if f == field),
            "{field} = {value}: {e}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("hostile.toml") && msg.contains(&shown(value)) && msg.contains("fix:"),
            "{field} = {value}: {msg}"
        );
        assert!(
            msg.len() < 600,
            "{field} = {value}: message too long: {msg}"
        );
    }
}

#[test]
fn literal_1_8e308_is_refused_naming_the_field() {
    // past f64::MAX: TOML reads it as infinity (or refuses it); either way never a hang
    for (from, to) in [
        ("sample_rate_hz = 100.0", "sample_rate_hz = 1.8e308"),
        ("accel_mps2 = 1.0", "accel_mps2 = 1.8e308"),
    ] {
        let text = EVERY_KIND.replacen(from, to, 1);
        assert_ne!(text, EVERY_KIND);
        let e = load(&text).unwrap_err();
        let field = to.split(' ').next().unwrap();
        let msg = e.to_string();
        assert!(msg.contains(field) && msg.contains("hostile.toml"), "{msg}");
    }
}

#[test]
fn ranges_are_in_the_message() {
    let e = load(&with(
        EVERY_KIND,
        "vehicle.longitudinal[1].accel_mps2",
        Value::Float(1e300),
    ))
    .unwrap_err()
    .to_string();
    assert!(e.contains("-30 <= x <= 30 m/s²"), "{e}");
    let e = load(&with(EVERY_KIND, "sample_rate_hz", Value::Float(1e9)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("10 <= x <= 1000 Hz"), "{e}");
}

#[test]
fn a_trace_over_max_samples_is_refused_before_generation() {
    // 3600 s at 1000 Hz: both in range, the product is ten times the cap
    let text = with(
        &with(EVERY_KIND, "duration_s", Value::Float(3600.0)),
        "sample_rate_hz",
        Value::Float(1000.0),
    );
    // the refusal is the range check's, which runs before any sample is generated (a trace
    // would be refused by nothing else: its segments are all valid)
    let e = load(&text).unwrap_err().to_string();
    assert!(
        e.contains("duration_s") && e.contains(&MAX_SAMPLES.to_string()),
        "{e}"
    );
    // exactly one hour at 100 Hz is the cap, and accepted
    let s = load(&with(EVERY_KIND, "duration_s", Value::Float(3600.0))).unwrap();
    assert_eq!(s.vehicle.len(), MAX_SAMPLES);
}

#[test]
fn a_duration_under_one_sample_period_is_refused() {
    let e = load(&with(EVERY_KIND, "duration_s", Value::Float(0.004)))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("duration_s") && e.contains("sample period"),
        "{e}"
    );
}

#[test]
fn combinations_past_the_trace_bounds_are_refused_naming_the_segment() {
    // 1 m radius at 30 m/s: 900 m/s² lateral, 30 rad/s yaw
    let t = with(EVERY_KIND, "vehicle.initial_speed_mps", Value::Float(30.0));
    let t = with(&t, "vehicle.lateral[1].radius_m", Value::Float(1.0));
    let e = load(&t).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("vehicle.lateral[1]") && msg.contains("f_y"),
        "{msg}"
    );
    // 30 m/s² for an hour: far past 100 m/s
    let t = with(
        EVERY_KIND,
        "vehicle.longitudinal[1].accel_mps2",
        Value::Float(MAX_ACCEL_MPS2),
    );
    let t = with(&t, "vehicle.longitudinal[1].duration_s", Value::Float(10.0));
    let msg = load(&t).unwrap_err().to_string();
    assert!(
        msg.contains("vehicle.longitudinal[1]") && msg.contains("faster"),
        "{msg}"
    );
}

#[test]
fn huge_integers_are_refused() {
    for v in [i64::MAX, i64::MIN, 1 << 53, 360_000_000] {
        let e = load(&with(EVERY_KIND, "duration_s", Value::Integer(v)));
        let msg = e.unwrap_err().to_string();
        assert!(msg.contains("duration_s"), "{v}: {msg}");
    }
    // beyond i64 TOML itself refuses
    let text = EVERY_KIND.replace("duration_s = 20.0", "duration_s = 99999999999999999999999");
    assert!(matches!(load(&text), Err(ScenarioError::Parse { .. })));
}

// ---------------------------------------------------------------------------------------------
// windows
// ---------------------------------------------------------------------------------------------

#[test]
fn window_checked_refuses_what_the_trace_cannot_give() {
    let s = load(EVERY_KIND).unwrap();
    let tr = &s.vehicle;
    for d in [1e300, f64::NAN, f64::INFINITY, -1.0, 0.0, 20.5, 0.004] {
        let e = tr.window_checked(d).unwrap_err();
        assert!(matches!(e, ScenarioError::Window { .. }), "{d}: {e}");
        let msg = e.to_string();
        assert!(
            msg.contains(&shown(d)) && msg.contains("fix:"),
            "{d}: {msg}"
        );
    }
    // longer than the trace: the error says how long the trace is
    let msg = s.window_checked(1e300).unwrap_err().to_string();
    assert!(msg.contains("hostile.toml") && msg.contains("(20"), "{msg}");
    let w = tr.window_checked(3.0).unwrap();
    assert_eq!(w.len(), 301);
    assert_eq!(w.specific_force_mps2[..], tr.specific_force_mps2[..301]);
    assert_eq!(tr.window_checked(20.0).unwrap().len(), tr.len());
}

#[test]
fn window_clamps_instead_of_panicking_or_emptying() {
    let s = load(EVERY_KIND).unwrap();
    let tr = &s.vehicle;
    assert_eq!(tr.window(1e300).len(), tr.len());
    assert_eq!(tr.window(f64::INFINITY).len(), tr.len());
    assert_eq!(tr.window(f64::NAN).len(), 1);
    assert_eq!(tr.window(-5.0).len(), 1);
    assert_eq!(tr.window(1.0).len(), 101);
}

// ---------------------------------------------------------------------------------------------
// CSV traces
// ---------------------------------------------------------------------------------------------

fn tempdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "cuetwin-scenario-hostile-{}-{tag}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn good_rows(n: usize) -> Vec<[String; 7]> {
    (0..n)
        .map(|k| {
            [
                format!("{}", k as f64 * 0.01),
                format!("{}", (k as f64 * 0.1).sin()),
                "0".into(),
                "9.81".into(),
                "0".into(),
                "0".into(),
                "0.1".into(),
            ]
        })
        .collect()
}

/// Writes `rows` as `trace.csv` next to a scenario that reads it; returns the result.
fn load_csv(tag: &str, rows: &[[String; 7]]) -> Result<Scenario, ScenarioError> {
    let dir = tempdir(tag);
    let mut text = String::from("t,f_x,f_y,f_z,w_x,w_y,w_z\n");
    for r in rows {
        text += &r.join(",");
        text.push('\n');
    }
    std::fs::write(dir.join("trace.csv"), text).unwrap();
    let scen = dir.join("s.toml");
    std::fs::write(
        &scen,
        "name = \"telemetry\"\n[vehicle]\ncsv = \"trace.csv\"\n",
    )
    .unwrap();
    Scenario::load(&scen)
}

#[test]
fn csv_values_out_of_range_are_refused_naming_line_column_and_value() {
    let cols = ["t", "f_x", "f_y", "f_z", "w_x", "w_y", "w_z"];
    let cases: &[(usize, usize, &str)] = &[
        (40, 3, "1e300"), // f_z
        (12, 6, "1e15"),  // w_z
        (7, 1, "1e30"),   // f_x
        (3, 2, "-1e300"), // f_y
        (5, 4, "11"),     // w_x just past 10 rad/s
        (9, 3, "100.5"),  // f_z just past 100 m/s²
        (2, 5, "inf"),    // w_y
        (2, 1, "NaN"),    // f_x
        (50, 0, "1e30"),  // t
    ];
    for (i, &(row, col, value)) in cases.iter().enumerate() {
        let mut rows = good_rows(101);
        rows[row][col] = value.to_string();
        let e = load_csv(&format!("range{i}"), &rows).unwrap_err();
        let line = row + 2; // header on line 1
        assert!(
            matches!(&e, ScenarioError::Csv { line: l, column, .. } if *l == line && column == cols[col]),
            "{value} in {}: {e}",
            cols[col]
        );
        let msg = e.to_string();
        let v: f64 = value.parse().unwrap();
        assert!(
            msg.contains(&format!("trace.csv:{line}"))
                && msg.contains(&shown(v))
                && msg.contains("fix:"),
            "{msg}"
        );
    }
}

#[test]
fn every_signal_at_plus_minus_1e300_is_refused() {
    let mut rows = good_rows(101);
    for (k, r) in rows.iter_mut().enumerate() {
        for c in r.iter_mut().skip(1) {
            *c = if k % 2 == 0 { "1e300" } else { "-1e300" }.to_string();
        }
    }
    let e = load_csv("all1e300", &rows).unwrap_err();
    assert!(matches!(e, ScenarioError::Csv { line: 2, .. }), "{e}");
}

#[test]
fn csv_time_must_step_uniformly_and_strictly_increase() {
    let mut rows = good_rows(101);
    rows[30][0] = rows[29][0].clone(); // a repeated time stamp
    let msg = load_csv("time_repeat", &rows).unwrap_err().to_string();
    assert!(msg.contains("trace.csv:32") && msg.contains("`t`"), "{msg}");
    let mut rows = good_rows(101);
    rows.swap(10, 11); // out of order
    let msg = load_csv("time_swap", &rows).unwrap_err().to_string();
    assert!(
        msg.contains("trace.csv:12") && msg.contains("expected 0.1"),
        "{msg}"
    );
}

#[test]
fn csv_with_one_sample_is_refused() {
    let msg = load_csv("one", &good_rows(1)).unwrap_err().to_string();
    assert!(msg.contains(&format!("fewer than {MIN_SAMPLES}")), "{msg}");
}

#[test]
fn csv_longer_than_max_samples_is_refused_at_the_first_extra_row() {
    // 1000 Hz so the time column stays inside one hour
    let dir = tempdir("long");
    let mut text = String::with_capacity(40 * (MAX_SAMPLES + 10));
    text += "t,f_x,f_y,f_z,w_x,w_y,w_z\n";
    for k in 0..MAX_SAMPLES + 5 {
        text += &format!("{},0,0,9.81,0,0,0\n", k as f64 * 0.001);
    }
    std::fs::write(dir.join("trace.csv"), text).unwrap();
    let scen = dir.join("s.toml");
    std::fs::write(
        &scen,
        "name = \"long\"\nsample_rate_hz = 1000\n[vehicle]\ncsv = \"trace.csv\"\n",
    )
    .unwrap();
    let e = Scenario::load(&scen).unwrap_err();
    assert!(
        matches!(e, ScenarioError::Csv { line, .. } if line == MAX_SAMPLES + 2),
        "{e}"
    );
    assert!(e.to_string().contains(&MAX_SAMPLES.to_string()), "{e}");
}

#[test]
fn csv_line_without_end_is_refused_without_reading_it_all() {
    let dir = tempdir("longline");
    let mut text = String::from("t,f_x,f_y,f_z,w_x,w_y,w_z\n0,");
    text += &"0".repeat(1 << 20);
    std::fs::write(dir.join("trace.csv"), text).unwrap();
    let scen = dir.join("s.toml");
    std::fs::write(&scen, "name = \"x\"\n[vehicle]\ncsv = \"trace.csv\"\n").unwrap();
    let msg = Scenario::load(&scen).unwrap_err().to_string();
    assert!(
        msg.contains("trace.csv:2") && msg.contains("longer than"),
        "{msg}"
    );
}

// ---------------------------------------------------------------------------------------------
// property: mutated bundled scenarios either error or give a finite, bounded trace
// ---------------------------------------------------------------------------------------------

fn scenario_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

/// Every bundled manoeuvre scenario (text, path) and the paths of its numeric fields.
fn bundled() -> Vec<(String, PathBuf, Vec<String>)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scenario_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && !p.ends_with("suite.toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 6, "{files:?}");
    files
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            let t: toml::Table = toml::from_str(&text).unwrap();
            let mut fields = Vec::new();
            numeric_fields(&Value::Table(t), String::new(), &mut fields);
            assert!(!fields.is_empty());
            (text, p, fields)
        })
        .collect()
}

fn numeric_fields(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Float(_) | Value::Integer(_) => out.push(at),
        Value::Table(t) => {
            for (k, v) in t {
                // [cueing], [check] and [[variant]] pass through untouched, to other crates
                if at.is_empty() && matches!(k.as_str(), "cueing" | "check" | "variant") {
                    continue;
                }
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                numeric_fields(v, path, out);
            }
        }
        Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                numeric_fields(v, format!("{at}[{i}]"), out);
            }
        }
        _ => {}
    }
}

fn hostile_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        prop::sample::select(vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -1e300,
            0.0,
            -0.0,
            -1.0,
            1e-300,
            -1e-300,
            f64::MAX,
            f64::MIN_POSITIVE,
            3600.0,
            1000.0,
            100.0,
        ])
        .prop_map(Value::Float),
        prop::sample::select(vec![i64::MAX, i64::MIN, 1 << 53, -(1 << 53), 0, 1, -1])
            .prop_map(Value::Integer),
        any::<f64>().prop_map(Value::Float),
        (-1000.0..1000.0f64).prop_map(Value::Float),
        (-50.0..50.0f64).prop_map(Value::Float),
        (-100_000i64..100_000).prop_map(Value::Integer),
    ]
}

/// A mutation: a hostile replacement, or the field's own value scaled (stays plausible often
/// enough that accepted traces are checked too, not only refusals).
#[derive(Debug, Clone)]
enum Mutation {
    Replace(Value),
    Scale(f64),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => hostile_value().prop_map(Mutation::Replace),
        2 => (0.0..3.0f64).prop_map(Mutation::Scale),
    ]
}

fn apply(v: &mut Value, m: &Mutation) {
    *v = match (m, &*v) {
        (Mutation::Replace(new), _) => new.clone(),
        (Mutation::Scale(k), Value::Float(x)) => Value::Float(x * k),
        (Mutation::Scale(k), Value::Integer(x)) => Value::Float(*x as f64 * k),
        (Mutation::Scale(_), other) => other.clone(),
    };
}

fn assert_bounded(s: &Scenario) -> Result<(), TestCaseError> {
    let tr = &s.vehicle;
    prop_assert!(
        tr.len() >= MIN_SAMPLES && tr.len() <= MAX_SAMPLES,
        "{} samples",
        tr.len()
    );
    prop_assert_eq!(tr.angular_rate_radps.len(), tr.len());
    prop_assert_eq!(tr.speed_mps.len(), tr.len());
    prop_assert!(tr.ts_s.is_finite() && tr.ts_s > 0.0);
    prop_assert!(s.duration_s.is_finite());
    for k in 0..tr.len() {
        let (f, w, v) = (
            tr.specific_force_mps2[k],
            tr.angular_rate_radps[k],
            tr.speed_mps[k],
        );
        prop_assert!(
            f.iter().chain(&w).all(|x| x.is_finite()),
            "sample {k}: {f:?} {w:?}"
        );
        prop_assert!(v.is_finite() && v >= 0.0, "speed {v} at {k}");
        // gravity is always there: a car never reads free fall upside down past 10 g
        prop_assert!((f[2] - STANDARD_GRAVITY_MPS2).abs() <= 100.0 + STANDARD_GRAVITY_MPS2);
    }
    Ok(())
}

proptest! {
    // a fixed seed set in CI; CUETWIN_PROPTEST_FRESH=1 explores, PROPTEST_CASES=N resizes;
    // failures are kept in tests/hostile_inputs.proptest-regressions (commit it) and replayed
    // first, as tests/qp_backends.proptest-regressions is in the cueing crate
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(256),
        rng_seed: if std::env::var_os("CUETWIN_PROPTEST_FRESH").is_some() {
            RngSeed::Random
        } else {
            RngSeed::Fixed(0x5ce7_a210)
        },
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/hostile_inputs.proptest-regressions",
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn mutated_bundled_scenarios_error_or_give_finite_bounded_traces(
        pick in any::<prop::sample::Index>(),
        mutations in prop::collection::vec((any::<prop::sample::Index>(), mutation()), 1..4),
    ) {
        let all = bundled();
        let (text, path, fields) = &all[pick.index(all.len())];
        let mut t: toml::Table = toml::from_str(text).unwrap();
        for (field, m) in &mutations {
            apply(slot(&mut t, &fields[field.index(fields.len())]), m);
        }
        let mutated = toml::to_string(&t).unwrap();
        match Scenario::from_toml_str(&mutated, path) {
            Ok(s) => assert_bounded(&s)?,
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains(path.to_str().unwrap()) && msg.contains("fix:") || matches!(e, ScenarioError::Parse { .. }), "{msg}");
            }
        }
    }
}
