//! Output files that are complete or absent.
//!
//! Every file a command writes goes to `NAME.part` first and is renamed to `NAME` only once it
//! is whole ([`PartFile::commit`], [`OutputSet::commit`]); a `.part` dropped without commit is
//! removed. Output paths must be regular files or absent ([`check_target`]): a FIFO, a device
//! node or a folder under an output's name is refused, never replaced. Every open `.part` is
//! registered, so an interrupt handler can remove them all ([`abandon_all`]) before the process
//! ends, and a commit in progress finishes first (both take the same lock).
//!
//! Every output has exactly one `.part` name: a file staged in an [`OutputSet`] for another
//! writer ([`OutputSet::stage`], e.g. a recording) is `NAME.part`, and that writer's own
//! [`PartFile::create`] of the staging path writes it in place instead of adding a second
//! suffix — a killed process leaves `NAME.part`, which the next run clears
//! ([`clear_outputs`]), never `NAME.part.part`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// Why an output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{}: {problem}; fix: {fix}", path.display())]
    Target {
        path: PathBuf,
        problem: String,
        fix: String,
    },
    #[error("{}: {problem}", path.display())]
    Io { path: PathBuf, problem: String },
}

/// The `.part` files of the process.
struct Registry {
    /// Open now (an interrupt removes them all).
    open: Vec<PathBuf>,
    /// Staged by an [`OutputSet`] for another writer: a [`PartFile::create`] of one of these
    /// writes it in place.
    staged: Vec<PathBuf>,
}

static OPEN: Mutex<Registry> = Mutex::new(Registry {
    open: Vec::new(),
    staged: Vec::new(),
});

fn open_parts() -> MutexGuard<'static, Registry> {
    // a panic while holding the lock leaves the lists themselves intact
    OPEN.lock().unwrap_or_else(|e| e.into_inner())
}

/// How a guard's `.part` came to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// `path.part`, created and registered by the guard's own [`PartFile`].
    Own,
    /// `path.part` staged by an [`OutputSet`] for another writer.
    Staged,
    /// The guard's path is itself a staged `.part`: written in place, registered by its set;
    /// commit leaves it for the set's rename.
    InPlace,
}

/// `path` with `.part` appended to its file name.
pub fn part_path(path: &Path) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".part");
    PathBuf::from(p)
}

/// An output path must be a regular file (it is replaced) or absent; anything else under its
/// name (a folder, a FIFO, a device, a socket) is refused by name.
pub fn check_target(path: &Path) -> Result<(), OutputError> {
    let refuse = |what: &str| OutputError::Target {
        path: path.to_path_buf(),
        problem: format!("is {what}, not a regular file"),
        fix: "name a new file (or a regular file to replace)".into(),
    };
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(OutputError::Io {
            path: path.to_path_buf(),
            problem: e.to_string(),
        }),
        Ok(m) if m.is_file() => Ok(()),
        Ok(m) if m.is_dir() => Err(refuse("a folder")),
        Ok(m) => {
            use std::os::unix::fs::FileTypeExt;
            let t = m.file_type();
            Err(refuse(if t.is_fifo() {
                "a FIFO"
            } else if t.is_char_device() || t.is_block_device() {
                "a device"
            } else if t.is_socket() {
                "a socket"
            } else {
                "a special file"
            }))
        }
    }
}

/// A registered `.part` file and its final name: renamed by [`PartGuard::commit`], removed
/// when dropped uncommitted (and by [`abandon_all`]). For writers that own their `File`
/// (a recording, a video): see [`PartFile::into_file`].
pub struct PartGuard {
    path: PathBuf,
    /// Empty once committed.
    part: PathBuf,
    kind: Kind,
}

impl PartGuard {
    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the bytes go until commit.
    pub fn part(&self) -> &Path {
        &self.part
    }

    fn io(&self, e: std::io::Error) -> OutputError {
        OutputError::Io {
            path: self.part.clone(),
            problem: e.to_string(),
        }
    }

