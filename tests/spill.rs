//! `process` with its held points spilled to temporary files (`[process] memory_budget_mb`,
//! `orchard::process::spill`): the outputs must be byte for byte those of a run holding
//! everything in memory, at any thread count, and the temporaries must be gone after a run,
//! whether it succeeded or failed.

mod common;

use common::{leftovers, run, sample, stderr};
use std::path::Path;

/// `process` of the sample orchard into `out` with `[process] memory_budget_mb = budget`.
fn process(dir: &Path, out: &Path, budget: u64, extra: &[&str]) -> std::process::Output {
    let config = dir.join(format!("budget-{budget}.toml"));
    std::fs::write(&config, format!("[process]\nmemory_budget_mb = {budget}\n")).unwrap();
    let (cloud, blocks) = (sample("cloud.laz"), sample("blocks.geojson"));
    let mut args = vec![
        "--force".to_string(),
        "--config".into(),
        config.display().to_string(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(["process", "--cloud", &cloud, "--blocks", &blocks, "--out"].map(String::from));
    args.push(out.display().to_string());
    run(args)
}

/// The manifest without what differs between any two runs (timings).
fn manifest_without_timings(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m.as_object_mut().unwrap().remove("timings_s");
    for b in m["blocks"].as_array_mut().unwrap() {
        b.as_object_mut().unwrap().remove("seconds");
    }
    m
}

#[test]
fn spilled_runs_write_the_outputs_of_a_run_in_memory() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let o = process(tmp.path(), &whole, 0, &["--threads", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("spilled"), "{}", stderr(&o));
    for threads in ["1", "2"] {
        let out = tmp.path().join(format!("spilled-{threads}"));
        // 1 MB: less than the sample's canopy samples alone, so the read spills
        let o = process(tmp.path(), &out, 1, &["--threads", threads]);
        let err = stderr(&o);
        assert!(o.status.success(), "{err}");
        assert!(
            err.contains("spilled") && err.contains("temporary file"),
            "{err}"
        );
        for name in orchard::process::write::OUTPUTS {
            if name != "manifest.json" {
                assert_eq!(
                    std::fs::read(whole.join(name)).unwrap(),
                    std::fs::read(out.join(name)).unwrap(),
                    "{name} differs with spilling at {threads} thread(s)"
                );
            }
        }
        assert_eq!(
            manifest_without_timings(&whole),
            manifest_without_timings(&out),
            "manifest.json differs with spilling at {threads} thread(s)"
        );
        assert_eq!(leftovers(tmp.path()), Vec::<String>::new());
        let names: Vec<String> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains("spill"))
            .collect();
        assert!(names.is_empty(), "spill files in the outputs: {names:?}");
    }
}

#[test]
fn a_spilled_run_that_fails_after_the_read_leaves_nothing_and_stale_spills_go() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // a dead run's staging folder holding its spill files
    let stale = tmp.path().join(".out.orchard-new-dead");
    std::fs::create_dir_all(stale.join(".orchard-spill-dead")).unwrap();
    std::fs::write(stale.join(".orchard-spill-dead/group-00000.bin"), "old").unwrap();
    // feet are refused after the read, once the points were spilled
    let o = process(tmp.path(), &out, 1, &["--threads", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stale.exists(), "the dead run's spill files are left");
    let failed = tmp.path().join("failed");
    let o = process(tmp.path(), &failed, 1, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&failed).unwrap();
    let (cloud, blocks) = (sample("cloud.laz"), sample("blocks.geojson"));
    let config = tmp.path().join("budget-1.toml");
    let o = run([
        "--config",
        &config.display().to_string(),
        "process",
        "--cloud",
        &cloud,
        "--blocks",
        &blocks,
        "--cloud-units",
        "foot",
        "--out",
        &failed.display().to_string(),
    ]);
    let err = stderr(&o);
    assert!(!o.status.success() && err.contains("feet"), "{err}");
    assert!(!failed.exists(), "a failed run left {}", failed.display());
    assert_eq!(leftovers(tmp.path()), Vec::<String>::new());
}
