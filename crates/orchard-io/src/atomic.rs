//! Outputs that never leave a partial file behind: write to a temporary file in the target
//! folder, then rename it into place; refuse to overwrite an existing output without `force`.

use orchard_core::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written; it appears under its final name only on [`AtomicFile::commit`].
/// Dropped without commit, the temporary file is deleted.
pub struct AtomicFile {
    target: PathBuf,
    temp: Option<tempfile::NamedTempFile>,
}

impl AtomicFile {
    /// Starts writing `target`. Fails when it exists and `force` is false.
    pub fn create(target: impl AsRef<Path>, force: bool) -> Result<Self> {
        let target = target.as_ref().to_path_buf();
        check_writable(&target, force)?;
        let dir = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        // The temporary file keeps the target's extension, for writers that pick the format
        // from the file name (plotters' bitmap encoder).
        let suffix = target
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_default();
        let temp = tempfile::Builder::new()
            .prefix(".orchard-tmp-")
            .suffix(&suffix)
            .tempfile_in(&dir)
            .map_err(|e| Error::io(&target, e))?;
        Ok(AtomicFile {
            target,
            temp: Some(temp),
        })
    }

    /// The final path.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary file, to write into.
    pub fn file(&mut self) -> &mut File {
        self.temp
            .as_mut()
            .expect("AtomicFile used after commit")
            .as_file_mut()
    }

    /// The temporary file's path (for writers that want a path rather than a handle).
    pub fn temp_path(&self) -> &Path {
        self.temp
            .as_ref()
            .expect("AtomicFile used after commit")
            .path()
    }

    /// Flushes and renames the temporary file to the target.
    pub fn commit(mut self) -> Result<()> {
        let temp = self.temp.take().expect("AtomicFile committed twice");
        temp.as_file()
            .sync_all()
            .map_err(|e| Error::io(&self.target, e))?;
        // temp files are created 0600; outputs get the usual rw-r--r--
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = temp
                .as_file()
                .set_permissions(std::fs::Permissions::from_mode(0o644));
        }
        temp.persist(&self.target)
            .map_err(|e| Error::io(&self.target, e.error))?;
        Ok(())
    }
}

/// Fails with [`Error::OutputExists`] when `path` exists and `force` is false.
pub fn check_writable(path: &Path, force: bool) -> Result<()> {
    if !force && path.exists() {
        return Err(Error::OutputExists {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// Writes `bytes` to `target` atomically.
pub fn write_bytes(target: impl AsRef<Path>, bytes: &[u8], force: bool) -> Result<()> {
    let mut f = AtomicFile::create(target, force)?;
    let path = f.target().to_path_buf();
    f.file().write_all(bytes).map_err(|e| Error::io(&path, e))?;
    f.commit()
}

/// Writes a text file atomically through a buffered writer filled by `fill`.
pub fn write_with(
    target: impl AsRef<Path>,
    force: bool,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let mut f = AtomicFile::create(target, force)?;
    let path = f.target().to_path_buf();
    {
        let mut w = BufWriter::new(f.file());
        fill(&mut w).map_err(|e| Error::io(&path, e))?;
        w.flush().map_err(|e| Error::io(&path, e))?;
    }
    f.commit()
}

/// An output folder: created if missing; every file in it is checked against `force` before
/// any work starts, so a refused run leaves nothing behind.
#[derive(Debug, Clone)]
pub struct OutputDir {
    /// The folder.
    pub dir: PathBuf,
    /// Overwrite existing outputs.
    pub force: bool,
}

impl OutputDir {
    /// Creates the folder (and parents) if needed.
    pub fn create(dir: impl AsRef<Path>, force: bool) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        Ok(OutputDir { dir, force })
    }

    /// The path of `name` inside the folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Fails if any of `names` exists and `force` is false.
    pub fn check(&self, names: &[&str]) -> Result<()> {
        for n in names {
            check_writable(&self.path(n), self.force)?;
        }
        Ok(())
    }

    /// Starts writing `name` atomically.
    pub fn file(&self, name: &str) -> Result<AtomicFile> {
        AtomicFile::create(self.path(name), self.force)
    }

    /// Writes a text file atomically.
    pub fn write_with(
        &self,
        name: &str,
        fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<()> {
        write_with(self.path(name), self.force, fill)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_to_overwrite_without_force_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_bytes(&p, b"one", false).unwrap();
        assert!(matches!(
            write_bytes(&p, b"two", false),
            Err(Error::OutputExists { .. })
        ));
        assert_eq!(std::fs::read(&p).unwrap(), b"one");
        write_bytes(&p, b"two", true).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        {
            let mut f = AtomicFile::create(dir.path().join("b.txt"), false).unwrap();
            f.file().write_all(b"partial").unwrap();
            // dropped without commit
        }
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names, vec!["a.txt".to_string()]);
    }
}
