//! `plan` → the task commands run by a shell loop → `merge` on the committed sample
//! (data/sample), against one `process` run: the CSVs and GeoJSON byte for byte; and the parts
//! `merge` must refuse (missing, doubled, other seed) without leaving a merged folder behind.

mod common;

use common::{arg as s, assert_same_files, assert_success, planned_parts};
use common::{run as orchard, run_ok, stderr, Csv};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The committed sample's cloud and polygons.
fn sample() -> (PathBuf, PathBuf) {
    let p = |name: &str| PathBuf::from(common::sample(name));
    (p("cloud.laz"), p("blocks.geojson"))
}

/// `orchard -q process` of the sample limited to blocks `ids`, into `out`, then `extra` flags.
fn process_only(ids: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let (cloud, blocks) = sample();
    let mut args = vec![
        "-q",
        "process",
        "--cloud",
        s(&cloud),
        "--blocks",
        s(&blocks),
    ];
    args.extend(["--only-blocks", ids, "--out", s(out)]);
    args.extend_from_slice(extra);
    orchard(args)
}

#[test]
fn planned_tasks_merge_into_the_one_machine_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, plan) = common::sample_whole_run_and_plan(tmp.path(), &[]);
    let tasks = check_tasks_and_sbatch(&plan, &whole);
    let rows = &tasks.rows;
    run_task_loop(tmp.path(), rows);
    let parts = planned_parts(&plan);
    assert_eq!(parts.len(), 2);
    let merged = plan.join("merged");
    check_merge_equals_whole_run(&merged, &whole, &parts);
    check_merge_refusals(tmp.path(), &plan, &whole, &merged, rows, &parts);
}

/// tasks.csv: the promised columns, every block in one task, a command per task, and the
/// sbatch script runs each task's command.
fn check_tasks_and_sbatch(plan: &Path, whole: &Path) -> Csv {
    let tasks = Csv::read(plan.join("tasks.csv"));
    assert_eq!(
        tasks.header,
        ["task", "flight", "block_ids", "points_estimate", "command"]
    );
    let rows = &tasks.rows;
    assert_eq!(rows.len(), 2);
    let mut ids: Vec<String> = rows
        .iter()
        .flat_map(|r| r[2].split(',').map(String::from).collect::<Vec<_>>())
        .collect();
    ids.sort();
    let whole_csv = Csv::read(whole.join("blocks.csv"));
    let mut want: Vec<String> = whole_csv
        .column("block_id")
        .into_iter()
        .map(String::from)
        .collect();
    want.sort();
    assert_eq!(ids, want);
    for r in rows {
        assert!(r[3].parse::<u64>().unwrap() > 0);
        assert!(r[4].contains(" process ") && r[4].contains("--only-blocks"));
    }
    let sbatch = std::fs::read_to_string(plan.join("process.sbatch")).unwrap();
    assert!(sbatch.contains("#SBATCH --array=1-2"));
    for r in rows {
        assert!(
            sbatch.contains(&r[4]),
            "the sbatch script runs task {}",
            &r[0]
        );
    }
    tasks
}

