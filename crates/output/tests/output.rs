//! Outputs are complete or absent, and never replace a special file.

use std::ffi::CString;
use std::io::Write;
use std::path::Path;

use output::{check_target, clear_outputs, part_path, write_atomic, OutputSet, PartFile};

#[test]
fn an_uncommitted_part_file_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("summary.json");
    {
        let mut f = PartFile::create(&p).unwrap();
        f.writer().write_all(b"{\"half\":").unwrap();
        assert!(part_path(&p).exists());
    }
    assert!(!p.exists() && !part_path(&p).exists());
}

#[test]
fn a_committed_file_has_exactly_its_bytes_and_no_part_remains() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a/b/timeseries.csv");
    write_atomic(&p, b"t_s\n0.00\n").unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"t_s\n0.00\n");
    assert!(!part_path(&p).exists());
}

#[test]
fn an_output_set_appears_only_when_committed_and_vanishes_when_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.json"), dir.path().join("b.csv"));
    let mut set = OutputSet::new();
    set.add(&a, b"1").unwrap();
    set.add_with(&b, |w: &mut dyn Write| w.write_all(b"2"))
        .unwrap();
    assert!(!a.exists() && !b.exists());
    set.commit().unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), b"1");
    assert_eq!(std::fs::read(&b).unwrap(), b"2");
    let mut set = OutputSet::new();
    let c = dir.path().join("c.json");
    set.add(&c, b"3").unwrap();
    drop(set);
    assert!(!c.exists() && !part_path(&c).exists());
}

#[test]
fn a_fifo_a_device_and_a_folder_are_refused_by_name_and_left_as_they_are() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("review.mp4");
    let c = CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    for (p, what) in [
        (fifo.clone(), "a FIFO"),
        ("/dev/full".into(), "a device"),
        (dir.path().to_path_buf(), "a folder"),
    ] {
        let e = write_atomic(&p, b"x").unwrap_err().to_string();
        assert!(
            e.contains(what) && e.contains(&p.display().to_string()),
            "{e}"
        );
        assert!(check_target(&p).is_err());
    }
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    assert!(std::fs::metadata("/dev/full")
        .unwrap()
        .file_type()
        .is_char_device());
}

#[test]
fn clearing_removes_only_the_named_outputs() {
    let dir = tempfile::tempdir().unwrap();
    for n in ["summary.json", "run.mcap.part", "notes.txt"] {
        std::fs::write(dir.path().join(n), "old").unwrap();
    }
    clear_outputs(dir.path(), &["summary.json", "run.mcap"]).unwrap();
    assert!(!dir.path().join("summary.json").exists());
    assert!(!dir.path().join("run.mcap.part").exists());
    assert!(dir.path().join("notes.txt").exists());
}

#[test]
fn a_staged_file_is_renamed_with_the_set_or_removed_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.mcap");
    let mut set = OutputSet::new();
    let staging = set.stage(&p).unwrap();
    // the other writer (e.g. the recorder) writes the staging path through its own part file
    let mut f = PartFile::create(&staging).unwrap();
    f.writer().write_all(b"mcap").unwrap();
    f.commit().unwrap();
    assert!(!p.exists());
    set.commit().unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"mcap");
    assert!(!staging.exists() && !part_path(&staging).exists());
    let q = dir.path().join("other.mcap");
    let mut set = OutputSet::new();
    let staging = set.stage(&q).unwrap();
    std::fs::write(&staging, b"half").unwrap();
    drop(set);
    assert!(!q.exists() && !staging.exists());
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn a_staged_output_written_through_its_writers_own_part_file_has_exactly_one_part_suffix() {
    // what `run` and `check` do with a recording: the set stages run.mcap, the recorder
    // creates its own part file at the staging path and owns the File
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.mcap");
    let mut set = OutputSet::new();
    set.add(&dir.path().join("summary.json"), b"{}").unwrap();
    let staging = set.stage(&p).unwrap();
    assert_eq!(staging, dir.path().join("run.mcap.part"));
    let (mut file, guard) = PartFile::create(&staging).unwrap().into_file().unwrap();
    file.write_all(b"mcap half").unwrap();
    // a SIGKILL now leaves what is on disk now: one `.part` per output, none doubled
    assert_eq!(listing(dir.path()), ["run.mcap.part", "summary.json.part"]);
    file.write_all(b" and whole").unwrap();
    drop(file);
    assert_eq!(guard.commit().unwrap(), staging);
    assert_eq!(listing(dir.path()), ["run.mcap.part", "summary.json.part"]);
    set.commit().unwrap();
    assert_eq!(listing(dir.path()), ["run.mcap", "summary.json"]);
    assert_eq!(std::fs::read(&p).unwrap(), b"mcap half and whole");
}

#[test]
fn a_staged_output_whose_writer_fails_leaves_no_part_of_any_suffix() {
    let dir = tempfile::tempdir().unwrap();
    let mut set = OutputSet::new();
    let staging = set.stage(&dir.path().join("run.mcap")).unwrap();
    let mut inner = PartFile::create(&staging).unwrap();
    inner.writer().write_all(b"half").unwrap();
    assert_eq!(listing(dir.path()), ["run.mcap.part"]);
    // the recorder fails: its part goes, and the set's with it
    drop(inner);
    assert!(listing(dir.path()).is_empty());
    drop(set);
    assert!(listing(dir.path()).is_empty());
}

#[test]
fn clearing_removes_a_doubled_part_an_older_version_left() {
    let dir = tempfile::tempdir().unwrap();
    for n in ["run.mcap.part.part", "run.mcap.part", "notes.txt"] {
        std::fs::write(dir.path().join(n), b"x").unwrap();
    }
    clear_outputs(dir.path(), &["run.mcap"]).unwrap();
    assert_eq!(listing(dir.path()), ["notes.txt"]);
}

#[test]
fn a_fifo_under_the_part_name_is_refused_not_opened() {
    // opening a FIFO for writing would block forever
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("report.html");
    let c = CString::new(part_path(&p).as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    let e = write_atomic(&p, b"x").unwrap_err().to_string();
    assert!(
        e.contains("a FIFO") && e.contains("report.html.part"),
        "{e}"
    );
    assert!(!p.exists());
}

#[test]
fn a_guard_renames_the_file_its_writer_owned() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("review.mp4");
    let (mut file, guard) = PartFile::create(&p).unwrap().into_file().unwrap();
    file.write_all(b"mp4").unwrap();
    drop(file);
    assert!(guard.part().exists() && !p.exists());
    guard.commit().unwrap();
    assert_eq!(std::fs::read(&p).unwrap(), b"mp4");
    let q = dir.path().join("other.mp4");
    let (_file, guard) = PartFile::create(&q).unwrap().into_file().unwrap();
    let part = guard.part().to_path_buf();
    drop(guard);
    assert!(!part.exists() && !q.exists());
}
