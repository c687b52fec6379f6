//! `cuetwin serve` and `cuetwin send` end to end, on loopback.

mod common;

use std::process::Child;

use common::{cuetwin, fails, json, scratch, succeeds};

const COMMANDS: &str = "scenarios/replay/washout_surge_commands.csv";

/// Starts `cuetwin serve ARGS` from the repository root on a free port.
fn serve(args: &[&str]) -> (Child, String) {
    common::serve_in(std::path::Path::new(env!("CARGO_MANIFEST_DIR")), args)
}

/// A session's output; it must have ended with a verdict (exit 0 passed, 1 failed).
fn finished(child: Child) -> String {
    let o = child.wait_with_output().unwrap();
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "{:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn lockstep_serve_and_send_of_a_command_file_write_the_replays_outputs() {
    let dir = scratch("live", "lockstep");
    let (served, replayed) = (dir.join("serve"), dir.join("replay"));
    let (child, addr) = serve(&["--lockstep", "--out", served.to_str().unwrap()]);
    succeeds(cuetwin().args(["send", COMMANDS, "--lockstep", "--to", &addr]));
    let stdout = finished(child);
    // the external washout tilts the head past 3.05 °/s for 0.04 s: serve and replay both
    // judge it by the built-in criteria and fail it alike
    let tilt = "check: FAIL — max_tilt_above_threshold_s: 0.0400 s";
    assert!(stdout.contains(tilt), "{stdout}");
    let o = cuetwin()
        .args(["replay", COMMANDS, "--out", replayed.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stdout).contains(tilt));
    for file in ["timeseries.csv", "events.json"] {
        let a = std::fs::read(served.join(file)).unwrap();
        let b = std::fs::read(replayed.join(file)).unwrap();
        assert!(a == b, "{file} differs between serve --lockstep and replay");
    }
    let live = &json(&served.join("summary.json"))["live"];
    assert_eq!(live["end"], "end_packet");
    assert_eq!(live["packets"]["applied"], 1501);
    assert_eq!(live["packets"]["missing"], 0);
    // the packet statistics travel in the recording too
    let attached = record::attachment(&served.join("run.mcap"), "live.json")
        .unwrap()
        .expect("a live.json attachment");
    let attached: serde_json::Value = serde_json::from_slice(&attached).unwrap();
    assert_eq!(&attached, live);
}

#[test]
fn ctrl_c_ends_a_real_time_session_with_a_complete_recording() {
    let dir = scratch("live", "interrupt");
    // the session interrupts itself after its first simulated second (CUETWIN_TEST_SIGINT_AT),
    // the same point of the session on any machine; its clock starts at the first command, so
    // a sender streams the command file meanwhile
    let (child, addr) = common::serve_with_env(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")),
        &["--out", dir.to_str().unwrap()],
        &[("CUETWIN_TEST_SIGINT_AT", "second:1")],
    );
    let mut sender = cuetwin()
        .args(["send", COMMANDS, "--to", &addr])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let out = finished(child);
    // the file runs 15 s: the sender is still streaming to a session that has ended
    let _ = sender.kill();
    let _ = sender.wait();
    assert!(out.contains("session ended (Interrupted) after"), "{out}");
    let live = &json(&dir.join("summary.json"))["live"];
    assert_eq!(live["end"], "interrupted");
    for file in ["timeseries.csv", "events.json", "run.mcap"] {
        assert!(dir.join(file).is_file(), "{file}");
    }
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".part"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn serve_refuses_a_network_address_without_allow_remote() {
    let err = fails(cuetwin().args(["serve", "--listen", "0.0.0.0:9870", "--duration", "1"]));
    assert!(err.contains("--allow-remote"), "{err}");
}

#[test]
fn send_refuses_a_rate_outside_1_to_1000_naming_the_fix() {
    let err = fails(cuetwin().args(["send", COMMANDS, "--rate", "0"]));
    assert!(err.contains("--rate 0") && err.contains("fix"), "{err}");
}

#[test]
fn lockstep_vehicle_mode_writes_the_twin_closed_loops_outputs() {
    let dir = scratch("live", "vehicle");
    let (served, ran) = (dir.join("serve"), dir.join("run"));
    let scen = "scenarios/step_surge.toml";
    let (child, addr) = serve(&[
        "--mode",
        "vehicle",
        "--lockstep",
        "--tuning-from",
        scen,
        "--out",
        served.to_str().unwrap(),
    ]);
    succeeds(cuetwin().args(["send", "--vehicle", scen, "--lockstep", "--to", &addr]));
    finished(child);
    succeeds(cuetwin().args([
        "run",
        scen,
        "--plant",
        "twin",
        "--out",
        ran.to_str().unwrap(),
    ]));
    let (h1, r1) = common::csv_rows(&served.join("timeseries.csv"));
    let (h2, r2) = common::csv_rows(&ran.join("timeseries.csv"));
    assert_eq!(h1, h2);
    assert_eq!(r1.len(), r2.len());
    // every column but the wall-clock solve times
    let keep: Vec<usize> = (0..h1.len()).filter(|&i| !h1[i].ends_with("_ms")).collect();
    for (k, (a, b)) in r1.iter().zip(&r2).enumerate() {
        for &i in &keep {
            assert_eq!(a[i], b[i], "{} at row {k}", h1[i]);
        }
    }
    let summary = json(&served.join("summary.json"));
    assert_eq!(summary["fidelity_assessed"], true);
    assert_eq!(summary["live"]["mode"], "vehicle");
}
