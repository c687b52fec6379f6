//! A gate a CI can trust: the same verdict on any load, outputs complete or absent, nothing
//! written outside the output folder, hostile input refused by name.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn cuetwin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cuetwin"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cuetwin-trust-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bundled(f: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(f)
}

/// Every file under `dir`, relative, sorted.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// Keys whose values are wall-clock measurements: they may differ between two runs.
const TIMING_KEYS: [&str; 10] = [
    "wall_s",
    "realtime_factor",
    "tick_solve_time_ms",
    "solve_time_ms",
    "tick_us_per_iteration",
    "wall_clock_deadline_misses",
    "time_physics_s",
    "time_servo_s",
    "time_monitor_s",
    "time_mpc_solve_s",
];

fn without_timing(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            for k in TIMING_KEYS {
                m.remove(k);
            }
            m.values_mut().for_each(without_timing);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(without_timing),
        _ => {}
    }
}

fn json_without_timing(path: &Path) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    without_timing(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

/// `dir/s<i>.toml`: the step scenario renamed to each of `names`.
fn named_copies(dir: &Path, names: &[&str]) {
    let surge = std::fs::read_to_string(bundled("step_surge.toml")).unwrap();
    for (i, name) in names.iter().enumerate() {
        std::fs::write(
            dir.join(format!("s{i}.toml")),
            surge.replace("name = \"step_surge\"", &format!("name = {name:?}")),
        )
        .unwrap();
    }
}

/// A suite of a nominal scenario and a fault scenario, shortened by `--duration 5`.
fn suite(name: &str) -> PathBuf {
    let dir = tmp(name);
    for f in ["step_surge.toml", "faults/leg_stall.toml", "suite.toml"] {
        std::fs::copy(bundled(f), dir.join(Path::new(f).file_name().unwrap())).unwrap();
    }
    dir
}

fn check(dir: &Path, out: &Path, json: &Path) -> Option<i32> {
    let o = cuetwin()
        .arg("check")
        .arg(dir)
        .args(["--duration", "5", "--out"])
        .arg(out)
        .arg("--json")
        .arg(json)
        .output()
        .unwrap();
    o.status.code()
}

#[test]
fn check_gives_the_same_verdict_bit_for_bit_idle_and_beside_a_cpu_hog() {
    let dir = suite("hog");
    let idle = check(&dir, &dir.join("idle"), &dir.join("idle.json"));
    // a hog on every core and then some: each tick's wall-clock time is now preempted
    let stop = Arc::new(AtomicBool::new(false));
    let hogs: Vec<_> = (0..4)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut x = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                x
            })
        })
        .collect();
    let loaded = check(&dir, &dir.join("loaded"), &dir.join("loaded.json"));
    stop.store(true, Ordering::Relaxed);
    for h in hogs {
        h.join().unwrap();
    }
    assert_eq!(idle, Some(0));
    assert_eq!(idle, loaded);
    assert_eq!(
        json_without_timing(&dir.join("idle.json")),
        json_without_timing(&dir.join("loaded.json"))
    );
    let cases = files_under(&dir.join("idle"));
    assert_eq!(cases, files_under(&dir.join("loaded")));
    for f in &cases {
        let (a, b) = (dir.join("idle").join(f), dir.join("loaded").join(f));
        if f.extension().is_some_and(|e| e == "json") {
            assert_eq!(json_without_timing(&a), json_without_timing(&b), "{f:?}");
        } else {
            // the recording holds simulation time only
            assert!(
                std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
                "{f:?}"
            );
        }
    }
}

