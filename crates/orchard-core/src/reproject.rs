//! Block polygons moved from their own CRS to the cloud's, with `proj4rs` (a pure-Rust port of
//! PROJ.4: transverse Mercator/UTM, Lambert conformal conic, oblique Mercator, …, with Helmert
//! datum shifts from `+towgs84`). Each CRS is described by its PROJ string
//! ([`Crs::proj_definition`]); a CRS that cannot be described is an error, never a silent pass.
//! Geographic coordinates are longitude, latitude in degrees (x east, y north), as GeoJSON,
//! shapefiles and GeoPackages store them.

use crate::blocks::BlockSet;
use crate::crs::Crs;
use crate::{Error, Result};
use geo::{Coord, LineString};
use proj4rs::proj::Proj;
use serde::Serialize;

/// What a reprojection did, for `info` and the manifest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reprojection {
    /// The polygons' CRS, as a label (`EPSG:4326 (WGS 84)`).
    pub from: String,
    /// The cloud's CRS, as a label.
    pub to: String,
    /// The PROJ definition used for `from`.
    pub from_proj: String,
    /// The PROJ definition used for `to`.
    pub to_proj: String,
    /// Vertices transformed.
    pub vertices: usize,
}

/// A transformation between two CRSs.
pub struct Transformer {
    src: Proj,
    dst: Proj,
    from_proj: String,
    to_proj: String,
}

impl Transformer {
    /// The transformation from `from` to `to`; an error names the CRS that cannot be described.
    pub fn new(from: &Crs, to: &Crs) -> std::result::Result<Self, String> {
        let make = |c: &Crs| -> std::result::Result<(Proj, String), String> {
            let def = c.proj_definition()?;
            let proj = Proj::from_proj_string(&def)
                .map_err(|e| format!("PROJ string `{def}` of {}: {e}", c.label()))?;
            Ok((proj, def))
        };
        let (src, from_proj) = make(from)?;
        let (dst, to_proj) = make(to)?;
        Ok(Transformer {
            src,
            dst,
            from_proj,
            to_proj,
        })
    }

    /// True when both ends have the same PROJ definition (nothing to do).
    pub fn is_identity(&self) -> bool {
        self.from_proj == self.to_proj
    }

    /// Transforms one point (x, y in the source CRS's units, degrees for geographic ones).
    pub fn apply(&self, x: f64, y: f64) -> std::result::Result<(f64, f64), String> {
        let to_rad = |v: f64| {
            if self.src.is_latlong() {
                v.to_radians()
            } else {
                v
            }
        };
        let mut p = (to_rad(x), to_rad(y), 0.0);
        proj4rs::transform::transform(&self.src, &self.dst, &mut p)
            .map_err(|e| format!("point ({x}, {y}): {e}"))?;
        let (mut u, mut v) = (p.0, p.1);
        if self.dst.is_latlong() {
            u = u.to_degrees();
            v = v.to_degrees();
        }
        if u.is_finite() && v.is_finite() {
            Ok((u, v))
        } else {
            Err(format!("point ({x}, {y}) has no finite image"))
        }
    }
}

