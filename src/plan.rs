//! `plan`: one or many flights split into `process --only-blocks` tasks of about equal points,
//! written as `tasks.csv` (the command line of every task: the contract any engine runs) and
//! `process.sbatch` (a Slurm job array, one task per array index).
//!
//! A block's points are estimated without reading the points: the cloud header's point count
//! spread evenly over its x/y bounds, times the block polygon's area (over the polygons' total
//! area when the header has no bounds, e.g. PLY). Blocks are dealt largest first to the task
//! with the fewest points so far (ties: the lower task number); each task lists its blocks in
//! file order. Every task still reads its whole cloud: the split shares the detection, which is
//! most of the time, not the read.

use geo::Area;
use orchard_core::blocks::BlockSet;
use orchard_core::{Error, Result};
use orchard_io::polygons::read_blocks;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Columns of `tasks.csv`.
pub const TASK_COLUMNS: [&str; 5] = ["task", "flight", "block_ids", "points_estimate", "command"];

/// One flight: a cloud and its block polygons.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    /// Flight name (folder name of its parts).
    pub name: String,
    /// The dense cloud.
    pub cloud: PathBuf,
    /// The block polygons.
    pub blocks: PathBuf,
}

/// One task: some blocks of one flight.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// Task number, from 1 (the Slurm array index).
    pub task: usize,
    /// Flight name.
    pub flight: String,
    /// Block ids, in file order.
    pub block_ids: Vec<String>,
    /// Estimated points in these blocks.
    pub points_estimate: u64,
    /// The part folder this task writes.
    pub out: PathBuf,
    /// The shell command line of the task.
    pub command: String,
}

/// What goes into every task's command besides cloud, blocks, blocks and output.
#[derive(Debug, Clone, Default)]
pub struct CommandTemplate {
    /// The orchard program to call.
    pub program: String,
    /// Arguments placed after `process` (config, seed, ground, checksum, column names), each
    /// one word.
    pub extra_args: Vec<String>,
}

/// Quotes `s` for a POSIX shell when it holds anything but safe characters.
pub fn shell_quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./,:=+@%".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// Reads `flights.csv` (`flight,cloud,blocks`; paths relative to the CSV's folder). A missing
/// column, an empty or doubled flight name, or a cloud or polygon file that does not exist is an
/// error naming the file and line.
pub fn read_flights(path: &Path) -> Result<Vec<Flight>> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| Error::bad_input(path, format!("cannot read: {e}")))?;
    let headers = rdr
        .headers()
        .map_err(|e| Error::bad_input(path, format!("cannot read the header: {e}")))?
        .clone();
    let col = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            Error::bad_input(
                path,
                format!("no `{name}` column (the columns must be flight,cloud,blocks)"),
            )
        })
    };
    let (cf, cc, cb) = (col("flight")?, col("cloud")?, col("blocks")?);
    let base = path.parent().unwrap_or(Path::new(""));
    let mut flights: Vec<Flight> = Vec::new();
    for (k, rec) in rdr.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {line}: {e}")))?;
        let get = |c: usize| rec.get(c).unwrap_or("").to_string();
        let (name, cloud, blocks) = (get(cf), get(cc), get(cb));
        if name.is_empty() || cloud.is_empty() || blocks.is_empty() {
            return Err(Error::bad_input(
                path,
                format!("line {line}: flight, cloud and blocks must all be given"),
            ));
        }
        if flights.iter().any(|f| f.name == name) {
            return Err(Error::bad_input(
                path,
                format!("line {line}: flight `{name}` is listed twice"),
            ));
        }
        let resolve = |p: &str| base.join(p);
        let (cloud, blocks) = (resolve(&cloud), resolve(&blocks));
        for (what, p) in [("cloud", &cloud), ("polygon file", &blocks)] {
            if !p.is_file() {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "line {line}: the {what} {} of flight `{name}` does not exist",
                        p.display()
                    ),
                ));
            }
        }
        flights.push(Flight {
            name,
            cloud,
            blocks,
        });
    }
    if flights.is_empty() {
        return Err(Error::bad_input(path, "no flights listed"));
    }
    Ok(flights)
}

/// Estimated points per block (see the module docs).
pub fn estimate_points(cloud: &Path, blocks: &BlockSet) -> Result<Vec<u64>> {
    let info = orchard_io::CloudReader::open(cloud)?.info().clone();
    let areas: Vec<f64> = blocks
        .blocks
        .iter()
        .map(|b| b.geometry.unsigned_area())
        .collect();
    let b = &info.bounds;
    let header_area = if b.is_empty() {
        0.0
    } else {
        (b.max[0] - b.min[0]) * (b.max[1] - b.min[1])
    };
    let spread_over = if header_area > 0.0 {
        header_area
    } else {
        areas.iter().sum::<f64>().max(f64::MIN_POSITIVE)
    };
    let density = info.point_count as f64 / spread_over;
    Ok(areas.iter().map(|a| (a * density).round() as u64).collect())
}

