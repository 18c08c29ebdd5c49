//! Reading an orchard's truth: `truth_apples.csv`, `harvest.csv` and, when present,
//! `truth_distractors.csv`, in our `synth` schema or in other generators' schemas.
//!
//! Columns are found by header name (any order, any case); extra columns are ignored.
//! - Required: `block_id,x,y,z,radius_m,visible_fraction`.
//! - `mass_kg` is optional: when absent, mass = 4/3·π·r³ × the cultivar's density (config
//!   `[yields.densities]`), and the truth says it inferred it.
//! - `tree_kind`, when present, decides which apples are yield: only `block` is; others
//!   (`guard`, `pollinator`, …) are kept apart as non-yield apples.
//! - `apple_id`, `cultivar`, `n_points`, `n_red_points`, `wind_blurred` are optional.

use super::Truth;
use orchard_core::{Error, Result};
use orchard_synth::{HarvestRow, TruthApple};
use orchard_uav::yields::{sphere_volume, YieldParams};
use std::path::Path;

/// Extra facts about a true apple that some truths carry (`None` when the column is absent).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AppleExtra {
    /// Points of the apple that pass the paper's colour rule.
    pub n_red_points: Option<u32>,
    /// Whether the apple's points are smeared by wind.
    pub wind_blurred: Option<bool>,
}

/// A true apple that is not yield (on a guard tree or a pollinator).
#[derive(Debug, Clone, PartialEq)]
pub struct NonYieldApple {
    /// Its `tree_kind` (e.g. `guard`, `pollinator`).
    pub kind: String,
    /// The apple.
    pub apple: TruthApple,
}

/// A red thing that is not an apple on a tree (a row of `truth_distractors.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct Distractor {
    /// Its kind (e.g. `fallen_apple`, `plate`, `red_leaf`, `crabapple`, `tag`).
    pub kind: String,
    /// Centre easting, metres.
    pub x: f64,
    /// Centre northing, metres.
    pub y: f64,
    /// Centre height, metres.
    pub z: f64,
    /// Size (radius or half-width), metres.
    pub size_m: f64,
}

/// A CSV read by header name: records and a column lookup.
pub(super) struct Table {
    headers: csv::StringRecord,
    /// The records, in file order.
    pub rows: Vec<csv::StringRecord>,
}

impl Table {
    /// Reads `path`, checking that the `required` columns exist (an error naming the file,
    /// the missing columns and the header otherwise).
    pub fn read(path: &Path, required: &[&str]) -> Result<Table> {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| match e.into_kind() {
                csv::ErrorKind::Io(io) => Error::io(path, io),
                other => Error::bad_input(path, format!("{other:?}")),
            })?;
        let headers = rdr
            .headers()
            .map_err(|e| Error::bad_input(path, format!("cannot read the header line: {e}")))?
            .clone();
        let missing: Vec<&str> = required
            .iter()
            .copied()
            .filter(|r| !headers.iter().any(|h| h.eq_ignore_ascii_case(r)))
            .collect();
        if !missing.is_empty() {
            return Err(Error::bad_input(
                path,
                format!(
                    "missing column(s) {}; the header has: {}",
                    missing.join(", "),
                    headers.iter().collect::<Vec<_>>().join(",")
                ),
            ));
        }
        let mut rows = Vec::new();
        for (line, rec) in rdr.records().enumerate() {
            rows.push(rec.map_err(|e| Error::bad_input(path, format!("line {}: {e}", line + 2)))?);
        }
        Ok(Table { headers, rows })
    }

    /// Index of a column (case-insensitive).
    pub fn col(&self, name: &str) -> Option<usize> {
        self.headers
            .iter()
            .position(|h| h.eq_ignore_ascii_case(name))
    }

    /// Positions of the columns `names`, which [`Table::read`] has checked are all there.
    pub fn columns(&self, names: &[&str]) -> Vec<usize> {
        names.iter().map(|c| self.col(c).unwrap_or(0)).collect()
    }

    /// Reads the CSV `path`, which must have the columns `required`, and maps every data row
    /// with `f` (in file order; the first error stops the reading).
    pub fn map_rows<T>(
        path: &Path,
        required: &[&str],
        mut f: impl FnMut(&Row) -> Result<T>,
    ) -> Result<Vec<T>> {
        let t = Table::read(path, required)?;
        let ix = t.columns(required);
        let mut out = Vec::with_capacity(t.rows.len());
        for (k, rec) in t.rows.iter().enumerate() {
            out.push(f(&Row {
                path,
                table: &t,
                rec,
                ix: &ix,
                required,
                line: k + 2,
            })?);
        }
        Ok(out)
    }
}

