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

#[test]
fn odometry_yaw_in_degrees_is_told_from_radians_by_the_motion() {
    // a robot driving a gentle S (heading within ±0.3 rad, so within ±2π in either unit),
    // forward along its heading, 5 cm a step; and a stretch driven backward
    let mut poses = Vec::new();
    let (mut x, mut y) = (0.0, 0.0);
    for i in 0..200 {
        let yaw = 0.3 * (i as f64 * 0.05).sin();
        let dir = if (80..100).contains(&i) { -1.0 } else { 1.0 };
        poses.push(Pose2::new(x, y, yaw));
        x += dir * 0.05 * yaw.cos();
        y += dir * 0.05 * yaw.sin();
    }
    let p = Path::new("odom.csv");
    assert_eq!(odometry_yaw_unit_warning(p, &poses), None, "radians fit");
    let degrees: Vec<Pose2> = poses
        .iter()
        .map(|q| Pose2::new(q.x, q.y, q.yaw.to_degrees()))
        .collect();
    let w = odometry_yaw_unit_warning(p, &degrees).expect("degrees are told");
    assert!(
        w.contains("odom.csv") && w.contains("looks like degrees"),
        "{w}"
    );
    // a frame whose x is not the forward axis (travel at yaw + π/2) fits radians as well
    let sideways: Vec<Pose2> = poses
        .iter()
        .map(|q| Pose2::new(q.x, q.y, q.yaw - std::f64::consts::FRAC_PI_2))
        .collect();
    assert_eq!(
        odometry_yaw_unit_warning(p, &sideways),
        None,
        "offset radians fit"
    );
    // standing still (or too few moves) says nothing either way
    assert_eq!(odometry_yaw_unit_warning(p, &degrees[..8]), None);
    let still: Vec<Pose2> = degrees
        .iter()
        .map(|q| Pose2::new(0.0, 0.0, q.yaw))
        .collect();
    assert_eq!(odometry_yaw_unit_warning(p, &still), None);
}
