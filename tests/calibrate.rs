//! `orchard calibrate` end to end: the real binary on small CSV files with known answers.

mod common;

use common::{arg, stderr, Csv};
use std::path::{Path, PathBuf};
use std::process::Output;

const HEADER: &str = "block_id,row,cultivar,points_in_block,red_points,apples,mean_diameter_mm,\
volume_m3,mass_kg,canopy_points,canopy_density,red_share,explained_share,d_60_65";

/// An estimates row in `orchard process`'s layout (with an unknown extra size-class column).
fn est_row(id: &str, row: u32, cultivar: &str, mass: f64, apples: f64, density: f64) -> String {
    format!("{id},{row},{cultivar},10000,400,{apples},70.5,0.01,{mass},9000,{density},0.04,0.8,3")
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn run(args: &[&str]) -> Output {
    common::run(["calibrate"].iter().chain(args))
}

/// `orchard calibrate --estimates EST... --harvest HARVEST --out OUT` with `extra` flags.
fn calibrate(est: &[&Path], harvest: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["--estimates"];
    args.extend(est.iter().map(|p| arg(p)));
    args.extend(["--harvest", arg(harvest), "--out", arg(out)]);
    args.extend_from_slice(extra);
    run(&args)
}

/// Estimates and harvest files from (estimate, harvest) pairs, blocks B01.., row = index + 1.
fn xy_files(dir: &Path, xs: &[f64], ys: &[f64]) -> (PathBuf, PathBuf) {
    let mut e = format!("{HEADER}\n");
    let mut h = String::from("block_id,mass_kg\n");
    for (i, (x, y)) in xs.iter().zip(ys).enumerate() {
        let id = format!("B{:02}", i + 1);
        e.push_str(&est_row(&id, i as u32 + 1, "Gala", *x, 10.0, 1.0));
        e.push('\n');
        h.push_str(&format!("{id},{y}\n"));
    }
    (write(dir, "blocks.csv", &e), write(dir, "harvest.csv", &h))
}

fn calibrate_ok(dir: &Path, est: &Path, harvest: &Path, extra: &[&str]) -> toml::Value {
    let out = dir.join("out");
    let mut args = vec!["--quiet"];
    args.extend_from_slice(extra);
    let o = calibrate(&[est], harvest, &out, &args);
    assert!(o.status.success(), "calibrate failed: {}", stderr(&o));
    let text = std::fs::read_to_string(out.join("calibration.toml")).unwrap();
    toml::from_str(&text).unwrap()
}

fn model<'a>(cal: &'a toml::Value, target: &str, group: &str, name: &str) -> &'a toml::Value {
    cal[target]["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["group"].as_str() == Some(group))
        .expect("group")["models"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"].as_str() == Some(name))
        .expect("model")
}

fn chosen<'a>(cal: &'a toml::Value, target: &str, group: &str) -> &'a str {
    cal[target]["groups"]
        .as_array()
        .unwrap()
        .iter()
        .find(|g| g["group"].as_str() == Some(group))
        .unwrap()["chosen"]
        .as_str()
        .unwrap()
}

fn f(v: &toml::Value) -> f64 {
    v.as_float().unwrap()
}

