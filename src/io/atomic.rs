//! Atomic output: write to a hidden temporary file beside the target, rename on success.
//!
//! A run that fails or is interrupted leaves any earlier output untouched and no
//! partial file behind: every temporary file is listed in a process-wide registry, which
//! a signal handler empties with [`remove_pending_files`] before the process exits.
//! [`commit_all`] renames a run's files while holding that registry, so an interrupt
//! sees either all of them committed or none.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use crate::error::{Error, Result};

/// Temporary files not yet committed or removed.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn registry() -> MutexGuard<'static, Vec<PathBuf>> {
    PENDING.lock().unwrap_or_else(|e| e.into_inner())
}

fn remove_with_sidecars(tmp: &Path) {
    if tmp.is_dir() {
        let _ = std::fs::remove_dir_all(tmp);
        return;
    }
    let _ = std::fs::remove_file(tmp);
    // GDAL may leave sidecars next to the temporary file: its .aux.xml, and SQLite's
    // journals of a GeoPackage interrupted mid-transaction.
    for suffix in [".aux.xml", "-journal", "-wal", "-shm", ".ovr.tmp", ".ovr"] {
        let mut side = tmp.to_path_buf().into_os_string();
        side.push(suffix);
        let _ = std::fs::remove_file(side);
    }
}

/// Child processes writing pending outputs (Chromium printing the PDF): killed by
/// [`remove_pending_files`], so none writes after the cleanup.
static CHILDREN: Mutex<Vec<std::process::Child>> = Mutex::new(Vec::new());

fn children() -> MutexGuard<'static, Vec<std::process::Child>> {
    CHILDREN.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `cmd` to completion (stdout discarded), returning its status and stderr; while
/// it runs it is registered, so that an interrupt kills it before removing the files.
///
/// # Errors
/// When it cannot be started or waited for.
pub fn run_tracked(
    cmd: &mut std::process::Command,
) -> std::io::Result<(std::process::ExitStatus, String)> {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn()?;
    let mut err = child.stderr.take();
    let id = child.id();
    children().push(child);
    let mut text = String::new();
    if let Some(e) = err.as_mut() {
        let _ = e.read_to_string(&mut text);
    }
    let child = {
        let mut c = children();
        c.iter()
            .position(|c| c.id() == id)
            .map(|i| c.swap_remove(i))
    };
    match child {
        Some(mut c) => Ok((c.wait()?, text)),
        None => Err(std::io::Error::other("the process was stopped")),
    }
}

/// Registers a temporary file or folder that is not a [`PendingFile`] (a scratch
/// folder), so that an interrupt removes it.
pub fn register_temporary(path: &Path) {
    registry().push(path.to_path_buf());
}

/// Removes a temporary registered with [`register_temporary`], and forgets it.
pub fn remove_temporary(path: &Path) {
    remove_with_sidecars(path);
    registry().retain(|p| p != path);
}

/// Deletes every temporary file not yet committed, and keeps the registry locked so no
/// commit can follow: for a signal handler that exits right after. A batch's site runs
/// ([`crate::io::sites::child_runs`]) are stopped and waited for first; other registered child
/// processes are killed.
pub fn remove_pending_files() {
    // A batch's sites: each removes its own partial files on SIGTERM.
    crate::io::sites::child_runs::stop_all(std::time::Duration::from_secs(60));
    for c in children().iter_mut() {
        let _ = c.kill();
        let _ = c.wait();
    }
    let mut reg = registry();
    for tmp in reg.drain(..) {
        remove_with_sidecars(&tmp);
    }
    std::mem::forget(reg);
    // Folders this run made for its outputs, deepest first: gone once empty.
    let mut made = made_folders();
    for dir in made.drain(..).rev() {
        let _ = std::fs::remove_dir(dir);
    }
    std::mem::forget(made);
}

/// Folders made by [`NewFolders::create`] and not yet kept.
static MADE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn made_folders() -> MutexGuard<'static, Vec<PathBuf>> {
    MADE.lock().unwrap_or_else(|e| e.into_inner())
}

/// An output folder made for a run (with any parents it needed): a run that fails or
/// is refused after making it leaves no folder behind. Dropped without
/// [`NewFolders::keep`], every folder it made is removed again if it is empty (a folder
/// that holds anything, such as an earlier run's files, is left as it is); an interrupt
/// does the same through [`remove_pending_files`].
#[derive(Debug)]
#[must_use = "dropping it removes the folders it made"]
pub struct NewFolders {
    made: Vec<PathBuf>,
}

