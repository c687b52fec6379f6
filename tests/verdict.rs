//! One verdict per case, failing closed: the same criteria and faults wherever a case runs,
//! exit codes that gate CI, case ids and names that resolve (or say what was meant).

mod common;

use common::{cuetwin, json, scratch};

/// The bundled scenario's text.
fn bundled(name: &str) -> String {
    std::fs::read_to_string(format!("{}/scenarios/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

#[test]
fn a_folder_without_a_suite_file_is_judged_by_the_built_in_criteria_and_fails_closed() {
    let dir = scratch("verdict", "no-suite");
    // urban with the plain `normal` strategy leaves the workspace on the twin
    let urban = bundled("urban.toml").replace("name = \"urban\"", "name = \"urban_normal\"");
    assert!(
        !urban.contains("[cueing]"),
        "urban sets no [cueing] of its own"
    );
    std::fs::write(
        dir.join("urban_normal.toml"),
        urban + "\n[cueing]\nstrategy = \"normal\"\n",
    )
    .unwrap();
    let junit = dir.join("j.xml");
    let o = cuetwin()
        .arg("check")
        .arg(&dir)
        .arg("--out")
        .arg(dir.join("out"))
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(text.contains("FAIL urban_normal"), "{text}");
    let x = std::fs::read_to_string(&junit).unwrap();
    assert!(
        x.contains("failures=\"1\"") && x.contains("breaches."),
        "{x}"
    );
}

#[test]
fn run_injects_the_cases_faults_as_check_does_and_gives_its_verdict() {
    let dir = scratch("verdict", "runaway");
    let out = dir.join("run");
    let o = cuetwin()
        .args(["run", "faults/leg_runaway", "--plant", "both", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    // the monitor catches the runaway: the run fails the criterion the case must fail, and
    // so the case passes, exactly as `check` says
    assert_eq!(
        o.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        text.contains("check: PASS — failed as expected (breaches.tracking_error)"),
        "{text}"
    );
    assert!(text.contains("faults injected: leg_runaway:2@4"), "{text}");
    let events = json(&out.join("events.json"));
    assert!(events
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e["kind"] == "tracking_error"));
    let s = json(&out.join("summary.json"));
    assert_eq!(s["check"]["faults"][0], "leg_runaway:2@4");
    assert!(s["check"]["failures"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f["criterion"] == "breaches.tracking_error"));
    // check gives the same verdict on the same case
    let c = cuetwin()
        .args(["check", "fault_leg_runaway", "--out"])
        .arg(dir.join("check"))
        .output()
        .unwrap();
    let ctext = String::from_utf8_lossy(&c.stdout);
    assert_eq!(c.status.code(), Some(0), "{ctext}");
    assert!(
        ctext.contains("PASS fault_leg_runaway — failed as expected (breaches.tracking_error)"),
        "{ctext}"
    );
    assert!(ctext.contains("1 of 1 cases passed"), "{ctext}");
    // clean: no fault, and what it was to cause is not assessed (never passed)
    let clean = dir.join("clean");
    let o = cuetwin()
        .args([
            "run",
            "faults/leg_runaway",
            "--plant",
            "both",
            "--no-faults",
            "--out",
        ])
        .arg(&clean)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{text}");
    assert!(
        text.contains("not assessed: breaches.tracking_error") && text.contains("--no-faults"),
        "{text}"
    );
    assert!(json(&clean.join("events.json"))
        .as_array()
        .unwrap()
        .is_empty());
    // the ideal plant cannot take the fault: an error naming the fix, not a silent clean run
    let o = cuetwin()
        .args(["run", "faults/leg_runaway", "--out"])
        .arg(dir.join("ideal"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("faults need the twin") && e.contains("--plant both"),
        "{e}"
    );
}

#[test]
fn a_case_id_that_check_prints_runs_and_a_misspelt_name_gets_a_suggestion() {
    let dir = scratch("verdict", "ids");
    let o = cuetwin()
        .args([
            "run",
            "fault_leg_stall",
            "--plant",
            "both",
            "--duration",
            "2",
            "--out",
        ])
        .arg(dir.join("stall"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(text.contains("fault_leg_stall"), "{text}");
    assert!(
        text.contains("not assessed: breaches.actuator_fault"),
        "{text}"
    );
    for (typo, meant) in [
        ("slalon", "slalom"),
        ("fault_leg_stal", "fault_leg_stall"),
        ("scenarios/urbn.toml", "urban"),
    ] {
        let o = cuetwin().args(["run", typo]).output().unwrap();
        assert_eq!(o.status.code(), Some(2));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains("did you mean")
                && e.contains(&format!("`{meant}`"))
                && e.contains("cuetwin scenarios"),
            "{typo}: {e}"
        );
        let o = cuetwin().args(["check", typo]).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{typo}");
    }
}

#[test]
fn an_output_folder_never_shadows_the_bundled_scenario_of_its_name() {
    let dir = scratch("verdict", "shadow");
    let run = |out: &str| {
        cuetwin()
            .current_dir(&dir)
            .args(["run", "step_surge", "--duration", "1", "--out", out])
            .output()
            .unwrap()
    };
    assert!(run("step_surge").status.success());
    // `step_surge/` now holds a run's outputs and no scenario: the name is still the bundled one
    let o = run("again");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("again/summary.json").is_file());
}

#[test]
fn a_shortened_check_of_the_bundled_suite_passes_what_it_assessed_and_lists_the_rest() {
    let dir = scratch("verdict", "smoke");
    let junit = dir.join("j.xml");
    let o = cuetwin()
        .args(["check", "scenarios", "--duration", "1", "--out"])
        .arg(dir.join("out"))
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{text}");
    assert!(text.contains("18 of 18 cases passed"), "{text}");
    // every fault case's expected failure, and the correlations a second cannot define
    for id in [
        "fault_leg_stall · breaches.actuator_fault",
        "fault_rail_brake · breaches.rail_force",
    ] {
        assert!(
            text.contains(&format!("not assessed: {id}")),
            "{id}: {text}"
        );
    }
    let skipped = text
        .lines()
        .filter(|l| l.trim_start().starts_with("not assessed:"))
        .count();
    assert!(skipped >= 4, "{text}");
    assert!(
        text.contains(&format!("{skipped} criteria not assessed")),
        "{text}"
    );
    let x = std::fs::read_to_string(&junit).unwrap();
    assert_eq!(x.matches("<skipped ").count(), skipped, "{x}");
}

#[test]
fn the_built_in_criteria_are_stated_in_check_help_and_the_readme() {
    let help =
        String::from_utf8(cuetwin().args(["check", "--help"]).output().unwrap().stdout).unwrap();
    let readme =
        std::fs::read_to_string(format!("{}/README.md", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let builtin = eval::check::builtin();
    assert_eq!(builtin.len(), 7, "{builtin:?}");
    for (key, value) in &builtin {
        let shown = match value {
            toml::Value::Array(a) if a.is_empty() => "[]".to_string(),
            toml::Value::Float(x) if *x == 0.0 => "0".to_string(),
            v => v.to_string(),
        };
        assert!(
            help.contains(&format!("{key} = {shown}")),
            "{key} = {shown} in\n{help}"
        );
        assert!(
            readme.contains(&format!("`{key}")) && readme.contains("(built in: "),
            "{key}"
        );
    }
    for kind in eval::check::breach_kinds() {
        assert!(
            readme.contains(&format!("`{kind}`")),
            "README lists breach kind {kind}"
        );
    }
}