/// Moves every polygon of `set` into `to` when the polygons' CRS differs from it (or cannot be
/// shown to be the same), and sets `set.crs` to `to`. Returns what was done, `None` when
/// nothing needed doing (same CRS, or either CRS unknown: then nothing can be decided and the
/// clip's own checks apply). An error names the file and the CRS that cannot be described, or
/// the block whose vertex cannot be transformed.
pub fn reproject_blocks(set: &mut BlockSet, to: Option<&Crs>) -> Result<Option<Reprojection>> {
    let (Some(from), Some(to)) = (set.crs.clone(), to) else {
        return Ok(None);
    };
    if from.same_as(to) == Some(true) {
        return Ok(None);
    }
    let tr = match Transformer::new(&from, to) {
        Ok(t) => t,
        // Undecidable (no EPSG code on one side) and not describable: leave as before.
        Err(_) if from.same_as(to).is_none() => return Ok(None),
        Err(why) => {
            return Err(Error::bad_input(
                &set.path,
                format!(
                    "its polygons are in {} but the cloud is in {}, and orchard cannot reproject: {why}; set the polygons' CRS as a PROJ string with --blocks-crs (config `blocks.crs`), or reproject them by hand (QGIS: Export > Save Features As, CRS of the cloud)",
                    from.label(),
                    to.label()
                ),
            ))
        }
    };
    if tr.is_identity() {
        set.crs = Some(to.clone());
        return Ok(None);
    }
    let mut vertices = 0usize;
    let mut failure: Option<String> = None;
    for b in &mut set.blocks {
        for p in &mut b.geometry.0 {
            let mut result = Ok(());
            p.exterior_mut(|ring| result = transform_ring(ring, &tr, &mut vertices));
            p.interiors_mut(|rings| {
                for ring in rings {
                    if result.is_ok() {
                        result = transform_ring(ring, &tr, &mut vertices);
                    }
                }
            });
            if let Err(e) = result {
                failure.get_or_insert_with(|| format!("block `{}`: {e}", b.id));
            }
        }
    }
    if let Some(why) = failure {
        return Err(Error::bad_input(
            &set.path,
            format!(
                "cannot reproject the polygons from {} to {}: {why}",
                from.label(),
                to.label()
            ),
        ));
    }
    set.crs = Some(to.clone());
    Ok(Some(Reprojection {
        from: from.label(),
        to: to.label(),
        from_proj: tr.from_proj,
        to_proj: tr.to_proj,
        vertices,
    }))
}

