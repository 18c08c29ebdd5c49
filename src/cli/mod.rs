//! The command-line interface: clap types live here and are turned into plain library
//! parameters; every subcommand is one file. Errors are printed with their cause chain.
//! Exit codes: 0 success, 1 failed run, 2 usage error.

use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `println!` that returns the write error from the enclosing function instead of panicking, so
/// output into a closed pipe (`orchard ... | head`) ends the command cleanly (see [`main`]).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout().lock(), $($arg)*) {
            return Err(orchard_core::Error::io("standard output", e).into());
        }
    }};
}

/// `eprintln!` that never panics: a warning or progress line that cannot be written (stderr
/// closed, or its disk full) is dropped, as there is nowhere left to report it; the run goes
/// on and its exit code still tells the outcome.
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// `print!` with the same error handling as `outln!`.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout().lock(), $($arg)*) {
            return Err(orchard_core::Error::io("standard output", e).into());
        }
    }};
}

pub mod bag_info;
pub mod calibrate;
pub mod clip;
pub mod config;
pub mod evaluate;
pub mod ground;
pub mod index;
pub mod info;
pub mod lidar2d;
pub mod merge;
pub mod plan;
pub mod process;
pub mod progress;
pub mod scan_input;
pub mod sweep;
pub mod synth;

/// orchard: apple yield from UAV point clouds, and fruit trees from 2D LiDAR scans.
#[derive(Debug, Parser)]
#[command(name = "orchard", version, about, propagate_version = true)]
pub struct Cli {
    /// Flags every command takes.
    #[command(flatten)]
    pub common: Common,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Flags every command takes.
#[derive(Debug, Clone, clap::Args)]
pub struct Common {
    /// TOML config file on top of the built-in defaults (see `orchard config`).
    #[arg(long, global = true, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// No progress bars; only warnings and errors on stderr.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Overwrite existing outputs.
    #[arg(long, global = true)]
    pub force: bool,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true, value_name = "N")]
    pub threads: Option<usize>,
    /// Seed of every random stage (overrides the config's run.seed).
    #[arg(long, global = true, value_name = "N")]
    pub seed: Option<u64>,
}

impl Common {
    /// The effective configuration: defaults < `--config` file < `--seed`.
    pub fn load_config(&self) -> anyhow::Result<orchard::config::Config> {
        let mut cfg = orchard::config::Config::load(self.config.as_deref())?;
        if let Some(seed) = self.seed {
            cfg.run.seed = seed;
        }
        Ok(cfg)
    }
}

/// Flags naming the polygon attribute columns; they override the config's `[blocks]` section.
#[derive(Debug, Clone, clap::Args)]
pub struct BlockColumnArgs {
    /// Polygon attribute holding the block id (default from config: block_id).
    #[arg(long, value_name = "NAME")]
    pub block_id_column: Option<String>,
    /// Polygon attribute holding the row (default: row).
    #[arg(long, value_name = "NAME")]
    pub row_column: Option<String>,
    /// Polygon attribute holding the cultivar (default: cultivar).
    #[arg(long, value_name = "NAME")]
    pub cultivar_column: Option<String>,
    /// GeoPackage layer to read when the file has several polygon layers (`*`: all of them).
    #[arg(long, value_name = "NAME")]
    pub layer: Option<String>,
    /// The polygons' CRS when their file states none or a wrong one: `EPSG:2056` or a PROJ
    /// string (`+proj=tmerc …`); they are reprojected to the cloud's CRS.
    #[arg(long, value_name = "CRS")]
    pub blocks_crs: Option<String>,
}

impl BlockColumnArgs {
    /// Writes the columns given on the command line into the config's block columns.
    pub fn apply(&self, columns: &mut orchard::blocks::BlockColumns) {
        if let Some(c) = &self.block_id_column {
            columns.block_id = c.clone();
        }
        if let Some(c) = &self.row_column {
            columns.row = c.clone();
        }
        if let Some(c) = &self.cultivar_column {
            columns.cultivar = c.clone();
        }
        if let Some(l) = &self.layer {
            columns.layer = l.clone();
        }
        if let Some(c) = &self.blocks_crs {
            columns.crs = c.clone();
        }
    }
}

