//! Scenario arguments: a file or folder on disk, else a bundled scenario by name (`urban`,
//! `faults/leg_stall`) or by its repository path (`scenarios/urban.toml`, `scenarios/`), so
//! the documented commands work from any folder. `cuetwin scenarios` lists the bundled ones.

use std::path::{Component, Path, PathBuf};

use anyhow::Result;
use scenario::{bundled, Scenario};

/// Where a scenario argument is read from: `arg` itself when it exists on disk, else the
/// bundled file or folder it names, else `arg` (whose loader then reports it missing).
pub fn resolve(arg: &Path) -> PathBuf {
    if arg.exists() || bundled::is_bundled(arg) {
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
