//! `process` writes one output set per run: a run killed (`kill -9`) or out of disk at any
//! write leaves either the complete old set or the complete new one, never a mix, and the next
//! run clears what the dead one left; a refused run leaves nothing, not even the folder; an
//! output never replaces an input. Runs the real binary on the committed sample orchard; the
//! kills and disk-full errors are injected with `strace -e inject` (skipped with a message where
//! strace or ptrace is unavailable; the timed `kill -9` test always runs).

mod common;

use common::{leftovers, orchard, sample, stderr};
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};

/// The outputs of `process` that two runs with the same seed write byte for byte (all but the
/// manifest, which holds timings).
const DETERMINISTIC: [&str; 6] = [
    "blocks.csv",
    "apples.csv",
    "blocks.geojson",
    "apples.geojson",
    "yield_map.png",
    "yield_map.svg",
];

/// The arguments of a `process` run of the sample's cloud over `blocks` into `out`, then `extra`.
fn sample_process_args(blocks: &str, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = vec![
        "process".into(),
        "--cloud".into(),
        sample("cloud.laz"),
        "--blocks".into(),
        blocks.into(),
        "--out".into(),
        out.to_string_lossy().into_owned(),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    args
}

/// The arguments of a `process` run of the sample into `out` with `seed`.
fn process_args(out: &Path, seed: u64) -> Vec<String> {
    let seed = seed.to_string();
    let extra = ["--seed", &seed, "--force", "--quiet"];
    sample_process_args(&sample("blocks.geojson"), out, &extra)
}

fn run(out: &Path, seed: u64) -> Output {
    common::run(process_args(out, seed))
}

/// The bytes of the deterministic outputs of a folder (`None` for a missing file).
fn snapshot(dir: &Path) -> Vec<Option<Vec<u8>>> {
    DETERMINISTIC
        .iter()
        .map(|n| std::fs::read(dir.join(n)).ok())
        .collect()
}

/// The seed of the complete set in `dir` (1 or 2), failing on a mixed or partial set.
fn which_set(dir: &Path, sets: &[(u64, Vec<Option<Vec<u8>>>)]) -> u64 {
    let now = snapshot(dir);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).expect("manifest"))
            .expect("manifest is whole JSON");
    for (seed, files) in sets {
        if now == *files {
            assert_eq!(manifest["seed"], *seed, "manifest of another run");
            return *seed;
        }
    }
    let mixed: Vec<String> = DETERMINISTIC
        .iter()
        .zip(&now)
        .map(|(n, f)| {
            let from: Vec<String> = sets
                .iter()
                .filter(|(_, s)| s[DETERMINISTIC.iter().position(|m| m == n).unwrap()] == *f)
                .map(|(seed, _)| seed.to_string())
                .collect();
            format!("{n}: seed {}", from.join("/"))
        })
        .collect();
    panic!("the output folder holds a mixed set: {mixed:?}");
}

/// Two complete sets (seeds 1 and 2) and a folder `out` holding the first.
struct Fixture {
    _root: tempfile::TempDir,
    parent: PathBuf,
    out: PathBuf,
    sets: Vec<(u64, Vec<Option<Vec<u8>>>)>,
}

fn fixture() -> Fixture {
    let root = tempfile::tempdir().unwrap();
    let mut sets = Vec::new();
    for seed in [1, 2] {
        let dir = root.path().join(format!("set{seed}"));
        let o = run(&dir, seed);
        assert!(o.status.success(), "{}", stderr(&o));
        sets.push((seed, snapshot(&dir)));
    }
    assert_ne!(
        sets[0].1, sets[1].1,
        "the two seeds must give different sets"
    );
    let parent = root.path().join("runs");
    std::fs::create_dir(&parent).unwrap();
    let out = parent.join("out");
    assert!(run(&out, 1).status.success());
    Fixture {
        parent,
        out,
        sets,
        _root: root,
    }
}

/// The fixture, when strace can inject faults here (else `None`, with a message).
fn fixture_under_strace() -> Option<Fixture> {
    common::strace_works().then(fixture)
}

/// Runs `process` (seed `seed`) under strace with one fault `inject` (an strace `inject=`
/// expression); returns the exit status code (None when killed by a signal).
fn run_with_fault(out: &Path, seed: u64, inject: &str) -> Option<i32> {
    common::run_with_fault(process_args(out, seed), inject)
}

