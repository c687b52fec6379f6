//! Every documented command, run from a folder outside the repository: nothing may depend on
//! the working directory (the bundled mechanism and scenarios are compiled in; a run's
//! recording carries its URDF).

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use common::{fails, scratch, succeeds};

/// `cuetwin` started in `dir`.
fn cuetwin_in(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cuetwin"));
    c.current_dir(dir);
    c
}

/// The README's commands table: the command column of every row, up to its first optional
/// `[…]` part (so `cuetwin study feasibility [--json]` is `cuetwin study feasibility`).
fn documented_commands() -> BTreeSet<String> {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    readme
        .lines()
        .filter_map(|l| l.strip_prefix("| `cuetwin "))
        .map(|l| {
            let code = &l[..l.find('`').unwrap()];
            let head = code.split(" [").next().unwrap();
            format!("cuetwin {}", head.trim())
        })
        .collect()
}

/// Each documented command and the invocations (cheap: short durations, small frames) that
/// exercise it, as shell words (`"…"` quotes one word); run in this order, later ones reading
/// earlier ones' outputs. Paths are the documented ones (`scenarios/…`) or bundled names:
/// none exists in the folder they run in.
#[rustfmt::skip]
const INVOCATIONS: &[(&str, &[&str])] = &[
    ("cuetwin scenarios", &["scenarios --json"]),
    ("cuetwin run SCENARIO", &[
        "run urban --strategy normal --constraints legs --preview decay:2.5 --duration 1 --out ideal",
        "run scenarios/step_surge.toml --mca classical --no-rails --soft --plant-lag 0.05 --duration 1 --out classical",
    ]),
    ("cuetwin run … --check-reach", &["run slalom --duration 1 --check-reach --out reach"]),
    ("cuetwin run SCENARIO --plant twin\\|both", &[
        "run step_surge --plant both --duration 1.5 --fault rail_brake:x@1 --out twin",
    ]),
    ("cuetwin run … --render", &[
        "run faults/leg_stall --plant both --duration 1 --render --camera top --size 160x90 --fps 5 --msaa 1 --out rendered",
    ]),
    ("cuetwin render DIR", &[
        "render twin --video side.mp4 --frames frames --camera side --fps 5 --size 160x90 --ghost --aa fxaa",
    ]),
    ("cuetwin report DIR", &["report twin"]),
    ("cuetwin inspect DIR/run.mcap", &["inspect twin/run.mcap"]),
    ("cuetwin mechanism", &["mechanism --json"]),
    ("cuetwin mechanism --pose \"x=0.1 z=0.05 pitch=5 rail_x=0.5\"", &[
        "mechanism --pose \"x=0.1 z=0.05 pitch=5 rail_x=0.5\" --twist \"vx=0.1 wy=5\" --json",
    ]),
    ("cuetwin replay COMMANDS", &[
        "replay scenarios/replay/washout_surge_commands.csv --vehicle scenarios/step_surge.toml --plant both --stop-on-breach --out replay --render --size 160x90 --fps 2 --msaa 1",
    ]),
    ("cuetwin check", &[
        "check scenarios/faults --shard 1/2 --json s1.json --junit s1.xml --out c1",
        "check scenarios/faults --shard 2/2 --json s2.json --out c2",
    ]),
    ("cuetwin check merge A.json B.json …", &["check merge s1.json s2.json --junit all.xml --json all.json"]),
    ("cuetwin study feasibility", &[
        "study feasibility --duration 0.3 --json",
        "study feasibility --plant-lag 0.1 --qp clarabel --duration 0.1",
    ]),
    ("cuetwin study feasibility --plant twin", &["study feasibility --plant twin --duration 0.2"]),
    ("cuetwin study horizon", &["study horizon --duration 0.3 --json"]),
    ("cuetwin study moves", &["study moves --duration 0.3"]),
    ("cuetwin study fidelity", &[
        "study fidelity --duration 0.5 --json",
        "study fidelity --ablation --duration 0.3",
    ]),
    ("cuetwin study tune", &[
        "study tune --duration 0.2 --json",
        "study tune --duration 0.2 --shard 1/2 --out tune1.json",
        "study tune --duration 0.2 --shard 2/2 --out tune2.json",
    ]),
    ("cuetwin study tune merge FILES…", &["study tune merge tune1.json tune2.json --json"]),
    ("cuetwin study margin", &["study margin --constraints legs --duration 0.3 --json"]),
    ("cuetwin study optimum", &["study optimum step_surge --duration 1 --plant both --out optimum"]),
    ("cuetwin bench", &[
        "bench --constraints legs --duration 0.3 --json",
        "bench --backends active-set,clarabel --duration 0.1",
    ]),
    ("cuetwin bench --plant twin", &["bench --plant twin --duration 0.3"]),
    ("cuetwin bench --render", &["bench --render --frames 2"]),
    ("cuetwin bench --crosscheck", &["bench --crosscheck --every 10 --duration 0.2"]),
    ("cuetwin bench --export-qps DIR", &["bench --export-qps qps --scenario scenarios/slalom.toml --duration 0.3"]),
    ("cuetwin bench --random-qps N", &["bench --random-qps 20 --seed 3 --json"]),
    ("cuetwin fuzz", &["fuzz scenario packet --count 20 --seed 1 --start 0 --json"]),
];

