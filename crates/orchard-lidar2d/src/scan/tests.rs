use super::*;

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn long_csv_by_header_names_and_drops() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        &d,
        "s.csv",
        "beam,range_m,frame,angle_rad,t_s\n0,1.0,0,0.0,0.0\n1,0,0,0.1,0.0\n0,2.0,1,0.0,0.1\n1,99,1,0.1,0.1\n2,nan,1,0.2,0.1\n",
    );
    let log = read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).unwrap();
    assert_eq!(log.scans.len(), 2);
    assert_eq!(log.beams_read, 5);
    assert_eq!(log.beams_dropped, 3);
    assert_eq!(log.scans[1].ranges_m, vec![2.0]);
    assert!((log.scans[1].t_s - 0.1).abs() < 1e-12);
    // Spaces around names and values (a spreadsheet's export) read the same.
    let q = write(
        &d,
        "spaced.csv",
        " beam , range_m,frame , angle_rad,t_s \n0, 1.0 ,0,0.0 ,0.0\n1,0,0,0.1,0.0\n 0 ,2.0, 1 ,0.0, 0.1\n1,99,1,0.1,0.1\n2,nan,1,0.2,0.1\n",
    );
    let spaced = read_scan_file(&q, ScanFormat::Auto, &ScanParams::default()).unwrap();
    assert_eq!(spaced.scans.len(), 2);
    assert_eq!(spaced.beams_dropped, 3);
    for (a, b) in spaced.scans.iter().zip(&log.scans) {
        assert_eq!(a.ranges_m, b.ranges_m);
        assert_eq!(a.angles_rad, b.angles_rad);
        assert_eq!(a.t_s, b.t_s);
    }
}

#[test]
fn wide_csv_with_and_without_header() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        &d,
        "w.csv",
        "t_s,angle_min,angle_increment,r0,r1,r2\n0.0,-1.0,1.0,1,2,3\n0.1,-1.0,1.0,1,,3,4\n",
    );
    let log = read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).unwrap();
    assert_eq!(log.scans.len(), 2);
    assert_eq!(log.scans[0].angles_rad, vec![-1.0, 0.0, 1.0]);
    assert_eq!(log.scans[1].ranges_m, vec![1.0, 3.0, 4.0]);
    assert!(log.warnings.iter().any(|w| w.contains("beam count")));
    let p = write(&d, "w2.csv", "0.0,-1.0,0.5,1,2,3\n");
    let log = read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).unwrap();
    assert_eq!(log.scans[0].ranges_m.len(), 3);
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let d = tempfile::tempdir().unwrap();
    let p = write(&d, "e.csv", "");
    assert!(read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).is_err());
    let p = write(&d, "z.csv", "frame,angle_rad,range_m\n0,0,0\n0,1,0\n");
    let e = read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).unwrap_err();
    assert!(
        e.to_string().contains("every range") && e.to_string().contains("z.csv"),
        "{e}"
    );
    let p = write(&d, "r.csv", "frame,angle_rad,range_m\n0,0,0.01\n0,1,0\n");
    let e = read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).unwrap_err();
    assert!(e.to_string().contains("no valid return"), "{e}");
    let p = write(&d, "deg.csv", "frame,angle_rad,range_m\n0,-90,1\n0,90,2\n");
    let e = read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).unwrap_err();
    assert!(
        e.to_string().contains("angle_unit") && e.to_string().contains("deg.csv"),
        "{e}"
    );
    let deg = ScanParams {
        angle_unit: AngleUnit::Deg,
        clockwise: true,
        angle_offset_rad: 0.1,
        ..Default::default()
    };
    let log = read_scan_file(&p, ScanFormat::Auto, &deg).unwrap();
    let a = &log.scans[0].angles_rad;
    assert!(
        (a[0] - (std::f64::consts::FRAC_PI_2 + 0.1)).abs() < 1e-12,
        "{a:?}"
    );
    assert!(
        (a[1] - (-std::f64::consts::FRAC_PI_2 + 0.1)).abs() < 1e-12,
        "{a:?}"
    );
    // Upside down and clockwise cancel.
    let both = ScanParams {
        angle_unit: AngleUnit::Deg,
        clockwise: true,
        upside_down: true,
        ..Default::default()
    };
    let log = read_scan_file(&p, ScanFormat::Auto, &both).unwrap();
    assert!((log.scans[0].angles_rad[0] + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    let p = write(&d, "x.csv", "frame,angle_rad,range_m\n0,abc,1\n");
    assert!(read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).is_err());
    let p = write(&d, "n.csv", "frame,angle\n0,1\n");
    assert!(read_scan_file(&p, ScanFormat::Long, &ScanParams::default()).is_err());
    let p = write(&d, "b.dat", "1 2 3\n");
    assert!(read_scan_file(&p, ScanFormat::Auto, &ScanParams::default()).is_err());
}
