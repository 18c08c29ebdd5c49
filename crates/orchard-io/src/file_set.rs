//! Output files named one by one (`ground --out FILE --stats FILE`), written as one set: each
//! file is written complete into a staging folder beside its target, and [`FileSet::commit`]
//! renames them into place only once every one is written, so a run killed or out of disk
//! while writing leaves every old file as it was.
//!
//! It keeps the rules of [`crate::output_set`] (whose names it shares): a lock file beside each
//! target against a concurrent run (`.NAME.orchard-lock`), staging folders of dead runs removed
//! by the next run (`.NAME.orchard-new-*`), no overwrite without `force`, never an input
//! replaced, and nothing left behind by a failed or refused run. Files in different places
//! cannot be swapped by one rename: with two targets, a kill between the two renames of the
//! commit (a window of one system call) leaves the first new beside the second old.

use crate::output_set::{
    create_parents, parent_of, remove_stale, tagged, RunLock, LOCK_TAG, STAGING_TAG,
};
use orchard_core::{Error, Result};
use std::path::{Path, PathBuf};

/// One target: where it goes, its staging folder and its lock.
struct Staged {
    target: PathBuf,
    staging: PathBuf,
    lock: Option<RunLock>,
    created_parents: Vec<PathBuf>,
}

/// Output files being written as one set: see the module docs. Dropped without
/// [`FileSet::commit`], it removes everything it made.
pub struct FileSet {
    files: Vec<Staged>,
    committed: bool,
}

impl FileSet {
    /// Starts writing `targets` (in commit order): checks each against `force` and against the
    /// `inputs` (never replaced, even with `force`), takes their locks, removes stale staging
    /// folders and creates new ones. Fails on a target named twice or that is a folder.
    pub fn begin(targets: &[&Path], force: bool, inputs: &[&Path]) -> Result<Self> {
        let protected: Vec<PathBuf> = inputs
            .iter()
            .filter_map(|p| std::fs::canonicalize(p).ok())
            .collect();
        let mut set = FileSet {
            files: Vec::new(),
            committed: false,
        };
        for (k, t) in targets.iter().enumerate() {
            let target = std::path::absolute(t).map_err(|e| Error::io(t, e))?;
            let name = target
                .file_name()
                .map(|n| n.to_os_string())
                .ok_or_else(|| Error::io(t, std::io::Error::other("not a file name")))?;
            if targets[..k]
                .iter()
                .any(|o| std::path::absolute(o).is_ok_and(|o| o == target))
            {
                return Err(Error::io(
                    t,
                    std::io::Error::other("named as two outputs of one run"),
                ));
            }
            if target.is_dir() {
                return Err(Error::io(
                    t,
                    std::io::Error::other("is a folder; give a file name"),
                ));
            }
            if let Ok(c) = std::fs::canonicalize(&target) {
                if protected.contains(&c) {
                    return Err(Error::io(
                        t,
                        std::io::Error::other(
                            "this output would replace an input of the run (even with --force); choose another name",
                        ),
                    ));
                }
            }
            crate::atomic::check_writable(&target, force)?;
            let parent = parent_of(&target);
            let created_parents = create_parents(&parent)?;
            // Pushed before the lock, so that a failure from here on removes the parents.
            set.files.push(Staged {
                target: target.clone(),
                staging: PathBuf::new(),
                lock: None,
                created_parents,
            });
            let staged = set.files.last_mut().expect("just pushed");
            staged.lock = Some(RunLock::acquire(
                &parent.join(tagged(&name, LOCK_TAG)),
                &target,
            )?);
            remove_stale(&parent, &name, &target);
            staged.staging = tempfile::Builder::new()
                .prefix(&tagged(&name, STAGING_TAG))
                .tempdir_in(&parent)
                .map_err(|e| Error::io(&parent, e))?
                .keep()
                .join(&name);
        }
        Ok(set)
    }

