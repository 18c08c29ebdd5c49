use super::*;
use crate::copc::{Area, CopcFile, CopcSource, ENTRY_LEN};
use las::point::{Classification, ScanDirection};
use las::{Builder, Color, Point, Reader, Transform, Vector, Writer};

/// `n` points of format `format` with every attribute varied, written to `path`.
fn write_las(path: &Path, format: u8, n: usize) -> Vec<Point> {
    let mut b = Builder::from(if format >= 6 { (1, 4) } else { (1, 2) });
    b.point_format = las::point::Format::new(format).unwrap();
    let t = Transform {
        scale: 0.001,
        offset: 1000.0,
    };
    b.transforms = Vector { x: t, y: t, z: t };
    let mut w = Writer::from_path(path, b.into_header().unwrap()).unwrap();
    let mut state = 99u64;
    let mut next = |m: u64| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) % m
    };
    let mut pts = Vec::new();
    for _ in 0..n {
        let legacy = format < 6;
        let nret = 1 + next(if legacy { 5 } else { 15 }) as u8;
        let mut p = Point {
            x: 1000.0 + next(50_000) as f64 * 0.001,
            y: 1000.0 + next(30_000) as f64 * 0.001,
            z: 1000.0 + next(10_000) as f64 * 0.001,
            intensity: next(65536) as u16,
            return_number: 1 + next(nret as u64) as u8,
            number_of_returns: nret,
            scan_direction: if next(2) == 0 {
                ScanDirection::LeftToRight
            } else {
                ScanDirection::RightToLeft
            },
            is_edge_of_flight_line: next(2) == 1,
            classification: Classification::new(next(if legacy { 32 } else { 256 }) as u8)
                .unwrap_or(Classification::Unclassified),
            is_synthetic: next(2) == 1,
            is_key_point: next(2) == 1,
            is_withheld: next(2) == 1,
            scan_angle: next(181) as f32 - 90.0,
            user_data: next(256) as u8,
            point_source_id: next(65536) as u16,
            ..Default::default()
        };
        if b_has_gps(format) {
            p.gps_time = Some(next(1_000_000) as f64 * 0.25);
        }
        if matches!(format, 2 | 3 | 5 | 7 | 8 | 10) {
            p.color = Some(Color::new(
                next(65536) as u16,
                next(65536) as u16,
                next(65536) as u16,
            ));
        }
        if matches!(format, 8 | 10) {
            p.nir = Some(next(65536) as u16);
        }
        w.write_point(p.clone()).unwrap();
        pts.push(p);
    }
    w.close().unwrap();
    pts
}

fn b_has_gps(format: u8) -> bool {
    !matches!(format, 0 | 2)
}

/// Every attribute of a point that COPC keeps, as comparable integers (coordinates in
/// thousandths, the scan angle in whole degrees), for order-free comparison.
fn fields(p: &Point) -> Vec<i64> {
    let c = p.color.unwrap_or_default();
    vec![
        (p.x * 1000.0).round() as i64,
        (p.y * 1000.0).round() as i64,
        (p.z * 1000.0).round() as i64,
        p.intensity as i64,
        p.return_number as i64,
        p.number_of_returns as i64,
        matches!(p.scan_direction, ScanDirection::LeftToRight) as i64,
        p.is_edge_of_flight_line as i64,
        u8::from(p.classification) as i64,
        p.is_synthetic as i64,
        p.is_key_point as i64,
        p.is_withheld as i64,
        p.scan_angle.round() as i64,
        p.user_data as i64,
        p.point_source_id as i64,
        p.gps_time.unwrap_or(0.0).to_bits() as i64,
        c.red as i64,
        c.green as i64,
        c.blue as i64,
        p.nir.unwrap_or(0) as i64,
    ]
}

fn sorted(pts: impl IntoIterator<Item = Point>) -> Vec<Vec<i64>> {
    let mut v: Vec<Vec<i64>> = pts.into_iter().map(|p| fields(&p)).collect();
    v.sort();
    v
}

/// Small nodes and a small memory budget, so the tree is deep and written in many passes.
const SMALL: IndexOptions = IndexOptions {
    max_node_points: 400,
    memory_bytes: 64 << 10,
};

#[test]
fn every_point_comes_back_with_every_attribute_from_each_point_format() {
    let dir = tempfile::tempdir().unwrap();
    for format in [0u8, 1, 2, 3, 6, 7, 8] {
        let src = dir.path().join(format!("f{format}.las"));
        let out = dir.path().join(format!("f{format}.copc.laz"));
        let pts = write_las(&src, format, 20_000);
        let s = write_copc(&src, &out, &SMALL, false, &|_| {}).unwrap();
        assert_eq!(s.points, 20_000);
        assert_eq!(s.point_format, copc_format(format));
        assert!(s.max_level >= 2 && s.write_batches > 1, "{s:?}");
        // Read back as a plain LAZ by the las crate: the LAZ stream is whole and valid.
        let all = Reader::from_path(&out).unwrap().read_all().unwrap();
        let back: Vec<Point> = all.points().map(|p| p.unwrap()).collect();
        assert_eq!(sorted(back), sorted(pts.clone()), "format {format}");
        // The las crate's own COPC reader finds them all through the hierarchy.
        let mut lc = las::CopcReader::from_path(&out).unwrap();
        let q = lc
            .query(las::LodSelection::All, las::BoundsSelection::All)
            .unwrap();
        let back: Vec<Point> = q.points().map(|p| p.unwrap()).collect();
        assert_eq!(
            sorted(back),
            sorted(pts.clone()),
            "format {format}, las CopcReader"
        );
        // And node by node, every node once: the same points.
        let mut copc = CopcFile::open(&out).unwrap();
        assert_eq!(copc.point_format(), s.point_format);
        let nodes = copc.nodes().to_vec();
        assert_eq!(nodes.len(), s.nodes);
        let raws = copc.read_nodes(&nodes).unwrap();
        let hdr = Reader::from_path(&out).unwrap().header().clone();
        let mut by_node = Vec::new();
        for raw in raws {
            for r in raw.chunks_exact(copc.record_len()) {
                let rp = las::raw::Point::read_from(r, hdr.point_format()).unwrap();
                by_node.push(Point::new(rp, hdr.transforms()));
            }
        }
        assert_eq!(sorted(by_node), sorted(pts), "format {format}, by node");
    }
}