/// One data row of a [`Table`], read by the position of its column in the required list.
pub(super) struct Row<'a> {
    path: &'a Path,
    table: &'a Table,
    rec: &'a csv::StringRecord,
    ix: &'a [usize],
    required: &'a [&'a str],
    /// Line in the file (the header is line 1).
    pub line: usize,
}

impl Row<'_> {
    /// Required column `j` as a finite number.
    pub fn num(&self, j: usize) -> Result<f64> {
        num(self.path, self.rec, self.ix[j], self.required[j], self.line)
    }

    /// Required column `j` as text (trimmed).
    pub fn text(&self, j: usize) -> String {
        self.rec.get(self.ix[j]).unwrap_or("").to_string()
    }

    /// Required column `j`, an apple's radius: a finite number > 0, metres.
    pub fn radius(&self, j: usize) -> Result<f64> {
        radius(self.path, self.rec, self.ix[j], self.line)
    }

    /// Optional column `name` as a number, `None` when the table has no such column.
    pub fn opt_num(&self, name: &str) -> Result<Option<f64>> {
        opt_num(self.path, self.table, self.rec, name, self.line)
    }
}

/// A finite number from field `i` of `rec` (an error naming file, line and column otherwise).
pub(super) fn num(
    path: &Path,
    rec: &csv::StringRecord,
    i: usize,
    name: &str,
    line: usize,
) -> Result<f64> {
    let s = rec.get(i).unwrap_or("");
    let v: f64 = s.parse().map_err(|_| {
        Error::bad_input(
            path,
            format!("line {line}: `{name}` is not a number: {s:?}"),
        )
    })?;
    if !v.is_finite() {
        return Err(Error::bad_input(
            path,
            format!("line {line}: `{name}` is not finite"),
        ));
    }
    Ok(v)
}

/// An apple's radius from field `i` of `rec` (column `radius_m`): a finite number > 0, metres
/// (an error naming file and line otherwise).
fn radius(path: &Path, rec: &csv::StringRecord, i: usize, line: usize) -> Result<f64> {
    let v = num(path, rec, i, "radius_m", line)?;
    if v <= 0.0 {
        return Err(Error::bad_input(
            path,
            format!("line {line}: radius_m must be positive"),
        ));
    }
    Ok(v)
}

/// Optional column `name` of `t`, read as a number per row.
fn opt_num(
    path: &Path,
    t: &Table,
    r: &csv::StringRecord,
    name: &str,
    line: usize,
) -> Result<Option<f64>> {
    match t.col(name) {
        Some(i) => num(path, r, i, name, line).map(Some),
        None => Ok(None),
    }
}

/// The apples of `truth_apples.csv`: yield apples, their extras, non-yield apples, and notes on
/// what was inferred.
type ApplesRead = (
    Vec<TruthApple>,
    Vec<AppleExtra>,
    Vec<NonYieldApple>,
    Vec<String>,
);

