//! What an interrupt handler does: every open `.part` is removed, whoever writes it. (Its own
//! test binary: `abandon_all` keeps the registry locked for the rest of the process.)

use std::io::Write;

use output::{abandon_all, part_path, OutputSet, PartFile};

#[test]
fn abandoning_removes_created_owned_staged_and_sealed_parts_and_leaves_committed_files() {
    let dir = tempfile::tempdir().unwrap();
    let done = dir.path().join("done.json");
    output::write_atomic(&done, b"{}").unwrap();
    let mut created = PartFile::create(&dir.path().join("a.csv")).unwrap();
    created.writer().write_all(b"t_s\n").unwrap();
    let (_file, owned) = PartFile::create(&dir.path().join("b.mp4"))
        .unwrap()
        .into_file()
        .unwrap();
    let mut set = OutputSet::new();
    let staging = set.stage(&dir.path().join("run.mcap")).unwrap();
    let mut inner = PartFile::create(&staging).unwrap();
    inner.writer().write_all(b"mcap").unwrap();
    let mut sealed = OutputSet::new();
    sealed.add(&dir.path().join("summary.json"), b"{}").unwrap();
    sealed.seal().unwrap();
    let parts = [
        part_path(&dir.path().join("a.csv")),
        owned.part().to_path_buf(),
        // the recorder writes the staging path itself: one `.part`
        staging.clone(),
        part_path(&dir.path().join("summary.json")),
    ];
    assert!(parts.iter().all(|p| p.exists()));
    assert!(!part_path(&staging).exists());
    // a.csv, b.mp4, the staged run.mcap (which the recorder writes), summary.json
    assert_eq!(abandon_all(), 4);
    assert!(parts.iter().all(|p| !p.exists()), "{parts:?}");
    assert_eq!(std::fs::read(&done).unwrap(), b"{}");
    std::mem::forget((created, owned, set, inner, sealed));
}
