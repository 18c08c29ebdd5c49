//! The readers survive every input the fuzzers saved: the crashes and hangs they found
//! (`fuzz/regressions/TARGET/`, each fixed since) and the generated seeds (`fuzz/seeds/TARGET/`),
//! run through the fuzz targets' own functions (fuzz/src/harness.rs). A reader may refuse an
//! input with an error; a panic fails the test.

#[path = "../fuzz/src/harness.rs"]
#[allow(dead_code)]
mod harness;

use std::path::{Path, PathBuf};

/// The files of `fuzz/KIND/TARGET/`, sorted.
fn inputs(kind: &str, target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz")
        .join(kind)
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    files.sort();
    files
}

/// Seeds that are bad input on purpose (made from the bad bag fixtures).
fn is_bad_seed(f: &Path) -> bool {
    f.file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with("bad-"))
}

/// Runs target `t` on every saved input; returns how many there were.
fn replay(t: &str) -> usize {
    let mut n = 0;
    for kind in ["regressions", "seeds"] {
        for f in inputs(kind, t) {
            let data = std::fs::read(&f).unwrap();
            let got = std::panic::catch_unwind(|| harness::run(t, &data));
            let accepted = got
                .unwrap_or_else(|_| panic!("target {t} panicked on {}", f.display()))
                .expect("a known target");
            // a seed that the reader refuses would start the fuzzer off the reader's main path
            // (seeds a reader refuses are only reported: a GeoJSON without `crs` and a
            // BreezySLAM log named .csv are refused today)
            if !accepted && kind == "seeds" && !is_bad_seed(&f) {
                eprintln!("target {t} refuses its seed {}", f.display());
            }
            n += 1;
        }
    }
    let _ = std::fs::remove_dir_all(harness::scratch());
    n
}

macro_rules! target_test {
    ($name:ident, $t:literal) => {
        #[test]
        fn $name() {
            assert!(replay($t) > 0, "no saved input for target {}", $t);
        }
    };
}

target_test!(las_reader_survives_saved_fuzz_inputs, "las");
target_test!(ply_reader_survives_saved_fuzz_inputs, "ply");
target_test!(shapefile_reader_survives_saved_fuzz_inputs, "shapefile");
target_test!(geojson_reader_survives_saved_fuzz_inputs, "geojson");
target_test!(gpkg_geometry_reader_survives_saved_fuzz_inputs, "gpkg_wkb");
target_test!(scan_file_reader_survives_saved_fuzz_inputs, "scan_csv");
target_test!(bag_reader_survives_saved_fuzz_inputs, "bag");

#[test]
fn every_fuzz_target_has_a_test() {
    assert_eq!(harness::TARGETS.len(), 7);
    for t in harness::TARGETS {
        assert!(harness::run(t, b"").is_some(), "{t} is not a target");
    }
}