#[test]
fn hostile_case_names_stay_inside_the_output_folder() {
    let root = tmp("names");
    let dir = root.join("suite");
    std::fs::create_dir_all(&dir).unwrap();
    named_copies(&dir, &["../../escaped", "..", ".", "/tmp/absolute"]);
    let out = root.join("out");
    let o = cuetwin()
        .arg("check")
        .arg(&dir)
        .args(["--duration", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.code().is_some(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // nothing beside the suite and the output folder, nothing at the absolute path
    let mut top: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    top.sort();
    assert_eq!(top, ["out", "suite"]);
    assert!(!Path::new("/tmp/absolute").exists());
    let folders: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(folders.len(), 4, "{folders:?}");
    for f in &folders {
        assert!(!f.starts_with('.') && !f.contains('/'), "{f}");
        assert!(out.join(f).join("summary.json").is_file(), "{f}");
    }
}

#[test]
fn case_names_that_would_share_a_folder_are_refused() {
    let dir = tmp("collide");
    named_copies(&dir, &["a/b", "a_b"]);
    let o = cuetwin()
        .arg("check")
        .arg(&dir)
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("would share the output folder `a_b`"), "{e}");
    assert!(!dir.join("out").exists());
}

#[test]
fn a_failing_run_leaves_none_of_an_earlier_runs_outputs_in_its_folder() {
    let out = tmp("stale");
    let ok = cuetwin()
        .args([
            "run",
            "scenarios/step_surge.toml",
            "--duration",
            "1",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(out.join("summary.json").is_file() && out.join("run.mcap").is_file());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let bad = cuetwin()
        .args([
            "run",
            "scenarios/step_surge.toml",
            "--duration",
            "1",
            "--plant",
            "twin",
        ])
        .args(["--fault", "leg_stall:1@9", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(e.contains("starts after the run ends"), "{e}");
    // the user's own file stays; nothing of the earlier run does
    assert_eq!(files_under(&out), [PathBuf::from("notes.txt")]);
}

#[test]
fn a_fault_cut_off_by_a_shortened_check_is_not_assessed_never_passed() {
    let dir = suite("cut");
    let junit = dir.join("j.xml");
    let o = cuetwin()
        .arg("check")
        .arg(dir.join("leg_stall.toml"))
        .args(["--duration", "2", "--out"])
        .arg(dir.join("out"))
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    // what was assessed passed; the fault's failure is listed as not assessed, not as a pass
    assert_eq!(o.status.code(), Some(0), "{s}");
    assert!(
        s.contains("not assessed: fault_leg_stall · breaches.actuator_fault")
            && s.contains("was not injected (it starts after the shortened run ends)")
            && s.contains("criteria not assessed"),
        "{s}"
    );
    let x = std::fs::read_to_string(&junit).unwrap();
    assert!(
        x.contains("name=\"fault_leg_stall · breaches.actuator_fault\"")
            && x.contains("<skipped message=\"not assessed:"),
        "{x}"
    );
}

#[test]
fn interrupting_a_run_leaves_no_output_that_looks_complete() {
    let out = tmp("sigint");
    // an earlier run's summary: cleared when the new run starts
    std::fs::write(out.join("summary.json"), "{}").unwrap();
    // the run interrupts itself at its 200th tick (CUETWIN_TEST_SIGINT_AT): mid-simulation on
    // any machine, the old summary already cleared
    let status = cuetwin()
        .args(["run", "scenarios/urban.toml", "--plant", "both", "--out"])
        .arg(&out)
        .env("CUETWIN_TEST_SIGINT_AT", "tick:200")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    assert_eq!(files_under(&out), Vec::<PathBuf>::new());
}

#[test]
fn a_video_onto_a_fifo_or_a_device_is_refused_and_the_file_left_alone() {
    let out = tmp("fifo");
    let ok = cuetwin()
        .args([
            "run",
            "scenarios/step_surge.toml",
            "--duration",
            "0.5",
            "--plant",
            "twin",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let fifo = out.join("video.mp4");
    let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    for target in [fifo.clone(), PathBuf::from("/dev/full")] {
        let o = cuetwin()
            .arg("render")
            .arg(&out)
            .arg("--video")
            .arg(&target)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("not a regular file"), "{e}");
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(std::fs::metadata("/dev/full")
        .unwrap()
        .file_type()
        .is_char_device());
}

#[test]
fn an_ambiguous_or_out_of_range_check_bound_names_the_field_and_the_fix() {
    let dir = tmp("bounds");
    let surge = std::fs::read_to_string(bundled("step_surge.toml")).unwrap();
    for (extra, field, says) in [
        (
            "deadline_misses = 0",
            "deadline_misses",
            "solver_budget_misses",
        ),
        (
            "min_correlation_wz = -1e300",
            "min_correlation_wz",
            "[-1, 1]",
        ),
        ("max_rmse_fy = nan", "max_rmse_fy", "outside"),
        (
            "thresholds = { surge_mps2 = nan }",
            "thresholds.surge_mps2",
            "outside",
        ),
    ] {
        let path = dir.join("s.toml");
        std::fs::write(
            &path,
            surge.replace("[check]\n", &format!("[check]\n{extra}\n")),
        )
        .unwrap();
        let o = cuetwin()
            .args(["run"])
            .arg(&path)
            .args(["--duration", "1", "--out"])
            .arg(dir.join("out"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{extra}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains(field) && e.contains(says) && e.contains("fix:"),
            "{extra}: {e}"
        );
    }
}

#[test]
fn a_failing_check_removes_the_earlier_verdict_files_and_an_errored_case_its_old_folder() {
    let dir = suite("stale-check");
    let (json, junit, out) = (dir.join("v.json"), dir.join("j.xml"), dir.join("out"));
    // a passing run of the fault case first: its folder and verdict files exist
    let o = cuetwin()
        .arg("check")
        .arg(dir.join("leg_stall.toml"))
        .args(["--duration", "5", "--out"])
        .arg(&out)
        .arg("--json")
        .arg(&json)
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(
        json.is_file() && junit.is_file() && out.join("fault_leg_stall/summary.json").is_file()
    );
    // now the case's tuning is broken: the case errors, nothing of the first run stays in its
    // folder, and the verdict files are this run's
    let file = dir.join("leg_stall.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(&file, text + "\n[cueing]\nstrategy = \"magic\"\n").unwrap();
    let o = cuetwin()
        .arg("check")
        .arg(&file)
        .args(["--duration", "5", "--out"])
        .arg(&out)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(files_under(&out), Vec::<PathBuf>::new());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(v["cases"][0]["error"].as_str().unwrap().contains("magic"));
    // a check that cannot start at all leaves no verdict file behind
    let o = cuetwin()
        .args(["check", "/nonexistent-suite", "--json"])
        .arg(&json)
        .arg("--junit")
        .arg(&junit)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(!json.exists() && !junit.exists());
}

#[test]
fn interrupting_a_check_after_a_case_finished_leaves_no_case_folder() {
    let dir = suite("sigint-check");
    // a third case, so one still runs when the first has finished (two cores)
    for f in ["urban.toml", "highway.toml"] {
        std::fs::copy(bundled(f), dir.join(f)).unwrap();
    }
    let out = dir.join("out");
    // the check interrupts itself when its first case has finished (CUETWIN_TEST_SIGINT_AT):
    // that case's files are sealed .part files, the others still running, on any machine
    let status = cuetwin()
        .arg("check")
        .arg(&dir)
        .args(["--duration", "8", "--out"])
        .arg(&out)
        .env("CUETWIN_TEST_SIGINT_AT", "case:1")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    assert_eq!(files_under(&out), Vec::<PathBuf>::new());
}

#[test]
fn optimum_scenarios_that_would_share_a_folder_are_refused_before_any_work() {
    let dir = tmp("optimum-collide");
    named_copies(&dir, &["x/y", "x_y"]);
    let o = cuetwin()
        .args(["study", "optimum"])
        .arg(dir.join("s0.toml"))
        .arg(dir.join("s1.toml"))
        .args(["--duration", "1", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("would share the output folder `x_y`"));
    assert!(!dir.join("out").exists());
}