    /// Renames the `.part` to the final name (the caller holds the lock); a file written in
    /// place is already at its name (the staging path), which its set renames.
    fn rename(&mut self, reg: &mut Registry) -> Result<(), OutputError> {
        if self.kind != Kind::InPlace {
            check_target(&self.path)?;
            std::fs::rename(&self.part, &self.path).map_err(|e| self.io(e))?;
            reg.forget(&self.part, self.kind);
        }
        self.part.clear();
        Ok(())
    }

    /// The file is whole (its writer flushed and closed it): rename it to its final name.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        self.rename(&mut open_parts())?;
        Ok(self.path.clone())
    }
}

impl Registry {
    /// `part` is gone (renamed or removed): no longer open, nor staged.
    fn forget(&mut self, part: &Path, kind: Kind) {
        match kind {
            Kind::Own => self.open.retain(|p| p != part),
            Kind::Staged => {
                self.open.retain(|p| p != part);
                self.staged.retain(|p| p != part);
            }
            // its set's entry, which the set forgets
            Kind::InPlace => {}
        }
    }
}

impl Drop for PartGuard {
    fn drop(&mut self) {
        if self.part.as_os_str().is_empty() {
            return;
        }
        let _ = std::fs::remove_file(&self.part);
        open_parts().forget(&self.part, self.kind);
    }
}

/// An output being written: `NAME.part` until [`PartFile::commit`]; removed when dropped
/// uncommitted.
pub struct PartFile {
    guard: PartGuard,
    writer: Option<BufWriter<File>>,
}

impl PartFile {
    /// Checks `path` and its `.part` ([`check_target`]), creates the folder and `path.part`.
    /// A `path` that an [`OutputSet`] staged (a `.part` already) is written in place: its
    /// commit leaves it for the set, which renames it with the rest.
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        check_target(path)?;
        let in_place = open_parts().staged.iter().any(|p| p == path);
        let (part, kind) = if in_place {
            (path.to_path_buf(), Kind::InPlace)
        } else {
            let part = part_path(path);
            check_target(&part)?;
            (part, Kind::Own)
        };
        let io = |p: &Path, e: std::io::Error| OutputError::Io {
            path: p.to_path_buf(),
            problem: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        }
        let mut reg = open_parts();
        let file = File::create(&part).map_err(|e| io(&part, e))?;
        if kind == Kind::Own {
            reg.open.push(part.clone());
        }
        Ok(Self {
            guard: PartGuard {
                path: path.to_path_buf(),
                part,
                kind,
            },
            writer: Some(BufWriter::new(file)),
        })
    }

    /// A `.part` that another writer fills (e.g. a recording written by its own library):
    /// registered and cleaned up like any other, nothing created yet.
    fn staged(path: &Path) -> Result<Self, OutputError> {
        check_target(path)?;
        let part = part_path(path);
        check_target(&part)?;
        let mut reg = open_parts();
        reg.open.push(part.clone());
        reg.staged.push(part.clone());
        Ok(Self {
            guard: PartGuard {
                path: path.to_path_buf(),
                part,
                kind: Kind::Staged,
            },
            writer: None,
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.guard.path
    }

    /// Where the bytes go until commit.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("present until commit")
    }

    fn io(&self, e: std::io::Error) -> OutputError {
        self.guard.io(e)
    }

    /// Flushes, syncs and closes the `.part` (the expensive half of a commit, done outside the
    /// lock).
    fn finish_writing(&mut self) -> Result<(), OutputError> {
        let Some(mut w) = self.writer.take() else {
            // staged, or already sealed
            return Ok(());
        };
        w.flush().map_err(|e| self.io(e))?;
        let file = w.into_inner().map_err(|e| self.io(e.into_error()))?;
        file.sync_all().map_err(|e| self.io(e))
    }

    /// The file is whole: rename it to its final name.
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        self.finish_writing()?;
        let guard = std::mem::replace(
            &mut self.guard,
            PartGuard {
                path: PathBuf::new(),
                part: PathBuf::new(),
                kind: Kind::Own,
            },
        );
        guard.commit()
    }

    /// The open `.part` as a plain `File` (for a writer that must own it) and the guard that
    /// renames it on commit or removes it when dropped.
    pub fn into_file(mut self) -> Result<(File, PartGuard), OutputError> {
        let w = self.writer.take().expect("a created part file");
        let file = w.into_inner().map_err(|e| self.io(e.into_error()))?;
        let guard = std::mem::replace(
            &mut self.guard,
            PartGuard {
                path: PathBuf::new(),
                part: PathBuf::new(),
                kind: Kind::Own,
            },
        );
        Ok((file, guard))
    }
}

