//! Every command that writes an output folder writes one output set per run, as `process` does
//! (tests/output_set.rs): `synth`, `lidar2d simulate`, `lidar2d run` (register + trees),
//! `lidar2d trees`, `calibrate`, `plan` and `ground` (whose `--out FILE --stats FILE` form a
//! set of named files, orchard-io file_set.rs). For each, a run killed (`kill -9`) at several of its writes
//! or at the swap, or out of disk (ENOSPC) at a write, leaves either the complete old set or the
//! complete new one, never a mix, and the next run clears what the dead one left. Faults are
//! injected with `strace -e inject` (the tests skip with a message where strace or ptrace is
//! unavailable; CI installs strace).

mod common;

use common::{leftovers, orchard, stderr};
use std::path::{Path, PathBuf};

/// One command under test: its arguments for output folder `out` and variant `v` (1 or 2, two
/// runs whose outputs differ), and the files of its set compared byte for byte.
/// The arguments of a run into a folder, by variant.
type ArgsOf = Box<dyn Fn(&Path, u64) -> Vec<String>>;

struct Case {
    name: &'static str,
    args: ArgsOf,
    files: &'static [&'static str],
    /// Kills at the step that makes the new set visible (the folder swap by default).
    swap: &'static [&'static str],
}

/// The swap of an output folder.
const FOLDER_SWAP: &[&str] = &["renameat2:signal=SIGKILL:when=1"];

/// `bytes` of output `name` without the values that differ between two runs of one input
/// (a creation time, run times), so that runs compare by what they computed.
fn without_volatile(name: &str, bytes: Vec<u8>) -> Vec<u8> {
    let volatile = |line: &str| match name.rsplit('.').next() {
        Some("toml") => line.trim_start().starts_with("created_utc"),
        Some("json") => line.trim_start().starts_with("\"seconds_"),
        _ => false,
    };
    if !(name.ends_with(".toml") || name.ends_with(".json")) {
        return bytes;
    }
    let text = String::from_utf8_lossy(&bytes);
    text.lines()
        .map(|l| if volatile(l) { "<volatile>" } else { l })
        .collect::<Vec<_>>()
        .join("\n")
        .into_bytes()
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// Runs `args` (with the fault `inject` under strace when given); returns the exit code (None
/// when killed by a signal). A panic fails the test.
fn run(args: &[String], inject: Option<&str>) -> Option<i32> {
    if let Some(inject) = inject {
        return common::run_with_fault(args, inject);
    }
    let o = orchard().args(args).output().expect("run orchard");
    let err = stderr(&o);
    assert!(!err.contains("panicked"), "{inject:?}: panicked: {err}");
    o.status.code().filter(|c| *c < 128)
}

/// The set's files in `dir` (`None` for a missing one).
fn snapshot(dir: &Path, files: &[&str]) -> Vec<Option<Vec<u8>>> {
    files
        .iter()
        .map(|n| {
            std::fs::read(dir.join(n))
                .ok()
                .map(|b| without_volatile(n, b))
        })
        .collect()
}

/// Names beside and in the output folder `out` that a run left (staging folders, lock files).
fn leftovers_around(out: &Path) -> Vec<String> {
    let mut names = leftovers(out.parent().unwrap());
    if out.is_dir() {
        names.extend(leftovers(out));
    }
    names
}

/// Which complete set (1 or 2) `out` holds; fails on a mixed or partial one.
fn which(case: &Case, out: &Path, sets: &[Vec<Option<Vec<u8>>>; 2], fault: &str) -> u64 {
    let now = snapshot(out, case.files);
    if now == sets[0] {
        return 1;
    }
    if now == sets[1] {
        return 2;
    }
    let state: Vec<String> = case
        .files
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let from = match (now[i] == sets[0][i], now[i] == sets[1][i]) {
                (true, true) => "both",
                (true, false) => "old",
                (false, true) => "new",
                _ if now[i].is_none() => "missing",
                _ => "neither",
            };
            format!("{n}: {from}")
        })
        .collect();
    panic!(
        "{}: after {fault} the folder holds a mixed set: {state:?}",
        case.name
    );
}