    /// Where to write the `k`-th target (same file name, so writers that pick the format by
    /// extension pick the same; `force` is irrelevant there).
    pub fn path(&self, k: usize) -> &Path {
        &self.files[k].staging
    }

    /// The `k`-th final path.
    pub fn target(&self, k: usize) -> &Path {
        &self.files[k].target
    }

    /// Renames every staged file onto its target, in the order given to [`FileSet::begin`].
    /// A target the run did not write (its staged file is missing) is an error.
    pub fn commit(mut self) -> Result<()> {
        for f in &self.files {
            if !f.staging.is_file() {
                return Err(Error::io(
                    &f.target,
                    std::io::Error::other("the run wrote no such output"),
                ));
            }
        }
        for f in &self.files {
            std::fs::rename(&f.staging, &f.target).map_err(|e| Error::io(&f.target, e))?;
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for FileSet {
    fn drop(&mut self) {
        for f in self.files.iter_mut().rev() {
            if let Some(dir) = f.staging.parent() {
                if !dir.as_os_str().is_empty() {
                    let _ = std::fs::remove_dir_all(dir);
                }
            }
            if let Some(lock) = f.lock.take() {
                lock.release();
            }
            if !self.committed {
                for p in f.created_parents.iter().rev() {
                    let _ = std::fs::remove_dir(p);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output_set::tests::names;

    #[test]
    fn files_appear_only_on_commit_and_nothing_else_is_left() {
        let root = tempfile::tempdir().unwrap();
        let (a, b) = (root.path().join("a.las"), root.path().join("sub/b.json"));
        std::fs::write(&a, "old").unwrap();
        let set = FileSet::begin(&[&a, &b], true, &[]).unwrap();
        assert_eq!(set.path(0).file_name(), a.file_name());
        std::fs::write(set.path(0), "new").unwrap();
        std::fs::write(set.path(1), "stats").unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old");
        assert!(!b.exists());
        set.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "stats");
        assert_eq!(names(root.path()), ["a.las", "sub"]);
        assert_eq!(names(&root.path().join("sub")), ["b.json"]);
    }

    #[test]
    fn a_failed_or_refused_run_changes_nothing_and_leaves_nothing() {
        let root = tempfile::tempdir().unwrap();
        let a = root.path().join("a.las");
        std::fs::write(&a, "old").unwrap();
        let deep = root.path().join("new/deeper/b.json");
        {
            let set = FileSet::begin(&[&a, &deep], true, &[]).unwrap();
            std::fs::write(set.path(0), "half").unwrap();
            // dropped without commit: the run failed
        }
        assert_eq!(names(root.path()), ["a.las"]);
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old");
        assert!(matches!(
            FileSet::begin(&[&deep, &a], false, &[]),
            Err(Error::OutputExists { .. })
        ));
        assert_eq!(names(root.path()), ["a.las"]);
        let twice = FileSet::begin(&[&deep, &deep], true, &[]).err().unwrap();
        assert!(twice.to_string().contains("two outputs"), "{twice}");
        let input = FileSet::begin(&[&a], true, &[&a]).err().unwrap();
        assert!(input.to_string().contains("replace an input"), "{input}");
        assert_eq!(names(root.path()), ["a.las"]);
    }

    #[test]
    fn a_second_run_is_refused_and_a_dead_runs_staging_removed() {
        let root = tempfile::tempdir().unwrap();
        let a = root.path().join("a.las");
        let dead = root.path().join(".a.las.orchard-new-XYZ");
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join("a.las"), "half").unwrap();
        let first = FileSet::begin(&[&a], true, &[]).unwrap();
        assert!(!dead.exists());
        let second = FileSet::begin(&[&a], true, &[]).err().unwrap();
        assert!(
            second.to_string().contains("another orchard run"),
            "{second}"
        );
        std::fs::write(first.path(0), "x").unwrap();
        first.commit().unwrap();
        assert_eq!(names(root.path()), ["a.las"]);
    }
}