#[test]
fn killed_run_leaves_the_old_or_the_new_output_set() {
    let f = fixture();
    let mut current = 1;
    // kill -9 at wall-clock moments spread over a run (about 2 s on the sample)
    for delay_ms in [5u64, 150, 400, 700, 1000, 1300, 1600, 2000] {
        let next = 3 - current;
        let mut child = orchard()
            .args(process_args(&f.out, next))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        let _ = child.kill(); // SIGKILL
        let _ = child.wait();
        current = which_set(&f.out, &f.sets);
    }
    // the next run removes what the killed ones left
    assert!(run(&f.out, 1).status.success());
    assert_eq!(which_set(&f.out, &f.sets), 1);
    assert_eq!(leftovers(&f.parent), Vec::<String>::new());
}

#[test]
fn run_killed_at_any_write_or_rename_leaves_the_old_or_the_new_output_set() {
    let Some(f) = fixture_under_strace() else {
        return;
    };
    let mut current = 1;
    let mut outcomes = Vec::new();
    let faults = (1..=14)
        .step_by(2)
        .map(|n| format!("write:signal=SIGKILL:when={n}"))
        .chain([
            "renameat2:signal=SIGKILL:when=1".to_string(),
            "unlinkat:signal=SIGKILL:when=1".to_string(),
            "linkat:signal=SIGKILL:when=1".to_string(),
        ]);
    for fault in faults {
        let next = 3 - current;
        run_with_fault(&f.out, next, &fault);
        current = which_set(&f.out, &f.sets);
        outcomes.push((fault, current == next));
    }
    // at least one kill must have hit before the swap (old set kept)
    assert!(outcomes.iter().any(|(_, new)| !new), "{outcomes:?}");
    assert!(run(&f.out, 1).status.success());
    assert_eq!(leftovers(&f.parent), Vec::<String>::new());
}

#[test]
fn disk_full_at_any_write_leaves_the_old_output_set_and_an_error() {
    let Some(f) = fixture_under_strace() else {
        return;
    };
    // Every write of a run in turn, up to the first run with fewer writes than n: a failure at
    // the last write of a file (a PNG's closing chunk once went unseen: a truncated
    // yield_map.png and exit 0) must be an error like any other.
    for n in 1..=64 {
        let code = run_with_fault(&f.out, 2, &format!("write:error=ENOSPC:when={n}"));
        match code {
            // the write failed: an error, and the old set untouched, nothing left behind
            Some(1) => {
                assert_eq!(which_set(&f.out, &f.sets), 1, "ENOSPC at write {n}");
                assert_eq!(leftovers(&f.parent), Vec::<String>::new());
            }
            // fewer writes than n: the run completed with the whole new set
            Some(0) => {
                assert!(n > 1, "ENOSPC at the first write went unseen");
                assert_eq!(which_set(&f.out, &f.sets), 2, "ENOSPC at write {n}");
                return;
            }
            other => panic!("ENOSPC at write {n}: exit {other:?}"),
        }
    }
    panic!("a run of the sample makes more than 64 writes: raise the bound");
}

#[test]
fn refused_run_leaves_nothing_behind() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("a/b/out");
    let no_blocks = sample("no-such-blocks.geojson");
    let o = common::run(sample_process_args(&no_blocks, &out, &["--quiet"]));
    assert_eq!(o.status.code(), Some(1));
    let left: Vec<_> = std::fs::read_dir(root.path()).unwrap().collect();
    assert!(left.is_empty(), "a refused run left {left:?}");
}

#[test]
fn outputs_never_replace_an_input_even_with_force() {
    let root = tempfile::tempdir().unwrap();
    let blocks = root.path().join("blocks.geojson");
    std::fs::copy(sample("blocks.geojson"), &blocks).unwrap();
    let before = std::fs::read(&blocks).unwrap();
    let args = sample_process_args(common::arg(&blocks), root.path(), &["--force", "--quiet"]);
    let o = common::run(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("replace an input"), "{err}");
    assert_eq!(std::fs::read(&blocks).unwrap(), before);
    assert!(!root.path().join("blocks.csv").exists());
}

#[test]
fn files_beside_the_outputs_survive_the_swap() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out");
    std::fs::create_dir_all(out.join("notes")).unwrap();
    std::fs::write(out.join("notes/field.txt"), "rain on day 2").unwrap();
    std::fs::write(out.join("blocks.csv"), "stale").unwrap();
    let o = run(&out, 1);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(out.join("notes/field.txt")).unwrap(),
        "rain on day 2"
    );
    assert!(std::fs::read_to_string(out.join("blocks.csv"))
        .unwrap()
        .starts_with("block_id,"));
    assert_eq!(leftovers(root.path()), Vec::<String>::new());
}