/// Deals blocks (their estimated points) to `n` groups, largest first to the lightest group;
/// returns the block indices of each group in ascending order (empty groups dropped).
pub fn balance(points: &[u64], n: usize) -> Vec<Vec<usize>> {
    let n = n.max(1).min(points.len().max(1));
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[b].cmp(&points[a]).then(a.cmp(&b)));
    let mut groups: Vec<(u64, Vec<usize>)> = vec![(0, Vec::new()); n];
    for i in order {
        let g = (0..n)
            .min_by_key(|&g| (groups[g].0, groups[g].1.len(), g))
            .unwrap_or(0);
        groups[g].0 += points[i];
        groups[g].1.push(i);
    }
    groups
        .into_iter()
        .map(|(_, mut v)| {
            v.sort_unstable();
            v
        })
        .filter(|v| !v.is_empty())
        .collect()
}

/// Shares `tasks` among flights in proportion to their points: one each, then every further
/// task to the flight with the most points per task (D'Hondt), never more tasks than blocks.
fn share_tasks(points: &[u64], blocks: &[usize], tasks: usize) -> Vec<usize> {
    let mut share = vec![1usize; points.len()];
    for _ in points.len()..tasks {
        let next = (0..points.len())
            .filter(|&f| share[f] < blocks[f])
            .max_by(|&a, &b| {
                let (pa, pb) = (
                    points[a] as f64 / share[a] as f64,
                    points[b] as f64 / share[b] as f64,
                );
                pa.total_cmp(&pb).then(b.cmp(&a))
            });
        match next {
            Some(f) => share[f] += 1,
            None => break,
        }
    }
    share
}

/// Makes the tasks of `flights` split into `tasks` tasks (at least one per flight), each
/// writing into `parts/<flight>/task-NNNN` under `out` (`parts/task-NNNN` for one flight).
/// `columns` reads the polygons as `process` will.
pub fn plan_tasks(
    flights: &[Flight],
    tasks: usize,
    out: &Path,
    columns: &orchard_core::blocks::BlockColumns,
    template: &CommandTemplate,
) -> Result<Vec<Task>> {
    if tasks < flights.len() {
        return Err(Error::param(
            "tasks",
            format!(
                "{tasks} task(s) for {} flights: every flight needs at least one",
                flights.len()
            ),
        ));
    }
    let mut per_flight = Vec::new();
    for f in flights {
        let (blocks, _) = read_blocks(&f.blocks, columns)?;
        if let Some(b) = blocks.blocks.iter().find(|b| b.id.contains(',')) {
            return Err(Error::bad_input(
                &f.blocks,
                format!(
                    "block id `{}` holds a comma, which --only-blocks cannot pass",
                    b.id
                ),
            ));
        }
        if blocks.blocks.is_empty() {
            return Err(Error::bad_input(&f.blocks, "no blocks to plan"));
        }
        let points = estimate_points(&f.cloud, &blocks)?;
        per_flight.push((blocks, points));
    }
    let totals: Vec<u64> = per_flight.iter().map(|(_, p)| p.iter().sum()).collect();
    let counts: Vec<usize> = per_flight.iter().map(|(b, _)| b.blocks.len()).collect();
    let shares = share_tasks(&totals, &counts, tasks);
    let one = flights.len() == 1;
    let mut out_tasks = Vec::new();
    for ((f, (blocks, points)), share) in flights.iter().zip(&per_flight).zip(shares) {
        for group in balance(points, share) {
            let task = out_tasks.len() + 1;
            let dir = if one {
                out.join("parts").join(format!("task-{task:04}"))
            } else {
                out.join("parts")
                    .join(&f.name)
                    .join(format!("task-{task:04}"))
            };
            let ids: Vec<String> = group.iter().map(|&i| blocks.blocks[i].id.clone()).collect();
            let mut words = vec![
                template.program.clone(),
                "process".into(),
                "--cloud".into(),
                f.cloud.display().to_string(),
                "--blocks".into(),
                f.blocks.display().to_string(),
                "--only-blocks".into(),
                ids.join(","),
                "--out".into(),
                dir.display().to_string(),
            ];
            words.extend(template.extra_args.iter().cloned());
            let command = words
                .iter()
                .map(|w| shell_quote(w))
                .collect::<Vec<_>>()
                .join(" ");
            out_tasks.push(Task {
                task,
                flight: f.name.clone(),
                block_ids: ids,
                points_estimate: group.iter().map(|&i| points[i]).sum(),
                out: dir,
                command,
            });
        }
    }
    Ok(out_tasks)
}

/// Writes `tasks.csv`.
pub fn write_tasks_csv(w: &mut dyn std::io::Write, tasks: &[Task]) -> std::io::Result<()> {
    let mut csv = csv::Writer::from_writer(w);
    csv.write_record(TASK_COLUMNS)?;
    for t in tasks {
        csv.write_record([
            t.task.to_string(),
            t.flight.clone(),
            t.block_ids.join(","),
            t.points_estimate.to_string(),
            t.command.clone(),
        ])?;
    }
    csv.flush()
}