/// Writes `bytes` to `path` through a `.part` file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<PathBuf, OutputError> {
    let mut f = PartFile::create(path)?;
    f.writer().write_all(bytes).map_err(|e| f.io(e))?;
    f.commit()
}

/// The outputs of one command: each written as `.part`, all renamed together by
/// [`OutputSet::commit`], so an interrupted or failing command leaves none of them.
#[derive(Default)]
pub struct OutputSet {
    files: Vec<PartFile>,
}

impl OutputSet {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a file whose bytes are all known now.
    pub fn add(&mut self, path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
        let mut f = PartFile::create(path)?;
        f.writer().write_all(bytes).map_err(|e| f.io(e))?;
        self.files.push(f);
        Ok(())
    }

    /// Adds a file written by `write`.
    pub fn add_with(
        &mut self,
        path: &Path,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), OutputError> {
        let mut f = PartFile::create(path)?;
        write(f.writer()).map_err(|e| f.io(e))?;
        self.files.push(f);
        Ok(())
    }

    /// Reserves `path` for a file that another writer produces: returns the staging path it
    /// must write to (`path.part`, complete when that writer returns); renamed with the rest.
    /// A writer that writes it through [`PartFile::create`] writes it in place (one `.part`).
    pub fn stage(&mut self, path: &Path) -> Result<PathBuf, OutputError> {
        let f = PartFile::staged(path)?;
        let part = f.guard.part.clone();
        self.files.push(f);
        Ok(part)
    }

    /// Flushes and closes every file now (no handle stays open), leaving the renames for
    /// [`OutputSet::commit`]: a command with many sets commits them all at its end.
    pub fn seal(&mut self) -> Result<(), OutputError> {
        for f in &mut self.files {
            f.finish_writing()?;
        }
        Ok(())
    }

    /// Renames every file to its final name, in the order added; an interrupt waits for it.
    pub fn commit(mut self) -> Result<Vec<PathBuf>, OutputError> {
        for f in &mut self.files {
            f.finish_writing()?;
        }
        let mut reg = open_parts();
        let mut done = Vec::new();
        for f in &mut self.files {
            f.guard.rename(&mut reg)?;
            done.push(f.guard.path.clone());
        }
        Ok(done)
    }
}

/// Removes `names` (and their `.part`s) from `dir`: an earlier run's outputs must not stay
/// beside a new run's as if they were its own. Other files are left alone; a name that is not a
/// regular file is refused ([`check_target`]). (`NAME.part.part`, which a killed run of an
/// older version left beside a recording, goes too.)
pub fn clear_outputs(dir: &Path, names: &[&str]) -> Result<(), OutputError> {
    for name in names {
        let p = dir.join(name);
        for p in [p.clone(), part_path(&p), part_path(&part_path(&p))] {
            check_target(&p)?;
            match std::fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(OutputError::Io {
                        path: p,
                        problem: e.to_string(),
                    })
                }
            }
        }
    }
    Ok(())
}

/// Removes every open `.part` file and returns how many there were: for an interrupt handler,
/// just before the process ends. A commit in progress finishes first.
pub fn abandon_all() -> usize {
    let mut open = open_parts();
    let n = open.open.len();
    for p in open.open.drain(..) {
        let _ = std::fs::remove_file(p);
    }
    open.staged.clear();
    // keep the lock: the process ends, and no new .part may appear meanwhile
    std::mem::forget(open);
    n
}
