//! One run's outputs as one set: every file is written into a staging folder beside the output
//! folder, and [`OutputSet::commit`] swaps the staging folder in with one atomic rename
//! (Linux `renameat2(RENAME_EXCHANGE)`), so a reader, a `kill -9` or a full disk at any moment
//! sees either the complete old set or the complete new one.
//!
//! - Files in the output folder that this run does not write (inputs, notes, other tools'
//!   files) are hard-linked into the staging folder before the swap: they stay where they were,
//!   unchanged, and no byte of them is copied.
//! - A lock file beside the output folder (`.NAME.orchard-lock`, `flock`) keeps two runs from
//!   writing into one folder at once; the second fails at once, naming the folder.
//! - Staging folders of runs that died (killed, out of power) are removed by the next run into
//!   the same folder, under the lock, as are the `.orchard-tmp-*` files older versions left.
//! - A run that fails or is refused removes its staging folder, its lock file and any parent
//!   folders it created: it leaves nothing behind, not even an empty output folder.
//! - Where the file system cannot hard-link or exchange (not Linux, FAT, some network shares),
//!   files are renamed in one by one with `manifest.json` last, and the run warns that the set
//!   was not swapped atomically.

use super::atomic::{check_writable, OutputDir};
use orchard_core::{Error, Result};
use std::ffi::OsString;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Prefix (after `.NAME`) of staging folders beside the output folder.
pub(crate) const STAGING_TAG: &str = ".orchard-new-";
/// Suffix (after `.NAME`) of the lock file beside the output folder.
pub(crate) const LOCK_TAG: &str = ".orchard-lock";
/// Prefix of the per-file temporaries older versions wrote inside the output folder.
const OLD_TEMP_PREFIX: &str = ".orchard-tmp-";

/// An output set being written: see the module docs. Dropped without [`OutputSet::commit`],
/// it removes everything it made.
pub struct OutputSet {
    out: PathBuf,
    force: bool,
    staging: OutputDir,
    protected: Vec<PathBuf>,
    /// Names checked as this run's outputs: never carried over from the old set, even when
    /// this run does not write them (e.g. a map that could not be drawn).
    claimed: Vec<OsString>,
    created_parents: Vec<PathBuf>,
    lock: Option<RunLock>,
    committed: bool,
}

impl OutputSet {
    /// Starts a run into folder `out`: takes the lock, removes stale temporaries of dead runs
    /// and creates the staging folder. `out` itself is not created before the commit. Fails
    /// when `out` is a file, or another run holds the lock.
    pub fn begin(out: impl AsRef<Path>, force: bool) -> Result<Self> {
        let mut out = out.as_ref().to_path_buf();
        if out.file_name().is_none() {
            // `.`, `..` or `dir/..`: the staging folder must sit beside the real folder
            out = std::fs::canonicalize(&out).map_err(|e| Error::io(&out, e))?;
        }
        if out.exists() && !out.is_dir() {
            return Err(Error::io(
                &out,
                std::io::Error::other("the output folder is a file"),
            ));
        }
        let name = out.file_name().map(|n| n.to_os_string()).ok_or_else(|| {
            Error::io(
                &out,
                std::io::Error::other("cannot write into a root folder"),
            )
        })?;
        let parent = parent_of(&out);
        let created_parents = create_parents(&parent)?;
        let mut set = OutputSet {
            staging: OutputDir {
                dir: PathBuf::new(),
                force: true,
            },
            out: out.clone(),
            force,
            protected: Vec::new(),
            claimed: Vec::new(),
            created_parents,
            lock: None,
            committed: false,
        };
        set.lock = Some(RunLock::acquire(
            &parent.join(tagged(&name, LOCK_TAG)),
            &out,
        )?);
        remove_stale(&parent, &name, &out);
        let staging = tempfile::Builder::new()
            .prefix(&tagged(&name, STAGING_TAG))
            .tempdir_in(&parent)
            .map_err(|e| Error::io(&parent, e))?
            .keep();
        set.staging.dir = staging;
        Ok(set)
    }

    /// The final output folder.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// The staging folder to write into (files there are new; `force` is irrelevant in it).
    pub fn dir(&self) -> &OutputDir {
        &self.staging
    }

    /// Marks `paths` (the run's inputs) as never to be replaced: [`OutputSet::check`] fails
    /// when an output would take the place of one of them, even with `force`.
    pub fn protect(&mut self, paths: &[&Path]) {
        self.protected
            .extend(paths.iter().filter_map(|p| std::fs::canonicalize(p).ok()));
    }

    /// Fails if any of `names` exists in the output folder and `force` is false, or would
    /// replace a protected input. The names become this run's: the new set replaces them,
    /// and one this run does not write is gone from the folder after the commit.
    pub fn check(&mut self, names: &[&str]) -> Result<()> {
        for n in names {
            self.claimed.push(OsString::from(n));
            let target = self.out.join(n);
            if let Ok(c) = std::fs::canonicalize(&target) {
                if self.protected.contains(&c) {
                    return Err(Error::io(
                        &target,
                        std::io::Error::other(
                            "this output would replace an input of the run (even with --force); choose another --out",
                        ),
                    ));
                }
            }
            check_writable(&target, self.force)?;
        }
        Ok(())
    }