impl NewFolders {
    /// Creates `dir` and its missing parents, remembering those that did not exist.
    ///
    /// # Errors
    /// [`Error::Write`] when a folder cannot be made.
    pub fn create(dir: &Path) -> Result<Self> {
        let mut missing: Vec<PathBuf> = dir
            .ancestors()
            .filter(|a| !a.as_os_str().is_empty())
            .take_while(|a| !a.exists())
            .map(Path::to_path_buf)
            .collect();
        missing.reverse();
        std::fs::create_dir_all(dir).map_err(|e| Error::Write {
            path: dir.to_path_buf(),
            message: format!("cannot create the folder: {e}"),
        })?;
        made_folders().extend(missing.iter().cloned());
        Ok(NewFolders { made: missing })
    }

    /// The run succeeded: its folders stay.
    pub fn keep(mut self) {
        let mine = std::mem::take(&mut self.made);
        made_folders().retain(|p| !mine.contains(p));
    }
}

impl Drop for NewFolders {
    fn drop(&mut self) {
        let mut reg = made_folders();
        for dir in self.made.iter().rev() {
            let _ = std::fs::remove_dir(dir);
            reg.retain(|p| p != dir);
        }
    }
}

/// Commits several files as one step: no signal cleanup can run between their renames.
///
/// # Errors
/// [`Error::Write`] for the first rename that fails; the files not yet renamed are removed.
pub fn commit_all(files: Vec<PendingFile>) -> Result<()> {
    let mut files = files;
    let result = {
        let mut reg = registry();
        files.iter_mut().try_for_each(|f| f.rename_locked(&mut reg))
    };
    drop(files);
    result
}

/// A file being written: lives at [`PendingFile::path`] until [`PendingFile::commit`]
/// renames it onto the target; dropped uncommitted, it is deleted.
#[derive(Debug)]
pub struct PendingFile {
    tmp: PathBuf,
    target: PathBuf,
    committed: bool,
}

impl PendingFile {
    /// Prepares to write `target`.
    ///
    /// # Errors
    /// [`Error::Write`] when the target's folder does not exist.
    pub fn new(target: &Path) -> Result<Self> {
        let name = target.file_name().ok_or_else(|| Error::Write {
            path: target.to_path_buf(),
            message: "not a file name".into(),
        })?;
        let dir = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        if !dir.is_dir() {
            return Err(Error::Write {
                path: target.to_path_buf(),
                message: format!("folder {} does not exist; create it first", dir.display()),
            });
        }
        let tmp = dir.join(format!(
            ".{}.partial-{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let _ = std::fs::remove_file(&tmp);
        registry().push(tmp.clone());
        Ok(PendingFile {
            tmp,
            target: target.to_path_buf(),
            committed: false,
        })
    }

    /// As [`PendingFile::new`], with the temporary path ending in the target's extension,
    /// for writers that choose their format by it (GDAL's GeoPackage driver).
    ///
    /// # Errors
    /// As [`PendingFile::new`].
    pub fn new_with_extension(target: &Path) -> Result<Self> {
        let mut p = PendingFile::new(target)?;
        if let Some(ext) = target.extension() {
            let mut reg = registry();
            reg.retain(|r| r != &p.tmp);
            let mut name = p.tmp.clone().into_os_string();
            name.push(".");
            name.push(ext);
            p.tmp = PathBuf::from(name);
            let _ = std::fs::remove_file(&p.tmp);
            reg.push(p.tmp.clone());
        }
        Ok(p)
    }

    /// Where to write now.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the finished file onto the target.
    ///
    /// # Errors
    /// [`Error::Write`] when the rename fails.
    pub fn commit(mut self) -> Result<()> {
        let mut reg = registry();
        self.rename_locked(&mut reg)
    }

    fn rename_locked(&mut self, reg: &mut Vec<PathBuf>) -> Result<()> {
        if self.committed {
            return Ok(());
        }
        std::fs::rename(&self.tmp, &self.target).map_err(|e| Error::Write {
            path: self.target.clone(),
            message: e.to_string(),
        })?;
        self.committed = true;
        reg.retain(|p| p != &self.tmp);
        Ok(())
    }
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        if !self.committed {
            remove_with_sidecars(&self.tmp);
            registry().retain(|p| p != &self.tmp);
        }
    }
}

/// Writes `bytes` to `target` atomically.
///
/// # Errors
/// [`Error::Write`] on any failure; the target is then unchanged.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> Result<()> {
    stage(target, bytes)?.commit()
}

