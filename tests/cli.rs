//! End-to-end tests of the `cuetwin` binary: what a user types, what lands on disk.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::judged;

fn cuetwin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cuetwin"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Runs the command, which must exit 0 (else the test fails with its stderr).
fn succeeds(c: &mut Command) -> std::process::Output {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cuetwin-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `cuetwin run scenarios/step_surge.toml --plant both --duration 3 EXTRA… --out DIR`, which
/// must succeed; returns DIR.
fn run_both(name: &str, extra: &[&str]) -> PathBuf {
    let out = tmp(name);
    judged(
        cuetwin()
            .args([
                "run",
                "scenarios/step_surge.toml",
                "--plant",
                "both",
                "--duration",
                "3",
            ])
            .args(extra)
            .arg("--out")
            .arg(&out),
    );
    out
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn run_writes_timeseries_and_summary_for_a_bundled_scenario() {
    let out = tmp("run");
    let o = succeeds(
        cuetwin()
            .args([
                "run",
                "scenarios/step_surge.toml",
                "--strategy",
                "braking",
                "--duration",
                "3",
                "--out",
            ])
            .arg(&out),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("| fx [m/s²]") && stdout.contains("QPs:"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "t_s",
        "vehicle_fx_mps2",
        "sim_perceived_fy_mps2",
        "rail_x_pos_m",
        "pitch_vel_radps",
        "longitudinal_solve_ms",
        "yaw_status",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 301);
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    let s = json(&out.join("summary.json"));
    assert_eq!(s["scenario"], "step_surge");
    assert_eq!(s["summary"]["strategy"], "braking");
    assert_eq!(s["summary"]["ticks"], 301);
    assert_eq!(s["summary"]["fidelity"].as_array().unwrap().len(), 6);
    // the default's one coupled QP
    assert_eq!(s["summary"]["qp_sizes"].as_array().unwrap().len(), 1);
}

#[test]
fn classical_run_has_no_qp_and_reports_workspace() {
    let out = tmp("classical");
    judged(
        cuetwin()
            .args([
                "run",
                "scenarios/emergency_braking.toml",
                "--mca",
                "classical",
                "--out",
            ])
            .arg(&out),
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["summary"]["mca"], "classical");
    assert!(s["summary"]["strategy"].is_null());
    assert_eq!(s["summary"]["workspace"].as_array().unwrap().len(), 8);
}

#[test]
fn malformed_scenario_is_a_clear_error_not_a_panic() {
    let dir = tmp("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"bad\"\nduration_s = 5\n[vehicle]\n[[vehicle.longitudinal]]\nkind = \"accelerate\"\naccel_mps2 = 2\nduration_s = -3\n").unwrap();
    let o = cuetwin().arg("run").arg(&bad).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml")
            && err.contains("vehicle.longitudinal[0].duration_s")
            && err.contains("fix:"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    let o = cuetwin().args(["run", "no/such.toml"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no/such.toml"));

    std::fs::write(&bad, "name = \"bad\"\nduration_s = 5\n[cueing]\nstrategy = \"magic\"\n[vehicle]\n[[vehicle.longitudinal]]\nkind = \"cruise\"\nduration_s = 5\n").unwrap();
    let o = cuetwin().arg("run").arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("magic") && err.contains("braking"), "{err}");
}

#[test]
fn feasibility_study_json_has_every_strategy_scenario_and_plant() {
    let o = succeeds(cuetwin().args(["study", "feasibility", "--duration", "0.3", "--json"]));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    // (6 strategies + classical) × 3 scenarios × (exact, lagged)
    assert_eq!(rows.len(), 42);
    for r in rows {
        for key in [
            "strategy",
            "scenario",
            "infeasible",
            "rmse_fx",
            "rmse_fy",
            "max_abs_x_m",
            "solve_p99_ms",
        ] {
            assert!(!r[key].is_null(), "{key} missing in {r}");
        }
    }
    for s in [
        "normal",
        "normal_p",
        "zero_terminal",
        "invariant",
        "invariant_p",
        "braking",
        "classical",
    ] {
        assert_eq!(rows.iter().filter(|r| r["strategy"] == s).count(), 6, "{s}");
    }
}

#[test]
fn horizon_study_covers_the_four_coarse_steps() {
    let o = succeeds(cuetwin().args(["study", "horizon", "--duration", "0.2", "--json"]));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let np: Vec<u64> = rows
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["prediction_steps"].as_u64().unwrap())
        .collect();
    assert_eq!(np, vec![150, 80, 57, 45]);
}

#[test]
fn bench_times_the_active_set_by_default_and_both_backends_when_asked() {
    // the default times the real-time backend alone, on the default's one coupled QP per tick
    let o = succeeds(cuetwin().args(["bench", "--duration", "0.2", "--json"]));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["channels"].as_array().unwrap().len(), 3);
    assert!(doc["tick_p99_ms"]["clarabel"].is_null());
    let o = succeeds(cuetwin().args([
        "bench",
        "--duration",
        "0.2",
        "--json",
        "--constraints",
        "boxes",
        "--backends",
        "active-set,clarabel",
    ]));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let channels = doc["channels"].as_array().unwrap();
    // 3 scenarios × 4 channels × 2 backends
    assert_eq!(channels.len(), 24);
    for c in channels {
        for key in [
            "channel",
            "backend",
            "n",
            "rows",
            "median_us",
            "p99_us",
            "max_us",
        ] {
            assert!(!c[key].is_null(), "{key} missing in {c}");
        }
    }
    assert!(doc["tick_p99_ms"]["active-set"].as_f64().unwrap() > 0.0);
    assert!(doc["tick_p99_ms"]["clarabel"].as_f64().unwrap() > 0.0);
    let o = cuetwin()
        .args([
            "bench",
            "--duration",
            "0.2",
            "--backends",
            "active-set",
            "--constraints",
            "boxes",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("| urban | longitudinal | active-set | 9 | 960 |")
            && text.contains("p99 / budget"),
        "{text}"
    );
}

#[test]
fn export_qps_writes_a_self_describing_sequence() {
    let out = tmp("export");
    succeeds(
        cuetwin()
            .args(["bench", "--export-qps"])
            .arg(&out)
            .args(["--duration", "0.1"]),
    );
    let doc = json(&out.join("qps.json"));
    assert_eq!(doc["format"], "cuetwin-qp-sequence/1");
    let problems = doc["problems"].as_array().unwrap();
    assert_eq!(problems.len(), 4);
    let n = problems[0]["n"].as_u64().unwrap() as usize;
    let m = problems[0]["m"].as_u64().unwrap() as usize;
    assert_eq!(problems[0]["H"].as_array().unwrap().len(), n);
    assert_eq!(problems[0]["A"].as_array().unwrap().len(), m);
    let ticks = doc["ticks"].as_array().unwrap();
    assert_eq!(ticks.len(), 11 * 4);
    assert_eq!(ticks[0]["f"].as_array().unwrap().len(), n);
    assert_eq!(ticks[0]["lower"].as_array().unwrap().len(), m);
    assert_eq!(ticks[0]["status"], "solved");
}

#[test]
fn crosscheck_command_agrees_on_a_short_window() {
    let o = cuetwin()
        .args([
            "bench",
            "--crosscheck",
            "--duration",
            "0.5",
            "--every",
            "10",
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("0 disagreements"), "{text}");
}

#[test]
fn mechanism_reports_ranges_and_reachable_share_in_si() {
    let o = succeeds(cuetwin().args(["mechanism", "--json", "--samples", "5000"]));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let single = doc["single_dof"].as_array().unwrap();
    assert_eq!(single.len(), 6);
    for r in single {
        assert!(r["min"].as_f64().unwrap() < 0.0 && r["max"].as_f64().unwrap() > 0.0);
        assert!(!r["dof"].is_null() && r["limited_by"].as_array().unwrap().len() == 2);
    }
    let f = doc["box_reachable_fraction"].as_f64().unwrap();
    assert!(f > 0.0 && f < 1.0, "{f}");
}

#[test]
fn mechanism_pose_gives_legs_rates_and_violations() {
    let o = succeeds(cuetwin().args([
        "mechanism",
        "--pose",
        "x=0.1 y=0 z=0.05 roll=0 pitch=5 yaw=0 rail_x=0.5 rail_y=0",
        "--twist",
        "vx=0.1 wy=5",
        "--json",
    ]));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["legs_m"].as_array().unwrap().len(), 6);
    assert_eq!(doc["leg_velocities_mps"].as_array().unwrap().len(), 6);
    assert!(doc["violations"].as_array().unwrap().is_empty());
    let o = cuetwin()
        .args(["mechanism", "--pose", "z=0.3 rail_y=3", "--json"])
        .output()
        .unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let v = doc["violations"].as_array().unwrap();
    assert!(
        v.iter().any(|x| x["kind"] == "leg_stroke") && v.iter().any(|x| x["kind"] == "rail_travel"),
        "{v:?}"
    );
    let o = cuetwin()
        .args(["mechanism", "--pose", "heave=0.1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown key `heave`"));
}

#[test]
fn run_check_reach_counts_unreachable_ticks() {
    // the per-axis `normal` MPC alone (no safety filter) on slalom leaves the legs' workspace
    let dir = tmp("reach");
    let raw = dir.join("slalom_raw.toml");
    let text = std::fs::read_to_string("scenarios/slalom.toml").unwrap();
    std::fs::write(&raw, format!("{text}\n[cueing]\nsafety_filter = false\n")).unwrap();
    let reach_of = |scenario: &Path, name: &str| {
        let out = dir.join(name);
        judged(
            cuetwin()
                .arg("run")
                .arg(scenario)
                .args([
                    "--strategy",
                    "normal",
                    "--constraints",
                    "boxes",
                    "--check-reach",
                    "--out",
                ])
                .arg(&out),
        );
        json(&out.join("summary.json"))
    };
    let s = reach_of(&raw, "raw");
    let reach = &s["reach"];
    assert_eq!(reach["ticks"], 5001);
    assert!(
        reach["unreachable_ticks"].as_u64().unwrap() > 0,
        "the per-axis MPC does command unreachable poses: {reach}"
    );
    assert!(reach["worst_leg_overshoot_m"].as_f64().unwrap() > 0.0);
    assert!(s["summary"]["safety_filter"].is_null(), "no filter ran");
    // behind the safety filter none reaches the plant, and the filter says how often it acted
    let s = reach_of(Path::new("scenarios/slalom.toml"), "filtered");
    assert_eq!(s["reach"]["unreachable_ticks"], 0, "{}", s["reach"]);
    let acted = s["summary"]["safety_filter"]["interventions"]
        .as_u64()
        .unwrap();
    assert!(acted > 0, "{}", s["summary"]["safety_filter"]);
    assert!(
        s["check"]["failures"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["criterion"] == "filter_interventions"),
        "{}",
        s["check"]
    );
}

#[test]
fn run_on_the_twin_closes_the_loop_without_breaching_table_i() {
    let out = tmp("twin");
    succeeds(
        cuetwin()
            .args([
                "run",
                "scenarios/step_surge.toml",
                "--plant",
                "twin",
                "--duration",
                "4",
                "--out",
            ])
            .arg(&out),
    );
    let s = json(&out.join("summary.json"));
    assert_eq!(s["summary"]["plant"], "twin");
    assert_eq!(s["summary"]["limit_violation_ticks"], 0);
    let twin = &s;
    assert!(twin["max_loop_closure_error_m"].as_f64().unwrap() < 1e-4);
    assert_eq!(twin["collisions"], 0);
    assert!(twin["realtime_factor"].as_f64().unwrap() > 0.0);
    assert!(twin["breaches"].as_object().unwrap().is_empty(), "{twin}");
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("twin_leg6_force_n"));
    assert!(out.join("events.json").exists());
    let fx = &s["summary"]["fidelity"][0];
    assert!(fx["correlation"].as_f64().unwrap() > 0.3, "{fx}");
}

#[test]
fn an_injected_fault_shows_in_events_json() {
    let out = tmp("fault");
    judged(
        cuetwin()
            .args([
                "run",
                "scenarios/step_surge.toml",
                "--plant",
                "twin",
                "--duration",
                "3",
                "--fault",
                "leg_stall:2@1.5",
                "--out",
            ])
            .arg(&out),
    );
    let events = json(&out.join("events.json"));
    let first = events
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "actuator_fault")
        .expect("stall flagged");
    assert_eq!(first["element"], "leg2_actuator");
    let t = first["start_s"].as_f64().unwrap();
    assert!((1.5..=1.51).contains(&t), "flagged at {t}");
    let o = cuetwin()
        .args([
            "run",
            "scenarios/step_surge.toml",
            "--plant",
            "twin",
            "--fault",
            "leg_melt:2@1",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown fault `leg_melt`"));
}

/// A small suite: two fault scenarios and a nominal one from the bundle, a suite file, and a
/// scenario with a bound it cannot meet; `variants` adds a two-variant sweep to the nominal one.
fn small_suite(name: &str) -> PathBuf {
    let dir = tmp(name);
    for f in [
        "faults/leg_stall.toml",
        "faults/command_freeze.toml",
        "step_surge.toml",
    ] {
        let to = dir.join(Path::new(f).file_name().unwrap());
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("scenarios")
                .join(f),
            to,
        )
        .unwrap();
    }
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/suite.toml"),
        dir.join("suite.toml"),
    )
    .unwrap();
    let surge = std::fs::read_to_string(dir.join("step_surge.toml")).unwrap();
    let strict = surge
        .replace("name = \"step_surge\"", "name = \"strict_surge\"")
        .replace("[check]\n", "[check]\nmax_tracking_error_m = 0.0001\n");
    std::fs::write(dir.join("strict_surge.toml"), strict).unwrap();
    std::fs::write(
        dir.join("step_surge.toml"),
        format!("{surge}\n[[variant]]\nname = \"braking\"\nstrategy = \"braking\"\n\n[[variant]]\nname = \"light_tilt\"\ntilt_rate_limit_dps = 2.0\n"),
    )
    .unwrap();
    dir
}

#[test]
fn check_exit_code_lines_and_junit_agree() {
    let dir = small_suite("check");
    let junit = dir.join("out/junit.xml");
    let o = cuetwin()
        .arg("check")
        .arg(&dir)
        .args(["--duration", "6", "--junit"])
        .arg(&junit)
        .arg("--out")
        .arg(dir.join("rec"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    // strict_surge cannot track to 0.1 mm: the only failure, so exit code 1
    assert_eq!(
        o.status.code(),
        Some(1),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("FAIL strict_surge — max_tracking_error_m:"),
        "{stdout}"
    );
    assert!(
        stdout.contains("PASS fault_leg_stall — failed as expected (breaches.actuator_fault)"),
        "{stdout}"
    );
    assert!(
        stdout.contains("PASS step_surge@braking") && stdout.contains("PASS step_surge@light_tilt"),
        "{stdout}"
    );
    let xml = std::fs::read_to_string(&junit).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    // one testcase per case, and one skipped per criterion a case could not assess
    let cases: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("testcase"))
        .filter(|c| !c.children().any(|n| n.has_tag_name("skipped")))
        .collect();
    assert_eq!(cases.len(), 5);
    let failed: Vec<_> = cases
        .iter()
        .filter(|c| c.children().any(|n| n.has_tag_name("failure")))
        .map(|c| c.attribute("name").unwrap())
        .collect();
    assert_eq!(failed, ["strict_surge"]);
    let msg = cases
        .iter()
        .flat_map(|c| c.children())
        .find(|n| n.has_tag_name("failure"))
        .unwrap();
    assert!(
        msg.attribute("message").unwrap().contains("> 0.0001 m"),
        "{msg:?}"
    );
    let suite = doc
        .descendants()
        .find(|n| n.has_tag_name("testsuite"))
        .unwrap();
    assert_eq!(suite.attribute("failures"), Some("1"));
}

#[test]
fn sharded_check_merged_gives_the_unsharded_verdict() {
    let dir = small_suite("shard");
    let run = |extra: &[&str], json_name: &str| {
        let o = cuetwin()
            .arg("check")
            .arg(&dir)
            .args(["--duration", "6"])
            .args(extra)
            .arg("--out")
            .arg(dir.join("rec"))
            .arg("--json")
            .arg(dir.join(json_name))
            .output()
            .unwrap();
        assert!(
            o.status.code().is_some(),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        o.status.code()
    };
    let whole = run(&[], "all.json");
    let one = run(&["--shard", "1/2"], "s1.json");
    let two = run(&["--shard", "2/2"], "s2.json");
    let s1 = json(&dir.join("s1.json"));
    let s2 = json(&dir.join("s2.json"));
    let n = |v: &serde_json::Value| v["cases"].as_array().unwrap().len();
    assert_eq!(n(&s1) + n(&s2), 5);
    assert!(n(&s1) > 0 && n(&s2) > 0);
    // a shard alone fails only if it holds the failing case
    assert!(one != two, "one shard holds strict_surge: {one:?} {two:?}");
    let o = cuetwin()
        .args(["check", "merge"])
        .arg(dir.join("s2.json"))
        .arg(dir.join("s1.json"))
        .arg("--json")
        .arg(dir.join("merged.json"))
        .arg("--junit")
        .arg(dir.join("merged.xml"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), whole);
    let verdict = |v: &serde_json::Value| -> Vec<(String, bool)> {
        v["cases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["id"].as_str().unwrap().to_string(),
                    c["passed"].as_bool().unwrap(),
                )
            })
            .collect()
    };
    assert_eq!(
        verdict(&json(&dir.join("merged.json"))),
        verdict(&json(&dir.join("all.json")))
    );
    // a missing shard is refused, naming the fix
    let o = cuetwin()
        .args(["check", "merge"])
        .arg(dir.join("s1.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("merge every shard"));
}

#[test]
fn run_on_both_plants_reports_fidelity_of_every_pair_and_workspace_of_both() {
    let out = run_both("both", &[]);
    let s = json(&out.join("summary.json"));
    let f = &s["fidelity"];
    assert_eq!(f["delay_resolution_s"], 0.01);
    let axes = f["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 6);
    let fx = &axes[0];
    assert_eq!(fx["axis"], "fx");
    for pair in ["ideal_vs_vehicle", "twin_vs_vehicle", "twin_vs_ideal"] {
        for k in [
            "rmse",
            "peak_abs_error",
            "correlation",
            "delay_s",
            "false_cues",
        ] {
            assert!(!fx[pair][k].is_null(), "{pair}.{k}: {fx}");
        }
    }
    // the twin follows the ideal plant far closer than either follows the car
    let r = |p: &str| fx[p]["rmse"].as_f64().unwrap();
    assert!(r("twin_vs_ideal") < 0.5 * r("twin_vs_vehicle"), "{fx}");
    for plant in ["ideal", "twin"] {
        let uses = s["workspace"][plant].as_array().unwrap();
        assert_eq!(uses.len(), 14, "8 DOFs and 6 legs");
        assert!(
            uses.iter().all(|u| {
                let (p, r) = (
                    u["peak_fraction"].as_f64().unwrap(),
                    u["rms_fraction"].as_f64().unwrap(),
                );
                (0.0..=1.0).contains(&p) && r <= p + 1e-12
            }),
            "{uses:?}"
        );
    }
}

#[test]
fn a_run_recording_holds_the_urdf_links_cues_events_and_config() {
    let out = run_both("mcap", &["--fault", "leg_stall:2@1.5"]);
    let i = succeeds(cuetwin().arg("inspect").arg(out.join("run.mcap")));
    let text = String::from_utf8_lossy(&i.stdout);
    let count = |topic: &str| -> u64 {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("| {topic} |")))
            .unwrap_or_else(|| panic!("{topic} missing: {text}"));
        line.trim_end_matches(" |")
            .rsplit("| ")
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let ticks = 301;
    for topic in [
        "/cues/vehicle_perceived",
        "/cues/ideal_perceived",
        "/cues/twin_perceived",
        "/dofs/twin",
        "/dofs/ideal",
    ] {
        assert_eq!(count(topic), ticks, "{topic}");
    }
    assert!(
        text.contains("| /tf | foxglove.FrameTransform | json |"),
        "{text}"
    );
    assert!(text.contains("| /events | foxglove.Log | json |"), "{text}");
    assert!(count("/events") >= 1, "the stall is logged");
    // twin and ideal each move every link but the static environment, every tick
    let urdf = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/urdf/ultimate8.urdf"),
    )
    .unwrap();
    let links = urdf.matches("<link name=").count() as u64;
    let tf = count("/tf");
    assert!(
        tf > 2 * (ticks - 1) * (links - 10) && tf <= 2 * ticks * links,
        "{tf} transforms for {links} links"
    );
    assert!(
        text.contains("scenario.toml") && text.contains("cueing_config.json"),
        "{text}"
    );
}

#[test]
fn run_render_and_report_make_a_video_and_a_self_contained_page() {
    let out = run_both("report", &["--fault", "leg_stall:3@2"]);
    let o = succeeds(cuetwin().arg("render").arg(&out).args([
        "--size", "320x180", "--fps", "10", "--camera", "follow", "--ghost",
    ]));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("rendered 30 frames"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    succeeds(cuetwin().arg("report").arg(&out));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    // self-contained: plots inline, key frames and the video as data URIs, nothing fetched
    assert!(
        html.matches("<svg").count() >= 15,
        "plots of cues, DOFs, legs, solve times"
    );
    assert!(html.contains("data:image/png;base64,") && html.contains("data:video/mp4;base64,"));
    assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
    assert!(
        html.contains("actuator_fault") && html.contains("Check verdict"),
        "the stall and the verdict"
    );
    assert!(
        html.contains("llvmpipe") || html.contains("Vulkan") || html.contains("Gl"),
        "adapter logged"
    );
}

#[test]
fn a_camera_or_size_that_makes_no_sense_is_a_clear_error() {
    for (flag, value, needle) in [
        ("--camera", "eye=1,2 target=0,0,0", "eye=x,y,z"),
        ("--size", "1280by720", "WIDTHxHEIGHT"),
    ] {
        let o = cuetwin()
            .args(["render", "scenarios", flag, value])
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(needle), "{e}");
    }
}

#[test]
fn study_optimum_gives_rows_per_axis_and_a_run_folder_that_reads_back() {
    let out = tmp("optimum");
    let o = succeeds(
        cuetwin()
            .args([
                "study",
                "optimum",
                "scenarios/step_surge.toml",
                "--duration",
                "6",
                "--json",
                "--out",
            ])
            .arg(&out),
    );
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, axis) in rows.iter().zip(["fx", "fy"]) {
        assert_eq!(r["axis"], axis);
        assert_eq!(r["status"], "solved");
        assert_eq!(r["unreachable_ticks"], 0);
        assert!(r["max_violation"].as_f64().unwrap() < 1e-6, "{r}");
        for k in ["rmse", "cost", "solve_s"] {
            assert!(r[k].as_f64().unwrap().is_finite(), "{k}: {r}");
        }
    }
    // the optimum beats the default MPC on the same drive (the measuring stick)
    let mpc = tmp("optimum-mpc");
    succeeds(
        cuetwin()
            .args([
                "run",
                "scenarios/step_surge.toml",
                "--duration",
                "6",
                "--out",
            ])
            .arg(&mpc),
    );
    let fx = |v: &serde_json::Value| -> f64 {
        v["fidelity"]["axes"][0]["ideal_vs_vehicle"]["rmse"]
            .as_f64()
            .unwrap()
    };
    let opt_doc = json(&out.join("step_surge/summary.json"));
    assert_eq!(opt_doc["mca"], "optimum");
    assert!(fx(&opt_doc) < fx(&json(&mpc.join("summary.json"))));
    assert!((fx(&opt_doc) - rows[0]["rmse"].as_f64().unwrap()).abs() < 1e-9);
    succeeds(
        cuetwin()
            .arg("inspect")
            .arg(out.join("step_surge/run.mcap")),
    );
}

#[test]
fn study_fidelity_compares_the_mcas_per_scenario_and_axis_with_the_optimum_and_the_rest_bound_best()
{
    let o = succeeds(cuetwin().args(["study", "fidelity", "--duration", "8", "--json"]));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    // eight MCAs and the rest-start bound, per scenario and axis
    assert_eq!(rows.len(), 3 * 2 * 9);
    for r in rows {
        for k in [
            "scenario",
            "axis",
            "mca",
            "knowledge",
            "filter_interventions",
            "plant",
            "rmse",
            "correlation",
            "unreachable_ticks",
            "breaches",
            "collisions",
            "infeasible_qps",
        ] {
            assert!(r.get(k).is_some(), "{k} missing in {r}");
        }
        assert_eq!(r["plant"], "ideal");
    }
    let rmse = |s: &str, a: &str, m: &str| {
        rows.iter()
            .find(|r| r["scenario"] == s && r["axis"] == a && r["mca"] == m)
            .unwrap()["rmse"]
            .as_f64()
            .unwrap()
    };
    // the optimum knows the whole drive and shares the MPC's cost: no causal MCA beats it
    for s in ["urban", "highway", "slalom"] {
        for a in ["fx", "fy"] {
            for m in [
                "scripted",
                "default",
                "normal",
                "default_stop",
                "default_route",
                "default_oracle",
                "classical",
            ] {
                assert!(rmse(s, a, "optimum") <= rmse(s, a, m) + 1e-9, "{s} {a} {m}");
            }
            // every MCA that rests until its channel's first cue is at or above the bound
            for m in ["default", "normal", "classical"] {
                assert!(
                    rmse(s, a, "rest_bound") <= rmse(s, a, m) + 1e-6,
                    "{s} {a} {m}"
                );
            }
        }
    }
    // and it minimises cost (14) over everything inside the same bounds, which the braking
    // law keeps on the exact plant, with or without the oracle
    let ratio = |s: &str, m: &str| {
        rows.iter()
            .find(|r| r["scenario"] == s && r["mca"] == m)
            .unwrap()["cost_ratio_to_optimum"]
            .as_f64()
            .unwrap()
    };
    for s in ["urban", "highway", "slalom"] {
        assert!((ratio(s, "optimum") - 1.0).abs() < 1e-12);
        for m in [
            "default",
            "default_stop",
            "default_route",
            "default_oracle",
            "scripted",
        ] {
            assert!(ratio(s, m) >= 1.0 - 1e-6, "{s} {m}: {}", ratio(s, m));
        }
    }
}

#[test]
fn study_tune_sweeps_90_configurations_of_three_modes_sorted_by_their_worst_ratio_to_classical() {
    let o = succeeds(cuetwin().args(["study", "tune", "--duration", "2", "--json"]));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 90);
    let worst: Vec<f64> = rows
        .iter()
        .map(|r| r["worst_ratio_to_classical"].as_f64().unwrap())
        .collect();
    assert!(worst.windows(2).all(|w| w[0] <= w[1]), "{worst:?}");
    assert_eq!(rows.iter().filter(|r| r["is_default"] == true).count(), 1);
    let mode = |r: &serde_json::Value| {
        format!(
            "{} {}",
            r["constraints"].as_str().unwrap(),
            r["strategy"].as_str().unwrap()
        )
    };
    for m in ["boxes braking", "legs braking", "legs normal"] {
        assert_eq!(rows.iter().filter(|r| mode(r) == m).count(), 30, "{m}");
    }
    for r in rows {
        assert_eq!(r["rmse"].as_array().unwrap().len(), 3, "{r}");
        assert!((r["c_a"].as_f64().unwrap() - r["c_v"].as_f64().unwrap() / 2.0).abs() < 1e-12);
        if r["constraints"] == "legs" {
            assert_eq!(r["unreachable_ticks"], 0, "{r}");
        }
    }
}

#[test]
fn the_workspace_optimum_is_reachable_where_the_box_optimum_is_not() {
    // Table I boxes widened (and a faster tilt allowed): the box optimum commands poses the
    // legs and joints cannot reach; `--constraints legs` keeps every tick in the workspace
    let dir = tmp("optimum-legs");
    let wide = std::fs::read_to_string("scenarios/emergency_braking.toml").unwrap()
        + "\n[cueing]\ntilt_rate_limit_dps = 20.0\n\
           limits.x = { position = 0.6, velocity = 1.5, acceleration = 6.0 }\n\
           limits.pitch = { position = 0.6, velocity = 1.0, acceleration = 6.0 }\n";
    let path = dir.join("wide.toml");
    std::fs::write(&path, wide).unwrap();
    let rows = |constraints: &str| -> serde_json::Value {
        let o = succeeds(cuetwin().args(["study", "optimum"]).arg(&path).args([
            "--json",
            "--constraints",
            constraints,
        ]));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (boxes, legs) = (rows("boxes"), rows("legs"));
    assert!(
        boxes[0]["unreachable_ticks"].as_u64().unwrap() > 50,
        "{boxes}"
    );
    assert_eq!(legs[0]["unreachable_ticks"], 0, "{legs}");
    assert!(legs[0]["cost"].as_f64().unwrap() > boxes[0]["cost"].as_f64().unwrap());
}

#[test]
fn study_margin_reports_small_nonzero_linearisation_errors_for_each_paper_scenario() {
    let o = succeeds(cuetwin().args(["study", "margin", "--duration", "10", "--json"]));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for r in rows {
        let (max, p99, first) = (
            r["max_error_m"].as_f64().unwrap(),
            r["p99_error_m"].as_f64().unwrap(),
            r["max_error_first_s_m"].as_f64().unwrap(),
        );
        assert!(r["ticks"].as_u64().unwrap() > 900, "{r}");
        // the linearisation is exact to first order: errors are small but not zero
        assert!(max > 0.0 && max < 0.05, "{r}");
        assert!(p99 <= max && first <= max, "{r}");
    }
}

/// Every run says what its MCA knew of the drive: the causal default, the oracle preview, the
/// scripted plan.
#[test]
fn a_runs_summary_names_what_its_mca_knew_of_the_drive() {
    let dir = tmp("knowledge");
    for (args, knowledge) in [
        (&[][..], "causal"),
        (&["--preview", "oracle"][..], "oracle"),
        (&["--preview", "route"][..], "road"),
        (&["--preview", "manoeuvre:2.5:3"][..], "causal"),
        (&["--mca", "scripted"][..], "scripted"),
        (&["--mca", "classical"][..], "causal"),
    ] {
        let out = dir.join(knowledge).join(args.join("_"));
        let o = cuetwin()
            .args(["run", "urban", "--duration", "2"])
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains(&format!("({knowledge})")), "{args:?}: {text}");
        let s = json(&out.join("summary.json"));
        assert_eq!(s["summary"]["knowledge"], knowledge, "{args:?}");
    }
}