/// The inputs and output folder of a run over one flight: `--cloud`, `--blocks`, `--out` (clip,
/// process and sweep take them; a command words a flag's help for itself with [`help_of`]).
#[derive(Debug, Clone, clap::Args)]
pub struct FlightArgs {
    /// The flight's dense cloud (LAS/LAZ/COPC/PLY) with RGB.
    #[arg(long, value_name = "FILE")]
    pub cloud: PathBuf,
    /// Block polygons (.shp, .geojson, .gpkg).
    #[arg(long, value_name = "FILE")]
    pub blocks: PathBuf,
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

impl FlightArgs {
    /// Begins the run's output set in `--out`, with the input files (and `more`) protected
    /// from being replaced by an output.
    pub fn begin_outputs(
        &self,
        force: bool,
        more: &[PathBuf],
    ) -> anyhow::Result<orchard::io::output_set::OutputSet> {
        let mut out_set = orchard::io::output_set::OutputSet::begin(&self.out, force)?;
        let mut inputs = orchard::process::input_files(&self.cloud, &self.blocks);
        inputs.extend_from_slice(more);
        out_set.protect(&inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>());
        Ok(out_set)
    }
}

/// Begins the output set of a run into `out` (see [`orchard::io::output_set`]): `inputs` are
/// protected from being replaced by an output, and `names` (the files the run writes) are
/// checked against `force` before any work starts.
pub fn begin_set(
    out: &Path,
    force: bool,
    inputs: &[&Path],
    names: &[&str],
) -> anyhow::Result<orchard::io::output_set::OutputSet> {
    let mut set = orchard::io::output_set::OutputSet::begin(out, force)?;
    set.protect(inputs);
    set.check(names)?;
    Ok(set)
}

/// For `#[command(mut_args(help_of(ID, HELP)))]` on a command's arguments: gives the argument
/// `id` (one of a flattened struct's) the help text `help`, leaving it where it is in the usage
/// line (`mut_arg` would move it to the end).
pub fn help_of(id: &'static str, help: &'static str) -> impl FnMut(clap::Arg) -> clap::Arg {
    move |a| {
        if a.get_id() == id {
            a.help(help)
        } else {
            a
        }
    }
}

/// Swaps a run's staged outputs in, then prints the run's `warnings` with the swap's own, if
/// any, added at the end.
pub fn commit_outputs(
    out_set: orchard::io::output_set::OutputSet,
    warnings: &mut Vec<String>,
) -> anyhow::Result<()> {
    if let Some(w) = out_set.commit()? {
        warnings.push(w);
    }
    for w in warnings.iter() {
        errln!("warning: {w}");
    }
    Ok(())
}

/// Block ids from a comma-separated `--only-blocks` list: trimmed, empty ones dropped.
pub fn clean_ids(ids: &[String]) -> Vec<String> {
    ids.iter()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Describe cloud and polygon files (like `pdal info` / `lasinfo`).
    Info(info::Args),
    /// Print the effective configuration as TOML.
    Config(config::Args),
    /// Clip a cloud into tree blocks and keep the red (apple-coloured) points of each.
    Clip(clip::Args),
    /// Detect apples and estimate the yield of every block (the main job).
    Process(process::Args),
    /// Split flights into `process --only-blocks` tasks: tasks.csv and a Slurm job array.
    Plan(plan::Args),
    /// Join the part folders of planned tasks into the outputs of one whole run.
    Merge(merge::Args),
    /// Write a COPC file (an octree of LAZ chunks) for reading by block.
    Index(index::Args),
    /// Make a synthetic orchard with ground truth.
    Synth(synth::Args),
    /// Score detected apples against a synthetic orchard's truth.
    Evaluate(evaluate::Args),
    /// Calibrate block estimates against harvest weights.
    Calibrate(calibrate::Args),
    /// Run the detection over a grid of parameter settings.
    Sweep(sweep::Args),
    /// Cloth-simulation ground filter.
    Ground(ground::Args),
    /// 2D LiDAR tree finder: registration, LAPO-DBSCAN trees, simulator, evaluation.
    Lidar2d(lidar2d::Args),
}

/// Parses the command line, runs the command, prints any error with its causes.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(asked) = cli.common.threads {
        let n = capped_threads(asked, available_cores());
        if n != asked {
            errln!(
                "warning: --threads {asked} is more than {MAX_THREADS_PER_CORE} per core ({} cores): using {n}",
                available_cores()
            );
        }
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            errln!("error: cannot set {n} threads: {e}");
            return ExitCode::from(2);
        }
    }
    let result = match &cli.command {
        Command::Info(a) => info::run(a, &cli.common),
        Command::Config(a) => config::run(a, &cli.common),
        Command::Clip(a) => clip::run(a, &cli.common),
        Command::Process(a) => process::run(a, &cli.common),
        Command::Plan(a) => plan::run(a, &cli.common),
        Command::Merge(a) => merge::run(a, &cli.common),
        Command::Index(a) => index::run(a, &cli.common),
        Command::Synth(a) => synth::run(a, &cli.common),
        Command::Evaluate(a) => evaluate::run(a, &cli.common),
        Command::Calibrate(a) => calibrate::run(a, &cli.common),
        Command::Sweep(a) => sweep::run(a, &cli.common),
        Command::Ground(a) => ground::run(a, &cli.common),
        Command::Lidar2d(a) => lidar2d::run(a, &cli.common),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of our output went away (`| head`): not a failure.
        Err(e) if is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            for w in warnings_before(&e) {
                errln!("warning: {w}");
            }
            errln!("error: {}", error_text(&e));
            ExitCode::from(1)
        }
    }
}

