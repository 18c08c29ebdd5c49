//! `plan`'s job array on a real Slurm cluster: `sbatch --wait DIR/process.sbatch`, then `merge`,
//! against one `process` run on the committed sample (data/sample), byte for byte for the CSVs.
//!
//! Needs a cluster whose `sbatch` reaches it (`scripts/slurm-local.sh start` brings up one on
//! this machine; `.ci/run` does so) and `ORCHARD_SLURM_TEST=1`. Without that variable the test
//! skips with a message, except under `CI=true`, where it fails.

mod common;

use common::{arg as s, assert_same_files, assert_success, planned_parts, run_ok};
use std::process::Command;

#[test]
fn the_plan_runs_as_a_slurm_job_array_and_merges_into_the_one_machine_run() {
    if std::env::var("ORCHARD_SLURM_TEST").as_deref() != Ok("1") {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("CI=true but ORCHARD_SLURM_TEST is not 1: start the cluster with scripts/slurm-local.sh start");
        }
        eprintln!("skipped: set ORCHARD_SLURM_TEST=1 with a running cluster (scripts/slurm-local.sh start)");
        return;
    }
    // The job's tasks must see the folder: a temporary folder on this machine's file system.
    let tmp = tempfile::tempdir().unwrap();
    let (whole, plan) = common::sample_whole_run_and_plan(tmp.path(), &["--cpus-per-task", "1"]);
    let o = Command::new("sbatch")
        .arg("--wait")
        .arg(plan.join("process.sbatch"))
        .output()
        .expect("sbatch is not installed or not on PATH");
    assert_success(&o, "sbatch --wait");
    let parts = planned_parts(&plan);
    assert_eq!(parts.len(), 2, "one part per array task");
    let merged = plan.join("merged");
    let mut args = vec!["-q", "merge", "--out", s(&merged), "--parts"];
    args.extend(parts.iter().map(|p| s(p)));
    run_ok(args, "merge");
    assert_same_files(
        &merged,
        &whole,
        &["blocks.csv", "apples.csv"],
        "the Slurm run",
    );
}