/// Runs the tasks' commands as the shell loop any engine could be: one command per line.
fn run_task_loop(tmp: &Path, rows: &[Vec<String>]) {
    let list = tmp.join("commands.txt");
    let text: String = rows.iter().map(|r| format!("{}\n", &r[4])).collect();
    std::fs::write(&list, text).unwrap();
    let o = Command::new("sh")
        .arg("-c")
        .arg(r#"while IFS= read -r cmd; do sh -c "$cmd" || exit 1; done < "$1""#)
        .arg("sh")
        .arg(&list)
        .output()
        .unwrap();
    assert_success(&o, "the task loop");
}

/// The merge of the parts (given in reverse: the merge follows the polygon file's order, not
/// the parts') equals the one-machine run, file by file, counts and inputs.
fn check_merge_equals_whole_run(merged: &Path, whole: &Path, parts: &[PathBuf]) {
    let mut args = vec!["-q", "merge", "--out", s(merged), "--parts"];
    args.extend(parts.iter().rev().map(|p| s(p)));
    run_ok(args, "merge");
    let same = [
        "blocks.csv",
        "apples.csv",
        "blocks.geojson",
        "apples.geojson",
    ];
    assert_same_files(merged, whole, &same, "the merge");
    for f in ["yield_map.png", "yield_map.svg", "manifest.json"] {
        assert!(merged.join(f).exists(), "{f} missing");
    }
    let json = |p: PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let m = json(merged.join("manifest.json"));
    let w = json(whole.join("manifest.json"));
    assert_eq!(m["counts"], w["counts"]);
    assert_eq!(m["inputs"], w["inputs"]);
    assert_eq!(m["merge"]["parts"].as_array().unwrap().len(), 2);
}

/// Refused merges (a block in no part, a block in two, a folder that is no part, a part made
/// with another seed) leave no merged folder; an existing merged folder is kept without --force.
fn check_merge_refusals(
    tmp: &Path,
    plan: &Path,
    whole: &Path,
    merged: &Path,
    rows: &[Vec<String>],
    parts: &[PathBuf],
) {
    let refused = |args: &[&str], needle: &str| {
        let out = tmp.join("refused");
        let mut a = vec!["-q", "merge", "--out", s(&out), "--parts"];
        a.extend_from_slice(args);
        let o = orchard(a);
        let err = stderr(&o);
        assert!(!o.status.success(), "merge of {args:?} was not refused");
        assert!(err.contains(needle), "{err}");
        assert!(
            !out.exists(),
            "a refused merge left {} behind",
            out.display()
        );
    };
    refused(&[s(&parts[0])], "in no part");
    refused(
        &[s(&parts[0]), s(&parts[1]), s(&parts[0])],
        "more than one part",
    );
    refused(&[s(whole)], "not the output of");
    // A part made with another seed.
    let ids0 = rows
        .iter()
        .find(|r| {
            plan.join("parts")
                .join(format!("task-{:04}", r[0].parse::<u32>().unwrap()))
                == parts[0]
        })
        .map(|r| r[2].to_string())
        .unwrap();
    let other = tmp.join("other-seed");
    let o = process_only(&ids0, &other, &["--seed", "99"]);
    assert_success(&o, "process with another seed");
    refused(&[s(&other), s(&parts[1])], "another config");
    // An existing merged folder is kept without --force.
    let o = orchard([
        "-q",
        "merge",
        "--out",
        s(merged),
        "--parts",
        s(&parts[0]),
        s(&parts[1]),
    ]);
    assert!(!o.status.success());
}

#[test]
fn only_blocks_is_refused_for_unknown_ids_and_clip_writes_just_those_blocks() {
    let (cloud, blocks) = sample();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("p");
    let o = process_only("no-such-block", &out, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no-such-block"));

    // clip: all blocks, then one; the one's row and file equal the whole run's.
    let clip = |out: &Path, extra: &[&str], what: &str| {
        let mut args = vec!["-q", "clip", "--cloud", s(&cloud), "--blocks", s(&blocks)];
        args.extend_from_slice(extra);
        args.extend(["--out", s(out)]);
        run_ok(args, what);
    };
    let all = tmp.path().join("clip-all");
    clip(&all, &[], "clip");
    let text = std::fs::read_to_string(all.join("blocks.csv")).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert!(rows.len() >= 3, "the sample has two blocks");
    let last = rows[rows.len() - 1];
    let id = last.split(',').next().unwrap();
    let one = tmp.path().join("clip-one");
    clip(&one, &["--only-blocks", id], "clip --only-blocks");
    let one_text = std::fs::read_to_string(one.join("blocks.csv")).unwrap();
    assert_eq!(one_text, format!("{}\n{last}\n", rows[0]));
    let files: Vec<String> = std::fs::read_dir(&one)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n != "blocks.csv")
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    assert_eq!(
        std::fs::read(one.join(&files[0])).unwrap(),
        std::fs::read(all.join(&files[0])).unwrap()
    );
}

#[test]
fn ground_only_blocks_writes_those_points_with_their_whole_run_classes() {
    let (cloud, blocks) = sample();
    let tmp = tempfile::tempdir().unwrap();
    let all = tmp.path().join("all.las");
    run_ok(
        ["-q", "ground", "--cloud", s(&cloud), "--out", s(&all)],
        "ground",
    );
    let (set, _) =
        orchard::io::polygons::read_blocks(&blocks, &orchard::blocks::BlockColumns::default())
            .unwrap();
    let k = set.blocks.len() - 1;
    let id = set.blocks[k].id.clone();
    let one = tmp.path().join("one.las");
    run_ok(
        [
            "-q",
            "ground",
            "--cloud",
            s(&cloud),
            "--blocks",
            s(&blocks),
            "--only-blocks",
            &id,
            "--out",
            s(&one),
        ],
        "ground --only-blocks",
    );
    let index = orchard::block_index::BlockIndex::new(&set);
    let read = |p: &Path| -> Vec<(f64, f64, f64, u8)> {
        let mut r = las::Reader::from_path(p).unwrap();
        r.read_all()
            .unwrap()
            .points()
            .map(|p| {
                let p = p.unwrap();
                (p.x, p.y, p.z, u8::from(p.classification))
            })
            .collect()
    };
    let want: Vec<_> = read(&all)
        .into_iter()
        .filter(|p| matches!(index.locate(p.0, p.1), Some((b, _)) if b == k))
        .collect();
    assert!(!want.is_empty());
    assert!(want.iter().any(|p| p.3 == 2), "some ground in the block");
    assert_eq!(read(&one), want);
}