fn read_apples(path: &Path, yields: &YieldParams) -> Result<ApplesRead> {
    let req = ["block_id", "x", "y", "z", "radius_m", "visible_fraction"];
    let t = Table::read(path, &req)?;
    let ix = t.columns(&req);
    let (c_id, c_cult, c_kind) = (t.col("apple_id"), t.col("cultivar"), t.col("tree_kind"));
    let has_mass = t.col("mass_kg").is_some();
    let (mut apples, mut extras, mut others, mut notes) = (vec![], vec![], vec![], vec![]);
    for (k, r) in t.rows.iter().enumerate() {
        let line = k + 2;
        let n = |j: usize| num(path, r, ix[j], req[j], line);
        let text = |c: Option<usize>| c.and_then(|i| r.get(i)).unwrap_or("").to_string();
        let radius_m = radius(path, r, ix[4], line)?;
        let cultivar = text(c_cult);
        let kind = text(c_kind);
        let is_yield = c_kind.is_none() || kind.eq_ignore_ascii_case("block");
        let mass_kg = match opt_num(path, &t, r, "mass_kg", line)? {
            Some(m) => m,
            None if is_yield => {
                let d = yields.density(Some(&cultivar)).map_err(|e| {
                    Error::bad_input(path, format!("line {line}: no mass_kg, and {e}"))
                })?;
                sphere_volume(radius_m) * d
            }
            None => 0.0,
        };
        let apple = TruthApple {
            apple_id: match c_id {
                Some(i) => num(path, r, i, "apple_id", line)? as u32,
                None => k as u32 + 1,
            },
            block_id: text(Some(ix[0])),
            cultivar,
            x: n(1)?,
            y: n(2)?,
            z: n(3)?,
            radius_m,
            visible_fraction: n(5)?,
            n_points: opt_num(path, &t, r, "n_points", line)?.unwrap_or(0.0) as u32,
            mass_kg,
        };
        if !is_yield {
            others.push(NonYieldApple { kind, apple });
            continue;
        }
        extras.push(AppleExtra {
            n_red_points: opt_num(path, &t, r, "n_red_points", line)?.map(|v| v as u32),
            wind_blurred: opt_num(path, &t, r, "wind_blurred", line)?.map(|v| v != 0.0),
        });
        apples.push(apple);
    }
    if !has_mass {
        notes.push(format!(
            "{} has no mass_kg column: mass = 4/3 pi r^3 x cultivar density ([yields.densities])",
            path.display()
        ));
    }
    if c_kind.is_some() {
        notes.push(format!(
            "{}: {} apples on block trees are yield; {} on other trees (tree_kind) are not",
            path.display(),
            apples.len(),
            others.len()
        ));
    }
    Ok((apples, extras, others, notes))
}

fn read_harvest(path: &Path) -> Result<Vec<HarvestRow>> {
    let cols = [
        "block_id",
        "cultivar",
        "apples",
        "mass_kg",
        "apples_visible25",
        "mass_visible25_kg",
    ];
    Table::map_rows(path, &cols, |r| {
        Ok(HarvestRow {
            block_id: r.text(0),
            cultivar: r.text(1),
            apples: r.num(2)? as u64,
            mass_kg: r.num(3)?,
            apples_visible25: r.num(4)? as u64,
            mass_visible25_kg: r.num(5)?,
        })
    })
}

fn read_distractors(path: &Path) -> Result<Vec<Distractor>> {
    Table::map_rows(path, &["kind", "x", "y", "z"], |r| {
        Ok(Distractor {
            kind: r.text(0),
            x: r.num(1)?,
            y: r.num(2)?,
            z: r.num(3)?,
            size_m: r.opt_num("size_m")?.unwrap_or(0.02),
        })
    })
}

impl Truth {
    /// Reads the truth folder `dir` with the built-in cultivar densities (see the module docs).
    pub fn load(dir: &Path) -> Result<Truth> {
        Truth::load_with(dir, &YieldParams::default())
    }