#[test]
fn a_query_returns_exactly_the_points_inside_its_rectangles() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("c.las"), dir.path().join("c.copc.laz"));
    let pts = write_las(&src, 7, 30_000);
    write_copc(&src, &out, &SMALL, false, &|_| {}).unwrap();
    let areas = [
        Area {
            min: [1010.0, 1005.0],
            max: [1013.5, 1012.25],
        },
        Area {
            min: [1040.0, 1000.0],
            max: [1050.0, 1001.0],
        },
    ];
    let mut want: Vec<[i64; 3]> = pts
        .iter()
        .filter(|p| areas.iter().any(|a| a.contains(p.x, p.y)))
        .map(|p| {
            [
                (p.x * 1e3).round() as i64,
                (p.y * 1e3).round() as i64,
                (p.z * 1e3).round() as i64,
            ]
        })
        .collect();
    want.sort();
    let mut src = CopcSource::open(&out, &areas).unwrap();
    let mut chunk = orchard_core::cloud::PointChunk::default();
    let mut got = Vec::new();
    while src.read_chunk(1000, &mut chunk).unwrap() > 0 {
        assert_eq!(chunk.rgb.len(), chunk.len());
        for i in 0..chunk.len() {
            got.push([
                (chunk.x[i] * 1e3).round() as i64,
                (chunk.y[i] * 1e3).round() as i64,
                (chunk.z[i] * 1e3).round() as i64,
            ]);
        }
    }
    got.sort();
    assert!(!want.is_empty());
    assert_eq!(got, want);
    // Only the nodes over the rectangles were decompressed.
    assert!(src.points_decoded() < 30_000, "{}", src.points_decoded());
    assert!(src.points_decoded() >= want.len() as u64);
}

#[test]
fn the_same_input_gives_the_same_bytes_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("c.las");
    write_las(&src, 3, 10_000);
    let mut files = Vec::new();
    for threads in [1, 3] {
        let out = dir.path().join(format!("t{threads}.copc.laz"));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| write_copc(&src, &out, &SMALL, false, &|_| {}))
            .unwrap();
        files.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(files[0], files[1]);
}

#[test]
fn a_hierarchy_pointing_outside_the_file_is_an_error_naming_the_node() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("c.las"), dir.path().join("c.copc.laz"));
    write_las(&src, 7, 5_000);
    write_copc(&src, &out, &SMALL, false, &|_| {}).unwrap();
    let info = *CopcFile::open(&out).unwrap().info();
    let mut bytes = std::fs::read(&out).unwrap();
    let len = bytes.len() as u64;
    // The first entry that holds points: its offset moved past the end of the file.
    let page = info.root_hier_offset as usize;
    let e = (0..info.root_hier_size as usize / ENTRY_LEN)
        .map(|i| page + i * ENTRY_LEN)
        .find(|&e| i32::from_le_bytes(bytes[e + 28..e + 32].try_into().unwrap()) > 0)
        .unwrap();
    bytes[e + 16..e + 24].copy_from_slice(&(len + 1000).to_le_bytes());
    let bad = dir.path().join("bad.copc.laz");
    std::fs::write(&bad, &bytes).unwrap();
    let err = CopcFile::open(&bad).unwrap_err().to_string();
    assert!(
        err.contains("bad.copc.laz") && err.contains("outside the file") && err.contains("node"),
        "{err}"
    );
    // The root page itself beyond the end.
    let mut bytes = std::fs::read(&out).unwrap();
    let at = HEADER_LEN + 54 + 5 * 8;
    bytes[at..at + 8].copy_from_slice(&(len * 2).to_le_bytes());
    std::fs::write(&bad, &bytes).unwrap();
    let err = CopcFile::open(&bad).unwrap_err().to_string();
    assert!(
        err.contains("root hierarchy page") && err.contains("outside the file"),
        "{err}"
    );
}

#[test]
fn an_existing_output_is_kept_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("c.las"), dir.path().join("c.copc.laz"));
    write_las(&src, 2, 100);
    std::fs::write(&out, b"keep").unwrap();
    assert!(write_copc(&src, &out, &SMALL, false, &|_| {}).is_err());
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
    write_copc(&src, &out, &SMALL, true, &|_| {}).unwrap();
    assert!(CopcFile::is_copc(&out));
}
