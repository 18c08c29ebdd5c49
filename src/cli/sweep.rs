//! `orchard sweep`: the detection over a grid of parameter settings, scored against a reference
//! (see [`orchard::sweep`]). Writes `DIR/sweep.csv`, `best.toml`, `sweep.png` and `sweep.svg`,
//! then prints the settings ranked by the objective.

use super::{progress, Common};
use anyhow::Context;
use orchard::sweep::{self, write::OUTPUTS, Grid, Objective, Reference, SweepOptions};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

/// Arguments of `orchard sweep`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The flight's cloud and polygons, and the output folder.
    #[command(flatten)]
    pub flight: super::FlightArgs,
    /// The grid: config parameters with lists of values, e.g. configs/sweep-paper.toml.
    #[arg(long, value_name = "FILE")]
    pub grid: PathBuf,
    /// Reference per block: CSV with block_id and apples and/or mass_kg.
    #[arg(long, value_name = "CSV", group = "objective_source")]
    pub reference: Option<PathBuf>,
    /// Harvest sheet (`block_id,mass_kg[,apples]`) as `orchard calibrate` reads it.
    #[arg(long, value_name = "CSV", group = "objective_source")]
    pub harvest: Option<PathBuf>,
    /// A synthetic orchard's folder (`orchard synth`): adds precision, recall and F1.
    #[arg(long, value_name = "DIR", group = "objective_source")]
    pub truth: Option<PathBuf>,
    /// What picks the best setting: apples-mae, apples-rmse, apples-diff, apples-r2, mass-mae,
    /// mass-rmse, mass-diff, mass-r2, f1, f1-visible25 (default: depends on the reference).
    #[arg(long, value_name = "NAME")]
    pub objective: Option<String>,
    /// Only these blocks (comma-separated ids).
    #[arg(long, value_delimiter = ',', value_name = "IDS")]
    pub only_blocks: Vec<String>,
    /// Remove ground first: `csf` (cloth simulation, `[ground]`) or `none`, as in `process`.
    #[arg(long, value_parser = ["none", "csf"], default_value = "none")]
    pub ground: String,
    /// The unit of the cloud's coordinates when its CRS states a wrong one or none, as in
    /// `process` (a cloud in feet or degrees is refused).
    #[arg(long, value_name = "UNIT", value_parser = super::process::parse_units)]
    pub cloud_units: Option<orchard::crs::LinearUnit>,
}

/// Runs `orchard sweep`.
pub fn run(args: &Args, common: &Common) -> anyhow::Result<()> {
    let cfg = common.load_config()?;
    let reference = match (&args.reference, &args.harvest, &args.truth) {
        (Some(p), None, None) => Reference::counts(p)?,
        (None, Some(p), None) => {
            let (r, warnings) = Reference::harvest(p)?;
            for w in warnings {
                errln!("warning: {w}");
            }
            r
        }
        (None, None, Some(p)) => Reference::truth(p)?,
        _ => anyhow::bail!("give exactly one of --reference CSV, --harvest CSV or --truth DIR"),
    };
    let objective = args
        .objective
        .as_deref()
        .map(Objective::parse)
        .transpose()?;
    let grid = Grid::from_file(&args.grid, &cfg)?;
    let only = super::clean_ids(&args.only_blocks);
    let opts = SweepOptions {
        ground: args.ground == "csf",
        only_blocks: only,
        objective,
        cloud_units: args.cloud_units,
    };
    let plan = sweep::plan(
        &args.flight.cloud,
        &args.flight.blocks,
        &grid,
        &cfg,
        reference,
        opts,
    )?;
    let mut out_set = args.flight.begin_outputs(common.force, &[])?;
    out_set.check(&OUTPUTS)?;
    let out_dir = out_set.dir();
    let n_blocks = plan.block_sets[0].selected.len() as u64;
    let n_settings = plan.settings.len();
    if !common.quiet {
        errln!(
            "sweep: {n_settings} setting(s) × {n_blocks} block(s), {} read(s) of the cloud, objective {}",
            plan.groups.len(),
            plan.objective.name()
        );
    }

    let header = orchard::io::CloudReader::point_count(&args.flight.cloud)?;
    let read_bar = progress::bar(header, "read", common.quiet);
    let bar = progress::bar(
        n_settings as u64 * n_blocks,
        "settings×blocks",
        common.quiet,
    );
    let done = AtomicU64::new(0);
    let mut swept = sweep::run(
        plan,
        &sweep::Progress {
            group: &|g, n| {
                read_bar.set_position(0);
                read_bar.set_message(format!("read {}/{n}", g + 1));
            },
            points: &|n| read_bar.set_position(n),
            block: &|| {
                let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                bar.set_position(k);
            },
            ground: &progress::Bars::new(common.quiet),
        },
    )
    .with_context(|| format!("sweeping {}", args.flight.cloud.display()))?;
    read_bar.finish_and_clear();
    bar.finish_and_clear();
    sweep::write::write_outputs(out_dir, &mut swept)
        .with_context(|| format!("writing outputs to {}", args.flight.out.display()))?;
    super::commit_outputs(out_set, &mut swept.warnings)?;
    if !common.quiet {
        print_table(&swept)?;
        let t = &swept.timings;
        errln!(
            "time: ground {:.2} s, read+clip {:.2} s ({} read(s)), detect {:.2} s, write {:.2} s; total {:.2} s",
            t.ground, t.clip, swept.reads, t.detect, t.write, t.total + t.write
        );
        errln!("outputs in {}", args.flight.out.display());
    }
    Ok(())
}

/// Prints the settings, best first (at most 20), on stdout.
fn print_table(s: &sweep::Swept) -> anyhow::Result<()> {
    let o = s.plan.objective;
    let mut order: Vec<usize> = (0..s.results.len()).collect();
    order.sort_by(|&a, &b| {
        let (va, vb) = (s.results[a].objective, s.results[b].objective);
        match (va, vb) {
            (Some(x), Some(y)) => {
                let c = x.total_cmp(&y);
                if o.higher_is_better() {
                    c.reverse()
                } else {
                    c
                }
            }
            (Some(_), None) => std::cmp::Ordering::Less,
            (None, Some(_)) => std::cmp::Ordering::Greater,
            (None, None) => std::cmp::Ordering::Equal,
        }
        .then(a.cmp(&b))
    });
    let names: Vec<String> = s
        .plan
        .grid
        .params
        .iter()
        .map(|p| p.written.clone())
        .collect();
    outln!(
        "{:>4} {} {:>8} {:>10} {:>14}",
        "set",
        names
            .iter()
            .map(|n| format!("{n:>12}"))
            .collect::<Vec<_>>()
            .join(" "),
        "apples",
        "mass_kg",
        o.name()
    );
    for &i in order.iter().take(20) {
        let r = &s.results[i];
        outln!(
            "{:>4} {} {:>8} {:>10.2} {:>14}{}",
            r.index,
            r.values
                .iter()
                .map(|v| format!("{:>12}", sweep::grid::show(v)))
                .collect::<Vec<_>>()
                .join(" "),
            r.total_apples,
            r.total_mass_kg,
            r.objective
                .map(|v| format!("{v:.4}"))
                .unwrap_or_else(|| "n/a".into()),
            if s.best == Some(i) { "  ← best" } else { "" }
        );
    }
    if order.len() > 20 {
        outln!("… {} more in sweep.csv", order.len() - 20);
    }
    Ok(())
}