/// Writes every `(target, text)` to a temporary beside its target, then renames them
/// all as one step: on an error none of the targets is touched.
///
/// # Errors
/// [`Error::Write`] naming the first target that cannot be written or renamed.
pub fn write_all_atomic(files: &[(PathBuf, String)]) -> Result<()> {
    let staged = files
        .iter()
        .map(|(target, text)| stage(target, text.as_bytes()))
        .collect::<Result<Vec<_>>>()?;
    commit_all(staged)
}

/// Writes `bytes` to a temporary file for `target`, to be committed later.
///
/// # Errors
/// [`Error::Write`] on any failure (a full disk, a read-only folder), naming `target`.
pub fn stage(target: &Path, bytes: &[u8]) -> Result<PendingFile> {
    let pending = PendingFile::new(target)?;
    let write = || -> std::io::Result<()> {
        use std::io::Write;
        let mut f = std::fs::File::create(pending.path())?;
        f.write_all(bytes)?;
        f.sync_all()
    };
    write().map_err(|e| Error::Write {
        path: target.to_path_buf(),
        message: format!("{e}; check the folder is writable and the disk has space"),
    })?;
    Ok(pending)
}

/// A folder being filled: lives at [`PendingDir::path`] (a hidden sibling of the target)
/// until [`PendingDir::commit`] renames it onto the target; dropped uncommitted, it is
/// deleted with everything in it.
#[derive(Debug)]
pub struct PendingDir {
    tmp: PathBuf,
    target: PathBuf,
    committed: bool,
    /// Whether a folder at the target is replaced on commit ([`PendingDir::replacing`]).
    replace: bool,
}

impl PendingDir {
    /// Prepares to fill `target`, which must not exist or be an empty folder; its parent
    /// folder is created if needed.
    ///
    /// # Errors
    /// [`Error::Write`] when the target holds files or the folders cannot be made.
    pub fn new(target: &Path) -> Result<Self> {
        Self::open(target, false)
    }

    /// Prepares to fill `target` like [`PendingDir::new`], but a folder already at the
    /// target, whatever it holds, is replaced whole on commit (moved aside, the new
    /// folder renamed in, the old one deleted), and left as it was if the run fails. The
    /// caller checks first that it holds only what may be replaced (an earlier run's
    /// outputs, no input).
    ///
    /// # Errors
    /// [`Error::Write`] when the target is a file or the folders cannot be made.
    pub fn replacing(target: &Path) -> Result<Self> {
        Self::open(target, true)
    }

    fn open(target: &Path, replace: bool) -> Result<Self> {
        let fail = |message: String| Error::Write {
            path: target.to_path_buf(),
            message,
        };
        if replace && target.exists() && !target.is_dir() {
            return Err(fail("is a file; give a folder".into()));
        }
        if !replace && target.exists() {
            let empty = std::fs::read_dir(target)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false);
            if !empty {
                return Err(fail(
                    "already exists and is not an empty folder; choose a new output folder or remove it".into(),
                ));
            }
        }
        let name = target
            .file_name()
            .ok_or_else(|| fail("not a folder name".into()))?;
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent)
            .map_err(|e| fail(format!("cannot create {}: {e}", parent.display())))?;
        let tmp = parent.join(format!(
            ".{}.partial-{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir(&tmp)
            .map_err(|e| fail(format!("cannot create {}: {e}", tmp.display())))?;
        registry().push(tmp.clone());
        Ok(PendingDir {
            tmp,
            target: target.to_path_buf(),
            committed: false,
            replace,
        })
    }

    /// Where to write now.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Moves the finished folder onto the target.
    ///
    /// # Errors
    /// [`Error::Write`] when the rename fails.
    pub fn commit(mut self) -> Result<()> {
        let mut reg = registry();
        let fail = |e: std::io::Error| Error::Write {
            path: self.target.clone(),
            message: e.to_string(),
        };
        // A folder being replaced goes aside first, beside the pending one, and comes
        // back if the new one cannot take its place.
        let aside = if self.replace && self.target.is_dir() {
            let name = self.tmp.file_name().unwrap_or_default().to_string_lossy();
            let aside = self
                .tmp
                .with_file_name(name.replace(".partial-", ".replaced-"));
            let _ = std::fs::remove_dir_all(&aside);
            std::fs::rename(&self.target, &aside).map_err(fail)?;
            Some(aside)
        } else {
            if self.target.is_dir() {
                let _ = std::fs::remove_dir(&self.target);
            }
            None
        };
        if let Err(e) = std::fs::rename(&self.tmp, &self.target) {
            if let Some(a) = &aside {
                let _ = std::fs::rename(a, &self.target);
            }
            return Err(fail(e));
        }
        reg.retain(|p| p != &self.tmp);
        self.committed = true;
        if let Some(a) = aside {
            std::fs::remove_dir_all(&a).map_err(|e| Error::Write {
                path: a,
                message: format!("cannot remove the replaced folder: {e}"),
            })?;
        }
        Ok(())
    }
}

