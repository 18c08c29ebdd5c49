//! Every command's outputs, hashed and compared with a committed list: a change that is meant to
//! keep behaviour (a refactoring, a dependency swap) must leave every output file byte for byte
//! as it was.
//!
//! Three tests run the real binary, each on its own data, with `-q` and default threads:
//!
//! - `sample/…`: the committed sample orchard (`data/sample/`): `synth` (the recipe of
//!   `scripts/make-sample.sh`), `clip`, `ground` (cloud, `--stats` and the printed counts),
//!   `process` (default, `--ground csf`, `--ground none`, and default with `--threads 1`), `sweep`
//!   (a 2 × 2 grid with `--truth`), `evaluate` (table and `--json`), `plan` in two tasks, the
//!   tasks' own commands and `merge`, `config` (default and `configs/paper.toml`) and `info`
//!   (table, and `--json --check`).
//! - `medium/…`: the 14-block foreign orchard `../shared/data/foreign/uav/medium_3003` (8 M
//!   points): `process`, `calibrate` on its harvest sheet, `calibrate --apply`, `evaluate`, and
//!   `process --calibration` of the sample with that calibration. Absent shared data skips this
//!   test with a message outside CI and fails it in CI.
//! - `lidar2d/…`: `lidar2d simulate` (paper scene, seed 7), `register`, `trees` on its map, `run`,
//!   `evaluate --runs 2`, `run` on the committed MCAP bag, and `info` of three bag storages.
//!
//! Every file a command writes is hashed (SHA-256) as `CASE/RELATIVE-PATH`, and its stdout and
//! stderr as `CASE/stdout` and `CASE/stderr` when they are not empty, so a file or message that
//! appears or disappears fails as well as one that changes. The list is
//! `tests/data/output-checksums.txt`; a failure names each case and file that differs.
//!
//! Normalised before hashing (the value differs between runs of one build, or between checkouts,
//! without any change in orchard); nothing else is:
//!
//! - absolute paths: the test's temporary folder, the sample folder, the shared medium folder,
//!   `tests/data/bags` and the binary under test are written as `<TMP>`, `<SAMPLE>`, `<MEDIUM>`,
//!   `<BAGS>` and `<BIN>` in every text file and stream (`plan` and `merge` write absolute paths,
//!   manifests record their inputs' paths);
//! - JSON (manifests, `part.json`, `ground --stats`): the values of `timings_s`, `timings` (when an
//!   object), `seconds` and `seconds_*` (wall-clock times), `modified_unix_ns` (the inputs'
//!   modification times, set by the checkout) and a `quick:` `fingerprint` (it mixes in that
//!   time) become `"<volatile>"` (the keys stay), and the JSON is hashed in a canonical form
//!   (keys sorted), so the result does not depend on serde_json's map order;
//! - TOML: the value of `created_utc` (the calibration's creation time);
//! - CSV: the columns `register_s` and `trees_s` (`lidar2d evaluate --csv` run times);
//! - the stdout/stderr of `ground` and `lidar2d register/trees/run/evaluate`: a number followed by
//!   ` s` or ` ms` (the run times they print) becomes `<t>`.
//!
//! Version strings ("orchard 0.1.0" in LAS headers, manifests, calibrations) are kept: they are
//! the same for every run of one build, and a restructuring must not change them.
//!
//! Plots (`.png`, `.svg`) are rendered with the system's sans-serif font through FreeType, so their
//! bytes depend on the machine. The list records a fingerprint of that renderer
//! (`env/plot-renderer`: SHA-256 of the font file `fc-match sans-serif` names and of the
//! `libfreetype` the binary loads); plots are compared only where the fingerprint matches, and
//! elsewhere skipped with a message (every other file is still compared).
//!
//! Regenerating the list: `ORCHARD_UPDATE_CHECKSUMS=1 cargo test --release --test byte_identity`
//! writes the hashes of this build instead of comparing. Do that only for a change that is meant
//! to change outputs, and say which in the commit; the committed list comes from the build before
//! the change it guards.

