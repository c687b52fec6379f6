//! `cuetwin replay` and command files in the suite, end to end: a run's own recorded commands
//! reproduce it, another tool's positions reproduce it to the resampling tolerance, commands
//! the machine cannot follow become breaches, malformed files are refused by line and column.

mod common;

use std::path::{Path, PathBuf};

use common::{csv_rows, cuetwin, fails, json, judged, scratch, succeeds};

fn column(path: &Path, name: &str) -> Vec<f64> {
    let (h, rows) = csv_rows(path);
    let i = h.iter().position(|c| c == name).unwrap();
    rows.iter().map(|r| r[i].parse().unwrap()).collect()
}

/// A position-form command file: every DOF at rest but `x`, which moves `x(t)` (m), 100 Hz.
fn x_motion(dir: &Path, seconds: f64, x: impl Fn(f64) -> f64) -> PathBuf {
    let dofs = ["rail_x", "rail_y", "x", "y", "z", "roll", "pitch", "yaw"];
    let unit = |d: &str| {
        if ["roll", "pitch", "yaw"].contains(&d) {
            "rad"
        } else {
            "m"
        }
    };
    let mut text = String::from("t_s");
    for d in dofs {
        text += &format!(",{d}_pos_{}", unit(d));
    }
    text += "\n";
    let n = (seconds * 100.0).round() as usize;
    for k in 0..=n {
        let t = k as f64 * 0.01;
        text += &format!("{t}");
        for d in dofs {
            text += &format!(",{}", if d == "x" { x(t) } else { 0.0 });
        }
        text += "\n";
    }
    let p = dir.join("x_motion.csv");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn replaying_a_twin_runs_recorded_commands_reproduces_its_twin_outputs_bit_for_bit() {
    let dir = scratch("replay", "recorded");
    let (run, rep) = (dir.join("run"), dir.join("replay"));
    succeeds(
        cuetwin()
            .args([
                "run",
                "scenarios/urban.toml",
                "--plant",
                "twin",
                "--duration",
                "8",
                "--out",
            ])
            .arg(&run),
    );
    succeeds(
        cuetwin()
            .arg("replay")
            .arg(run.join("run.mcap"))
            .args(["--vehicle", "scenarios/urban.toml", "--out"])
            .arg(&rep),
    );
    let (ha, a) = csv_rows(&run.join("timeseries.csv"));
    let (hb, b) = csv_rows(&rep.join("timeseries.csv"));
    assert_eq!(a.len(), b.len());
    let mut compared = 0;
    for (i, name) in ha.iter().enumerate() {
        // the MPC's own columns (solve times, statuses) exist only in the closed loop
        let Some(j) = hb.iter().position(|c| c == name) else {
            continue;
        };
        for (ra, rb) in a.iter().zip(&b) {
            assert_eq!(ra[i], rb[j], "column {name}");
        }
        compared += 1;
    }
    assert!(compared > 50, "{compared} columns compared");
    let s = json(&rep.join("summary.json"));
    assert_eq!(s["mca"], "external");
    assert_eq!(s["knowledge"], "external");
    assert_eq!(s["commands"]["form"], "accelerations");
    assert_eq!(s["fidelity_assessed"], true);
}

#[test]
fn another_tools_positions_and_velocities_at_50_hz_reproduce_the_run_they_came_from() {
    // the bundled example is the classical washout's ideal-plant motion on step_surge at 50 Hz;
    // the washout does not read the plant back, so on the twin it commands the same
    let dir = scratch("replay", "fifty_hz");
    let (run, rep) = (dir.join("run"), dir.join("replay"));
    // the classical washout tilts the head at 3.13 °/s for 0.05 s: its verdict fails
    judged(
        cuetwin()
            .args([
                "run",
                "scenarios/step_surge.toml",
                "--mca",
                "classical",
                "--plant",
                "twin",
                "--out",
            ])
            .arg(&run),
    );
    judged(
        cuetwin()
            .args([
                "replay",
                "scenarios/replay/washout_surge_commands.csv",
                "--vehicle",
                "scenarios/step_surge.toml",
                "--out",
            ])
            .arg(&rep),
    );
    assert_eq!(
        json(&rep.join("summary.json"))["commands"]["form"],
        "positions_velocities"
    );
    // positions: the file's 7 digits and the trapezoid over linearly interpolated velocities
    // (ts²·|a″|-sized steps, |a″| < 10 m/s⁴ here) keep them within 0.1 mm of the run's
    for c in ["rail_x_pos_m", "x_pos_m", "pitch_pos_rad"] {
        let (ra, rb) = (
            column(&run.join("timeseries.csv"), c),
            column(&rep.join("timeseries.csv"), c),
        );
        let worst = ra
            .iter()
            .zip(&rb)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "{c}: {worst}");
    }
    // the perceived surge: a 50 Hz file cannot carry the 100 Hz detail of the 100 m/s³ onset
    // (the acceleration is held over two ticks instead of one): 0.06 m/s² at the onset, below
    // 0.01 m/s² RMS over the run
    let c = "sim_perceived_fx_mps2";
    let (ra, rb) = (
        column(&run.join("timeseries.csv"), c),
        column(&rep.join("timeseries.csv"), c),
    );
    let e: Vec<f64> = ra.iter().zip(&rb).map(|(a, b)| a - b).collect();
    let worst = e.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    assert!(worst < 0.1 && rms < 0.01, "{c}: max {worst}, rms {rms}");
}