/// Transforms the vertices of one ring in place, counting them.
fn transform_ring(
    ring: &mut LineString<f64>,
    tr: &Transformer,
    vertices: &mut usize,
) -> std::result::Result<(), String> {
    for c in ring.0.iter_mut() {
        let (x, y) = tr.apply(c.x, c.y)?;
        *c = Coord { x, y };
        *vertices += 1;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference coordinates of (longitude, latitude) in WGS 84, computed once with pyproj 3.7.2
    /// (PROJ 9.5.1), `Transformer.from_crs(4326, code, always_xy=True)`, Helmert datum shifts
    /// (no grids): code, lon, lat, easting, northing (metres, or feet for 2227/2992).
    const PYPROJ: &[(u32, f64, f64, f64, f64)] = &[
        (25832, 9.0, 50.0, 500000.0000, 5538630.7027),
        (2056, 7.4386, 46.9511, 2599997.5325, 1200001.9164),
        (27700, -1.5, 52.5, 434039.4573, 289239.2811),
        (3067, 25.0, 61.0, 391839.9655, 6764438.6590),
        (2154, 2.35, 48.85, 652301.5648, 6861302.7259),
        (31370, 4.35, 50.85, 148679.4474, 171066.8103),
        (32633, 15.0, 50.0, 500000.0000, 5538630.7029),
        (2227, -122.0, 37.5, 6126548.2445, 2008012.8128),
        (2992, -122.5, 45.5, 799538.4886, 1373185.1189),
    ];

    #[test]
    fn wgs84_to_national_grids_matches_pyproj() {
        let wgs = Crs::from_epsg(4326);
        for &(code, lon, lat, e, n) in PYPROJ {
            let tr = Transformer::new(&wgs, &Crs::from_epsg(code)).unwrap();
            let (x, y) = tr.apply(lon, lat).unwrap();
            // within 1 cm (27700: PROJ picks another OSGB36 Helmert; 3 mm apart)
            assert!(
                (x - e).abs() < 0.01 && (y - n).abs() < 0.01,
                "EPSG:{code}: ({x:.4}, {y:.4}) vs pyproj ({e}, {n})"
            );
            let back = Transformer::new(&Crs::from_epsg(code), &wgs).unwrap();
            let (lo, la) = back.apply(x, y).unwrap();
            // back within 1e-7° (about 1 cm): the Helmert shifts do not invert exactly
            assert!(
                (lo - lon).abs() < 1e-7 && (la - lat).abs() < 1e-7,
                "EPSG:{code}: back to ({lo}, {la})"
            );
        }
    }

    #[test]
    fn etrs89_geographic_to_utm_matches_pyproj() {
        // pyproj: Transformer.from_crs(4258, 25833, always_xy=True).transform(13.4, 52.5)
        let tr = Transformer::new(&Crs::from_epsg(4258), &Crs::from_epsg(25833)).unwrap();
        let (x, y) = tr.apply(13.4, 52.5).unwrap();
        assert!((x - 391390.7313).abs() < 0.01 && (y - 5817855.2407).abs() < 0.01);
    }

    /// The WKT of `../shared/data/real/las/autzen_trim.las` (no EPSG code; Oregon Lambert in
    /// international feet).
    const AUTZEN_WKT: &str = r#"PROJCS["NAD_1983_HARN_Lambert_Conformal_Conic",GEOGCS["GCS_North_American_1983_HARN",DATUM["NAD83_High_Accuracy_Regional_Network",SPHEROID["GRS_1980",6378137,298.257222101,AUTHORITY["EPSG","7019"]],AUTHORITY["EPSG","6152"]],PRIMEM["Greenwich",0],UNIT["degree",0.0174532925199433]],PROJECTION["Lambert_Conformal_Conic_2SP"],PARAMETER["standard_parallel_1",43],PARAMETER["standard_parallel_2",45.5],PARAMETER["latitude_of_origin",41.75],PARAMETER["central_meridian",-120.5],PARAMETER["false_easting",1312335.958005249],PARAMETER["false_northing",0],UNIT["foot",0.3048,AUTHORITY["EPSG","9002"]]]"#;

    #[test]
    fn wkt_without_epsg_code_is_described_and_reprojected() {
        let autzen = Crs::from_wkt(AUTZEN_WKT).unwrap();
        assert_eq!(autzen.linear_unit(), Some(crate::crs::LinearUnit::Foot));
        // pyproj 3.7.2: Transformer.from_crs(CRS(4152), CRS(wkt), always_xy=True)
        //   .transform(-123.067, 44.06) = (637793.3162, 852561.6751) ft; NAD83(HARN) is taken
        // as WGS 84 here (no datum grid; PROJ's HARN pipeline from 4326 is 1.1 m away)
        let tr = Transformer::new(&Crs::from_epsg(4326), &autzen).unwrap();
        let (x, y) = tr.apply(-123.067, 44.06).unwrap();
        assert!(
            (x - 637793.3162).abs() < 0.03 && (y - 852561.6751).abs() < 0.03,
            "({x}, {y})"
        );
    }

    #[test]
    fn proj_strings_are_accepted_as_crs() {
        let utm = Crs::from_user("+proj=utm +zone=32 +ellps=GRS80 +units=m +no_defs").unwrap();
        let tr = Transformer::new(&Crs::from_epsg(4326), &utm).unwrap();
        let (x, y) = tr.apply(9.0, 50.0).unwrap();
        assert!((x - 500000.0).abs() < 0.01 && (y - 5538630.7027).abs() < 0.01);
    }

    #[test]
    fn undescribable_crs_is_an_error_naming_the_file() {
        let mut set = BlockSet {
            path: "blocks.shp".into(),
            blocks: vec![],
            crs: Some(Crs::from_epsg(4326)),
        };
        let unknown = Crs {
            epsg: Some(999_999),
            ..Default::default()
        };
        let err = reproject_blocks(&mut set, Some(&unknown)).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("blocks.shp") && msg.contains("cannot reproject"),
            "{msg}"
        );
        assert!(msg.contains("--blocks-crs"), "{msg}");
    }

    #[test]
    fn blocks_in_wgs84_are_moved_to_utm() {
        use geo::{polygon, Area, MultiPolygon};
        let square = polygon![(x: 9.0, y: 50.0), (x: 9.001, y: 50.0), (x: 9.001, y: 50.001), (x: 9.0, y: 50.001)];
        let mut set = BlockSet {
            path: "b.geojson".into(),
            blocks: vec![crate::blocks::Block::new("A", MultiPolygon(vec![square]))],
            crs: Some(Crs::from_epsg(4326)),
        };
        let done = reproject_blocks(&mut set, Some(&Crs::from_epsg(25832)))
            .unwrap()
            .unwrap();
        assert_eq!(done.vertices, 5);
        assert_eq!(set.crs.as_ref().and_then(|c| c.epsg), Some(25832));
        let a = set.blocks[0].geometry.unsigned_area();
        // 0.001° × 0.001° at 50° N: 71.7 m × 111.2 m ≈ 7 970 m² (UTM scale 0.9996 at the meridian)
        assert!((a - 7968.0).abs() < 30.0, "area {a}");
        // nothing to do when the CRS is the same
        assert!(reproject_blocks(&mut set, Some(&Crs::from_epsg(25832)))
            .unwrap()
            .is_none());
    }
}