    /// Reads the truth folder `dir`; apples without `mass_kg` get volume × the density `yields`
    /// gives their cultivar.
    pub fn load_with(dir: &Path, yields: &YieldParams) -> Result<Truth> {
        let (apples, extras, non_yield, notes) =
            read_apples(&dir.join("truth_apples.csv"), yields)?;
        let harvest = read_harvest(&dir.join("harvest.csv"))?;
        let dpath = dir.join("truth_distractors.csv");
        let distractors = if dpath.is_file() {
            read_distractors(&dpath)?
        } else {
            Vec::new()
        };
        Ok(Truth {
            dir: dir.to_path_buf(),
            apples,
            harvest,
            extras,
            non_yield,
            distractors,
            notes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::{evaluate, DetectedApple};
    use super::*;

    /// A truth folder in another generator's schema: no mass_kg, extra columns, tree_kind,
    /// distractors.
    fn foreign(dir: &Path) {
        std::fs::write(
            dir.join("truth_apples.csv"),
            "apple_id,block_id,cultivar,x,y,z,radius_m,visible_fraction,n_points,n_red_points,tree_id,tree_kind,depth_m,wind_blurred\n\
             0,B1,Gala,10.0,0.0,1.5,0.04,0.50,160,60,T1,block,0.0,0\n\
             1,B1,Gala,10.5,0.0,1.5,0.03,0.30,40,30,T1,block,0.0,1\n\
             2,B1,Gala,11.0,0.0,1.5,0.04,0.00,0,0,T1,block,0.3,0\n\
             3,,,20.0,0.0,1.5,0.04,0.60,150,90,G1,guard,0.0,0\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("harvest.csv"),
            "block_id,cultivar,apples,mass_kg,trees,apples_visible25,mass_visible25_kg\nB1,Gala,3,0.9,8,2,0.6\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("truth_distractors.csv"),
            "distractor_id,kind,x,y,z,size_m\n0,fallen_apple,12.0,0.0,0.04,0.04\n1,red_leaf,13.0,0.0,1.2,0.03\n",
        )
        .unwrap();
    }

    fn det(x: f64, z: f64) -> DetectedApple {
        DetectedApple {
            apple_id: format!("{x}"),
            block_id: "B1".into(),
            x,
            y: 0.0,
            z,
            radius_m: 0.04,
        }
    }

    #[test]
    fn foreign_schema_reads_and_scores() {
        let dir = tempfile::tempdir().unwrap();
        foreign(dir.path());
        let t = Truth::load(dir.path()).unwrap();
        assert_eq!(t.apples.len(), 3, "guard apple is not yield");
        assert_eq!(t.non_yield.len(), 1);
        assert_eq!(t.non_yield[0].kind, "guard");
        assert_eq!(t.distractors.len(), 2);
        let m = sphere_volume(0.04) * 1459.73;
        assert!((t.apples[0].mass_kg - m).abs() < 1e-12);
        assert_eq!(t.extras[1].wind_blurred, Some(true));
        assert_eq!(t.extras[0].n_red_points, Some(60));
        assert!(t.notes.iter().any(|n| n.contains("no mass_kg")));
        // found: apple 0; false positives: the guard apple, the fallen apple, the red leaf,
        // a duplicate of apple 0, and one in the open
        let d = vec![
            det(10.0, 1.5),
            det(20.0, 1.5),
            det(12.0, 0.05),
            det(13.0, 1.21),
            det(10.0, 1.54),
            det(30.0, 1.5),
        ];
        let e = evaluate(&t, &d, None);
        assert_eq!((e.visible25.tp, e.visible25.fp, e.visible25.fn_), (1, 5, 1));
        let fp = &e.false_positives_by_kind;
        for k in [
            "guard apple",
            "fallen_apple",
            "red_leaf",
            "duplicate",
            "unexplained",
        ] {
            assert_eq!(fp.get(k), Some(&1), "{k}: {fp:?}");
        }
        let vis = |class: &str| {
            e.recall_by_class
                .iter()
                .find(|c| c.group == "visible_fraction" && c.class == class)
                .unwrap()
                .clone()
        };
        assert_eq!((vis("0.40-0.60").apples, vis("0.40-0.60").found), (1, 1));
        assert_eq!((vis("0.25-0.40").apples, vis("0.25-0.40").found), (1, 0));
        let wind = e.recall_by_class.iter().find(|c| c.class == "yes").unwrap();
        assert_eq!((wind.apples, wind.recall), (1, Some(0.0)));
        assert!(e.warnings.is_empty());
    }

    #[test]
    fn bad_truth_is_an_error_naming_file_and_columns_and_no_match_warns() {
        let dir = tempfile::tempdir().unwrap();
        foreign(dir.path());
        let p = dir.path().join("truth_apples.csv");
        std::fs::write(&p, "apple_id,block_id,x,y,visible_fraction\n1,B1,0,0,0.5\n").unwrap();
        let msg = Truth::load(dir.path()).unwrap_err().to_string();
        assert!(msg.contains("truth_apples.csv"), "{msg}");
        assert!(msg.contains("z") && msg.contains("radius_m"), "{msg}");
        // an unknown cultivar without mass_kg names the line and the cultivar
        foreign(dir.path());
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("Gala", "Elstar");
        std::fs::write(&p, text).unwrap();
        let msg = Truth::load(dir.path()).unwrap_err().to_string();
        assert!(msg.contains("line 2") && msg.contains("Elstar"), "{msg}");
        // detections in another CRS: nothing matches, and the evaluation says so
        foreign(dir.path());
        let t = Truth::load(dir.path()).unwrap();
        let far: Vec<DetectedApple> = (0..3).map(|k| det(363_000.0 + k as f64, 1.5)).collect();
        let e = evaluate(&t, &far, None);
        assert_eq!(e.all.tp, 0);
        assert_eq!(e.warnings.len(), 1);
        assert!(e.warnings[0].contains("same CRS"), "{}", e.warnings[0]);
    }
}
