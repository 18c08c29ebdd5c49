//! Helpers shared by the integration tests: the binary under test and how to run it, the
//! team's shared data and the committed sample, and one reader of the CSV files the commands
//! write.
//!
//! Each test file includes this module with `mod common;`; not every file uses every helper.
#![allow(dead_code)]

use std::collections::HashMap;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `orchard` binary built for these tests.
pub fn orchard() -> Command {
    Command::new(env!("CARGO_BIN_EXE_orchard"))
}

/// The file or folder `rel` inside `../shared/data/` (beside the project root).
///
/// `None`, with a message, when it is absent outside CI; in CI (`CI=true`) the shared data is
/// always there, so its absence fails the test instead of letting it pass unchecked.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel);
    if p.exists() {
        return Some(p);
    }
    let in_ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    assert!(
        !in_ci,
        "{} is missing: in CI the shared data must be present",
        p.display()
    );
    eprintln!("skipping: {} is not present", p.display());
    None
}

/// The path of `name` in the committed sample orchard (`data/sample/`), as a string argument.
pub fn sample(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/sample")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

/// Runs `orchard ARGS` and returns its output, whatever its exit status.
pub fn run<S: AsRef<OsStr>>(args: impl IntoIterator<Item = S>) -> Output {
    orchard().args(args).output().expect("run orchard")
}

/// Runs `orchard ARGS` and fails the test, with its output, when it does not succeed (`what`
/// names the step in the message).
pub fn run_ok<S: AsRef<OsStr>>(args: impl IntoIterator<Item = S>, what: &str) -> Output {
    let o = run(args);
    assert_success(&o, what);
    o
}

/// Fails the test, with the run's stdout and stderr, when the run (`what`) did not succeed.
pub fn assert_success(o: &Output, what: &str) {
    assert!(o.status.success(), "{what} failed: {}", text(o));
}

/// What a run wrote on stdout.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// What a run wrote on stderr.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// What a run wrote on stdout, then on stderr.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A path as a command-line argument (the tests' temporary paths are UTF-8).
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `orchard --quiet synth --preset tiny` with `blocks_per_row` blocks in each row of
/// `trees_per_block` trees into `out`, then `extra` flags; whatever its exit.
pub fn synth_tiny(out: &Path, blocks_per_row: u32, trees_per_block: u32, extra: &[&str]) -> Output {
    let (b, t) = (blocks_per_row.to_string(), trees_per_block.to_string());
    let mut args = vec!["--quiet", "synth", "--preset", "tiny"];
    args.extend([
        "--blocks-per-row",
        &b,
        "--trees-per-block",
        &t,
        "--out",
        arg(out),
    ]);
    args.extend_from_slice(extra);
    run(args)
}

/// `orchard lidar2d SUB --scans SCANS EXTRA --out OUT`, whatever its exit. The global flags
/// (`-q`, `--seed`, `--config`, ...) may stand in `extra`.
pub fn lidar2d(sub: &str, scans: &Path, extra: &[&str], out: &Path) -> Output {
    orchard()
        .args(["lidar2d", sub, "--scans"])
        .arg(scans)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .expect("run orchard")
}

/// `orchard -q lidar2d simulate EXTRA --out SIM`; fails the test, with its output, when it does
/// not succeed.
pub fn lidar2d_simulate(sim: &Path, extra: &[&str]) {
    let o = orchard()
        .args(["-q", "lidar2d", "simulate"])
        .args(extra)
        .arg("--out")
        .arg(sim)
        .output()
        .expect("run orchard");
    assert_success(&o, "lidar2d simulate");
}

/// `orchard -q lidar2d run` on the scans and odometry of the simulation in `sim`, with `extra`,
/// into `out`; fails the test, with its output, when it does not succeed.
pub fn lidar2d_run_simulated(sim: &Path, extra: &[&str], out: &Path) {
    let odometry = sim.join("odometry.csv");
    let mut args = vec!["-q", "--odometry", arg(&odometry)];
    args.extend_from_slice(extra);
    let o = lidar2d("run", &sim.join("scans.csv"), &args, out);
    assert_success(&o, "lidar2d run");
}

/// Names in `dir` that a run left beside its output folder (staging folders, lock files: names
/// holding `.orchard-`).
pub fn leftovers(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".orchard-"))
        .collect()
}

/// Whether `strace` can trace a program here (installed, and ptrace permitted); says so when it
/// cannot, for the tests that then skip their fault injection.
pub fn strace_works() -> bool {
    let ok = Command::new("strace")
        .args(["-f", "-o", "/dev/null", "true"])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("skipped: strace is not installed or ptrace is not permitted here");
    }
    ok
}

/// Runs `orchard ARGS` under strace with the one fault `inject` (an strace `inject=`
/// expression, e.g. `write:signal=KILL:when=3`); returns its exit code, `None` when a signal
/// killed it. A panic fails the test.
pub fn run_with_fault<S: AsRef<OsStr>>(
    args: impl IntoIterator<Item = S>,
    inject: &str,
) -> Option<i32> {
    let o = Command::new("strace")
        .args(["-f", "-o", "/dev/null", "-e", &format!("inject={inject}")])
        .arg(env!("CARGO_BIN_EXE_orchard"))
        .args(args)
        .output()
        .expect("run strace");
    let err = stderr(&o);
    assert!(
        !err.contains("panicked"),
        "{inject}: the run panicked: {err}"
    );
    // strace exits with the traced program's code, or 128+signal
    o.status.code().filter(|c| *c < 128)
}

