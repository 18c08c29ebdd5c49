//! One function per fuzz target: each takes arbitrary bytes, hands them to one of orchard's
//! readers the way the command line does (through a file, since the readers take paths), and
//! ignores the result. A reader may refuse the bytes with an error; it must never panic, hang
//! or allocate without bound. `tests/fuzz_regressions.rs` runs the same functions on every
//! input the fuzzers found crashing (`fuzz/regressions/TARGET/`).

use std::io::Write;
use std::path::{Path, PathBuf};

/// The fuzz targets, by name (`scripts/fuzz.sh TARGET`).
pub const TARGETS: [&str; 7] = [
    "las",
    "ply",
    "shapefile",
    "geojson",
    "gpkg_wkb",
    "scan_csv",
    "bag",
];

/// Runs target `name` on `data`: `Some(accepted)` (whether the reader read the input without
/// an error), `None` for an unknown name.
pub fn run(name: &str, data: &[u8]) -> Option<bool> {
    Some(match name {
        "las" => las(data),
        "ply" => ply(data),
        "shapefile" => shapefile(data),
        "geojson" => geojson(data),
        "gpkg_wkb" => gpkg_wkb(data),
        "scan_csv" => scan_csv(data),
        "bag" => bag(data),
        _ => return None,
    })
}

/// A scratch folder of this process and thread (under `TMPDIR`: the fuzz script points it at a
/// RAM disk).
pub fn scratch() -> PathBuf {
    let thread = format!("{:?}", std::thread::current().id());
    let thread: String = thread.chars().filter(char::is_ascii_digit).collect();
    let dir = std::env::temp_dir().join(format!("orchard-fuzz-{}-{thread}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    dir
}

/// Writes `data` to `name` in the scratch folder and returns its path.
fn put(name: &str, data: &[u8]) -> PathBuf {
    let path = scratch().join(name);
    let mut f = std::fs::File::create(&path).expect("scratch file");
    f.write_all(data).expect("scratch write");
    path
}

/// Reads a whole cloud, then its fixed-size records by position (the parallel readers' path).
fn cloud(path: &Path) -> bool {
    use orchard_io::reader::CloudRecords;
    let _ = orchard_io::CloudReader::point_count(path);
    let accepted = orchard_io::CloudReader::read_all(path).is_ok();
    if let Ok(r) = orchard_io::CloudReader::open(path) {
        match r.records() {
            Ok(Some(CloudRecords::Las(records))) => scan_records(&records),
            Ok(Some(CloudRecords::Ply(records))) => scan_records(&records),
            _ => {}
        }
    }
    accepted
}

/// Decodes the first records by position.
fn scan_records(records: &impl orchard_io::records::PointRecords) {
    let n = records.count().min(4096) as usize;
    let mut buf = Vec::new();
    if records.read(0, n, &mut buf).is_ok() {
        for rec in buf.chunks_exact(records.record_len().max(1)) {
            let _ = records.xyz(rec);
            let _ = records.rgb(rec);
        }
    }
}

/// The LAS/LAZ header and record reader (the LAZ decompressor included).
pub fn las(data: &[u8]) -> bool {
    cloud(&put("input.las", data))
}

/// The PLY reader (ascii and binary, both byte orders).
pub fn ply(data: &[u8]) -> bool {
    cloud(&put("input.ply", data))
}

/// A shapefile and its DBF: the first two bytes (little-endian) give the length of the `.shp`
/// part; the rest is the `.dbf`.
pub fn shapefile(data: &[u8]) -> bool {
    let (shp, dbf) = split(data);
    let path = put("input.shp", shp);
    put("input.dbf", dbf);
    let _ = std::fs::remove_file(path.with_extension("shx"));
    orchard_io::polygons::read_blocks(&path, &Default::default()).is_ok()
}

/// Splits `data` at the length in its first two bytes.
pub fn split(data: &[u8]) -> (&[u8], &[u8]) {
    if data.len() < 2 {
        return (data, &[]);
    }
    let n = u16::from_le_bytes([data[0], data[1]]) as usize;
    let rest = &data[2..];
    rest.split_at(n.min(rest.len()))
}

/// Block polygons in GeoJSON.
pub fn geojson(data: &[u8]) -> bool {
    let path = put("input.geojson", data);
    orchard_io::polygons::read_blocks(&path, &Default::default()).is_ok()
}

/// A GeoPackage geometry blob (GP header + WKB).
pub fn gpkg_wkb(data: &[u8]) -> bool {
    orchard_io::polygons::gpkg_geometry(data).is_ok()
}

/// A scan file: long, wide or pairs CSV, or a BreezySLAM log, as `--scan-format auto` guesses.
pub fn scan_csv(data: &[u8]) -> bool {
    use orchard_lidar2d::scan::{ScanFormat, ScanParams};
    let path = put("input.csv", data);
    orchard_lidar2d::input::read_scans(&path, ScanFormat::Auto, &ScanParams::default()).is_ok()
}

/// A ROS bag file: ROS 1 `.bag`, MCAP or rosbag2 `.db3`, by its first bytes.
pub fn bag(data: &[u8]) -> bool {
    use orchard_lidar2d::scan::{ScanFormat, ScanParams};
    let name = if data.starts_with(b"#ROSBAG") {
        "input.bag"
    } else if data.starts_with(b"SQLite format 3") {
        "input.db3"
    } else {
        "input.mcap"
    };
    let path = put(name, data);
    let _ = orchard_lidar2d::bag::describe(&path);
    orchard_lidar2d::input::read_scans(&path, ScanFormat::Auto, &ScanParams::default()).is_ok()
}