/// Shell words: split at spaces, `"…"` one word without its quotes.
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, part) in line.split('"').enumerate() {
        if i % 2 == 1 {
            out.push(part.to_string());
        } else {
            out.extend(part.split_whitespace().map(str::to_string));
        }
    }
    out
}

#[test]
fn every_documented_command_works_from_a_folder_outside_the_repository() {
    let dir = scratch("anywhere", "documented");
    let covered: BTreeSet<String> = INVOCATIONS.iter().map(|(k, _)| k.to_string()).collect();
    let mut documented = documented_commands();
    // exercised by the live-loop step below
    for live in [
        "cuetwin serve",
        "cuetwin send COMMANDS \\| --vehicle SCENARIO",
    ] {
        assert!(
            documented.remove(live),
            "README no longer documents `{live}`"
        );
    }
    // failing cases are rendered: the step after the table
    assert!(documented.remove("cuetwin check … --render-failures"));
    assert_eq!(
        documented, covered,
        "every documented command has an invocation here"
    );
    for (_, runs) in INVOCATIONS {
        for line in *runs {
            // a judging command completes with its verdict: 0 passed, 1 failed (an injected
            // fault, a breach the safe stop caught), never 2 (could not run)
            let judging = ["run ", "replay ", "check "]
                .iter()
                .any(|c| line.starts_with(c));
            let o = cuetwin_in(&dir).args(words(line)).output().unwrap();
            let ok = o.status.success() || (judging && o.status.code() == Some(1));
            assert!(
                ok,
                "{line}: {:?} {}",
                o.status,
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
    for f in [
        "twin/report.html",
        "rendered/review.mp4",
        "side.mp4",
        "frames/frame_00000.png",
        "replay/review.mp4",
        "all.xml",
        "qps/qps.json",
        "optimum/step_surge/run.mcap",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    // the recording carries the mechanism even though its file is not here
    let urdf = record::attachment(&dir.join("twin/run.mcap"), "mechanism.urdf")
        .unwrap()
        .expect("mechanism.urdf attached");
    assert_eq!(urdf, mechanism::BUNDLED_URDF.as_bytes());
    // a case that cannot track to 0.1 mm: a failing case, rendered and reported
    let strict = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/step_surge.toml"),
    )
    .unwrap()
    .replace("[check]\n", "[check]\nmax_tracking_error_m = 0.0001\n");
    std::fs::create_dir_all(dir.join("strict")).unwrap();
    std::fs::write(dir.join("strict/step_surge.toml"), strict).unwrap();
    let o = cuetwin_in(&dir)
        .args(["check", "strict", "--duration", "3", "--out", "failing"])
        .args(["--render-failures"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in [
        "failing/step_surge/review.mp4",
        "failing/step_surge/report.html",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    live_loop_from(&dir);
}

/// `serve --lockstep` and `send` of the documented command file, both from `dir`.
fn live_loop_from(dir: &Path) {
    let (child, addr) = common::serve_in(dir, &["--lockstep", "--out", "live"]);
    succeeds(cuetwin_in(dir).args([
        "send",
        "scenarios/replay/washout_surge_commands.csv",
        "--lockstep",
        "--to",
        &addr,
    ]));
    let o = child.wait_with_output().unwrap();
    assert!(
        matches!(o.status.code(), Some(0 | 1)),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(dir.join("live/run.mcap").is_file());
}

#[test]
fn a_missing_file_is_named_with_the_os_error_once() {
    let dir = scratch("anywhere", "missing");
    let err = fails(cuetwin_in(&dir).args(["mechanism", "--urdf", "nope.urdf"]));
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    // a scenario argument is a file, a bundled name or a case id: the error says all three once
    let err = fails(cuetwin_in(&dir).args(["run", "nope.toml"]));
    assert_eq!(err.matches("no such file or folder").count(), 1, "{err}");
    assert_eq!(err.matches("nope.toml").count(), 1, "{err}");
}

#[test]
fn a_file_on_disk_wins_over_the_bundled_scenario_of_the_same_name() {
    let dir = scratch("anywhere", "shadow");
    let mine = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/step_surge.toml"),
    )
    .unwrap()
    .replace("name = \"step_surge\"", "name = \"my_surge\"");
    std::fs::create_dir_all(dir.join("scenarios")).unwrap();
    std::fs::write(dir.join("scenarios/step_surge.toml"), mine).unwrap();
    succeeds(cuetwin_in(&dir).args([
        "run",
        "scenarios/step_surge.toml",
        "--duration",
        "0.5",
        "--out",
        "a",
    ]));
    succeeds(cuetwin_in(&dir).args(["run", "step_surge", "--duration", "0.5", "--out", "b"]));
    let name = |d: &str| common::json(&dir.join(d).join("summary.json"))["scenario"].clone();
    assert_eq!(name("a"), "my_surge");
    assert_eq!(name("b"), "step_surge");
}