#[test]
fn anscombe_quartet_through_the_binary() {
    let x123 = [10.0, 8.0, 13.0, 9.0, 11.0, 14.0, 6.0, 4.0, 12.0, 7.0, 5.0];
    let x4 = [8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 8.0, 19.0, 8.0, 8.0, 8.0];
    let sets: [(&[f64], &[f64]); 4] = [
        (
            &x123,
            &[
                8.04, 6.95, 7.58, 8.81, 8.33, 9.96, 7.24, 4.26, 10.84, 4.82, 5.68,
            ],
        ),
        (
            &x123,
            &[
                9.14, 8.14, 8.74, 8.77, 9.26, 8.10, 6.13, 3.10, 9.13, 7.26, 4.74,
            ],
        ),
        (
            &x123,
            &[
                7.46, 6.77, 12.74, 7.11, 7.81, 8.84, 6.08, 5.39, 8.15, 6.42, 5.73,
            ],
        ),
        (
            &x4,
            &[
                6.58, 5.76, 7.71, 8.84, 8.47, 7.04, 5.25, 12.50, 5.56, 7.91, 6.89,
            ],
        ),
    ];
    for (k, (xs, ys)) in sets.iter().enumerate() {
        let d = tempfile::tempdir().unwrap();
        let (e, h) = xy_files(d.path(), xs, ys);
        let cal = calibrate_ok(d.path(), &e, &h, &[]);
        let m = model(&cal, "mass", "all", "intercept");
        let c = m["coefficients"].as_array().unwrap();
        assert!((f(&c[0]) - 3.00).abs() < 0.005, "set {k}: a = {}", c[0]);
        assert!((f(&c[1]) - 0.500).abs() < 0.0005, "set {k}: b = {}", c[1]);
        assert!((f(&m["metrics"]["r2"]) - 0.67).abs() < 0.005, "set {k}");
        // Set IV: the x = 19 block alone fixes the slope, so the intercept model's LOOCV is
        // undefined; it cannot be validated and is not chosen.
        let has_loocv = m["metrics"].get("loocv_rmse").is_some();
        assert_eq!(has_loocv, k != 3, "set {k}");
        // Sets I–III have a real intercept (3.00), so the intercept model predicts left-out
        // blocks better than the line through the origin.
        let expect = if k == 3 { "origin" } else { "intercept" };
        assert_eq!(chosen(&cal, "mass", "all"), expect, "set {k}");
    }
}

/// The 4-point set of the hand computation in `stats.rs`: (1,1), (2,3), (3,3), (4,5).
/// Through the origin the LOOCV predictions are 35/29, 30/13, 27/7, 32/7 (LOOCV RMSE 0.600097),
/// with an intercept LOOCV RMSE is 0.767834, so the origin model is chosen.
#[test]
fn hand_computed_loocv_in_pairs_csv() {
    let d = tempfile::tempdir().unwrap();
    let (e, h) = xy_files(d.path(), &[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 3.0, 5.0]);
    let cal = calibrate_ok(d.path(), &e, &h, &[]);
    assert_eq!(chosen(&cal, "mass", "all"), "origin");
    let m = model(&cal, "mass", "all", "origin");
    assert!((f(&m["metrics"]["loocv_rmse"]) - 0.600_097).abs() < 1e-6);
    let mi = model(&cal, "mass", "all", "intercept");
    assert!((f(&mi["metrics"]["loocv_rmse"]) - 0.767_834).abs() < 1e-6);
    let pairs = Csv::read(d.path().join("out/pairs.csv"));
    let loocv = pairs.numbers("loocv_kg");
    for (a, b) in loocv
        .iter()
        .zip([35.0 / 29.0, 30.0 / 13.0, 27.0 / 7.0, 32.0 / 7.0])
    {
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
    }
    let fitted = pairs.numbers("fitted_kg");
    assert!((fitted[3] - 4.8).abs() < 1e-6);
}

