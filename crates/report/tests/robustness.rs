//! `write_report` on damaged or incomplete run folders: typed errors naming the file, the line
//! and the fix, never a panic; "n/a" for figures that are missing or not finite; the page is
//! written whole or not at all. The run folders are made here with the record crate's writer
//! and hand-written `summary.json` / `timeseries.csv` (no events, so no renderer is needed).

use std::path::Path;

use mechanism::Mechanism;
use record::Recorder;
use report::{write_report, ReportError};
use serde_json::json;

fn mech() -> Mechanism {
    Mechanism::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../assets/urdf/ultimate8.urdf"
    ))
    .unwrap()
}

const CSV_HEADER: &str = "t_s,twin_leg1_length_m,longitudinal_solve_ms,longitudinal_status";

/// A small run folder: 5 ticks, one of them with a non-finite cue (written as JSON null) and a
/// NaN leg length, a fidelity figure that is null, no deadline-miss count.
fn run_folder(dir: &Path) {
    let summary = json!({
        "scenario": "hand_made",
        "plant": "ultimate8",
        "scenario_file": "hand.toml",
        "summary": {"strategy": "braking", "ticks": 5, "tick_budget_ms": 10.0},
        "fidelity": {
            "axes": [{"axis": "fx", "twin_vs_vehicle": {
                "rmse": null, "peak_abs_error": 0.5, "correlation": 0.9,
                "delay_s": 0.01, "false_cue_duration_s": 0.0}}],
            "delay_resolution_s": 0.01,
            "delay_search_s": 0.5
        },
        "check": {"passed": false, "criteria": [{"MaxRmse": [0, 1.0]}],
            "failures": [{"criterion": "max_rmse_fx", "measured": null, "bound": 1.0, "message": "no figure"}]}
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let mut r = Recorder::create(&dir.join("run.mcap")).unwrap();
    let schema = record::number_fields_schema(
        "cuetwin.Cue",
        &[("", &["fx", "fy", "fz", "wx", "wy", "wz"])],
    );
    for k in 0..5 {
        let t = k as f64 * 0.01;
        let fx = if k == 2 { f64::NAN } else { t };
        for topic in ["/cues/vehicle_perceived", "/cues/twin_perceived"] {
            r.json(
                topic,
                "cuetwin.Cue",
                &schema,
                t,
                &json!({"fx": fx, "fy": 0.0, "fz": 0.0, "wx": 0.0, "wy": 0.0, "wz": 0.0}),
            )
            .unwrap();
        }
    }
    r.attach(
        "cueing_config.json",
        "application/json",
        br#"{"limits": {}}"#,
    )
    .unwrap();
    r.finish().unwrap();
    let mut csv = format!("{CSV_HEADER}\n");
    for k in 0..5 {
        let len = if k == 2 {
            "NaN".to_string()
        } else {
            format!("{:.6e}", 1.0 + 0.001 * k as f64)
        };
        csv += &format!(
            "{:.2},{len},{:.4},solved\n",
            k as f64 * 0.01,
            0.5 + k as f64 * 0.1
        );
    }
    std::fs::write(dir.join("timeseries.csv"), csv).unwrap();
}

fn input_error(e: ReportError) -> (std::path::PathBuf, String, String) {
    match e {
        ReportError::Input { path, problem, fix } => (path, problem, fix),
        other => panic!("expected an input error, got {other}"),
    }
}

#[test]
fn a_sound_folder_gives_a_whole_report_with_n_a_for_missing_or_non_finite_figures() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    let r = write_report(dir.path(), &mech()).unwrap();
    assert_eq!(r.path, dir.path().join("report.html"));
    assert!(!dir.path().join("report.html.part").exists());
    let html = std::fs::read_to_string(&r.path).unwrap();
    assert!(html.contains("hand_made") && html.contains("</html>"));
    // the null RMSE, the null measured value, the missing budget-miss counts
    assert!(
        html.contains("<td>twin vs vehicle</td><td>m/s²</td><td>n/a</td><td>0.5000</td>"),
        "fidelity row"
    );
    assert!(
        html.contains("<td>RMSE of the perceived specific force fx (surge) against the vehicle's</td><td>n/a</td><td>≤ 1.0000</td><td>m/s²</td><td class=\"fail\">fail</td><td>no figure</td>"),
        "criterion row"
    );
    assert!(
        html.contains("(ticks over: n/a, deterministic)"),
        "solver budget"
    );
    assert!(
        html.contains("ticks over n/a (varies with machine load)"),
        "wall clock"
    );
    // the NaN cue and the NaN leg length are gaps in the plots, not numbers in the page
    for bad in ["NaN", "nan\"", "inf\"", ">inf<", "null"] {
        assert!(!html.contains(bad), "{bad} in the page");
    }
}

#[test]
fn truncated_timeseries_is_refused_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    let p = dir.path().join("timeseries.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    // cut in the middle of the last line (line 6: the header and 5 rows), after "0.04,1.0"
    let last = text.trim_end().rfind('\n').unwrap() + 1;
    std::fs::write(&p, &text[..last + 8]).unwrap();
    let (path, problem, fix) = input_error(write_report(dir.path(), &mech()).unwrap_err());
    assert_eq!(path, p);
    assert!(
        problem.starts_with("line 6: 2 fields, the header has 4"),
        "{problem}"
    );
    assert!(fix.contains("cuetwin run"), "{fix}");
    assert!(!dir.path().join("report.html").exists());
    assert!(!dir.path().join("report.html.part").exists());
}

#[test]
fn a_row_with_fewer_columns_than_the_header_is_refused_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    let p = dir.path().join("timeseries.csv");
    let mut lines: Vec<String> = std::fs::read_to_string(&p)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    lines[3] = "0.02,1.0".into();
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    let e = write_report(dir.path(), &mech()).unwrap_err().to_string();
    assert!(
        e.contains("timeseries.csv: line 4: 2 fields, the header has 4") && e.contains("fix:"),
        "{e}"
    );
}