/// One `process` run over the committed sample orchard into `tmp/whole`, and its `plan` in two
/// tasks (with `plan_args` added) into `tmp/plan`; returns the two folders.
pub fn sample_whole_run_and_plan(tmp: &Path, plan_args: &[&str]) -> (PathBuf, PathBuf) {
    let (cloud, blocks) = (sample("cloud.laz"), sample("blocks.geojson"));
    let whole = tmp.join("whole");
    let plan = tmp.join("plan");
    let (w, p) = (whole.to_string_lossy(), plan.to_string_lossy());
    run_ok(
        [
            "-q", "process", "--cloud", &cloud, "--blocks", &blocks, "--out", &w,
        ],
        "process",
    );
    let mut args = vec![
        "-q", "plan", "--cloud", &cloud, "--blocks", &blocks, "--tasks", "2",
    ];
    args.extend_from_slice(plan_args);
    args.extend(["--out", &p]);
    run_ok(args, "plan");
    (whole, plan)
}

/// The part folders the tasks of a plan wrote (`PLAN/parts/*`), in name order.
pub fn planned_parts(plan: &Path) -> Vec<PathBuf> {
    let mut parts: Vec<PathBuf> = std::fs::read_dir(plan.join("parts"))
        .unwrap_or_else(|e| panic!("{}/parts: {e}", plan.display()))
        .map(|e| e.unwrap().path())
        .collect();
    parts.sort();
    parts
}

/// Fails the test unless each of `files` has the same bytes in folder `a` as in folder `b`
/// (`what` says what `a` is, in the message).
pub fn assert_same_files(a: &Path, b: &Path, files: &[&str], what: &str) {
    for f in files {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}: {what} differs from the one-machine run"
        );
    }
}

/// A CSV file read whole: its header and its rows as text, cells found by column name.
///
/// Every failure (no such file, a malformed row, no such column, a cell that is not a number)
/// fails the test with the file named.
pub struct Csv {
    /// Where the text came from, for messages.
    pub source: String,
    /// The column names, in file order.
    pub header: Vec<String>,
    /// The rows after the header, one cell per column.
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    /// Reads the CSV file at `path`.
    pub fn read(path: impl AsRef<Path>) -> Csv {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        Csv::parse(&text, &path.display().to_string())
    }

    /// Reads CSV text (a command's stdout, say); `source` names it in messages.
    pub fn parse(text: &str, source: &str) -> Csv {
        let mut r = csv::Reader::from_reader(text.as_bytes());
        let header = r
            .headers()
            .unwrap_or_else(|e| panic!("{source}: bad header: {e}"))
            .iter()
            .map(String::from)
            .collect();
        let rows = r
            .records()
            .map(|rec| {
                rec.unwrap_or_else(|e| panic!("{source}: bad row: {e}"))
                    .iter()
                    .map(String::from)
                    .collect()
            })
            .collect();
        Csv {
            source: source.to_string(),
            header,
            rows,
        }
    }

    /// The index of column `name`.
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("{}: no column {name} in {:?}", self.source, self.header))
    }

    /// The cell of column `name` in `row` (one of [`Csv::rows`]).
    pub fn get<'a>(&self, row: &'a [String], name: &str) -> &'a str {
        &row[self.col(name)]
    }

    /// The cell of column `name` in `row`, parsed as a `T` (an integer, say).
    pub fn value<T: std::str::FromStr>(&self, row: &[String], name: &str) -> T
    where
        T::Err: std::fmt::Display,
    {
        let cell = self.get(row, name);
        cell.parse().unwrap_or_else(|e| {
            panic!(
                "{}: {name} = {cell:?} does not parse as {}: {e}",
                self.source,
                std::any::type_name::<T>()
            )
        })
    }

    /// The cell of column `name` in `row`, as a number.
    pub fn number(&self, row: &[String], name: &str) -> f64 {
        self.value(row, name)
    }

    /// Column `name`, top to bottom.
    pub fn column(&self, name: &str) -> Vec<&str> {
        let i = self.col(name);
        self.rows.iter().map(|r| r[i].as_str()).collect()
    }

    /// Column `name`, top to bottom, as numbers.
    pub fn numbers(&self, name: &str) -> Vec<f64> {
        self.rows.iter().map(|r| self.number(r, name)).collect()
    }

    /// Columns `names` as numbers, one row of them per row of the file.
    pub fn rows_of(&self, names: &[&str]) -> Vec<Vec<f64>> {
        self.rows
            .iter()
            .map(|r| names.iter().map(|n| self.number(r, n)).collect())
            .collect()
    }

    /// Column `value` as numbers, keyed by the text of column `key`.
    pub fn by_key(&self, key: &str, value: &str) -> HashMap<String, f64> {
        let k = self.col(key);
        self.rows
            .iter()
            .map(|r| (r[k].clone(), self.number(r, value)))
            .collect()
    }
}
