//! Hostile and broken input through the real binary: never a panic, never a lost block, never a
//! silent wrong answer; each case ends in a clear error or a warning with a count. Inputs are
//! made here from the committed sample orchard or written byte by byte.

mod common;

use common::{run as orchard, sample, stderr};
use std::path::Path;
use std::process::Output;

/// Asserts a run ended without a panic (exit 0, 1 or 2).
fn no_panic(o: &Output) {
    let code = o.status.code();
    assert!(
        matches!(code, Some(0..=2)) && !stderr(o).contains("panicked"),
        "exit {code:?}: {}",
        stderr(o)
    );
}

/// The sample's blocks with features edited by `edit`, written to `dir/name`.
fn edited_blocks(dir: &Path, name: &str, edit: impl FnOnce(&mut Vec<serde_json::Value>)) -> String {
    let mut g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sample("blocks.geojson")).unwrap()).unwrap();
    edit(g["features"].as_array_mut().unwrap());
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_string(&g).unwrap()).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn yield_map_that_cannot_be_drawn_leaves_a_complete_output_set() {
    let dir = tempfile::tempdir().unwrap();
    let blocks = edited_blocks(dir.path(), "huge.geojson", |f| {
        let mut huge = f[0].clone();
        huge["properties"]["block_id"] = "HUGE".into();
        huge["geometry"] = serde_json::json!({"type": "Polygon", "coordinates":
            [[[-1e308, -1e308], [1e308, -1e308], [1e308, 1e308], [-1e308, -1e308]]]});
        f.push(huge);
    });
    let out = dir.path().join("out");
    let o = on_sample_cloud("process", &blocks, &out);
    no_panic(&o);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("yield_map.png and yield_map.svg not written"));
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    let listed: Vec<&str> = m["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let mut present: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    present.sort();
    let mut want: Vec<String> = listed.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(
        present, want,
        "the manifest lists exactly the files written"
    );
    assert!(!out.join("yield_map.png").exists());
    assert!(m["warnings"].to_string().contains("yield_map"));
}

/// A binary little-endian PLY of `xyz` as float32.
fn binary_ply(path: &Path, xyz: &[[f32; 3]]) {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
        xyz.len()
    )
    .into_bytes();
    for p in xyz {
        for v in p {
            b.extend(v.to_le_bytes());
        }
    }
    std::fs::write(path, b).unwrap();
}

#[test]
fn ground_on_infinite_coordinates_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let all_inf: Vec<[f32; 3]> = (0..10).map(|i| [i as f32, f32::INFINITY, 0.0]).collect();
    let one_inf: Vec<[f32; 3]> = (0..10)
        .map(|i| {
            let y = if i == 3 {
                f32::INFINITY
            } else {
                (i % 3) as f32
            };
            [i as f32, y, (i % 2) as f32]
        })
        .collect();
    for (name, pts) in [("all_inf.ply", all_inf), ("one_inf.ply", one_inf)] {
        let p = dir.path().join(name);
        binary_ply(&p, &pts);
        let o = orchard(["ground", "--cloud", p.to_str().unwrap()]);
        no_panic(&o);
        let e = stderr(&o);
        assert!(
            e.contains("no point has finite coordinates") || e.contains("NaN or infinite"),
            "{name}: {e}"
        );
    }
}

#[test]
fn clip_writes_one_file_per_block_even_when_ids_share_a_file_name() {
    let dir = tempfile::tempdir().unwrap();
    let blocks = edited_blocks(dir.path(), "ab.geojson", |f| {
        f[0]["properties"]["block_id"] = "a/b".into();
        f[1]["properties"]["block_id"] = "a_b".into();
    });
    let out = dir.path().join("out");
    let o = on_sample_cloud("clip", &blocks, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("a_b -> a_b_2.laz"), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("blocks.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0].last(), Some(&"file"));
    let files: Vec<&str> = rows[1..].iter().map(|r| *r.last().unwrap()).collect();
    let mut unique = files.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), files.len(), "{files:?}");
    for (r, f) in rows[1..].iter().zip(&files) {
        assert!(out.join(f).exists(), "{f}");
        let red: u64 = r[5].parse().unwrap();
        let info = orchard(["info", "--json", out.join(f).to_str().unwrap()]);
        assert!(info.status.success());
        let s = common::stdout(&info);
        assert!(
            s.contains(&format!("{red}")),
            "block {} file {f}: {s}",
            r[0]
        );
    }
}