impl Drop for PendingDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
            registry().retain(|p| p != &self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncommitted_file_vanishes_and_target_survives() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.txt");
        std::fs::write(&target, "old").unwrap();
        {
            let p = PendingFile::new(&target).unwrap();
            std::fs::write(p.path(), "half").unwrap();
        }
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        assert!(PendingFile::new(&dir.path().join("nope/x.tif")).is_err());
    }

    #[test]
    fn pending_folder_appears_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("run/out");
        {
            let p = PendingDir::new(&target).unwrap();
            std::fs::write(p.path().join("a.png"), "x").unwrap();
        }
        assert!(!target.exists());
        assert_eq!(
            std::fs::read_dir(dir.path().join("run")).unwrap().count(),
            0
        );
        let p = PendingDir::new(&target).unwrap();
        std::fs::write(p.path().join("a.png"), "x").unwrap();
        p.commit().unwrap();
        assert!(target.join("a.png").is_file());
        let e = PendingDir::new(&target).unwrap_err().to_string();
        assert!(e.contains("not an empty folder"), "{e}");
        // Replacing: the old folder stays whole until the new one commits, then the new
        // one is all there is.
        std::fs::create_dir(target.join("old")).unwrap();
        std::fs::write(target.join("old/b.png"), "old").unwrap();
        {
            let p = PendingDir::replacing(&target).unwrap();
            std::fs::write(p.path().join("c.png"), "new").unwrap();
        }
        assert!(target.join("a.png").is_file() && target.join("old/b.png").is_file());
        let p = PendingDir::replacing(&target).unwrap();
        std::fs::write(p.path().join("c.png"), "new").unwrap();
        p.commit().unwrap();
        let names = |d: &Path| -> Vec<String> {
            let mut v: Vec<String> = std::fs::read_dir(d)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        };
        assert_eq!(names(&target), ["c.png"]);
        assert_eq!(
            names(&dir.path().join("run")),
            ["out"],
            "nothing left aside"
        );
        let file = dir.path().join("run/file");
        std::fs::write(&file, "x").unwrap();
        let e = PendingDir::replacing(&file).unwrap_err().to_string();
        assert!(e.contains("is a file"), "{e}");
        // A pending folder is registered for the signal handler until committed or dropped.
        let other = dir.path().join("run/second");
        let p = PendingDir::new(&other).unwrap();
        let tmp = p.path().to_path_buf();
        assert!(registry().contains(&tmp));
        drop(p);
        assert!(!registry().contains(&tmp) && !tmp.exists());
    }

    #[test]
    fn new_folders_vanish_unless_kept_and_full_ones_stay() {
        let root = tempfile::tempdir().unwrap();
        let deep = root.path().join("a/b/c");
        drop(NewFolders::create(&deep).unwrap());
        assert!(
            !root.path().join("a").exists(),
            "every folder it made is gone"
        );
        let kept = root.path().join("k/l");
        NewFolders::create(&kept).unwrap().keep();
        assert!(kept.is_dir());
        // A folder that already existed, or holds a file, is not removed.
        let g = NewFolders::create(&root.path().join("k/l/m/n")).unwrap();
        std::fs::write(root.path().join("k/l/m/keep.txt"), "x").unwrap();
        drop(g);
        assert!(!root.path().join("k/l/m/n").exists());
        assert!(root.path().join("k/l/m/keep.txt").is_file());
    }

    #[test]
    fn commit_all_renames_every_file_and_the_registry_forgets_them() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let staged = vec![stage(&a, b"1").unwrap(), stage(&b, b"2").unwrap()];
        commit_all(staged).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"1");
        assert_eq!(std::fs::read(&b).unwrap(), b"2");
        assert!(!registry().iter().any(|p| p.starts_with(dir.path())));
        let left = stage(&dir.path().join("c"), b"3").unwrap();
        let tmp = left.path().to_path_buf();
        assert!(registry().contains(&tmp), "a staged file is registered");
        drop(left);
        assert!(!tmp.exists() && !registry().contains(&tmp));
    }
}
