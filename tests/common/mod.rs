//! Helpers shared by the end-to-end tests: the binary, a scratch folder, JSON files.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `cuetwin` binary, run from the repository root.
pub fn cuetwin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_cuetwin"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// Runs the command, which must exit 0 (else the test fails with its stderr).
pub fn succeeds(c: &mut Command) -> std::process::Output {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

/// Runs the command, which must fail; its stderr.
pub fn fails(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh, empty scratch folder for test `name` of suite `suite`.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cuetwin-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A CSV file's rows as (header, cells).
pub fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}
