//! Helpers shared by the integration tests: the binary under test and the team's shared data.
//!
//! Each test file includes this module with `mod common;`; not every file uses every helper.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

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

/// Runs `orchard ARGS` and fails the test, with its output, when it does not succeed (`what`
/// names the step in the message).
pub fn run_ok(args: &[&str], what: &str) -> std::process::Output {
    let o = orchard().args(args).output().expect("run orchard");
    assert!(
        o.status.success(),
        "{what} failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// One `process` run over the committed sample orchard into `tmp/whole`, and its `plan` in two
/// tasks (with `plan_args` added) into `tmp/plan`; returns the two folders.
pub fn sample_whole_run_and_plan(tmp: &Path, plan_args: &[&str]) -> (PathBuf, PathBuf) {
    let (cloud, blocks) = (sample("cloud.laz"), sample("blocks.geojson"));
    let whole = tmp.join("whole");
    let plan = tmp.join("plan");
    let (w, p) = (whole.to_string_lossy(), plan.to_string_lossy());
    run_ok(
        &[
            "-q", "process", "--cloud", &cloud, "--blocks", &blocks, "--out", &w,
        ],
        "process",
    );
    let mut args = vec![
        "-q", "plan", "--cloud", &cloud, "--blocks", &blocks, "--tasks", "2",
    ];
    args.extend_from_slice(plan_args);
    args.extend(["--out", &p]);
    run_ok(&args, "plan");
    (whole, plan)
}
