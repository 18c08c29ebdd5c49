//! CSV outputs (`poses.csv`, `map.csv`, `trees.csv`, `objects.csv`, `rows.csv`, and the simulator's files) and
//! readers for the ones another command takes back in. All are written atomically.

use super::rows::RowLine;
use super::scan::Scan;
use super::sim::TruthTree;
use super::trees::{RejectedObject, Side, Tree};
use super::Pose2;
use orchard_core::{Error, Result};
use orchard_io::atomic::OutputDir;
use std::path::Path;

/// `poses.csv`: frame,t_s,x,y,yaw (metres, radians, first scan's frame).
pub fn write_poses(dir: &OutputDir, name: &str, scans: &[Scan], poses: &[Pose2]) -> Result<()> {
    dir.write_with(name, |w| {
        writeln!(w, "frame,t_s,x,y,yaw")?;
        for (s, p) in scans.iter().zip(poses) {
            writeln!(
                w,
                "{},{:.4},{:.5},{:.5},{:.6}",
                s.frame, s.t_s, p.x, p.y, p.yaw
            )?;
        }
        Ok(())
    })
}

/// `map.csv`: x,y,hits (metres; hits = returns merged into the map cell).
pub fn write_map(dir: &OutputDir, map: &[[f64; 2]], hits: &[u32]) -> Result<()> {
    dir.write_with("map.csv", |w| {
        writeln!(w, "x,y,hits")?;
        for (p, h) in map.iter().zip(hits) {
            writeln!(w, "{:.4},{:.4},{}", p[0], p[1], h)?;
        }
        Ok(())
    })
}

/// `trees.csv`: tree_id,side,x,y,radius_m,points,row (side: relative to the travel of the
/// first alley that saw the tree; row: numbered across the field from 1, the first alley's left
/// row).
pub fn write_trees(dir: &OutputDir, trees: &[Tree]) -> Result<()> {
    dir.write_with("trees.csv", |w| {
        writeln!(w, "tree_id,side,x,y,radius_m,points,row")?;
        for t in trees {
            writeln!(
                w,
                "{},{},{:.4},{:.4},{:.4},{},{}",
                t.id,
                t.side.as_str(),
                t.x,
                t.y,
                t.radius_m,
                t.points,
                t.row
            )?;
        }
        Ok(())
    })
}

/// `objects.csv`: object_id,side,x,y,extent_m,radius_m,points,looks_like,reason (the clusters
/// the tree finder rejected; x, y the mean of their points; radius 0 when no circle fits).
pub fn write_objects(dir: &OutputDir, objects: &[RejectedObject]) -> Result<()> {
    dir.write_with("objects.csv", |w| {
        writeln!(
            w,
            "object_id,side,x,y,extent_m,radius_m,points,looks_like,reason"
        )?;
        for o in objects {
            writeln!(
                w,
                "{},{},{:.4},{:.4},{:.3},{:.4},{},{},{}",
                o.id,
                o.side.as_str(),
                o.x,
                o.y,
                o.extent_m,
                o.radius_m,
                o.points,
                o.looks_like,
                o.reason.as_str()
            )?;
        }
        Ok(())
    })
}

/// `rows.csv`: line,heading_rad,offset_m,x0,y0,x1,y1,trees,rms_m,alley,row: per alley (numbered
/// from 1 in the order driven) its left and right row lines (`row`: their row number across
/// the field) and its navigation line (`line` = centre, `row` 0).
pub fn write_rows(dir: &OutputDir, rows: &[RowLine]) -> Result<()> {
    dir.write_with("rows.csv", |w| {
        writeln!(
            w,
            "line,heading_rad,offset_m,x0,y0,x1,y1,trees,rms_m,alley,row"
        )?;
        for r in rows {
            writeln!(
                w,
                "{},{:.6},{:.4},{:.4},{:.4},{:.4},{:.4},{},{:.4},{},{}",
                r.name,
                r.heading_rad,
                r.offset_m,
                r.start[0],
                r.start[1],
                r.end[0],
                r.end[1],
                r.trees,
                r.rms_m,
                r.alley,
                r.row
            )?;
        }
        Ok(())
    })
}