/// The warnings a run gathered before the error that ended it (see
/// [`orchard_core::Error::AfterWarnings`]), so that a refusal is shown with what may explain it.
pub fn warnings_before(e: &anyhow::Error) -> &[String] {
    e.chain()
        .filter_map(|c| c.downcast_ref::<orchard_core::Error>())
        .map(|c| c.warnings())
        .find(|w| !w.is_empty())
        .unwrap_or(&[])
}

/// An error with its causes, `: `-separated, each cause left out when the text before it
/// already says it (our file errors print their OS error themselves and also keep it as the
/// cause, which `{:#}` would print twice).
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

/// The most worker threads per core `--threads` may ask for; more only add switching cost
/// (results do not depend on the thread count).
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The number of cores this process may use (1 when unknown).
fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The thread count used for `--threads asked` on `cores` cores: at most
/// [`MAX_THREADS_PER_CORE`] per core; 0 keeps rayon's default (one per core).
pub fn capped_threads(asked: usize, cores: usize) -> usize {
    asked.min(MAX_THREADS_PER_CORE * cores.max(1))
}

/// True when an error (or one of its causes) is a write into a closed pipe.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_os_error_is_printed_once_and_context_is_kept() {
        let io = std::io::Error::from(std::io::ErrorKind::NotFound);
        let msg = io.to_string();
        let e: anyhow::Error = orchard::Error::io("/nope.laz", io).into();
        let e = e.context("reading the cloud");
        let text = error_text(&e);
        assert_eq!(text.matches(&msg).count(), 1, "{text}");
        assert!(text.starts_with("reading the cloud: /nope.laz: "), "{text}");
    }

    #[test]
    fn thread_count_is_capped_at_a_multiple_of_the_cores() {
        assert_eq!(capped_threads(100_000, 2), 2 * MAX_THREADS_PER_CORE);
        assert_eq!(capped_threads(3, 2), 3);
        assert_eq!(capped_threads(0, 2), 0);
        assert_eq!(capped_threads(9, 0), MAX_THREADS_PER_CORE.min(9));
    }
}