#[test]
fn thread_count_beyond_the_cap_is_capped_with_a_warning() {
    let o = orchard(["--threads", "100000", "config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--threads 100000 is more than"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn config_names_a_value_no_stage_accepts_and_exits_nonzero() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "[detect.small_fruit]\nshare = nan\n").unwrap();
    let o = orchard(["--config", cfg.to_str().unwrap(), "config"]);
    no_panic(&o);
    assert!(
        !o.status.success(),
        "an invalid config passed `orchard config`"
    );
    assert!(
        stderr(&o).contains("detect.small_fruit.share"),
        "{}",
        stderr(&o)
    );
}

/// A LAS file of `n` points around the sample's first block (red ones), in `format`.
fn small_las(path: &Path, n: usize, format: orchard::io::write::LasPointFormat) {
    let mut chunk = orchard::cloud::PointChunk::default();
    for i in 0..n {
        chunk.push(
            363014.0 + 0.001 * i as f64,
            5815035.0,
            1.0,
            Some([200 * 257, 30 * 257, 30 * 257]),
        );
    }
    let opts = orchard::io::write::WriteOptions {
        point_format: format,
        ..Default::default()
    };
    orchard::io::write::write_cloud(path, &chunk, &opts, true).unwrap();
}

/// `orchard COMMAND --cloud CLOUD --blocks BLOCKS --out OUT --quiet`.
fn run_on(command: &str, cloud: &str, blocks: &str, out: &Path) -> Output {
    orchard([
        command,
        "--cloud",
        cloud,
        "--blocks",
        blocks,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ])
}

/// `orchard COMMAND` on the sample cloud with `blocks`.
fn on_sample_cloud(command: &str, blocks: &str, out: &Path) -> Output {
    run_on(command, &sample("cloud.laz"), blocks, out)
}

/// `process` of `cloud` with `blocks`, which must not panic: (exit code, stderr).
fn process(cloud: &str, blocks: &str, out: &Path) -> (Option<i32>, String) {
    let o = run_on("process", cloud, blocks, out);
    no_panic(&o);
    (o.status.code(), stderr(&o))
}

#[test]
fn cloud_without_points_is_an_error_not_a_zero_yield() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("empty.las");
    small_las(&p, 0, orchard::io::write::LasPointFormat::Las12Format3);
    let (code, e) = process(
        p.to_str().unwrap(),
        &sample("blocks.geojson"),
        &dir.path().join("out"),
    );
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("no points"), "{e}");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn cloud_whose_points_are_all_invalid_is_an_error_not_a_zero_yield() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nan.ply");
    let mut b = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n".to_vec();
    b.extend(b"nan 5815035 1 200 30 30\n363014 inf 1 200 30 30\n363014 5815035 nan 200 30 30\n");
    std::fs::write(&p, b).unwrap();
    let (code, e) = process(
        p.to_str().unwrap(),
        &sample("blocks.geojson"),
        &dir.path().join("out"),
    );
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("NaN or infinite") || e.contains("no point has finite"),
        "{e}"
    );
}

#[test]
fn cloud_without_red_points_warns_that_every_yield_is_zero() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("black.ply");
    let mut b = b"ply\nformat ascii 1.0\nelement vertex 50\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n".to_vec();
    for i in 0..50 {
        b.extend(format!("{} 5815035.0 1.0 0 0 0\n", 363013.0 + 0.05 * i as f64).bytes());
    }
    std::fs::write(&p, b).unwrap();
    let (code, e) = process(
        p.to_str().unwrap(),
        &sample("blocks.geojson"),
        &dir.path().join("out"),
    );
    assert_eq!(code, Some(0), "{e}");
    assert!(e.contains("is red, so every yield is 0"), "{e}");
}

