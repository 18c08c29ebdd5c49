//! `orchard merge`: joins the part folders of `process --only-blocks` runs (one plan's tasks)
//! into the outputs of one whole `process` run (see [`orchard::process::merge`]). Everything is
//! checked and written into a temporary sibling folder first, which is renamed into place: a
//! refused or failed merge leaves no `--out` folder behind.

use super::Common;
use anyhow::Context;
use orchard::io::atomic::OutputDir;
use orchard::process::{merge, write};
use serde_json::json;
use std::path::{Path, PathBuf};

/// Arguments of `orchard merge`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Part folders (each with part.json), e.g. `DIR/parts/*`.
    #[arg(long, value_name = "DIR", num_args = 1.., required = true)]
    pub parts: Vec<PathBuf>,
    /// Output folder of the merged run (must not exist or be empty, unless `--force`).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

fn is_empty_dir(p: &Path) -> bool {
    std::fs::read_dir(p).is_ok_and(|mut d| d.next().is_none())
}

/// Runs `orchard merge`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let out = &args.out;
    if out.exists() && !common.force && !is_empty_dir(out) {
        return Err(orchard_core::Error::OutputExists { path: out.clone() }.into());
    }
    if out.exists() && !out.is_dir() {
        anyhow::bail!("{} exists and is not a folder", out.display());
    }
    let merged = merge::merge_parts(&args.parts).context("merging the parts")?;
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| orchard_core::Error::io(&parent, e))?;
    let temp = tempfile::Builder::new()
        .prefix(".orchard-tmp-merge-")
        .tempdir_in(&parent)
        .map_err(|e| orchard_core::Error::io(&parent, e))?;
    let dir = OutputDir {
        dir: temp.path().to_path_buf(),
        force: false,
    };
    let mut p = merged.processed;
    let mut notes = serde_json::Map::new();
    notes.insert(
        "merge".into(),
        json!({
            "parts": merged.parts,
            "timings": "stage times are sums over the parts",
        }),
    );
    write::write_outputs_with_notes(&dir, &mut p, &merged.config, &merged.inputs, notes)
        .with_context(|| format!("writing the merged outputs for {}", out.display()))?;
    // Into place: an existing (empty, or with --force replaced) folder is swapped out first.
    let staged = temp.keep();
    if out.exists() {
        let old = tempfile::Builder::new()
            .prefix(".orchard-tmp-old-")
            .tempdir_in(&parent)
            .map_err(|e| orchard_core::Error::io(&parent, e))?;
        let old_path = old.path().join("merged");
        std::fs::rename(out, &old_path).map_err(|e| orchard_core::Error::io(out, e))?;
        if let Err(e) = std::fs::rename(&staged, out) {
            let _ = std::fs::rename(&old_path, out);
            let _ = std::fs::remove_dir_all(&staged);
            return Err(orchard_core::Error::io(out, e).into());
        }
        drop(old);
    } else if let Err(e) = std::fs::rename(&staged, out) {
        let _ = std::fs::remove_dir_all(&staged);
        return Err(orchard_core::Error::io(out, e).into());
    }
    for w in &p.warnings {
        errln!("warning: {w}");
    }
    if !common.quiet {
        errln!(
            "{} part(s), {} block(s), {} apples; outputs in {}",
            args.parts.len(),
            p.results.len(),
            p.results.iter().map(|r| r.yields.apples).sum::<usize>(),
            out.display()
        );
    }
    Ok(())
}
