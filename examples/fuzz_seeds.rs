//! Writes the small generated seeds of the fuzz targets (fuzz/README.md) into
//! `OUT_DIR/TARGET/` (run by `fuzz/make-seeds.sh`): clouds and polygons through orchard's own
//! writers, scan files and GeoPackage blobs by hand. Each seed is a few hundred bytes, so the
//! fuzzer mutates quickly. An example of the main package, so it builds without the fuzz
//! workspace's instrumented build.

#[path = "../fuzz/src/harness.rs"]
#[allow(dead_code)]
mod harness;

use orchard_core::cloud::PointChunk;
use orchard_io::write::{write_cloud, LasPointFormat, WriteOptions};
use std::path::Path;

fn main() {
    let root = Path::new(&std::env::args().nth(1).expect("usage: seeds OUT_DIR")).to_path_buf();
    for t in harness::TARGETS {
        std::fs::create_dir_all(root.join(t)).unwrap();
    }
    clouds(&root);
    polygons(&root);
    wkb(&root);
    scans(&root);
}

/// A few coloured points.
fn points(n: usize) -> PointChunk {
    let mut pts = PointChunk::default();
    for i in 0..n {
        let f = i as f64;
        pts.push(
            500_000.0 + f * 0.5,
            5_000_000.0 + f * 0.25,
            100.0 + f * 0.1,
            Some([(i * 9000) as u16, 40_000, (65_535 - i * 5000) as u16]),
        );
    }
    pts
}

fn clouds(root: &Path) {
    let pts = points(5);
    for (name, fmt) in [
        ("f2.las", LasPointFormat::Las12Format2),
        ("f3.las", LasPointFormat::Las12Format3),
        ("f7.las", LasPointFormat::Las14Format7),
        ("f3.laz", LasPointFormat::Las12Format3),
        ("f7.laz", LasPointFormat::Las14Format7),
    ] {
        let opts = WriteOptions {
            point_format: fmt,
            crs: Some(orchard_core::crs::Crs::from_epsg(32633)),
            ..Default::default()
        };
        let tmp = root.join("las").join(name);
        write_cloud(&tmp, &pts, &opts, true).unwrap();
    }
    write_cloud(
        &root.join("ply/binary.ply"),
        &pts,
        &WriteOptions::default(),
        true,
    )
    .unwrap();
    std::fs::write(
        root.join("ply/ascii.ply"),
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n\
         0 0 0 255 0 0\n1 0.5 2 10 200 30\n-1 2 3 0 0 255\n",
    )
    .unwrap();
    std::fs::write(
        root.join("ply/big_endian.ply"),
        [
            &b"ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\n\
               property double z\nproperty ushort red\nproperty ushort green\nproperty ushort blue\nend_header\n"[..],
            &[1.0f64, 2.0, 3.0].map(f64::to_be_bytes).concat(),
            &[65535u16, 0, 100].map(u16::to_be_bytes).concat(),
            &[4.0f64, 5.0, 6.0].map(f64::to_be_bytes).concat(),
            &[0u16, 65535, 0].map(u16::to_be_bytes).concat(),
        ]
        .concat(),
    )
    .unwrap();
}

fn polygons(root: &Path) {
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/sample");
    let (blocks, _) =
        orchard_io::polygons::read_blocks(&sample.join("blocks.geojson"), &Default::default())
            .unwrap();
    let dir = tempdir(root);
    let shp = dir.join("blocks.shp");
    orchard_io::write_polygons::write_blocks_shapefile(&shp, &blocks, &[], true).unwrap();
    let shp_bytes = std::fs::read(&shp).unwrap();
    let dbf_bytes = std::fs::read(shp.with_extension("dbf")).unwrap();
    let mut seed = (shp_bytes.len() as u16).to_le_bytes().to_vec();
    seed.extend_from_slice(&shp_bytes);
    seed.extend_from_slice(&dbf_bytes);
    std::fs::write(root.join("shapefile/blocks.seed"), seed).unwrap();
    let gj = root.join("geojson/blocks.geojson");
    orchard_io::write_polygons::write_blocks_geojson(&gj, &blocks, &[], true).unwrap();
    std::fs::write(
        root.join("geojson/no_crs.geojson"),
        r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"block_id":"A","cultivar":"Gala"},"geometry":{"type":"Polygon","coordinates":[[[0,0],[10,0],[10,5],[0,0]]]}},{"type":"Feature","properties":{"block_id":null},"geometry":{"type":"MultiPolygon","coordinates":[[[[0,0],[1,0],[1,1],[0,0]],[[0.2,0.2],[0.4,0.2],[0.4,0.4],[0.2,0.2]]]]}}]}"#,
    )
    .unwrap();
    let _ = std::fs::remove_dir_all(dir);
}

