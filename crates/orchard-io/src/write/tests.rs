use super::*;

fn sample(n: usize) -> PointChunk {
    let mut c = PointChunk::default();
    for i in 0..n {
        let f = i as f64;
        c.push(
            363_000.0 + f * 0.0137,
            5_815_000.0 + (f * 0.731).sin(),
            35.0 + f * 0.001,
            Some([(i * 257 % 65536) as u16, 1000, 65535]),
        );
    }
    c
}

fn read_back(path: &Path) -> (las::Header, Vec<las::Point>) {
    let mut r = las::Reader::from_path(path).unwrap();
    let pts: Vec<las::Point> = r.read_all().unwrap().points().map(|p| p.unwrap()).collect();
    (r.header().clone(), pts)
}

#[test]
fn las_and_laz_round_trip_with_crs_class_and_label() {
    let dir = tempfile::tempdir().unwrap();
    let c = sample(1500);
    let class: Vec<u8> = (0..c.len()).map(|i| (i % 7) as u8).collect();
    let label: Vec<u32> = (0..c.len()).map(|i| i as u32 * 3).collect();
    for (name, fmt) in [
        ("a.las", LasPointFormat::Las12Format3),
        ("b.laz", LasPointFormat::Las12Format2),
        ("c.laz", LasPointFormat::Las14Format7),
    ] {
        let opts = WriteOptions {
            point_format: fmt,
            classification: true,
            label_name: Some("apple_id".into()),
            ..WriteOptions::with_epsg(25833)
        };
        let p = dir.path().join(name);
        let mut w = CloudWriter::create(&p, &opts, false).unwrap();
        // two chunks
        let half = 700;
        let split = |v: &PointChunk, a: usize, b: usize| PointChunk {
            x: v.x[a..b].to_vec(),
            y: v.y[a..b].to_vec(),
            z: v.z[a..b].to_vec(),
            rgb: v.rgb[a..b].to_vec(),
        };
        w.write_chunk_with(
            &split(&c, 0, half),
            Some(&class[..half]),
            Some(&label[..half]),
        )
        .unwrap();
        w.write_chunk_with(
            &split(&c, half, c.len()),
            Some(&class[half..]),
            Some(&label[half..]),
        )
        .unwrap();
        assert_eq!(w.finish().unwrap(), c.len() as u64);
        let (h, pts) = read_back(&p);
        assert_eq!(pts.len(), c.len());
        assert_eq!(h.point_format().to_u8().unwrap(), fmt.id());
        assert_eq!(h.point_format().is_compressed, name.ends_with(".laz"));
        for (i, q) in pts.iter().enumerate() {
            assert!((q.x - c.x[i]).abs() <= 0.0005 + 1e-9, "{name} x {i}");
            assert!((q.y - c.y[i]).abs() <= 0.0005 + 1e-9);
            assert!((q.z - c.z[i]).abs() <= 0.0005 + 1e-9);
            let col = q.color.unwrap();
            assert_eq!([col.red, col.green, col.blue], c.rgb[i]);
            assert_eq!(u8::from(q.classification), class[i]);
            assert_eq!(q.return_number, 1);
            let l = u32::from_le_bytes(q.extra_bytes[..4].try_into().unwrap());
            assert_eq!(l, label[i]);
        }
        let wkt = h.vlrs().iter().any(|v| v.record_id == 2112);
        let geokeys = h.vlrs().iter().find(|v| v.record_id == 34735);
        assert!(wkt, "{name}: WKT VLR");
        if fmt.is_14() {
            assert!(h.has_wkt_crs());
            assert!(geokeys.is_none());
        } else {
            let keys: Vec<u16> = geokeys
                .unwrap()
                .data
                .chunks_exact(2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]))
                .collect();
            assert_eq!(
                orchard_core::crs::from_geotiff_keys(&keys).unwrap().epsg,
                Some(25833)
            );
        }
        let b = h.bounds();
        assert!((b.min.x - c.x[0]).abs() < 0.001 && (b.max.z - c.z[c.len() - 1]).abs() < 0.001);
    }
}

#[test]
fn ply_round_trip_and_no_leftovers_on_error() {
    let dir = tempfile::tempdir().unwrap();
    let c = sample(10);
    let p = dir.path().join("x.ply");
    let opts = WriteOptions {
        label_name: Some("label".into()),
        ..WriteOptions::with_epsg(25833)
    };
    let labels: Vec<u32> = (0..10).collect();
    write_cloud_with(&p, &c, None, Some(&labels), &opts, false).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let text = String::from_utf8_lossy(&bytes[..400]).to_string();
    assert!(text.contains("element vertex 00000000000000000010\n"));
    assert!(text.contains("comment crs EPSG:25833"));
    let body = bytes.len() - (text.find("end_header\n").unwrap() + 11);
    assert_eq!(body, 10 * 34);
    // parse with ply-rs
    let mut f = std::fs::File::open(&p).unwrap();
    let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
    let ply = parser.read_ply(&mut f).unwrap();
    let v = &ply.payload["vertex"];
    assert_eq!(v.len(), 10);
    match (&v[3]["x"], &v[3]["red"], &v[3]["label"]) {
        (
            ply_rs_bw::ply::Property::Double(x),
            ply_rs_bw::ply::Property::UShort(r),
            ply_rs_bw::ply::Property::UInt(l),
        ) => {
            assert_eq!(*x, c.x[3]);
            assert_eq!(*r, c.rgb[3][0]);
            assert_eq!(*l, 3);
        }
        other => panic!("unexpected property types {other:?}"),
    }
    // our own reader finds the CRS in the comment
    let back = crate::CloudReader::open(&p).unwrap();
    assert_eq!(back.info().crs.as_ref().and_then(|c| c.epsg), Some(25833));
    // refuse to overwrite; NaN input leaves no file behind
    assert!(matches!(
        write_cloud(&p, &c, &opts, false),
        Err(Error::OutputExists { .. })
    ));
    let mut bad = c.clone();
    bad.z[4] = f64::NAN;
    let q = dir.path().join("bad.laz");
    assert!(write_cloud(&q, &bad, &WriteOptions::default(), false).is_err());
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, vec!["x.ply".to_string()]);
    assert!(write_cloud(&dir.path().join("a.txt"), &c, &opts, false).is_err());
}

#[test]
fn empty_cloud_and_deterministic_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("e.las");
    assert_eq!(
        write_cloud(&p, &PointChunk::default(), &WriteOptions::default(), false).unwrap(),
        0
    );
    let (h, pts) = read_back(&p);
    assert_eq!(h.number_of_points(), 0);
    assert!(pts.is_empty());
    let c = sample(3000);
    let a = dir.path().join("1.laz");
    let b = dir.path().join("2.laz");
    write_cloud(&a, &c, &WriteOptions::with_epsg(25833), false).unwrap();
    write_cloud(&b, &c, &WriteOptions::with_epsg(25833), false).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}