/// The simulator's scans as a long CSV: frame,t_s,beam,angle_rad,range_m (0 = no return).
pub fn write_scans_long(dir: &OutputDir, name: &str, scans: &[Scan]) -> Result<()> {
    dir.write_with(name, |w| {
        writeln!(w, "frame,t_s,beam,angle_rad,range_m")?;
        for s in scans {
            for (k, (a, r)) in s.angles_rad.iter().zip(&s.ranges_m).enumerate() {
                writeln!(w, "{},{:.3},{},{:.6},{:.4}", s.frame, s.t_s, k, a, r)?;
            }
        }
        Ok(())
    })
}

/// Truth trees: tree_id,side,x,y,radius_m,row (row numbered across the field from 1, the first
/// alley's left row).
pub fn write_truth_trees(dir: &OutputDir, name: &str, trees: &[TruthTree]) -> Result<()> {
    dir.write_with(name, |w| {
        writeln!(w, "tree_id,side,x,y,radius_m,row")?;
        for (i, t) in trees.iter().enumerate() {
            writeln!(
                w,
                "{},{},{:.4},{:.4},{:.4},{}",
                i + 1,
                t.side.as_str(),
                t.x,
                t.y,
                t.radius_m,
                t.row
            )?;
        }
        Ok(())
    })
}

fn reader(path: &Path) -> Result<csv::Reader<std::fs::File>> {
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    Ok(csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(f))
}

fn columns(
    path: &Path,
    rdr: &mut csv::Reader<std::fs::File>,
    names: &[&str],
) -> Result<Vec<usize>> {
    let h = rdr
        .headers()
        .map_err(|e| Error::bad_input(path, format!("cannot read the header: {e}")))?
        .clone();
    names
        .iter()
        .map(|n| {
            h.iter()
                .position(|c| c.eq_ignore_ascii_case(n))
                .ok_or_else(|| Error::bad_input(path, format!("no `{n}` column")))
        })
        .collect()
}

fn num(path: &Path, line: usize, rec: &csv::StringRecord, c: usize) -> Result<f64> {
    let s = rec.get(c).unwrap_or("");
    s.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| Error::bad_input(path, format!("line {line}: `{s}` is not a finite number")))
}

/// Reads `map.csv` (x,y columns; others ignored).
pub fn read_map(path: &Path) -> Result<Vec<[f64; 2]>> {
    let mut rdr = reader(path)?;
    let c = columns(path, &mut rdr, &["x", "y"])?;
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {}: {e}", i + 2)))?;
        out.push([num(path, i + 2, &rec, c[0])?, num(path, i + 2, &rec, c[1])?]);
    }
    if out.is_empty() {
        return Err(Error::bad_input(path, "the map holds no point"));
    }
    Ok(out)
}

/// Reads `poses.csv` (x,y,yaw columns).
pub fn read_poses(path: &Path) -> Result<Vec<Pose2>> {
    let mut rdr = reader(path)?;
    let c = columns(path, &mut rdr, &["x", "y", "yaw"])?;
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {}: {e}", i + 2)))?;
        out.push(Pose2::new(
            num(path, i + 2, &rec, c[0])?,
            num(path, i + 2, &rec, c[1])?,
            num(path, i + 2, &rec, c[2])?,
        ));
    }
    if out.is_empty() {
        return Err(Error::bad_input(path, "no pose"));
    }
    Ok(out)
}

/// Reads a `trees.csv` (for tests and re-plotting; `row` is 0 when the file has no such column).
pub fn read_trees(path: &Path) -> Result<Vec<Tree>> {
    let mut rdr = reader(path)?;
    let c = columns(
        path,
        &mut rdr,
        &["tree_id", "side", "x", "y", "radius_m", "points"],
    )?;
    let row_col = rdr
        .headers()
        .ok()
        .and_then(|h| h.iter().position(|c| c.eq_ignore_ascii_case("row")));
    let mut out = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let l = i + 2;
        let rec = rec.map_err(|e| Error::bad_input(path, format!("line {l}: {e}")))?;
        let side = match rec.get(c[1]).unwrap_or("") {
            "left" => Side::Left,
            "right" => Side::Right,
            s => return Err(Error::bad_input(path, format!("line {l}: side `{s}`"))),
        };
        out.push(Tree {
            id: num(path, l, &rec, c[0])? as usize,
            side,
            x: num(path, l, &rec, c[2])?,
            y: num(path, l, &rec, c[3])?,
            radius_m: num(path, l, &rec, c[4])?,
            points: num(path, l, &rec, c[5])? as usize,
            row: match row_col {
                Some(k) => num(path, l, &rec, k)? as usize,
                None => 0,
            },
        });
    }
    Ok(out)
}