/// The Slurm batch script: a job array of one task per index, each running its `command` from
/// `tasks.csv` verbatim; logs go to `logs/task-N.out` under `out`.
pub fn sbatch_script(tasks: &[Task], out: &Path, cpus_per_task: usize) -> String {
    let mut s = String::new();
    let logs = out.join("logs");
    let _ = writeln!(s, "#!/bin/bash");
    let _ = writeln!(s, "#SBATCH --job-name=orchard-process");
    let _ = writeln!(s, "#SBATCH --array=1-{}", tasks.len());
    let _ = writeln!(s, "#SBATCH --cpus-per-task={cpus_per_task}");
    let _ = writeln!(s, "#SBATCH --ntasks=1");
    let _ = writeln!(
        s,
        "#SBATCH --output={}",
        shell_quote(&logs.join("task-%a.out").display().to_string())
    );
    let _ = writeln!(
        s,
        "# One orchard task per array index: the same command lines as tasks.csv."
    );
    let _ = writeln!(s, "set -euo pipefail");
    let _ = writeln!(s, "case \"${{SLURM_ARRAY_TASK_ID:?not run by sbatch}}\" in");
    for t in tasks {
        let _ = writeln!(s, "  {})\n    {}\n    ;;", t.task, t.command);
    }
    let _ = writeln!(
        s,
        "  *)\n    echo \"no task $SLURM_ARRAY_TASK_ID in this plan\" >&2\n    exit 2\n    ;;"
    );
    let _ = writeln!(s, "esac");
    s
}

/// `merge.sh`: one `orchard merge` per flight, joining its parts into `merged` (`merged/<flight>`
/// for several flights).
pub fn merge_script(tasks: &[Task], out: &Path, program: &str) -> String {
    let mut s =
        String::from("#!/bin/sh\n# Joins the parts of every flight once all tasks ran.\nset -eu\n");
    let mut flights: Vec<&str> = tasks.iter().map(|t| t.flight.as_str()).collect();
    flights.dedup();
    let one = flights.len() == 1;
    for f in flights {
        let parts: Vec<String> = tasks
            .iter()
            .filter(|t| t.flight == f)
            .map(|t| shell_quote(&t.out.display().to_string()))
            .collect();
        let merged = if one {
            out.join("merged")
        } else {
            out.join("merged").join(f)
        };
        let _ = writeln!(
            s,
            "{} merge --parts {} --out {}",
            shell_quote(program),
            parts.join(" "),
            shell_quote(&merged.display().to_string())
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balance_deals_largest_first_and_keeps_file_order() {
        let g = balance(&[10, 1, 7, 3, 3], 2);
        // 10 | 7, 3 | then 3 to the first (equal loads: fewer blocks), 1 to the second: 13 and 11
        assert_eq!(g, vec![vec![0, 4], vec![1, 2, 3]]);
        // more tasks than blocks: one block each
        assert_eq!(balance(&[5, 5], 4), vec![vec![0], vec![1]]);
        let loads: Vec<u64> = balance(&[9, 8, 7, 6, 5, 4, 3, 2, 1], 3)
            .iter()
            .map(|v| v.iter().map(|&i| [9, 8, 7, 6, 5, 4, 3, 2, 1][i]).sum())
            .collect();
        // Largest first is not optimal (15, 15, 15 exists) but within 4/3 of it.
        assert_eq!(loads, vec![16, 15, 14]);
    }

    #[test]
    fn tasks_are_shared_by_points_with_one_per_flight_at_least() {
        assert_eq!(share_tasks(&[900, 100], &[50, 50], 10), vec![9, 1]);
        assert_eq!(share_tasks(&[1, 1000], &[3, 3], 4), vec![1, 3]);
    }

    #[test]
    fn flights_csv_names_the_line_of_a_missing_cloud() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.laz"), b"").unwrap();
        std::fs::write(dir.path().join("b.geojson"), b"").unwrap();
        let csv = dir.path().join("flights.csv");
        std::fs::write(
            &csv,
            "flight,cloud,blocks\nf1,a.laz,b.geojson\nf2,gone.laz,b.geojson\n",
        )
        .unwrap();
        let e = read_flights(&csv).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("gone.laz"), "{e}");
        std::fs::write(&csv, "flight,cloud,blocks\nf1,a.laz,b.geojson\n").unwrap();
        let f = read_flights(&csv).unwrap();
        assert_eq!(f[0].cloud, dir.path().join("a.laz"));
        std::fs::write(&csv, "flight,cloud\nf1,a.laz\n").unwrap();
        assert!(read_flights(&csv)
            .unwrap_err()
            .to_string()
            .contains("blocks"));
    }

    #[test]
    fn shell_quoting_survives_spaces_and_quotes() {
        assert_eq!(shell_quote("a/b-c.laz"), "a/b-c.laz");
        assert_eq!(shell_quote("my dir"), "'my dir'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
    }
}