#[test]
fn commands_beyond_the_stroke_become_breach_events_and_the_run_goes_on_or_stops_safely() {
    let dir = scratch("replay", "beyond");
    // x to 0.5 m in 2 s: Table I allows 0.28 m
    let file = x_motion(&dir, 3.0, |t| {
        0.25 * (1.0 - (std::f64::consts::PI * t.min(2.0) / 2.0).cos())
    });
    let on = dir.join("on");
    // the replay's own check fails: it exits 1 (so it can gate CI), its folder complete
    let o = cuetwin()
        .arg("replay")
        .arg(&file)
        .arg("--out")
        .arg(&on)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("check: FAIL"));
    let s = json(&on.join("summary.json"));
    assert_eq!(s["fidelity_assessed"], false);
    assert!(s["fidelity"].is_null());
    assert_eq!(s["summary"]["ticks"], 301);
    let events = json(&on.join("events.json"));
    assert!(
        !events.as_array().unwrap().is_empty(),
        "no event for x at 0.5 m"
    );
    assert!(s["breaches"]
        .as_object()
        .unwrap()
        .values()
        .any(|n| n.as_u64() > Some(0)));
    assert_eq!(s["check"]["passed"], false);
    assert!(s.get("stopped_at_s").is_none());
    // a leg-stroke event states its worst value and its limit in one quantity (the actuator's
    // stroke coordinate, |q| under a metre and past or at the limit), not a length against a
    // stroke
    let strokes: Vec<_> = events
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "leg_stroke")
        .collect();
    assert!(!strokes.is_empty(), "no leg_stroke event for x at 0.5 m");
    for e in strokes {
        let (worst, limit) = (e["worst"].as_f64().unwrap(), e["limit"].as_f64().unwrap());
        assert!((worst - limit).abs() < 0.05, "{e}");
        assert_eq!(e["unit"], "m", "{e}");
    }
    // every event names the unit of its figures
    for e in events.as_array().unwrap() {
        assert!(e["unit"].as_str().is_some_and(|u| !u.is_empty()), "{e}");
    }
    // with the safe stop: braking from the first breach on, at rest at the end
    let stop = dir.join("stop");
    let o = cuetwin()
        .arg("replay")
        .arg(&file)
        .arg("--stop-on-breach")
        .arg("--out")
        .arg(&stop)
        .output()
        .unwrap();
    // the breach that triggered the stop still fails the verdict
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = json(&stop.join("summary.json"));
    let at = s["stopped_at_s"].as_f64().unwrap();
    assert!(at > 0.0 && at < 2.0, "{at}");
    // the stop takes over on the tick after the first breach began
    let first = json(&stop.join("events.json"))[0]["start_s"]
        .as_f64()
        .unwrap();
    assert!(
        at >= first - 1e-9 && at <= first + 0.01 + 1e-9,
        "stop {at}, breach {first}"
    );
    let x_stop = column(&stop.join("timeseries.csv"), "x_pos_m");
    let x_on = column(&on.join("timeseries.csv"), "x_pos_m");
    assert!(x_stop.last().unwrap() < x_on.last().unwrap());
    let v = column(&stop.join("timeseries.csv"), "x_vel_mps");
    assert!(v.last().unwrap().abs() < 1e-3, "{:?}", v.last());
}