mod common;

use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::Mutex;

/// The committed list, relative to the package root.
const LIST: &str = "tests/data/output-checksums.txt";
/// The key of the plot renderer's fingerprint in the list.
const RENDERER_KEY: &str = "env/plot-renderer";
/// JSON keys whose values are wall-clock times or file modification times.
const VOLATILE_JSON_KEYS: [&str; 4] = ["timings_s", "timings", "seconds", "modified_unix_ns"];
/// CSV columns that hold run times.
const VOLATILE_CSV_COLUMNS: [&str; 2] = ["register_s", "trees_s"];
/// Serialises updates of the list by the tests of this file (they run in parallel).
static LIST_LOCK: Mutex<()> = Mutex::new(());

fn update_mode() -> bool {
    std::env::var("ORCHARD_UPDATE_CHECKSUMS").is_ok_and(|v| v == "1")
}

/// Lowercase hex SHA-256 of `bytes`.
fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The runs of one test: its temporary folder, the path substitutions and the hashes so far.
struct Recorder {
    tmp: tempfile::TempDir,
    /// (text, placeholder), longest text first.
    subst: Vec<(String, String)>,
    hashes: BTreeMap<String, String>,
}

impl Recorder {
    /// A recorder whose outputs may name the given folders (`(path, placeholder)`).
    fn new(paths: &[(&Path, &str)]) -> Self {
        let tmp = tempfile::tempdir().expect("temporary folder");
        let bin = Path::new(env!("CARGO_BIN_EXE_orchard"));
        let mut subst = Vec::new();
        let all = [(tmp.path(), "<TMP>"), (bin, "<BIN>")];
        for (p, name) in all.iter().chain(paths) {
            subst.push((p.to_string_lossy().into_owned(), name.to_string()));
            if let Ok(c) = p.canonicalize() {
                subst.push((c.to_string_lossy().into_owned(), name.to_string()));
            }
        }
        subst.sort_by(|a, b| b.0.len().cmp(&a.0.len()).then(a.cmp(b)));
        subst.dedup();
        Recorder {
            tmp,
            subst,
            hashes: BTreeMap::new(),
        }
    }

    /// The path of `name` in the temporary folder, as an argument.
    fn path(&self, name: &str) -> String {
        self.tmp.path().join(name).to_string_lossy().into_owned()
    }

    fn paths_replaced(&self, text: &str) -> String {
        self.subst
            .iter()
            .fold(text.to_string(), |t, (from, to)| t.replace(from, to))
    }

    /// Runs `orchard -q ARGS` (which must succeed) and records its non-empty stdout and stderr
    /// as `CASE/stdout`, `CASE/stderr`; `timed` masks the run times they print.
    fn run(&mut self, case: &str, args: &[&str], timed: bool) -> Output {
        let mut all = vec!["-q"];
        all.extend_from_slice(args);
        let o = common::run_ok(&all, case);
        for (name, bytes) in [("stdout", &o.stdout), ("stderr", &o.stderr)] {
            if bytes.is_empty() {
                continue;
            }
            let mut text = self.paths_replaced(&String::from_utf8_lossy(bytes));
            if timed {
                text = durations_masked(&text);
            }
            self.hashes
                .insert(format!("{case}/{name}"), sha256_hex(text.as_bytes()));
        }
        o
    }

    /// Records every file under `dir` (a path from [`Recorder::path`]) as `CASE/RELATIVE-PATH`.
    fn files(&mut self, case: &str, dir: &str) {
        let root = Path::new(dir);
        let mut files = Vec::new();
        collect_files(root, &mut files);
        assert!(!files.is_empty(), "{case}: no file in {dir}");
        for f in files {
            let rel = f
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            let bytes = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let normal = self.normalised(&rel, bytes);
            self.hashes
                .insert(format!("{case}/{rel}"), sha256_hex(&normal));
        }
    }