    /// Swaps the staging folder in as the output folder. Returns a warning when the file
    /// system allowed only a file-by-file move (see the module docs).
    pub fn commit(mut self) -> Result<Option<String>> {
        let staging = self.staging.dir.clone();
        let warning = if !self.out.exists() {
            std::fs::rename(&staging, &self.out).map_err(|e| Error::io(&self.out, e))?;
            None
        } else {
            let ours = entry_names(&staging)?;
            let mut skip = ours.clone();
            skip.extend(self.claimed.iter().cloned());
            match link_others(&self.out, &staging, &skip)
                .and_then(|_| crate::os::exchange(&staging, &self.out))
            {
                Ok(()) => {
                    // `staging` now holds the old set (and links to files that `out` still has)
                    let _ = std::fs::remove_dir_all(&staging);
                    None
                }
                Err(_) => {
                    for n in self.claimed.iter().filter(|n| !ours.contains(n)) {
                        let _ = std::fs::remove_file(self.out.join(n));
                    }
                    move_one_by_one(&staging, &self.out, &ours)?;
                    let _ = std::fs::remove_dir_all(&staging);
                    Some(format!(
                        "{}: this file system cannot swap a folder atomically; the outputs were renamed in one by one (manifest.json last)",
                        self.out.display()
                    ))
                }
            }
        };
        self.committed = true;
        Ok(warning)
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed {
            if !self.staging.dir.as_os_str().is_empty() {
                let _ = std::fs::remove_dir_all(&self.staging.dir);
            }
            if let Some(lock) = self.lock.take() {
                lock.release();
            }
            for p in self.created_parents.iter().rev() {
                let _ = std::fs::remove_dir(p);
            }
        } else if let Some(lock) = self.lock.take() {
            lock.release();
        }
    }
}

/// `.NAME` + `tag`.
pub(crate) fn tagged(name: &std::ffi::OsStr, tag: &str) -> String {
    format!(".{}{tag}", name.to_string_lossy())
}