/// Pooling the same estimates twice over one harvest: cross-validation leaves out a whole block
/// (both copies), and refitting on the remaining duplicated data gives the same coefficients as
/// the single file's leave-one-out fits, so the LOOCV RMSE must equal the single file's. (Leaving
/// out one pair would let its copy predict it and report a flattering error.)
#[test]
fn pooled_twins_are_left_out_together() {
    let d = tempfile::tempdir().unwrap();
    let xs = [12.0, 30.0, 25.0, 41.0, 18.0, 35.0, 22.0];
    let ys = [20.0, 41.0, 38.0, 55.0, 24.0, 51.0, 33.0];
    let (e, h) = xy_files(d.path(), &xs, &ys);
    let single = calibrate_ok(d.path(), &e, &h, &[]);
    let twin = write(d.path(), "twin.csv", &std::fs::read_to_string(&e).unwrap());
    let out = d.path().join("pooled");
    let o = calibrate(&[&e, &twin], &h, &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let pooled: toml::Value =
        toml::from_str(&std::fs::read_to_string(out.join("calibration.toml")).unwrap()).unwrap();
    for name in ["origin", "intercept"] {
        let a = f(&model(&single, "mass", "all", name)["metrics"]["loocv_rmse"]);
        let b = f(&model(&pooled, "mass", "all", name)["metrics"]["loocv_rmse"]);
        assert!((a - b).abs() < 1e-9 * a, "{name}: single {a} vs pooled {b}");
        let ca = f(&model(&single, "mass", "all", name)["coefficients"][0]);
        let cb = f(&model(&pooled, "mass", "all", name)["coefficients"][0]);
        assert!((ca - cb).abs() < 1e-9 * ca.abs().max(1.0));
    }
}

#[test]
fn exact_proportional_data_through_origin() {
    let d = tempfile::tempdir().unwrap();
    let xs = [120.0, 340.5, 98.25, 410.0, 77.0, 260.0];
    let ys: Vec<f64> = xs.iter().map(|x| 1.375 * x).collect();
    let (e, h) = xy_files(d.path(), &xs, &ys);
    let cal = calibrate_ok(d.path(), &e, &h, &[]);
    assert_eq!(chosen(&cal, "mass", "all"), "origin");
    let m = model(&cal, "mass", "all", "origin");
    assert!((f(&m["coefficients"][0]) - 1.375).abs() < 1e-12);
    assert!((f(&m["metrics"]["r2"]) - 1.0).abs() < 1e-12);
}

/// Calibrate, apply the saved model to the same estimates (CLI `--apply` and the library's
/// `Calibration::predict`): the calibrated masses equal the fitted values of pairs.csv.
#[test]
fn round_trip_calibrate_then_apply() {
    let d = tempfile::tempdir().unwrap();
    let mut e = format!("{HEADER}\n");
    let mut h = String::from("block_id,mass_kg,apples\n");
    for i in 0..12 {
        let density = 0.5 + 0.09 * i as f64;
        let truth = 100.0 + 17.0 * ((i * 7) % 12) as f64;
        let est = truth * (0.8 - 0.2 * density) + ((i * 5) % 3) as f64;
        let apples = (truth / 0.18).round();
        e.push_str(&est_row(
            &format!("R{:02}B01", i + 1),
            i + 1,
            if i % 2 == 0 { "Gala" } else { "Jonaprince" },
            est,
            (apples * 0.7).round(),
            density,
        ));
        e.push('\n');
        h.push_str(&format!("R{:02}B01,{truth},{apples}\n", i + 1));
    }
    let e = write(d.path(), "blocks.csv", &e);
    let h = write(d.path(), "harvest.csv", &h);
    let cal = calibrate_ok(d.path(), &e, &h, &["--covariates", "canopy_density"]);
    assert!(
        cal.get("apples").is_some(),
        "harvest gave counts: apple models expected"
    );
    let fitted = Csv::read(d.path().join("out/pairs.csv")).numbers("fitted_kg");

    let applied = d.path().join("applied");
    let toml = d.path().join("out/calibration.toml");
    let (e_arg, applied_arg) = (arg(&e), arg(&applied));
    let o = run(&[
        "--apply",
        arg(&toml),
        "--estimates",
        e_arg,
        "--out",
        applied_arg,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let calibrated = Csv::read(applied.join("blocks_calibrated.csv"));
    let ah = &calibrated.header;
    assert!(
        ah.contains(&"d_60_65".to_string()),
        "columns are carried over"
    );
    let cal_mass = calibrated.numbers("mass_kg_calibrated");
    let lower = calibrated.numbers("mass_kg_calibrated_lower");
    assert_eq!(cal_mass.len(), fitted.len());
    for i in 0..fitted.len() {
        assert!((cal_mass[i] - fitted[i]).abs() < 1e-5, "{i}");
        assert!(lower[i] < cal_mass[i]);
    }
    assert!(ah.contains(&"apples_calibrated".to_string()));

    // Library API, as `orchard process --calibration` uses it.
    let c = orchard::calibrate::Calibration::load(d.path().join("out/calibration.toml")).unwrap();
    let estimates = Csv::read(&e);
    for (i, r) in estimates.rows.iter().enumerate() {
        let est = estimates.number(r, "mass_kg");
        let dens = estimates.number(r, "canopy_density");
        let p = c
            .predict_mass(Some(estimates.get(r, "cultivar")), est, &|name| {
                (name == "canopy_density").then_some(dens)
            })
            .unwrap();
        assert!((p.value - fitted[i]).abs() < 1e-5);
        assert!(p.lower < p.value && p.value < p.upper);
    }
    // A missing covariate is an error, not a NaN.
    let needs = c.required_covariates(orchard::calibrate::Target::Mass);
    if !needs.is_empty() {
        assert!(c.predict_mass(None, 100.0, &|_| None).is_err());
    }
}

/// Blocks whose hidden share grows with canopy density: the covariate model must win LOOCV;
/// with a covariate unrelated to the harvest the simpler model must be kept.
#[test]
fn covariates_kept_only_when_they_help() {
    let d = tempfile::tempdir().unwrap();
    let mut e = String::from("block_id,row,cultivar,mass_kg,canopy_density,red_share\n");
    let mut h = String::from("block_id,mass_kg\n");
    // Fixed pseudo-random sequences (no RNG needed).
    let noise = [
        0.3, -0.7, 0.9, -0.2, 0.5, -0.9, 0.1, 0.8, -0.4, -0.6, 0.7, -0.1, 0.2, -0.8,
    ];
    let dens = [
        0.6, 1.4, 0.9, 1.1, 0.5, 1.3, 0.7, 1.0, 1.5, 0.8, 1.2, 0.55, 1.35, 0.95,
    ];
    let unrelated = [
        0.2, 0.9, 0.4, 0.1, 0.7, 0.3, 0.8, 0.6, 0.05, 0.5, 0.35, 0.75, 0.15, 0.65,
    ];
    for i in 0..14 {
        let truth = 150.0 + 10.0 * ((i * 5) % 14) as f64;
        let visible = 1.0 - (0.1 + 0.3 * (dens[i] - 0.5));
        let est = truth * visible + noise[i];
        e.push_str(&format!(
            "B{i:02},1,Gala,{est},{},{}\n",
            dens[i], unrelated[i]
        ));
        h.push_str(&format!("B{i:02},{truth}\n"));
    }
    let e = write(d.path(), "blocks.csv", &e);
    let h = write(d.path(), "harvest.csv", &h);
    let cal = calibrate_ok(d.path(), &e, &h, &["--covariates", "canopy_density"]);
    let c = chosen(&cal, "mass", "all");
    assert!(c.ends_with("+covariates"), "chosen {c}");
    let base = model(&cal, "mass", "all", c.trim_end_matches("+covariates"));
    let cov = model(&cal, "mass", "all", c);
    assert!(f(&cov["metrics"]["loocv_rmse"]) < f(&base["metrics"]["loocv_rmse"]));

    std::fs::remove_dir_all(d.path().join("out")).unwrap();
    let cal = calibrate_ok(d.path(), &e, &h, &["--covariates", "red_share"]);
    let c = chosen(&cal, "mass", "all");
    assert!(!c.contains("covariates"), "unrelated covariate kept: {c}");
    let decision = cal["mass"]["groups"][0]["decision"].as_str().unwrap();
    assert!(decision.contains("no better"), "{decision}");
}

#[test]
fn pooled_flights_by_year_with_labels_exclusions_and_cultivars() {
    let d = tempfile::tempdir().unwrap();
    let mut h = String::from("block_id,mass_kg,cultivar,year,picker\n");
    let mut files = vec![];
    for (year, factor) in [("2023", 1.3), ("2024", 1.4)] {
        let mut e = format!("{HEADER}\n");
        for i in 0..8u32 {
            let cultivar = if i % 2 == 0 { "Gala" } else { "Jonaprince" };
            let est = 80.0 + 13.0 * i as f64 + if year == "2024" { 5.0 } else { 0.0 };
            e.push_str(&est_row(
                &format!("R{:02}B01", i + 1),
                i + 1,
                cultivar,
                est,
                0.0,
                1.0,
            ));
            e.push('\n');
            let truth = est * factor + if i % 3 == 0 { 4.0 } else { -3.0 };
            h.push_str(&format!(
                "R{:02}B01,{truth},{cultivar},{year},anna\n",
                i + 1
            ));
        }
        let sub = d.path().join(year);
        std::fs::create_dir(&sub).unwrap();
        files.push(write(&sub, "blocks.csv", &e));
    }
    // A block harvested but not flown, for the warning.
    h.push_str("R99B01,50,Gala,2023,anna\n");
    let h = write(d.path(), "harvest.csv", &h);
    let out = d.path().join("out");
    let o = calibrate(
        &[&files[0], &files[1]],
        &h,
        &out,
        &[
            "--exclude-row",
            "8",
            "--exclude-block",
            "R01B01",
            "--by",
            "cultivar",
        ],
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("`picker`"), "unknown column warned: {err}");
    assert!(
        err.contains("2023:R99B01"),
        "unmatched harvest warned: {err}"
    );
    let cal: toml::Value =
        toml::from_str(&std::fs::read_to_string(out.join("calibration.toml")).unwrap()).unwrap();
    // Labels from the folder names matched the `year` column: 16 pairs, 4 excluded.
    assert_eq!(cal["settings"]["pairs_used"].as_integer(), Some(12));
    let excluded = cal["settings"]["excluded_pairs"].as_array().unwrap();
    assert_eq!(excluded.len(), 4);
    assert_eq!(cal["settings"]["excluded_rows"][0].as_str(), Some("8"));
    let groups: Vec<&str> = cal["mass"]["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| g["group"].as_str().unwrap())
        .collect();
    assert_eq!(groups, vec!["all", "Gala", "Jonaprince"]);
    let pairs = Csv::read(out.join("pairs.csv"));
    assert_eq!(pairs.rows.len(), 16);
    let excl = pairs.column("excluded");
    assert_eq!(excl.iter().filter(|s| !s.is_empty()).count(), 4);
    // Excluded blocks get a prediction but no LOOCV value.
    let loocv = pairs.column("loocv_kg");
    let fitted = pairs.column("fitted_kg");
    for i in 0..pairs.rows.len() {
        assert_eq!(loocv[i].is_empty(), !excl[i].is_empty());
        assert!(!fitted[i].is_empty());
    }
    // A cultivar without its own model falls back to the pooled one.
    let c = orchard::calibrate::Calibration::load(out.join("calibration.toml")).unwrap();
    let none = |_: &str| None;
    assert_eq!(
        c.predict_mass(Some("gala"), 100.0, &none).unwrap().group,
        "Gala"
    );
    assert_eq!(
        c.predict_mass(Some("Fuji"), 100.0, &none).unwrap().group,
        "all"
    );
    assert_eq!(c.predict_mass(None, 100.0, &none).unwrap().group, "all");
    let png = std::fs::read(out.join("calibration.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(out.join("calibration.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Gala"));

    // Without --force the outputs are not overwritten.
    let before = std::fs::read(out.join("calibration.toml")).unwrap();
    let o = calibrate(&[&files[0]], &h, &out, &["--label", "2023"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("already exists"));
    assert_eq!(std::fs::read(out.join("calibration.toml")).unwrap(), before);
}

#[test]
fn fewer_than_three_pairs_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    let (e, _) = xy_files(d.path(), &[1.0, 2.0, 3.0, 4.0], &[1.0, 2.0, 3.0, 4.0]);
    let h = write(
        d.path(),
        "harvest.csv",
        "block_id,mass_kg\nB01,1\nB02,2\nX9,3\n",
    );
    let out = d.path().join("out");
    let o = calibrate(&[&e], &h, &out, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1));
    assert!(err.contains("only 2 block(s) pair up"), "{err}");
    assert!(
        err.contains("B03") && err.contains("X9"),
        "both-way warnings: {err}"
    );
    assert!(!out.join("calibration.toml").exists());
}

/// Bad inputs: a clear message naming the problem, exit code 1, no output at all.
#[test]
fn bad_inputs_leave_no_outputs() {
    let est = |rows: &[(&str, &str)]| {
        let mut s = format!("{HEADER}\n");
        for (i, (id, mass)) in rows.iter().enumerate() {
            s.push_str(&format!(
                "{id},{},Gala,10000,400,10,70,0.01,{mass},9000,1.0,0.04,0.8,3\n",
                i + 1
            ));
        }
        s
    };
    let good_h = "block_id,mass_kg\nA,10\nB,20\nC,30\nD,40\n";
    let good_e = est(&[("A", "8"), ("B", "15"), ("C", "24"), ("D", "31")]);
    // (case, estimates, harvest, extra flags, what the error says)
    let cases: Vec<(&str, String, String, &[&str], &str)> = vec![
        (
            "non-numeric harvest",
            good_e.clone(),
            good_h.replace("20", "twenty"),
            &[],
            "not a number",
        ),
        (
            "negative harvest",
            good_e.clone(),
            good_h.replace("30", "-30"),
            &[],
            "negative",
        ),
        (
            "negative estimate",
            est(&[("A", "8"), ("B", "-1"), ("C", "2"), ("D", "3")]),
            good_h.into(),
            &[],
            "negative",
        ),
        (
            "duplicate estimate id",
            est(&[("A", "8"), ("B", "15"), ("B", "24"), ("D", "31")]),
            good_h.into(),
            &[],
            "appears twice",
        ),
        (
            "duplicate harvest id",
            good_e.clone(),
            good_h.replace("C,30", "B,30"),
            &[],
            "appears twice",
        ),
        (
            "all estimates zero",
            est(&[("A", "0"), ("B", "0"), ("C", "0"), ("D", "0")]),
            good_h.into(),
            &[],
            "all 4 estimates are zero",
        ),
        (
            "singular fit",
            est(&[("A", "5"), ("B", "5"), ("C", "5"), ("D", "5")]),
            good_h.into(),
            &[],
            "singular",
        ),
        (
            "missing column",
            good_e.replace("mass_kg", "mass"),
            good_h.into(),
            &[],
            "no `mass_kg` column",
        ),
        (
            "a covariate that is not a column",
            good_e.clone(),
            good_h.into(),
            &["--covariates", "leafiness"],
            "covariate `leafiness` is not a column",
        ),
        // A constant covariate makes estimate × covariate collinear with the estimate.
        (
            "constant covariate",
            good_e.clone(),
            good_h.into(),
            &["--covariates", "canopy_density"],
            "singular",
        ),
    ];
    for (what, e, h, extra, needle) in cases {
        let d = tempfile::tempdir().unwrap();
        let e = write(d.path(), "blocks.csv", &e);
        let h = write(d.path(), "harvest.csv", &h);
        let out = d.path().join("out");
        let o = calibrate(&[&e], &h, &out, extra);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{what}: {err}");
        assert!(err.contains(needle), "{what}: {err}");
        assert!(!err.contains("panicked"), "{what}: {err}");
        let left: Vec<_> = std::fs::read_dir(&out)
            .map(|r| r.map(|e| e.unwrap().file_name()).collect())
            .unwrap_or_default();
        assert!(left.is_empty(), "{what}: outputs left behind: {left:?}");
    }
}

#[test]
fn per_cultivar_calibration_warns_of_blocks_it_pools() {
    let d = tempfile::tempdir().unwrap();
    let mut e = format!("{HEADER}\n");
    let mut h = String::from("block_id,mass_kg\n");
    for i in 0..12 {
        let cultivar = if i % 2 == 0 { "Gala" } else { "Jonaprince" };
        let est = 100.0 + 10.0 * i as f64;
        let truth = est * if i % 2 == 0 { 1.2 } else { 0.9 } + if i % 3 == 0 { 2.0 } else { -1.5 };
        e.push_str(&est_row(&format!("B{i:02}"), 1, cultivar, est, 10.0, 1.0));
        e.push('\n');
        h.push_str(&format!("B{i:02},{truth}\n"));
    }
    let est = write(d.path(), "blocks.csv", &e);
    let harvest = write(d.path(), "harvest.csv", &h);
    calibrate_ok(d.path(), &est, &harvest, &["--by", "cultivar"]);
    let new = format!(
        "{HEADER}\n{}\n{}\n{}\n{}\n",
        est_row("N1", 1, "Gala", 120.0, 10.0, 1.0),
        est_row("N2", 1, "Fuji", 120.0, 10.0, 1.0),
        est_row("N3", 1, "Fuji", 130.0, 10.0, 1.0),
        est_row("N4", 1, "", 130.0, 10.0, 1.0),
    );
    let new = write(d.path(), "new.csv", &new);
    let toml = d.path().join("out/calibration.toml");
    let applied = d.path().join("applied");
    let o = run(&[
        "--apply",
        arg(&toml),
        "--estimates",
        arg(&new),
        "--out",
        arg(&applied),
    ]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("3 block(s) were calibrated with the pooled model")
            && err.contains("`Fuji` (2)")
            && err.contains("no cultivar (1)"),
        "{err}"
    );
}