    /// The bytes that are hashed for the file `rel` (see the module doc).
    fn normalised(&self, rel: &str, bytes: Vec<u8>) -> Vec<u8> {
        let ext = rel.rsplit('.').next().unwrap_or("");
        if !["json", "geojson", "csv", "toml", "sh", "sbatch"].contains(&ext) {
            return bytes;
        }
        let text = String::from_utf8(bytes).unwrap_or_else(|_| panic!("{rel} is not UTF-8"));
        let text = self.paths_replaced(&text);
        let text = match ext {
            "json" => {
                let v: serde_json::Value =
                    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{rel}: {e}"));
                let mut out = String::new();
                canonical_json(&v, &mut out);
                out
            }
            "toml" => text
                .lines()
                .map(|l| match l.split_once('=') {
                    Some((k, _)) if k.trim() == "created_utc" => "created_utc = <volatile>",
                    _ => l,
                })
                .collect::<Vec<_>>()
                .join("\n"),
            "csv" => csv_times_masked(&text),
            _ => text,
        };
        text.into_bytes()
    }
}

fn collect_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect_files(&p, out);
        } else {
            out.push(p);
        }
    }
}

/// `v` as JSON with object keys sorted and volatile values replaced (see the module doc).
fn canonical_json(v: &serde_json::Value, out: &mut String) {
    use serde_json::Value;
    match v {
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&serde_json::to_string(k).unwrap());
                out.push(':');
                let x = &m[k];
                let volatile = match x {
                    Value::String(s) => k == "fingerprint" && s.starts_with("quick:"),
                    Value::Object(_) => VOLATILE_JSON_KEYS.contains(&k.as_str()),
                    _ => {
                        (VOLATILE_JSON_KEYS.contains(&k.as_str()) && k != "timings")
                            || k.starts_with("seconds_")
                    }
                };
                if volatile {
                    out.push_str("\"<volatile>\"");
                } else {
                    canonical_json(x, out);
                }
            }
            out.push('}');
        }
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                canonical_json(x, out);
            }
            out.push(']');
        }
        scalar => out.push_str(&serde_json::to_string(scalar).unwrap()),
    }
}

/// `text` (a CSV file) with the run-time columns blanked; unchanged when it has none.
fn csv_times_masked(text: &str) -> String {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let header = r.headers().expect("CSV header").clone();
    let masked: Vec<usize> = (0..header.len())
        .filter(|&i| VOLATILE_CSV_COLUMNS.contains(&&header[i]))
        .collect();
    if masked.is_empty() {
        return text.to_string();
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&header).unwrap();
    for rec in r.records() {
        let rec = rec.expect("CSV record");
        let row: Vec<&str> = (0..rec.len())
            .map(|i| if masked.contains(&i) { "<t>" } else { &rec[i] })
            .collect();
        w.write_record(&row).unwrap();
    }
    String::from_utf8(w.into_inner().unwrap()).unwrap()
}

/// `text` with every number followed by ` s` or ` ms` (a run time) replaced by `<t>`.
fn durations_masked(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < chars.len() {
        let starts_number = chars[i].is_ascii_digit()
            && (i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '.'));
        if starts_number {
            let mut j = i;
            while j < chars.len() && (chars[j].is_ascii_digit() || chars[j] == '.') {
                j += 1;
            }
            let rest: String = chars[j..chars.len().min(j + 4)].iter().collect();
            let unit_len = [" ms", " s"]
                .iter()
                .find(|u| rest.starts_with(*u))
                .map(|u| u.len());
            if let Some(n) = unit_len {
                let after = chars.get(j + n);
                if after.is_none_or(|c| !c.is_alphanumeric()) {
                    out.push_str("<t>");
                    i = j;
                    continue;
                }
            }
            out.extend(&chars[i..j]);
            i = j;
            continue;
        }
        out.push(chars[i]);
        i += 1;
    }
    out
}