/// The folder holding `out` (`.` for a bare name).
pub(crate) fn parent_of(out: &Path) -> PathBuf {
    match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Creates `dir` and its missing parents; returns the folders created, outermost first.
pub(crate) fn create_parents(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut missing = Vec::new();
    let mut p = Some(dir);
    while let Some(d) = p {
        if d.as_os_str().is_empty() || d.exists() {
            break;
        }
        missing.push(d.to_path_buf());
        p = d.parent();
    }
    missing.reverse();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    Ok(missing)
}

/// Removes staging folders of earlier runs into `out` (the caller holds the lock, so no live
/// run owns them) and the per-file temporaries older versions left inside `out`.
pub(crate) fn remove_stale(parent: &Path, name: &std::ffi::OsStr, out: &Path) {
    let prefix = tagged(name, STAGING_TAG);
    if let Ok(entries) = std::fs::read_dir(parent) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    if let Ok(entries) = std::fs::read_dir(out) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(OLD_TEMP_PREFIX) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// The names of the entries of `dir`.
fn entry_names(dir: &Path) -> Result<Vec<OsString>> {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        names.push(e.map_err(|e| Error::io(dir, e))?.file_name());
    }
    names.sort();
    Ok(names)
}

/// Hard-links every entry of `out` not named in `ours` into `staging` (folders recursively,
/// symbolic links re-created), so the swap keeps them. Old per-file temporaries are left out.
fn link_others(out: &Path, staging: &Path, ours: &[OsString]) -> std::io::Result<()> {
    for e in std::fs::read_dir(out)? {
        let e = e?;
        let name = e.file_name();
        if ours.contains(&name) || name.to_string_lossy().starts_with(OLD_TEMP_PREFIX) {
            continue;
        }
        link_tree(&e.path(), &staging.join(&name))?;
    }
    Ok(())
}

/// Mirrors `from` at `to` with hard links.
fn link_tree(from: &Path, to: &Path) -> std::io::Result<()> {
    let meta = std::fs::symlink_metadata(from)?;
    if meta.file_type().is_symlink() {
        symlink(&std::fs::read_link(from)?, to)
    } else if meta.is_dir() {
        std::fs::create_dir(to)?;
        for e in std::fs::read_dir(from)? {
            let e = e?;
            link_tree(&e.path(), &to.join(e.file_name()))?;
        }
        Ok(())
    } else {
        std::fs::hard_link(from, to)
    }
}

#[cfg(unix)]
fn symlink(target: &Path, link: &Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(target, link)
}

#[cfg(not(unix))]
fn symlink(_target: &Path, _link: &Path) -> std::io::Result<()> {
    Err(std::io::Error::other(
        "symbolic links are not mirrored here",
    ))
}

/// The fallback commit: renames the entries of `staging` into `out`, `manifest.json` last.
fn move_one_by_one(staging: &Path, out: &Path, ours: &[OsString]) -> Result<()> {
    let manifest = OsString::from("manifest.json");
    let (last, first): (Vec<&OsString>, Vec<&OsString>) =
        ours.iter().partition(|n| **n == manifest);
    for n in first.into_iter().chain(last) {
        let target = out.join(n);
        if target.is_dir() {
            let _ = std::fs::remove_dir_all(&target);
        }
        std::fs::rename(staging.join(n), &target).map_err(|e| Error::io(&target, e))?;
    }
    Ok(())
}

/// An exclusive `flock` on a lock file; the file is removed on release.
pub(crate) struct RunLock {
    path: PathBuf,
    file: File,
}

impl RunLock {
    /// Takes the lock at `path`, failing at once (naming `out`) when another run holds it.
    pub(crate) fn acquire(path: &Path, out: &Path) -> Result<Self> {
        loop {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(path)
                .map_err(|e| Error::io(path, e))?;
            if !crate::os::try_lock(&file).map_err(|e| Error::io(path, e))? {
                return Err(Error::io(
                    out,
                    std::io::Error::other(format!(
                        "another orchard run is writing this output (lock file {}); wait for it to finish",
                        path.display()
                    )),
                ));
            }
            // A run releasing the lock removes the file first: a lock on a removed file is no
            // lock, so try again on the file now at `path`.
            if same_file(&file, path) {
                return Ok(RunLock {
                    path: path.to_path_buf(),
                    file,
                });
            }
        }
    }

    /// Removes the lock file, then unlocks it (by closing it).
    pub(crate) fn release(self) {
        let _ = std::fs::remove_file(&self.path);
        drop(self.file);
    }
}

#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_file: &File, path: &Path) -> bool {
    path.exists()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The sorted entry names of `dir`.
    pub(crate) fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_swaps_in_the_new_set_and_keeps_other_files() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("a.csv"), "old").unwrap();
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        std::fs::create_dir(out.join("sub")).unwrap();
        std::fs::write(out.join("sub/x"), "x").unwrap();
        std::fs::write(out.join(".orchard-tmp-123.csv"), "debris").unwrap();
        std::fs::write(out.join("b.png"), "old map").unwrap();
        let mut set = OutputSet::begin(&out, true).unwrap();
        set.check(&["a.csv", "b.png"]).unwrap();
        std::fs::write(set.dir().path("a.csv"), "new").unwrap();
        assert_eq!(std::fs::read_to_string(out.join("a.csv")).unwrap(), "old");
        assert!(set.commit().unwrap().is_none());
        assert_eq!(std::fs::read_to_string(out.join("a.csv")).unwrap(), "new");
        assert_eq!(
            std::fs::read_to_string(out.join("notes.txt")).unwrap(),
            "mine"
        );
        assert_eq!(std::fs::read_to_string(out.join("sub/x")).unwrap(), "x");
        assert_eq!(names(&out), ["a.csv", "notes.txt", "sub"]);
        assert_eq!(names(root.path()), ["out"], "no lock or staging left");
    }

    #[test]
    fn refused_or_failed_run_leaves_nothing_behind() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("new/deeper/out");
        {
            let set = OutputSet::begin(&out, false).unwrap();
            std::fs::write(set.dir().path("a.csv"), "half").unwrap();
            // dropped without commit: the run failed
        }
        assert!(names(root.path()).is_empty(), "{:?}", names(root.path()));
        let out = root.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("a.csv"), "old").unwrap();
        let mut set = OutputSet::begin(&out, false).unwrap();
        assert!(matches!(
            set.check(&["a.csv"]),
            Err(Error::OutputExists { .. })
        ));
        drop(set);
        assert_eq!(names(root.path()), ["out"]);
        assert_eq!(names(&out), ["a.csv"]);
    }

    #[test]
    fn second_run_into_one_folder_is_refused_while_the_first_runs() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("out");
        let first = OutputSet::begin(&out, true).unwrap();
        let second = OutputSet::begin(&out, true);
        let msg = second
            .err()
            .expect("second run must be refused")
            .to_string();
        assert!(msg.contains("another orchard run"), "{msg}");
        first.commit().unwrap();
        OutputSet::begin(&out, true).unwrap().commit().unwrap();
    }

    #[test]
    fn stale_staging_of_a_dead_run_is_removed() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("out");
        let dead = root.path().join(".out.orchard-new-XYZ");
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join("blocks.csv"), "half").unwrap();
        // a lock file left by the dead run (its flock died with it)
        std::fs::write(root.path().join(".out.orchard-lock"), "").unwrap();
        let set = OutputSet::begin(&out, false).unwrap();
        assert!(!dead.exists());
        set.commit().unwrap();
        assert_eq!(names(root.path()), ["out"]);
    }

    #[test]
    fn outputs_never_replace_an_input() {
        let root = tempfile::tempdir().unwrap();
        let input = root.path().join("blocks.geojson");
        std::fs::write(&input, "{}").unwrap();
        let mut set = OutputSet::begin(root.path(), true).unwrap();
        set.protect(&[&input]);
        let msg = set.check(&["blocks.geojson"]).unwrap_err().to_string();
        assert!(msg.contains("replace an input"), "{msg}");
        set.check(&["apples.csv"]).unwrap();
    }
}