fn tempdir(root: &Path) -> std::path::PathBuf {
    let d = root.join(".tmp");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// GeoPackage blobs: the `GP` header (envelope none / xy) and little- or big-endian WKB.
fn wkb(root: &Path) {
    let ring = [[0.0f64, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 0.0]];
    let polygon_le = |out: &mut Vec<u8>| {
        out.push(1);
        out.extend_from_slice(&3u32.to_le_bytes());
        out.extend_from_slice(&1u32.to_le_bytes());
        out.extend_from_slice(&(ring.len() as u32).to_le_bytes());
        for p in ring {
            out.extend_from_slice(&p[0].to_le_bytes());
            out.extend_from_slice(&p[1].to_le_bytes());
        }
    };
    let mut poly = b"GP\0\x01".to_vec();
    poly.extend_from_slice(&32633i32.to_le_bytes());
    polygon_le(&mut poly);
    std::fs::write(root.join("gpkg_wkb/polygon.wkb"), &poly).unwrap();
    let mut multi = b"GP\0\x03".to_vec();
    multi.extend_from_slice(&4326i32.to_le_bytes());
    for v in [0.0f64, 4.0, 0.0, 3.0] {
        multi.extend_from_slice(&v.to_le_bytes());
    }
    multi.push(1);
    multi.extend_from_slice(&6u32.to_le_bytes());
    multi.extend_from_slice(&2u32.to_le_bytes());
    polygon_le(&mut multi);
    polygon_le(&mut multi);
    std::fs::write(root.join("gpkg_wkb/multipolygon.wkb"), &multi).unwrap();
    let mut be = b"GP\0\x00".to_vec();
    be.extend_from_slice(&0i32.to_be_bytes());
    be.push(0);
    be.extend_from_slice(&3u32.to_be_bytes());
    be.extend_from_slice(&1u32.to_be_bytes());
    be.extend_from_slice(&(ring.len() as u32).to_be_bytes());
    for p in ring {
        be.extend_from_slice(&p[0].to_be_bytes());
        be.extend_from_slice(&p[1].to_be_bytes());
    }
    std::fs::write(root.join("gpkg_wkb/big_endian.wkb"), &be).unwrap();
}

/// Scan files of each layout `--scan-format auto` recognises.
fn scans(root: &Path) {
    let dir = root.join("scan_csv");
    std::fs::write(
        dir.join("long.csv"),
        "frame,t_s,angle_rad,range_m\n0,0.0,-0.5,2.0\n0,0.0,0.0,2.5\n0,0.0,0.5,0\n1,0.1,-0.5,2.1\n1,0.1,0.0,2.4\n1,0.1,0.5,3.0\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("wide.csv"),
        "t_s,angle_min,angle_increment,r0,r1,r2\n0.0,-0.5,0.5,2.0,2.5,0\n0.1,-0.5,0.5,2.1,2.4,3.0\n",
    )
    .unwrap();
    std::fs::write(dir.join("pairs.csv"), "-0.5,2.0\n0.0,2.5\n0.5,3.1\n").unwrap();
    std::fs::write(
        dir.join("breezy.dat"),
        "1000 0 10 20 2000 2500 0 3100\n2000 0 12 22 2010 2490 0 3050\n",
    )
    .unwrap();
}