/// SHA-256 over the sans-serif font file fontconfig picks and the FreeType library the binary
/// loads, or `None` when either cannot be found (`fc-match` or `ldd` missing).
fn plot_renderer() -> Option<String> {
    let fc = std::process::Command::new("fc-match")
        .args(["-f", "%{file}", "sans-serif"])
        .output()
        .ok()?;
    let font = std::fs::read(String::from_utf8(fc.stdout).ok()?.trim()).ok()?;
    let ldd = std::process::Command::new("ldd")
        .arg(env!("CARGO_BIN_EXE_orchard"))
        .output()
        .ok()?;
    let ldd = String::from_utf8(ldd.stdout).ok()?;
    let freetype = ldd.lines().find(|l| l.contains("libfreetype"))?;
    let path = freetype.split("=>").nth(1)?.split(" (").next()?.trim();
    let lib = std::fs::read(path).ok()?;
    let mut h = Sha256::new();
    h.update(b"font\0");
    h.update(&font);
    h.update(b"freetype\0");
    h.update(&lib);
    Some(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The committed sample orchard's folder.
fn sample_dir() -> PathBuf {
    Path::new(&common::sample("cloud.laz"))
        .parent()
        .unwrap()
        .to_path_buf()
}

fn is_plot(key: &str) -> bool {
    key.ends_with(".png") || key.ends_with(".svg")
}

fn list_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(LIST)
}

/// The committed list as key → hash (comment and blank lines skipped).
fn read_list() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(list_path()).unwrap_or_default();
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let (k, h) = l
                .rsplit_once(' ')
                .unwrap_or_else(|| panic!("{LIST}: bad line `{l}`"));
            (k.to_string(), h.to_string())
        })
        .collect()
}

/// Writes the hashes of `group` (every key under `GROUP/`) into the list, keeping the other
/// groups' lines.
fn write_group(group: &str, got: &BTreeMap<String, String>) {
    let _guard = LIST_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut list = read_list();
    list.retain(|k, _| !k.starts_with(&format!("{group}/")));
    list.extend(got.iter().map(|(k, v)| (k.clone(), v.clone())));
    list.insert(
        RENDERER_KEY.to_string(),
        plot_renderer().unwrap_or_else(|| "unknown".into()),
    );
    let mut text = String::from(
        "# SHA-256 of every output of the commands in tests/byte_identity.rs (normalised as its\n\
         # module doc says): CASE/FILE HASH. Regenerate with ORCHARD_UPDATE_CHECKSUMS=1.\n",
    );
    for (k, v) in &list {
        text.push_str(&format!("{k} {v}\n"));
    }
    let path = list_path();
    let dir = path.parent().unwrap();
    let mut f = tempfile::NamedTempFile::new_in(dir).unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f.persist(&path).unwrap();
    eprintln!("wrote {} hashes of {group} into {LIST}", got.len());
}

/// Compares the hashes of `group` with the list (or writes them, in update mode); fails naming
/// every case and file that changed, is missing, or is new.
fn check_group(group: &str, got: BTreeMap<String, String>) {
    if update_mode() {
        write_group(group, &got);
        return;
    }
    let list = read_list();
    let prefix = format!("{group}/");
    let mut want: BTreeMap<String, String> = list
        .iter()
        .filter(|(k, _)| k.starts_with(&prefix))
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    assert!(
        !want.is_empty(),
        "{LIST} has no line for {group}: generate it with ORCHARD_UPDATE_CHECKSUMS=1 on the build \
         before the change"
    );
    let mut got = got;
    let renderer = plot_renderer();
    let recorded = list.get(RENDERER_KEY).cloned();
    if renderer.is_none() || renderer != recorded {
        let skipped = want.keys().filter(|k| is_plot(k)).count();
        eprintln!(
            "{group}: {skipped} plots not compared: the list was made with plot renderer {}, this \
             machine has {} (font or FreeType differ)",
            recorded.as_deref().unwrap_or("unknown"),
            renderer.as_deref().unwrap_or("unknown")
        );
        want.retain(|k, _| !is_plot(k));
        got.retain(|k, _| !is_plot(k));
    }
    let mut problems = Vec::new();
    for (k, w) in &want {
        match got.get(k) {
            None => problems.push(format!(
                "missing  {k}: in the list, not written by this build"
            )),
            Some(g) if g != w => problems.push(format!("changed  {k}: list {w}, this build {g}")),
            Some(_) => {}
        }
    }
    for k in got.keys().filter(|k| !want.contains_key(*k)) {
        problems.push(format!(
            "new      {k}: written by this build, not in the list"
        ));
    }
    assert!(
        problems.is_empty(),
        "{} of {} outputs of {group} differ from {LIST}:\n{}\n(if the change is meant to change \
         outputs, regenerate with ORCHARD_UPDATE_CHECKSUMS=1 and say why in the commit)",
        problems.len(),
        want.len(),
        problems.join("\n")
    );
    eprintln!("{group}: {} outputs as in {LIST}", want.len());
}

