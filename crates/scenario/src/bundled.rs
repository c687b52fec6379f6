//! The scenarios shipped with cuetwin, compiled into the binary so that `cuetwin run urban` and
//! the safety suite work from any folder. Each file keeps its place in the repository's
//! `scenarios/` tree under the virtual folder [`ROOT`] (`<bundled>/faults/leg_stall.toml`), so
//! relative paths inside a scenario (a command file) and the nearest `suite.toml` resolve as
//! they do on disk. A path under [`ROOT`] is never looked up on disk.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

/// The virtual folder of the bundled scenarios (no real folder is called this).
pub const ROOT: &str = "<bundled>";

/// One bundled file: its path below `scenarios/` and its text.
#[derive(Debug, Clone, Copy)]
pub struct BundledFile {
    pub rel_path: &'static str,
    pub text: &'static str,
}

macro_rules! bundled {
    ($($rel:literal),* $(,)?) => {
        &[$(BundledFile { rel_path: $rel, text: include_str!(concat!("../../../scenarios/", $rel)) }),*]
    };
}

/// Every bundled file, sorted by path.
pub const FILES: &[BundledFile] = bundled![
    "drives/city_junctions.toml",
    "drives/country_road.toml",
    "drives/evasive_swerve.toml",
    "drives/motorway_lane_changes.toml",
    "drives/mountain_pass.toml",
    "drives/roundabout_exit.toml",
    "drives/stop_and_go.toml",
    "emergency_braking.toml",
    "faults/command_freeze.toml",
    "faults/leg_runaway.toml",
    "faults/leg_stall.toml",
    "faults/rail_brake.toml",
    "highway.toml",
    "iso3888_double_lane_change.toml",
    "replay/external_washout_surge.toml",
    "replay/washout_surge_commands.csv",
    "slalom.toml",
    "step_surge.toml",
    "suite.toml",
    "urban.toml",
];

/// The path of a bundled file below [`ROOT`], if `path` is one.
fn rel_of(path: &Path) -> Option<String> {
    let rest = path.strip_prefix(ROOT).ok()?;
    let parts: Vec<_> = rest
        .components()
        .map(|c| c.as_os_str().to_str())
        .collect::<Option<_>>()?;
    Some(parts.join("/"))
}

/// Whether `path` names the bundled folder or something in it.
pub fn is_bundled(path: &Path) -> bool {
    path.starts_with(ROOT)
}

/// The text of the bundled file at `path` (under [`ROOT`]).
pub fn text(path: &Path) -> Option<&'static str> {
    let rel = rel_of(path)?;
    FILES.iter().find(|f| f.rel_path == rel).map(|f| f.text)
}

/// The bundled files below the bundled folder `dir` (any depth), as paths under [`ROOT`].
pub fn files_under(dir: &Path) -> Vec<PathBuf> {
    let Some(rel) = rel_of(dir) else {
        return Vec::new();
    };
    let prefix = if rel.is_empty() {
        rel
    } else {
        format!("{rel}/")
    };
    FILES
        .iter()
        .filter(|f| f.rel_path.starts_with(&prefix))
        .map(|f| Path::new(ROOT).join(f.rel_path))
        .collect()
}

/// A bundled scenario's name (`urban`, `faults/leg_stall`): its path below `scenarios/`
/// without `.toml`; the suite defaults are not a scenario.
pub fn scenario_names() -> impl Iterator<Item = &'static str> {
    FILES.iter().filter_map(|f| {
        f.rel_path
            .strip_suffix(".toml")
            .filter(|n| !n.ends_with("suite"))
    })
}

/// The virtual path of the bundled scenario called `name` (with or without `.toml`).
pub fn scenario_path(name: &str) -> Option<PathBuf> {
    let name = name.strip_suffix(".toml").unwrap_or(name);
    scenario_names()
        .any(|n| n == name)
        .then(|| Path::new(ROOT).join(format!("{name}.toml")))
}

/// Whether `path` is a file: a bundled one under [`ROOT`], else one on disk.
pub fn is_file(path: &Path) -> bool {
    match is_bundled(path) {
        true => text(path).is_some(),
        false => path.is_file(),
    }
}

/// Whether `path` is a folder: the bundled folder or one in it (holding some bundled file),
/// else one on disk.
pub fn is_dir(path: &Path) -> bool {
    match is_bundled(path) {
        true => text(path).is_none() && !files_under(path).is_empty(),
        false => path.is_dir(),
    }
}

/// The text of the bundled file at `path`, or `NotFound` naming the fix.
pub fn read(path: &Path) -> std::io::Result<&'static str> {
    text(path).ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::NotFound,
            "no bundled file of that name (`cuetwin scenarios` lists them)",
        )
    })
}

/// The text at `path`: a bundled file's, or the file's on disk.
pub fn read_to_string(path: &Path) -> std::io::Result<Cow<'static, str>> {
    match is_bundled(path) {
        true => read(path).map(Cow::Borrowed),
        false => std::fs::read_to_string(path).map(Cow::Owned),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_file_in_the_repository_is_bundled_with_identical_text() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let mut on_disk = Vec::new();
        let mut stack = vec![root.clone()];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    stack.push(p);
                } else {
                    on_disk.push(p);
                }
            }
        }
        let mut rels: Vec<String> = on_disk
            .iter()
            .map(|p| {
                let r = p.strip_prefix(&root).unwrap();
                r.to_str().unwrap().replace('\\', "/")
            })
            .collect();
        rels.sort();
        let bundled: Vec<_> = FILES.iter().map(|f| f.rel_path.to_string()).collect();
        assert_eq!(rels, bundled);
        for f in FILES {
            let disk = std::fs::read_to_string(root.join(f.rel_path)).unwrap();
            assert_eq!(disk, f.text, "{}", f.rel_path);
        }
    }

    #[test]
    fn bundled_paths_resolve_names_folders_and_relative_files() {
        let p = scenario_path("faults/leg_stall").unwrap();
        assert_eq!(p, Path::new("<bundled>/faults/leg_stall.toml"));
        assert!(text(&p).unwrap().contains("leg_stall"));
        assert_eq!(
            scenario_path("urban.toml").unwrap(),
            Path::new("<bundled>/urban.toml")
        );
        assert!(scenario_path("suite").is_none());
        assert!(scenario_path("../urban").is_none());
        let csv = Path::new(ROOT)
            .join("replay")
            .join("washout_surge_commands.csv");
        assert!(text(&csv).is_some());
        assert_eq!(files_under(Path::new(ROOT)).len(), FILES.len());
        assert_eq!(files_under(&Path::new(ROOT).join("faults")).len(), 4);
        let err = read_to_string(Path::new("<bundled>/nope.toml")).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::NotFound);
    }

    #[test]
    fn files_and_folders_are_told_apart_in_the_bundle_and_on_disk_alike() {
        let faults = Path::new(ROOT).join("faults");
        assert!(is_dir(Path::new(ROOT)) && is_dir(&faults));
        assert!(!is_file(&faults) && !is_dir(&faults.join("leg_stall.toml")));
        assert!(is_file(&faults.join("leg_stall.toml")));
        assert!(!is_file(&faults.join("nope.toml")) && !is_dir(&faults.join("nope")));
        // paths outside the bundle are looked up on disk
        let disk = Path::new(env!("CARGO_MANIFEST_DIR"));
        assert!(is_dir(disk) && !is_file(disk));
        assert!(is_file(&disk.join("Cargo.toml")) && !is_dir(&disk.join("Cargo.toml")));
        assert!(!is_file(&disk.join("faults")) && !is_dir(&disk.join("faults")));
    }
}