#[test]
fn ply_float_colour_in_0_255_reads_as_colour_not_white() {
    let dir = tempfile::tempdir().unwrap();
    for (name, red, depth) in [
        (
            "unit",
            [0.8f32, 0.1, 0.1],
            orchard::cloud::ColourDepth::Bits8,
        ),
        (
            "byte",
            [204.0, 25.5, 25.5],
            orchard::cloud::ColourDepth::Bits16,
        ),
    ] {
        // ASCII, and binary (whose records are read by position, another path)
        for format in ["ascii", "binary_little_endian"] {
            let head = format!(
                "ply\nformat {format} 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty float red\nproperty float green\nproperty float blue\nend_header\n"
            );
            let mut bytes = head.into_bytes();
            if format == "ascii" {
                bytes.extend(format!("0 0 0 {} {} {}\n", red[0], red[1], red[2]).bytes());
            } else {
                for v in [0.0f32, 0.0, 0.0, red[0], red[1], red[2]] {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
            let p = dir.path().join(format!("{name}_{format}.ply"));
            std::fs::write(&p, bytes).unwrap();
            let mut r = orchard::io::CloudReader::open(&p).unwrap();
            assert_eq!(r.info().colour_depth, Some(depth), "{name} {format}");
            let mut chunk = orchard::cloud::PointChunk::default();
            r.read_chunk(10, &mut chunk).unwrap();
            let rgb = depth.normalise(chunk.rgb[0]);
            assert!(
                (rgb[0] - 0.8).abs() < 0.01,
                "{name} {format}: red {}",
                rgb[0]
            );
            assert!(
                (rgb[1] - 0.1).abs() < 0.01,
                "{name} {format}: green {}",
                rgb[1]
            );
        }
    }
}

#[test]
fn blocks_without_an_id_are_an_error_naming_the_features() {
    let dir = tempfile::tempdir().unwrap();
    let blocks = edited_blocks(dir.path(), "noid.geojson", |f| {
        f[1]["properties"]["block_id"] = serde_json::Value::Null;
        let mut empty = f[0].clone();
        empty["properties"]["block_id"] = " ".into();
        f.push(empty);
    });
    let (code, e) = process(&sample("cloud.laz"), &blocks, &dir.path().join("out"));
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("empty or null `block_id`: feature(s) 2, 3"),
        "{e}"
    );
}

#[test]
fn bow_tie_block_polygon_is_a_warning_naming_the_block() {
    let dir = tempfile::tempdir().unwrap();
    let blocks = edited_blocks(dir.path(), "bowtie.geojson", |f| {
        f[0]["geometry"] = serde_json::json!({"type": "Polygon", "coordinates": [[
            [363012.0, 5815032.0], [363018.0, 5815038.0], [363018.0, 5815032.0],
            [363012.0, 5815038.0], [363012.0, 5815032.0]]]});
    });
    let (code, e) = process(&sample("cloud.laz"), &blocks, &dir.path().join("out"));
    assert_eq!(code, Some(0), "{e}");
    assert!(
        e.contains("1 block polygon(s) whose boundary crosses itself") && e.contains("`R1-B01`"),
        "{e}"
    );
}

/// `info` of a copy of `las` with `patch` applied to its bytes: (exit code, stderr).
fn info_patched(las: &Path, patch: impl FnOnce(&mut Vec<u8>)) -> (Option<i32>, String) {
    let mut b = std::fs::read(las).unwrap();
    patch(&mut b);
    let p = las.with_extension("patched.las");
    std::fs::write(&p, b).unwrap();
    let o = orchard(["info", p.to_str().unwrap()]);
    no_panic(&o);
    (o.status.code(), stderr(&o))
}

#[test]
fn las_header_numbers_that_would_give_wrong_points_are_errors() {
    use orchard::io::write::LasPointFormat;
    let dir = tempfile::tempdir().unwrap();
    let las12 = dir.path().join("a.las");
    small_las(&las12, 5, LasPointFormat::Las12Format3);
    let las14 = dir.path().join("b.las");
    small_las(&las14, 5, LasPointFormat::Las14Format7);
    // scale 0
    let (code, e) = info_patched(&las12, |b| b[131..139].copy_from_slice(&0f64.to_le_bytes()));
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("x scale is 0"), "{e}");
    // an offset near 1e15
    let (code, e) = info_patched(&las12, |b| {
        b[163..171].copy_from_slice(&1e15f64.to_le_bytes())
    });
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("y offset is 1e15"), "{e}");
    // LAS 1.4: legacy count 3, 64-bit count 5
    let (code, e) = info_patched(&las14, |b| b[107..111].copy_from_slice(&3u32.to_le_bytes()));
    assert_eq!(code, Some(1), "{e}");
    assert!(
        e.contains("legacy point count (3)") && e.contains("(5)"),
        "{e}"
    );
    // LAS 1.4: an extended VLR whose 64-bit length runs far past the end of the file (the las
    // crate would allocate by it), and one whose offset lies past the end
    let evlr = |length: u64| {
        move |b: &mut Vec<u8>| {
            let at = b.len() as u64;
            b[235..243].copy_from_slice(&at.to_le_bytes());
            b[243..247].copy_from_slice(&1u32.to_le_bytes());
            let mut head = vec![0u8; 60];
            head[20..28].copy_from_slice(&length.to_le_bytes());
            b.extend(head);
        }
    };
    for length in [1u64 << 40, u64::MAX] {
        let (code, e) = info_patched(&las14, evlr(length));
        assert_eq!(code, Some(1), "{e}");
        assert!(e.contains("extended VLR 1 of 1"), "{e}");
    }
    let (code, e) = info_patched(&las14, |b| {
        b[235..243].copy_from_slice(&(1u64 << 50).to_le_bytes());
        b[243..247].copy_from_slice(&3u32.to_le_bytes());
    });
    assert_eq!(code, Some(1), "{e}");
    assert!(e.contains("extended VLR 1 of 3"), "{e}");
    // the unpatched files read
    for p in [&las12, &las14] {
        let o = orchard(["info", p.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

/// A refusal is shown after the warnings the run gathered before it, which may explain it: here
/// a LAS header that declares fewer points than the file holds (the rest are not read), whose
/// declared points all lie outside the polygons.
#[test]
fn a_refusal_is_shown_after_the_warnings_gathered_before_it() {
    use orchard::io::write::LasPointFormat;
    let dir = tempfile::tempdir().unwrap();
    let las = dir.path().join("stale.las");
    small_las(&las, 10, LasPointFormat::Las12Format3);
    // the first 4 points 10 km east of the blocks, the header declaring those 4 only
    let mut b = std::fs::read(&las).unwrap();
    let offset = u32::from_le_bytes(b[96..100].try_into().unwrap()) as usize;
    let record = u16::from_le_bytes(b[105..107].try_into().unwrap()) as usize;
    let scale = f64::from_le_bytes(b[131..139].try_into().unwrap());
    for k in 0..4 {
        let at = offset + k * record;
        let x = i32::from_le_bytes(b[at..at + 4].try_into().unwrap());
        let moved = x + (10_000.0 / scale) as i32;
        b[at..at + 4].copy_from_slice(&moved.to_le_bytes());
    }
    b[107..111].copy_from_slice(&4u32.to_le_bytes());
    std::fs::write(&las, b).unwrap();
    let out = dir.path().join("out");
    let (code, e) = process(las.to_str().unwrap(), &sample("blocks.geojson"), &out);
    assert_eq!(code, Some(1), "{e}");
    let shown_in_order = |e: &str| {
        let warning = e
            .find("warning: ")
            .filter(|&i| e[i..].contains("6 more complete point record(s)"));
        let error = e
            .find("error: ")
            .filter(|&i| e[i..].contains("do not overlap"));
        match (warning, error) {
            (Some(w), Some(r)) => assert!(w < r, "the warning comes first: {e}"),
            _ => panic!("both the header warning and the refusal are shown: {e}"),
        }
    };
    shown_in_order(&e);
    assert!(!out.exists());
    // the same in `sweep`
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, "\"detect.dbscan.eps\" = [0.018]\n").unwrap();
    let reference = dir.path().join("counts.csv");
    std::fs::write(&reference, "block_id,apples\nR1-B01,3\n").unwrap();
    let o = orchard([
        "-q",
        "sweep",
        "--cloud",
        las.to_str().unwrap(),
        "--blocks",
        &sample("blocks.geojson"),
        "--grid",
        grid.to_str().unwrap(),
        "--reference",
        reference.to_str().unwrap(),
        "--out",
        dir.path().join("sweep").to_str().unwrap(),
    ]);
    no_panic(&o);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    shown_in_order(&stderr(&o));
}

/// `ground` reads every chunk after the first through the same guarded reader as `process`: a
/// LAZ whose compressed data is damaged past its first chunk is an error naming the file and
/// saying what may be wrong, as `process` says it, never a panic or the decoder's bare words.
#[test]
fn ground_on_laz_damaged_past_its_first_chunk_explains_like_process() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = std::fs::read(sample("cloud.laz")).unwrap();
    let n = b.len();
    for i in (2 * n / 3..n - 64).step_by(97) {
        b[i] = 0xA5;
    }
    let laz = dir.path().join("damaged.laz");
    std::fs::write(&laz, b).unwrap();
    let o = orchard([
        "-q",
        "ground",
        "--cloud",
        laz.to_str().unwrap(),
        "--out",
        dir.path().join("labelled.laz").to_str().unwrap(),
    ]);
    no_panic(&o);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("damaged.laz: cannot read points"), "{e}");
    assert!(e.contains("truncated, corrupt compressed data"), "{e}");
    let (code, p) = process(
        laz.to_str().unwrap(),
        &sample("blocks.geojson"),
        &dir.path().join("out"),
    );
    assert_eq!(code, Some(1), "{p}");
    assert!(p.contains("truncated, corrupt compressed data"), "{p}");
    assert!(!dir.path().join("labelled.laz").exists());
}