#[test]
fn sample_outputs_are_unchanged() {
    let sample_dir = sample_dir();
    let mut r = Recorder::new(&[(&sample_dir, "<SAMPLE>")]);
    let (cloud, geojson, shp) = (
        common::sample("cloud.laz"),
        common::sample("blocks.geojson"),
        common::sample("blocks.shp"),
    );
    sample_synth_clip_ground(&mut r, &cloud, &geojson);
    let whole = sample_process_plan_merge(&mut r, &cloud, &geojson);
    sample_sweep_evaluate(&mut r, &sample_dir, &cloud, &geojson, &whole);
    sample_config_info(&mut r, &cloud, &shp, &geojson);
    check_group("sample", r.hashes);
}

/// `synth` with the sample's recipe, `clip` and `ground` of the sample.
fn sample_synth_clip_ground(r: &mut Recorder, cloud: &str, geojson: &str) {
    let synth = r.path("synth");
    r.run(
        "sample/synth",
        &[
            "--seed",
            "2025",
            "synth",
            "--preset",
            "small",
            "--leaf-density-factor",
            "0.2",
            "--ground-density-factor",
            "0.14",
            "--out",
            &synth,
        ],
        false,
    );
    r.files("sample/synth", &synth);

    let clip = r.path("clip");
    let c = [
        "clip", "--cloud", cloud, "--blocks", geojson, "--out", &clip,
    ];
    r.run("sample/clip", &c, false);
    r.files("sample/clip", &clip);

    let ground = r.path("ground");
    std::fs::create_dir(&ground).unwrap();
    let (gcloud, gstats) = (r.path("ground/cloud.laz"), r.path("ground/stats.json"));
    let g = [
        "ground", "--cloud", cloud, "--out", &gcloud, "--stats", &gstats,
    ];
    r.run("sample/ground", &g, true);
    r.files("sample/ground", &ground);
}