#[test]
fn a_malformed_command_file_is_refused_naming_line_column_and_fix_and_writes_nothing() {
    let dir = scratch("replay", "malformed");
    let file = x_motion(&dir, 0.5, |_| 0.0);
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[3] = lines[3].replacen(",0,", ",abc,", 1);
    std::fs::write(&file, lines.join("\n")).unwrap();
    let out = dir.join("out");
    let err = fails(cuetwin().arg("replay").arg(&file).arg("--out").arg(&out));
    assert!(err.contains(":4:"), "{err}");
    assert!(err.contains("column `rail_x_pos_m`"), "{err}");
    assert!(err.contains("abc") && err.contains("fix"), "{err}");
    // nothing at all, not even a partial file
    let left: Vec<_> = std::fs::read_dir(&out)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_suite_case_naming_commands_gates_the_external_mca_by_its_criteria() {
    let dir = scratch("replay", "suite");
    let file = x_motion(&dir, 3.0, |t| {
        0.25 * (1.0 - (std::f64::consts::PI * t.min(2.0) / 2.0).cos())
    });
    std::fs::write(
        dir.join("bad_mca.toml"),
        format!(
            "name = \"bad_mca\"\nduration_s = 3.0\ncommands = \"{}\"\n[vehicle]\n[[vehicle.longitudinal]]\nkind = \"cruise\"\nduration_s = 3.0\n[check]\ncollisions = 0\n",
            file.file_name().unwrap().to_str().unwrap()
        ),
    )
    .unwrap();
    let o = cuetwin()
        .args(["check"])
        .arg(&dir)
        .arg("scenarios/replay")
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(!o.status.success(), "{text}");
    assert!(text.contains("FAIL bad_mca"), "{text}");
    assert!(text.contains("PASS external_washout_surge"), "{text}");
    let s = json(&dir.join("out/bad_mca/summary.json"));
    assert_eq!(s["mca"], "external");
    assert_eq!(s["summary"]["ticks"], 301);
    // --duration cuts the external commands with the vehicle motion
    let o = cuetwin()
        .args(["check"])
        .arg(&dir)
        .args(["--duration", "1", "--out"])
        .arg(dir.join("short"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(
        json(&dir.join("short/bad_mca/summary.json"))["summary"]["ticks"],
        101
    );
}

#[test]
fn a_vehicle_csv_is_a_reference_for_fidelity_like_a_scenario() {
    let dir = scratch("replay", "vehicle_csv");
    // the vehicle brakes at 1 m/s² for the file's 15 s: a surge cue to judge the commands by
    let mut text = String::from("t,f_x,f_y,f_z,w_x,w_y,w_z\n");
    for k in 0..=1500 {
        text.push_str(&format!("{:.2},-1.0,0,9.80665,0,0,0\n", k as f64 / 100.0));
    }
    let vehicle = dir.join("braking.csv");
    std::fs::write(&vehicle, text).unwrap();
    let out = dir.join("out");
    judged(cuetwin().args([
        "replay",
        "scenarios/replay/washout_surge_commands.csv",
        "--vehicle",
        vehicle.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    let s = json(&out.join("summary.json"));
    assert_eq!(s["fidelity_assessed"], true);
    assert_eq!(s["scenario"], "braking");
    let fx = &s["fidelity"]["axes"][0];
    assert_eq!(fx["axis"], "fx");
    assert!(fx["twin_vs_vehicle"]["rmse"].as_f64().unwrap() > 0.0);
}
