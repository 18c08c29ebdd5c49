//! `orchard plan`: splits one flight (`--cloud`, `--blocks`) or many (`--flights flights.csv`)
//! into `--tasks N` `process --only-blocks` tasks of about equal points (see [`orchard::plan`]).
//! Writes `DIR/tasks.csv` (`task,flight,block_ids,points_estimate,command`), `DIR/process.sbatch`
//! (a Slurm job array running task N at array index N) and `DIR/merge.sh` (the `orchard merge`
//! of every flight once the tasks ran).

use super::Common;
use orchard::plan::{self, CommandTemplate, Flight};
use std::path::{Path, PathBuf};

/// Arguments of `orchard plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The flight's dense cloud (with `--blocks`).
    #[arg(
        long,
        value_name = "FILE",
        requires = "blocks",
        conflicts_with = "flights"
    )]
    pub cloud: Option<PathBuf>,
    /// The flight's block polygons (with `--cloud`).
    #[arg(long, value_name = "FILE", requires = "cloud")]
    pub blocks: Option<PathBuf>,
    /// Many flights: a CSV with columns `flight,cloud,blocks` (paths relative to the CSV).
    #[arg(long, value_name = "CSV")]
    pub flights: Option<PathBuf>,
    /// Number of tasks (in all; at least one per flight, at most one per block).
    #[arg(long, value_name = "N")]
    pub tasks: usize,
    /// Plan folder: tasks.csv, process.sbatch, merge.sh; the tasks write into DIR/parts.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The orchard program the commands call (default: this one, by absolute path).
    #[arg(long, value_name = "PROGRAM")]
    pub orchard: Option<String>,
    /// CPUs per Slurm task (`#SBATCH --cpus-per-task`).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub cpus_per_task: usize,
    /// Passed on to every `process`: ground filter (`none` or `csf`).
    #[arg(long, value_parser = ["none", "csf"], default_value = "none")]
    pub ground: String,
    /// Passed on to every `process`: the manifest's input fingerprint (quick, blake3, full).
    #[arg(long, value_parser = ["quick", "blake3", "full"], default_value = "quick")]
    pub checksum: String,
    /// Polygon attribute columns (passed on to every `process`).
    #[command(flatten)]
    pub columns: super::BlockColumnArgs,
}

fn absolute(p: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
}

/// Runs `orchard plan`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let mut cfg = common.load_config()?;
    args.columns.apply(&mut cfg.blocks);
    let flights: Vec<Flight> = match (&args.flights, &args.cloud, &args.blocks) {
        (Some(csv), None, None) => plan::read_flights(csv)?,
        (None, Some(cloud), Some(blocks)) => vec![Flight {
            name: cloud
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "flight".into()),
            cloud: cloud.clone(),
            blocks: blocks.clone(),
        }],
        _ => anyhow::bail!("give --cloud FILE --blocks FILE, or --flights CSV"),
    };
    if args.tasks == 0 {
        anyhow::bail!("--tasks must be at least 1");
    }
    let flights: Vec<Flight> = flights
        .into_iter()
        .map(|f| {
            Ok(Flight {
                cloud: absolute(&f.cloud)?,
                blocks: absolute(&f.blocks)?,
                name: f.name,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let out = absolute(&args.out)?;
    let program = match &args.orchard {
        Some(p) => p.clone(),
        None => std::env::current_exe()?.display().to_string(),
    };
    let mut extra: Vec<String> = vec!["--quiet".into()];
    if let Some(c) = &common.config {
        extra.extend(["--config".into(), absolute(c)?.display().to_string()]);
    }
    if let Some(s) = common.seed {
        extra.extend(["--seed".into(), s.to_string()]);
    }
    if args.ground != "none" {
        extra.extend(["--ground".into(), args.ground.clone()]);
    }
    if args.checksum != "quick" {
        extra.extend(["--checksum".into(), args.checksum.clone()]);
    }
    let cols = [
        ("--block-id-column", &args.columns.block_id_column),
        ("--row-column", &args.columns.row_column),
        ("--cultivar-column", &args.columns.cultivar_column),
    ];
    for (flag, v) in cols {
        if let Some(v) = v {
            extra.extend([flag.to_string(), v.clone()]);
        }
    }
    let template = CommandTemplate {
        program: program.clone(),
        extra_args: extra,
    };
    let tasks = plan::plan_tasks(&flights, args.tasks, &out, &cfg.blocks, &template)?;

    // One output set (see orchard::io::output_set): the three files appear together or not
    // at all; what else the folder holds (parts/, logs/ of earlier runs) stays.
    let mut inputs: Vec<&Path> = flights
        .iter()
        .flat_map(|f| [f.cloud.as_path(), f.blocks.as_path()])
        .collect();
    inputs.extend(args.flights.as_deref());
    let set = super::begin_set(
        &out,
        common.force,
        &inputs,
        &["tasks.csv", "process.sbatch", "merge.sh"],
    )?;
    let dir = set.dir();
    dir.write_with("tasks.csv", |w| plan::write_tasks_csv(w, &tasks))?;
    let sbatch = plan::sbatch_script(&tasks, &out, args.cpus_per_task);
    dir.write_with("process.sbatch", |w| w.write_all(sbatch.as_bytes()))?;
    let merge = plan::merge_script(&tasks, &out, &program);
    dir.write_with("merge.sh", |w| w.write_all(merge.as_bytes()))?;
    // The job array writes its logs into DIR/logs: made with the set when the folder has none.
    if !out.join("logs").exists() {
        let logs = dir.path("logs");
        std::fs::create_dir(&logs).map_err(|e| orchard_core::Error::io(&logs, e))?;
    }
    super::commit_outputs(set, &mut Vec::new())?;
    if !common.quiet {
        let max = tasks.iter().map(|t| t.points_estimate).max().unwrap_or(0);
        let min = tasks.iter().map(|t| t.points_estimate).min().unwrap_or(0);
        errln!(
            "{} task(s) over {} flight(s), {min}..{max} estimated points per task; run them with `sbatch {}` (or any engine, from tasks.csv), then `sh {}`",
            tasks.len(),
            flights.len(),
            out.join("process.sbatch").display(),
            out.join("merge.sh").display()
        );
    }
    Ok(())
}