/// `process` (default and three variants), the two-task plan, its tasks run as any engine would,
/// and their merge; returns the default run's folder.
fn sample_process_plan_merge(r: &mut Recorder, cloud: &str, geojson: &str) -> String {
    // The default run and the two-task plan, as plan_merge sets them up.
    let _ = common::sample_whole_run_and_plan(r.tmp.path(), &[]);
    let (whole, plan) = (r.path("whole"), r.path("plan"));
    r.files("sample/process", &whole);
    for (case, extra) in [
        ("sample/process-csf", &["--ground", "csf"][..]),
        ("sample/process-none", &["--ground", "none"][..]),
        ("sample/process-threads1", &["--threads", "1"][..]),
    ] {
        let out = r.path(case.trim_start_matches("sample/"));
        let mut a = vec!["process", "--cloud", cloud, "--blocks", geojson];
        a.extend_from_slice(extra);
        a.extend(["--out", &out]);
        r.run(case, &a, false);
        r.files(case, &out);
    }
    // The plan, then its tasks as any engine would run them, then the merge.
    r.files("sample/plan", &plan);
    let mut tasks = csv::Reader::from_path(Path::new(&plan).join("tasks.csv")).unwrap();
    let col = tasks.headers().unwrap().iter().position(|h| h == "command");
    let commands: Vec<String> = tasks
        .records()
        .map(|t| t.unwrap()[col.expect("command column")].to_string())
        .collect();
    assert_eq!(commands.len(), 2);
    for cmd in &commands {
        let o = std::process::Command::new("sh")
            .args(["-c", cmd])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    r.files("sample/plan-tasks", &format!("{plan}/parts"));
    let merged = r.path("merged");
    let (p1, p2) = (
        format!("{plan}/parts/task-0001"),
        format!("{plan}/parts/task-0002"),
    );
    r.run(
        "sample/merge",
        &["merge", "--out", &merged, "--parts", &p1, &p2],
        false,
    );
    r.files("sample/merge", &merged);
    whole
}

/// `sweep` over a 2 × 2 grid with the sample's truth, and `evaluate` of the default run.
fn sample_sweep_evaluate(
    r: &mut Recorder,
    sample_dir: &Path,
    cloud: &str,
    geojson: &str,
    whole: &str,
) {
    let grid = r.path("grid.toml");
    std::fs::write(
        &grid,
        "\"detect.dbscan.eps\" = [0.012, 0.015]\n\"detect.dbscan.min_pts\" = [6, 8]\n",
    )
    .unwrap();
    let sweep = r.path("sweep");
    let sample_root = sample_dir.to_string_lossy().into_owned();
    let s = [
        "sweep",
        "--cloud",
        cloud,
        "--blocks",
        geojson,
        "--grid",
        &grid,
        "--truth",
        &sample_root,
        "--out",
        &sweep,
    ];
    r.run("sample/sweep", &s, false);
    r.files("sample/sweep", &sweep);

    let (apples, blocks) = (format!("{whole}/apples.csv"), format!("{whole}/blocks.csv"));
    let e = [
        "evaluate",
        "--truth",
        &sample_root,
        "--apples",
        &apples,
        "--blocks",
        &blocks,
    ];
    r.run("sample/evaluate", &e, false);
    r.run(
        "sample/evaluate-json",
        &[&e[..], &["--json"]].concat(),
        false,
    );
}

/// `config` (built-in and the paper's file) and `info` (table, and JSON with checks).
fn sample_config_info(r: &mut Recorder, cloud: &str, shp: &str, geojson: &str) {
    r.run("sample/config", &["config"], false);
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper.toml");
    let paper = paper.to_string_lossy();
    r.run(
        "sample/config-paper",
        &["--config", &paper, "config"],
        false,
    );
    r.run("sample/info", &["info", cloud, shp, geojson], false);
    r.run(
        "sample/info-json-check",
        &["info", "--json", "--check", cloud, shp],
        false,
    );
}

#[test]
fn medium_orchard_outputs_are_unchanged() {
    let Some(medium) = common::shared_data("foreign/uav/medium_3003") else {
        assert!(
            !update_mode(),
            "ORCHARD_UPDATE_CHECKSUMS=1 needs ../shared/data: the list would lose the medium lines"
        );
        return;
    };
    let sample_dir = sample_dir();
    let mut r = Recorder::new(&[(&medium, "<MEDIUM>"), (&sample_dir, "<SAMPLE>")]);
    let m = |name: &str| medium.join(name).to_string_lossy().into_owned();
    let (cloud, shp, harvest) = (m("cloud.laz"), m("blocks.shp"), m("harvest.csv"));
    let process = r.path("process");
    r.run(
        "medium/process",
        &[
            "process", "--cloud", &cloud, "--blocks", &shp, "--out", &process,
        ],
        false,
    );
    r.files("medium/process", &process);

    let blocks = format!("{process}/blocks.csv");
    let calibrate = r.path("calibrate");
    let c = [
        "calibrate",
        "--estimates",
        &blocks,
        "--harvest",
        &harvest,
        "--out",
        &calibrate,
    ];
    r.run("medium/calibrate", &c, false);
    r.files("medium/calibrate", &calibrate);

    let toml = format!("{calibrate}/calibration.toml");
    let apply = r.path("calibrate-apply");
    let a = [
        "calibrate",
        "--estimates",
        &blocks,
        "--apply",
        &toml,
        "--out",
        &apply,
    ];
    r.run("medium/calibrate-apply", &a, false);
    r.files("medium/calibrate-apply", &apply);

    let apples = format!("{process}/apples.csv");
    let medium_root = medium.to_string_lossy().into_owned();
    let e = [
        "evaluate",
        "--truth",
        &medium_root,
        "--apples",
        &apples,
        "--blocks",
        &blocks,
    ];
    r.run("medium/evaluate", &e, false);

    // A calibration applied to another flight (the sample: one process run, not a second
    // 8 M-point one).
    let calibrated = r.path("sample-calibrated");
    let (scloud, sblocks) = (
        common::sample("cloud.laz"),
        common::sample("blocks.geojson"),
    );
    let p = [
        "process",
        "--cloud",
        &scloud,
        "--blocks",
        &sblocks,
        "--calibration",
        &toml,
        "--out",
        &calibrated,
    ];
    r.run("medium/sample-calibrated", &p, false);
    r.files("medium/sample-calibrated", &calibrated);
    check_group("medium", r.hashes);
}

#[test]
fn lidar2d_outputs_are_unchanged() {
    let bags = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bags");
    let mut r = Recorder::new(&[(&bags, "<BAGS>")]);
    let sim = r.path("simulate");
    let seed = ["--seed", "7"];
    let s = [
        &seed[..],
        &["lidar2d", "simulate", "--scene", "paper", "--out", &sim],
    ]
    .concat();
    r.run("lidar2d/simulate", &s, true);
    r.files("lidar2d/simulate", &sim);

    let (scans, odometry) = (format!("{sim}/scans.csv"), format!("{sim}/odometry.csv"));
    let register = r.path("register");
    let g = [
        &seed[..],
        &[
            "lidar2d",
            "register",
            "--scans",
            &scans,
            "--odometry",
            &odometry,
            "--out",
            &register,
        ],
    ]
    .concat();
    r.run("lidar2d/register", &g, true);
    r.files("lidar2d/register", &register);

    let (map, poses) = (
        format!("{register}/map.csv"),
        format!("{register}/poses.csv"),
    );
    let trees = r.path("trees");
    let t = [
        &seed[..],
        &[
            "lidar2d", "trees", "--map", &map, "--poses", &poses, "--out", &trees,
        ],
    ]
    .concat();
    r.run("lidar2d/trees", &t, true);
    r.files("lidar2d/trees", &trees);

    let run = r.path("run");
    let u = [
        &seed[..],
        &[
            "lidar2d",
            "run",
            "--scans",
            &scans,
            "--odometry",
            &odometry,
            "--out",
            &run,
        ],
    ]
    .concat();
    r.run("lidar2d/run", &u, true);
    r.files("lidar2d/run", &run);

    let eval = r.path("evaluate");
    std::fs::create_dir(&eval).unwrap();
    let runs_csv = r.path("evaluate/runs.csv");
    let v = [
        &seed[..],
        &["lidar2d", "evaluate", "--runs", "2", "--csv", &runs_csv],
    ]
    .concat();
    r.run("lidar2d/evaluate", &v, true);
    r.files("lidar2d/evaluate", &eval);

    let mcap = bags.join("paper.mcap").to_string_lossy().into_owned();
    let bag_run = r.path("run-mcap");
    r.run(
        "lidar2d/run-mcap",
        &["lidar2d", "run", "--scans", &mcap, "--out", &bag_run],
        true,
    );
    r.files("lidar2d/run-mcap", &bag_run);
    let b = |name: &str| bags.join(name).to_string_lossy().into_owned();
    let (ros1, db3) = (b("paper.bag"), b("paper_db3"));
    r.run("lidar2d/info-bags", &["info", &mcap, &ros1, &db3], false);
    check_group("lidar2d", r.hashes);
}
