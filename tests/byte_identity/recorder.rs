//! The machinery of the byte-identity test: running commands, hashing what they write, the
//! normalisation, and the committed list.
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

use super::common;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::Mutex;

/// The committed list, relative to the package root.
pub const LIST: &str = "tests/data/output-checksums.txt";
/// The key of the plot renderer's fingerprint in the list.
pub const RENDERER_KEY: &str = "env/plot-renderer";
/// JSON keys whose values are wall-clock times or file modification times.
pub const VOLATILE_JSON_KEYS: [&str; 4] = ["timings_s", "timings", "seconds", "modified_unix_ns"];
/// CSV columns that hold run times.
pub const VOLATILE_CSV_COLUMNS: [&str; 2] = ["register_s", "trees_s"];
/// Serialises updates of the list by the tests of this file (they run in parallel).
pub static LIST_LOCK: Mutex<()> = Mutex::new(());

pub fn update_mode() -> bool {
    std::env::var("ORCHARD_UPDATE_CHECKSUMS").is_ok_and(|v| v == "1")
}

/// Lowercase hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The runs of one test: its temporary folder, the path substitutions and the hashes so far.
pub struct Recorder {
    pub tmp: tempfile::TempDir,
    /// (text, placeholder), longest text first.
    pub subst: Vec<(String, String)>,
    pub hashes: BTreeMap<String, String>,
}

impl Recorder {
    /// A recorder whose outputs may name the given folders (`(path, placeholder)`).
    pub fn new(paths: &[(&Path, &str)]) -> Self {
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
    pub fn path(&self, name: &str) -> String {
        self.tmp.path().join(name).to_string_lossy().into_owned()
    }

    pub fn paths_replaced(&self, text: &str) -> String {
        self.subst
            .iter()
            .fold(text.to_string(), |t, (from, to)| t.replace(from, to))
    }

    /// Runs `orchard -q ARGS` (which must succeed) and records its non-empty stdout and stderr
    /// as `CASE/stdout`, `CASE/stderr`; `timed` masks the run times they print.
    pub fn run(&mut self, case: &str, args: &[&str], timed: bool) -> Output {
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
    pub fn files(&mut self, case: &str, dir: &str) {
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
    pub fn normalised(&self, rel: &str, bytes: Vec<u8>) -> Vec<u8> {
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

pub fn collect_files(dir: &Path, out: &mut Vec<PathBuf>) {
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
pub fn canonical_json(v: &serde_json::Value, out: &mut String) {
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
pub fn csv_times_masked(text: &str) -> String {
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
pub fn durations_masked(text: &str) -> String {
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
pub fn plot_renderer() -> Option<String> {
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
pub fn sample_dir() -> PathBuf {
    Path::new(&common::sample("cloud.laz"))
        .parent()
        .unwrap()
        .to_path_buf()
}

pub fn is_plot(key: &str) -> bool {
    key.ends_with(".png") || key.ends_with(".svg")
}

pub fn list_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(LIST)
}

/// The committed list as key → hash (comment and blank lines skipped).
pub fn read_list() -> BTreeMap<String, String> {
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
pub fn write_group(group: &str, got: &BTreeMap<String, String>) {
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
pub fn check_group(group: &str, got: BTreeMap<String, String>) {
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
