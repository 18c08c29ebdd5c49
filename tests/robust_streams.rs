//! Every command survives a standard stream it cannot write to (a full disk, a closed
//! terminal): warnings and progress lines that cannot be written are dropped without a panic,
//! the run's outputs are still written, and its exit code still tells the outcome. `/dev/full`
//! fails every write with ENOSPC.

mod common;

use common::{arg, sample};
use std::process::Stdio;

/// Runs `orchard ARGS` with stderr (or, when `stdout_full`, stdout) into `/dev/full`; returns
/// its exit code (`None` when killed by a signal).
fn run_into_full(args: &[&str], stdout_full: bool) -> Option<i32> {
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full");
    let Ok(f) = full() else {
        panic!("/dev/full is missing");
    };
    let mut c = common::orchard();
    c.args(args);
    if stdout_full {
        c.stdout(f).stderr(Stdio::piped());
    } else {
        c.stderr(f).stdout(Stdio::piped());
    }
    let o = c.output().expect("run orchard");
    if stdout_full {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        // the error says what could not be written, as errors name their file
        if !o.status.success() {
            assert!(err.contains("standard output: "), "{args:?}: {err}");
        }
    }
    o.status.code()
}

#[test]
fn a_full_stderr_neither_panics_nor_stops_a_run() {
    if !std::path::Path::new("/dev/full").exists() {
        eprintln!("skipped: no /dev/full here");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let synth = tmp.path().join("synth");
    // synth prints its class counts on stderr (no -q), process its summary and warnings
    let args = [
        "synth",
        "--preset",
        "tiny",
        "--blocks-per-row",
        "1",
        "--trees-per-block",
        "1",
        "--out",
        arg(&synth),
    ];
    assert_eq!(run_into_full(&args, false), Some(0), "{args:?}");
    assert!(synth.join("cloud.laz").exists());
    let out = tmp.path().join("proc");
    let (cloud, blocks) = (
        arg(&synth.join("cloud.laz")).to_string(),
        arg(&synth.join("blocks.geojson")).to_string(),
    );
    let args = [
        "process",
        "--cloud",
        &cloud,
        "--blocks",
        &blocks,
        "--out",
        arg(&out),
    ];
    assert_eq!(run_into_full(&args, false), Some(0), "{args:?}");
    assert!(out.join("manifest.json").exists());
    // a refused run still exits 1, its error going nowhere
    assert_eq!(run_into_full(&args, false), Some(1), "{args:?}");
}

#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    if !std::path::Path::new("/dev/full").exists() {
        eprintln!("skipped: no /dev/full here");
        return;
    }
    let cloud = sample("cloud.laz");
    for args in [vec!["info", &cloud], vec!["config"]] {
        assert_eq!(run_into_full(&args, true), Some(1), "{args:?}");
    }
}
