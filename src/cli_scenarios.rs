//! Scenario arguments: a file or folder on disk, else a bundled scenario by name (`urban`,
//! `faults/leg_stall`) or by its repository path (`scenarios/urban.toml`, `scenarios/`), so
//! the documented commands work from any folder. `cuetwin scenarios` lists the bundled ones.

use std::path::{Component, Path, PathBuf};

use anyhow::{bail, Result};
use scenario::{bundled, Scenario};

/// A scenario argument: a file or folder (on disk or bundled), or a bundled case by the id
/// `check` prints (`fault_leg_stall`, `urban@soft`).
pub enum Target {
    Path(PathBuf),
    Case(Box<eval::Case>),
}

/// What `arg` names, or an error with the nearest bundled names ("did you mean …").
pub fn target(arg: &Path) -> Result<Target> {
    let p = resolve(arg);
    if bundled::is_file(&p) || bundled::is_dir(&p) {
        return Ok(Target::Path(p));
    }
    if let Some(case) = arg
        .to_str()
        .map(eval::suite::bundled_case)
        .transpose()?
        .flatten()
    {
        return Ok(Target::Case(Box::new(case)));
    }
    let near = arg
        .to_str()
        .map(eval::suite::suggestions)
        .unwrap_or_default();
    let hint = match near.as_slice() {
        [] => String::new(),
        [one] => format!("did you mean `{one}`? "),
        many => format!("did you mean one of `{}`? ", many.join("`, `")),
    };
    bail!(
        "{}: no such file or folder, bundled scenario or case id; {hint}fix: `cuetwin scenarios` lists the bundled scenarios, `cuetwin check` prints the case ids",
        arg.display()
    )
}

/// Whether a folder on disk holds a scenario (a `*.toml`, a few levels down at most): one
/// that holds none (a run's output folder) never hides a bundled scenario of its name.
fn holds_scenario(dir: &Path, depth: usize) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return true; // unreadable: let the loader say why
    };
    entries.flatten().take(10_000).any(|e| {
        let p = e.path();
        match p.is_dir() {
            true => depth > 0 && holds_scenario(&p, depth - 1),
            false => p.extension().is_some_and(|x| x == "toml"),
        }
    })
}

/// Where a scenario argument is read from: `arg` itself when it exists on disk (a folder only
/// if it holds a scenario), else the bundled file or folder it names, else `arg` (whose loader
/// then reports it missing).
pub fn resolve(arg: &Path) -> PathBuf {
    let shadow = arg.is_dir() && !holds_scenario(arg, 3);
    if (arg.exists() && !shadow) || bundled::is_bundled(arg) {
        return arg.to_path_buf();
    }
    if let Some(p) = arg.to_str().and_then(bundled::scenario_path) {
        return p;
    }
    let mut parts = arg.components();
    let mut first = parts.next();
    while first == Some(Component::CurDir) {
        first = parts.next();
    }
    if first != Some(Component::Normal("scenarios".as_ref())) {
        return arg.to_path_buf();
    }
    let inside = Path::new(bundled::ROOT).join(parts.as_path());
    if bundled::is_file(&inside) || bundled::is_dir(&inside) {
        inside
    } else {
        arg.to_path_buf()
    }
}

/// Several scenario arguments, each [`resolve`]d.
pub fn resolve_all(args: &[PathBuf]) -> Vec<PathBuf> {
    args.iter().map(|a| resolve(a)).collect()
}

/// `cuetwin scenarios`: every bundled scenario with its duration and description.
pub fn list(json: bool) -> Result<()> {
    let mut rows = Vec::new();
    for name in bundled::scenario_names() {
        let path = bundled::scenario_path(name).expect("a bundled name");
        let scen = Scenario::load(&path)?;
        rows.push((name, scen));
    }
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|(name, s)| {
                serde_json::json!({
                    "name": name,
                    "duration_s": s.duration_s,
                    "external_commands": s.commands.is_some(),
                    "variants": s.variants.len(),
                    "description": s.description,
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("| name | duration, s | description |");
    println!("| --- | ---: | --- |");
    for (name, s) in &rows {
        println!("| {name} | {:.1} | {} |", s.duration_s, s.description);
    }
    println!(
        "\nRun one with `cuetwin run NAME`; `cuetwin check` runs the bundled suite (all of them)."
    );
    Ok(())
}
