//! Commands run from a folder outside the repository: nothing may depend on the working
//! directory (the bundled mechanism is compiled in; a run's recording carries its URDF).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{fails, scratch, succeeds};

fn repo(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(path)
        .display()
        .to_string()
}

/// `cuetwin` started in `dir`.
fn cuetwin_in(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cuetwin"));
    c.current_dir(dir);
    c
}

#[test]
fn run_replay_mechanism_and_report_work_from_a_folder_outside_the_repository() {
    let dir: PathBuf = scratch("anywhere", "commands");
    let out = dir.join("run");
    succeeds(cuetwin_in(&dir).args(["mechanism"]));
    succeeds(cuetwin_in(&dir).args([
        "run",
        &repo("scenarios/step_surge.toml"),
        "--plant",
        "both",
        "--duration",
        "1",
        "--check-reach",
        "--out",
        "run",
    ]));
    // the recording carries the mechanism even though its file is not here
    let urdf = record::attachment(&out.join("run.mcap"), "mechanism.urdf")
        .unwrap()
        .expect("mechanism.urdf attached");
    assert_eq!(urdf, mechanism::BUNDLED_URDF.as_bytes());
    succeeds(cuetwin_in(&dir).args(["report", "run"]));
    assert!(out.join("report.html").is_file());
    succeeds(cuetwin_in(&dir).args([
        "replay",
        &repo("scenarios/replay/washout_surge_commands.csv"),
        "--out",
        "replay",
    ]));
    assert!(dir.join("replay/summary.json").is_file());
}

#[test]
fn a_missing_file_is_named_with_the_os_error_once() {
    let dir = scratch("anywhere", "missing");
    let err = fails(cuetwin_in(&dir).args(["mechanism", "--urdf", "nope.urdf"]));
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let err = fails(cuetwin_in(&dir).args(["run", "nope.toml"]));
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    assert!(err.contains("nope.toml"), "{err}");
}