/// Kills and disk-full errors at several writes of `case`, and at its swap. The two variants'
/// sets are made in the folder under test itself (some outputs name their folder).
fn check(case: &Case, root: &Path) {
    let parent = root.join(format!("{}-runs", case.name));
    std::fs::create_dir(&parent).unwrap();
    let out = parent.join("out");
    let sets = [2, 1].map(|v| {
        let args = (case.args)(&out, v);
        assert_eq!(run(&args, None), Some(0), "{}: {args:?}", case.name);
        let snap = snapshot(&out, case.files);
        assert!(
            snap.iter().all(Option::is_some),
            "{}: a file is missing",
            case.name
        );
        snap
    });
    let sets = [sets[1].clone(), sets[0].clone()];
    assert_ne!(sets[0], sets[1], "{}: the variants must differ", case.name);
    assert_eq!(run(&(case.args)(&out, 2), None), Some(0));
    assert_eq!(
        which(case, &out, &sets, "a clean run"),
        2,
        "{}: not deterministic",
        case.name
    );
    let mut current = 2;
    let mut kept_old = false;
    let kills = [1, 3, 6, 10, 20]
        .map(|n| format!("write:signal=SIGKILL:when={n}"))
        .into_iter()
        .chain(case.swap.iter().map(|f| f.to_string()));
    for fault in kills {
        let next = 3 - current;
        run(&(case.args)(&out, next), Some(&fault));
        current = which(case, &out, &sets, &fault);
        kept_old |= current != next;
    }
    assert!(kept_old, "{}: no kill hit before the swap", case.name);
    for n in [1, 4, 12] {
        let fault = format!("write:error=ENOSPC:when={n}");
        let next = 3 - current;
        match run(&(case.args)(&out, next), Some(&fault)) {
            Some(0) => current = next,
            Some(1) => {}
            other => panic!("{}: {fault}: exit {other:?}", case.name),
        }
        assert_eq!(
            which(case, &out, &sets, &fault),
            current,
            "{}: {fault}",
            case.name
        );
    }
    // the next run clears what the dead ones left
    assert_eq!(run(&(case.args)(&out, 1), None), Some(0));
    assert_eq!(which(case, &out, &sets, "the last run"), 1);
    assert_eq!(
        leftovers_around(&out),
        Vec::<String>::new(),
        "{}",
        case.name
    );
}

/// Simulated scans (100 beams a scan) of seed `v` in `root/scans-v`, and their map and poses
/// from `lidar2d register` in `root/reg-v`.
fn lidar2d_inputs(root: &Path, config: &Path) -> [PathBuf; 2] {
    [1u64, 2].map(|v| {
        let sim = root.join(format!("scans-{v}"));
        let args: Vec<String> = vec![
            "-q".into(),
            "--config".into(),
            s(config),
            "--seed".into(),
            v.to_string(),
            "lidar2d".into(),
            "simulate".into(),
            "--scene".into(),
            "paper".into(),
            "--out".into(),
            s(&sim),
        ];
        assert_eq!(run(&args, None), Some(0));
        let reg = root.join(format!("reg-{v}"));
        let args: Vec<String> = ["-q", "lidar2d", "register", "--bands", "off", "--scans"]
            .iter()
            .map(|a| a.to_string())
            .chain([s(&sim.join("scans.csv")), "--out".into(), s(&reg)])
            .collect();
        assert_eq!(run(&args, None), Some(0));
        sim
    })
}