#[test]
fn a_last_line_that_keeps_its_fields_but_lost_its_line_end_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    let p = dir.path().join("timeseries.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    // the last row keeps its 4 fields but loses the end of its last one and the newline
    std::fs::write(&p, &text[..text.len() - 3]).unwrap();
    let (_, problem, _) = input_error(write_report(dir.path(), &mech()).unwrap_err());
    assert!(
        problem.starts_with("line 6: the last line has no line end"),
        "{problem}"
    );
}

#[test]
fn a_timeseries_without_a_time_column_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    std::fs::write(dir.path().join("timeseries.csv"), "a,b\n1,2\n").unwrap();
    let (_, problem, _) = input_error(write_report(dir.path(), &mech()).unwrap_err());
    assert!(problem.contains("no `t_s` column"), "{problem}");
}

#[test]
fn a_damaged_recording_fails_the_report_with_the_record_error_and_keeps_the_old_page() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    write_report(dir.path(), &mech()).unwrap();
    let page = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    let mp = dir.path().join("run.mcap");
    let mut b = std::fs::read(&mp).unwrap();
    let mid = b.len() / 3;
    b[mid] ^= 0x10;
    std::fs::write(&mp, &b).unwrap();
    let e = write_report(dir.path(), &mech()).unwrap_err();
    assert!(
        matches!(&e, ReportError::Record(record::RecordError::Invalid { path, .. }) if *path == mp),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("run.mcap: not a valid recording") && text.contains("fix"),
        "{text}"
    );
    // the page of the sound folder is left as it was, and no partial page is left behind
    assert_eq!(
        std::fs::read_to_string(dir.path().join("report.html")).unwrap(),
        page
    );
    assert!(!dir.path().join("report.html.part").exists());
}

#[test]
fn malformed_summary_or_events_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    let sp = dir.path().join("summary.json");
    let good = std::fs::read_to_string(&sp).unwrap();
    std::fs::write(&sp, "[1, 2]").unwrap();
    let (path, problem, _) = input_error(write_report(dir.path(), &mech()).unwrap_err());
    assert_eq!((path, problem.as_str()), (sp.clone(), "not a JSON object"));
    std::fs::write(&sp, &good[..good.len() / 2]).unwrap();
    let (path, _, _) = input_error(write_report(dir.path(), &mech()).unwrap_err());
    assert_eq!(path, sp);
    std::fs::write(&sp, &good).unwrap();
    let ep = dir.path().join("events.json");
    std::fs::write(&ep, "[{\"kind\": ").unwrap();
    let (path, _, _) = input_error(write_report(dir.path(), &mech()).unwrap_err());
    assert_eq!(path, ep);
    std::fs::write(&ep, "{}").unwrap();
    let (path, problem, _) = input_error(write_report(dir.path(), &mech()).unwrap_err());
    assert_eq!((path, problem.as_str()), (ep, "not a JSON array of events"));
}

#[test]
fn a_case_that_fails_the_criterion_it_must_fail_is_headed_as_a_passing_test_case() {
    let dir = tempfile::tempdir().unwrap();
    run_folder(dir.path());
    let sp = dir.path().join("summary.json");
    let mut s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sp).unwrap()).unwrap();
    // `passed` is the test case's verdict: the expected criterion failed, and no other
    s["check"]["expect_fail"] = json!("max_rmse_fx");
    s["check"]["passed"] = json!(true);
    std::fs::write(&sp, s.to_string()).unwrap();
    write_report(dir.path(), &mech()).unwrap();
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    assert!(html.contains(
        "<h2>Check verdict: <span class=\"pass\">FAIL, as expected: the test case passes</span></h2>"
    ));
    assert!(html.contains("<td class=\"pass\">fail (as expected)</td><td>no figure</td>"));
    // expecting another criterion to fail: a plain FAIL
    s["check"]["expect_fail"] = json!("collisions");
    s["check"]["passed"] = json!(false);
    std::fs::write(&sp, s.to_string()).unwrap();
    write_report(dir.path(), &mech()).unwrap();
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    assert!(html.contains("<h2>Check verdict: <span class=\"fail\">FAIL</span></h2>"));
}