#[test]
fn synth_killed_or_out_of_disk_leaves_the_old_or_the_new_set() {
    if !common::strace_works() {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let case = Case {
        name: "synth",
        args: Box::new(|out, v| {
            let mut a: Vec<String> = ["-q", "--force", "--seed"]
                .iter()
                .map(|a| a.to_string())
                .collect();
            a.push(v.to_string());
            a.extend(
                [
                    "synth",
                    "--preset",
                    "tiny",
                    "--blocks-per-row",
                    "1",
                    "--trees-per-block",
                    "1",
                ]
                .iter()
                .map(|a| a.to_string()),
            );
            a.extend(["--out".into(), s(out)]);
            a
        }),
        files: &[
            "cloud.laz",
            "labels.bin",
            "blocks.shp",
            "blocks.dbf",
            "blocks.geojson",
            "truth_apples.csv",
            "harvest.csv",
        ],
        swap: FOLDER_SWAP,
    };
    check(&case, root.path());
}

#[test]
fn lidar2d_killed_or_out_of_disk_leaves_the_old_or_the_new_set() {
    if !common::strace_works() {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let config = root.path().join("small.toml");
    std::fs::write(&config, "[lidar2d.sim]\nbeams = 100\n").unwrap();
    let cfg = s(&config);
    let cfg2 = cfg.clone();
    let simulate = Case {
        name: "lidar2d-simulate",
        args: Box::new(move |out, v| {
            let a = ["-q", "--force", "--config", &cfg, "--seed", &v.to_string()];
            let b = ["lidar2d", "simulate", "--scene", "paper", "--out", &s(out)];
            a.iter().chain(&b).map(|x| x.to_string()).collect()
        }),
        files: &[
            "scans.csv",
            "odometry.csv",
            "truth_trees.csv",
            "truth_poses.csv",
        ],
        swap: FOLDER_SWAP,
    };
    check(&simulate, root.path());
    let scans = lidar2d_inputs(root.path(), &config);
    let run_case = Case {
        name: "lidar2d-run",
        args: Box::new(move |out, v| {
            let file = s(&scans[v as usize - 1].join("scans.csv"));
            let a = [
                "-q", "--force", "--config", &cfg2, "lidar2d", "run", "--bands", "off",
            ];
            let b = ["--scans", &file, "--out", &s(out)];
            a.iter().chain(&b).map(|x| x.to_string()).collect()
        }),
        files: &["poses.csv", "map.csv", "map.png", "trees.csv", "rows.csv"],
        swap: FOLDER_SWAP,
    };
    check(&run_case, root.path());
    let reg_root = root.path().to_path_buf();
    let trees = Case {
        name: "lidar2d-trees",
        args: Box::new(move |out, v| {
            let reg = reg_root.join(format!("reg-{v}"));
            let (map, poses) = (s(&reg.join("map.csv")), s(&reg.join("poses.csv")));
            let a = [
                "-q", "--force", "lidar2d", "trees", "--map", &map, "--poses", &poses,
            ];
            let b = ["--out", &s(out)];
            a.iter().chain(&b).map(|x| x.to_string()).collect()
        }),
        files: &["trees.csv", "rows.csv", "trees.png"],
        swap: FOLDER_SWAP,
    };
    check(&trees, root.path());
}

#[test]
fn calibrate_killed_or_out_of_disk_leaves_the_old_or_the_new_set() {
    if !common::strace_works() {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let est = root.path().join("blocks.csv");
    let har = root.path().join("harvest.csv");
    std::fs::write(
        &est,
        "block_id,mass_kg,apples\nB1,10,50\nB2,22,90\nB3,31,150\nB4,39,170\nB5,52,260\n",
    )
    .unwrap();
    std::fs::write(
        &har,
        "block_id,mass_kg,apples\nB1,12,55\nB2,20,95\nB3,35,140\nB4,41,180\nB5,50,250\n",
    )
    .unwrap();
    let blocks = s(&est);
    let harvest = s(&har);
    let case = Case {
        name: "calibrate",
        args: Box::new(move |out, v| {
            let level = if v == 1 { "0.95" } else { "0.8" };
            let a = [
                "-q",
                "--force",
                "calibrate",
                "--estimates",
                &blocks,
                "--harvest",
                &harvest,
            ];
            let b = ["--level", level, "--out", &s(out)];
            a.iter().chain(&b).map(|x| x.to_string()).collect()
        }),
        files: &[
            "calibration.toml",
            "pairs.csv",
            "calibration.png",
            "calibration.svg",
        ],
        swap: FOLDER_SWAP,
    };
    check(&case, root.path());
}

#[test]
fn plan_killed_or_out_of_disk_leaves_the_old_or_the_new_set() {
    if !common::strace_works() {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let (cloud, blocks) = (
        common::sample("cloud.laz"),
        common::sample("blocks.geojson"),
    );
    let case = Case {
        name: "plan",
        args: Box::new(move |out, v| {
            let a = [
                "-q", "--force", "plan", "--cloud", &cloud, "--blocks", &blocks,
            ];
            let b = ["--tasks", &v.to_string(), "--out", &s(out)];
            a.iter().chain(&b).map(|x| x.to_string()).collect()
        }),
        files: &["tasks.csv", "process.sbatch", "merge.sh"],
        swap: FOLDER_SWAP,
    };
    check(&case, root.path());
}

#[test]
fn ground_killed_or_out_of_disk_leaves_the_old_or_the_new_files() {
    if !common::strace_works() {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    let synth = root.path().join("orchard");
    common::assert_success(&common::synth_tiny(&synth, 1, 1, &[]), "synth");
    let cloud = s(&synth.join("cloud.laz"));
    let case = Case {
        name: "ground",
        args: Box::new(move |out, v| {
            let res = if v == 1 { "0.5" } else { "1.5" };
            let (las, stats) = (s(&out.join("ground.las")), s(&out.join("stats.json")));
            let a = [
                "-q",
                "--force",
                "ground",
                "--cloud",
                &cloud,
                "--resolution",
                res,
            ];
            let b = ["--out", &las, "--stats", &stats];
            a.iter().chain(&b).map(|x| x.to_string()).collect()
        }),
        files: &["ground.las", "stats.json"],
        // `renameat` puts each file into its staging folder, `rename` into place: a kill
        // between the two `rename`s would leave a new cloud beside old stats (file_set.rs)
        swap: &[
            "renameat:signal=SIGKILL:when=2",
            "rename:signal=SIGKILL:when=1",
        ],
    };
    check(&case, root.path());
}
