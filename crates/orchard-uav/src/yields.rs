//! From detected apples to block yield: volume 4/3·π·r³ per apple × cultivar density (kg/m³).
//!
//! Densities are looked up by cultivar name, case-insensitively ("gala", "Gala" and "GALA" are
//! one cultivar). The built-in table holds the two cultivars of Hobart et al. 2025 (Gala
//! 1459.73 kg/m³, Jonaprince 1465.39 kg/m³); a config's `[yields.densities]` adds to it (or
//! overrides an entry of the same name) rather than replacing it. A block whose cultivar is not in
//! the table is an error that lists the known cultivars, unless `default_density` is set.
//!
//! The size distribution counts apples per 5 mm diameter class, from 35 mm to 120 mm, with one
//! class below and one above. The classes are fixed (not configurable) so that the column names of
//! `blocks.csv` are the same for every run and can be joined across flights and years.

use orchard_core::{Error, Result};
use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;

/// Lower edge of the first regular size class, millimetres of diameter.
pub const SIZE_CLASS_MIN_MM: u32 = 35;
/// Upper edge of the last regular size class, millimetres of diameter.
pub const SIZE_CLASS_MAX_MM: u32 = 120;
/// Width of a size class, millimetres of diameter.
pub const SIZE_CLASS_WIDTH_MM: u32 = 5;

/// The built-in cultivar densities, kg/m³ (Hobart et al. 2025).
pub fn builtin_densities() -> BTreeMap<String, f64> {
    BTreeMap::from([
        ("Gala".to_string(), 1459.73),
        ("Jonaprince".to_string(), 1465.39),
    ])
}

/// Parameters of the yield stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct YieldParams {
    /// Apple density per cultivar, kg/m³. Entries from a config are added to the built-in table
    /// (same name, any case: replaced).
    #[serde(deserialize_with = "merge_with_builtin")]
    pub densities: BTreeMap<String, f64>,
    /// Density for blocks whose cultivar is missing or unknown, kg/m³. `None`: such a block is an
    /// error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub default_density: Option<f64>,
}

impl Default for YieldParams {
    fn default() -> Self {
        YieldParams {
            densities: builtin_densities(),
            default_density: None,
        }
    }
}

fn merge_with_builtin<'de, D: Deserializer<'de>>(d: D) -> Result<BTreeMap<String, f64>, D::Error> {
    let user = BTreeMap::<String, f64>::deserialize(d)?;
    let mut out = builtin_densities();
    for (name, v) in user {
        out.retain(|k, _| !k.eq_ignore_ascii_case(&name));
        out.insert(name, v);
    }
    Ok(out)
}

impl YieldParams {
    /// Checks every density is a positive finite number and names are not duplicated by case.
    pub fn check(&self) -> Result<()> {
        let mut seen: BTreeMap<String, &str> = BTreeMap::new();
        for (name, &v) in &self.densities {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::param(
                    format!("yields.densities.{name}"),
                    format!("must be a positive density in kg/m^3, got {v}"),
                ));
            }
            if let Some(other) = seen.insert(name.to_lowercase(), name) {
                return Err(Error::param(
                    format!("yields.densities.{name}"),
                    format!("duplicates `{other}` (cultivar names are case-insensitive)"),
                ));
            }
        }
        if let Some(v) = self.default_density {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::param(
                    "yields.default_density",
                    format!("must be a positive density in kg/m^3, got {v}"),
                ));
            }
        }
        Ok(())
    }

    /// The density of a cultivar, kg/m³ (case-insensitive). Missing or unknown cultivars get
    /// `default_density`, or an error naming the known cultivars.
    pub fn density(&self, cultivar: Option<&str>) -> Result<f64> {
        let name = cultivar.map(str::trim).filter(|s| !s.is_empty());
        if let Some(name) = name {
            if let Some((_, &v)) = self
                .densities
                .iter()
                .find(|(k, _)| k.eq_ignore_ascii_case(name))
            {
                return Ok(v);
            }
        }
        if let Some(v) = self.default_density {
            return Ok(v);
        }
        let known: Vec<&str> = self.densities.keys().map(String::as_str).collect();
        let what = match name {
            Some(n) => format!("unknown cultivar `{n}`"),
            None => "block has no cultivar".to_string(),
        };
        Err(Error::param(
            "yields.densities",
            format!(
                "{what}; known cultivars: {}. Add it under [yields.densities] (kg/m^3) or set \
                 yields.default_density",
                known.join(", ")
            ),
        ))
    }
}

/// Volume of a sphere of radius `radius_m` metres, m³.
pub fn sphere_volume(radius_m: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3)
}

/// Number of size classes (one below, the regular 5 mm classes, one above).
pub fn n_size_classes() -> usize {
    ((SIZE_CLASS_MAX_MM - SIZE_CLASS_MIN_MM) / SIZE_CLASS_WIDTH_MM) as usize + 2
}

/// Column names of the size classes, in order: `dia_lt35mm`, `dia_35_40mm`, …, `dia_115_120mm`,
/// `dia_ge120mm`. A class holds diameters in [low, high) millimetres.
pub fn size_class_names() -> Vec<String> {
    let mut out = vec![format!("dia_lt{SIZE_CLASS_MIN_MM}mm")];
    let mut lo = SIZE_CLASS_MIN_MM;
    while lo < SIZE_CLASS_MAX_MM {
        out.push(format!("dia_{lo}_{}mm", lo + SIZE_CLASS_WIDTH_MM));
        lo += SIZE_CLASS_WIDTH_MM;
    }
    out.push(format!("dia_ge{SIZE_CLASS_MAX_MM}mm"));
    out
}

/// Index of the size class of a diameter in millimetres.
pub fn size_class(diameter_mm: f64) -> usize {
    let lo = SIZE_CLASS_MIN_MM as f64;
    let hi = SIZE_CLASS_MAX_MM as f64;
    if diameter_mm.is_nan() || diameter_mm < lo {
        0
    } else if diameter_mm >= hi {
        n_size_classes() - 1
    } else {
        1 + ((diameter_mm - lo) / SIZE_CLASS_WIDTH_MM as f64) as usize
    }
}

/// Yield of one block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockYield {
    /// Number of apples.
    pub apples: usize,
    /// Mean apple diameter, millimetres (0 when there are no apples).
    pub mean_diameter_mm: f64,
    /// Total apple volume, m³.
    pub volume_m3: f64,
    /// Density used, kg/m³.
    pub density_kg_m3: f64,
    /// Total apple mass, kg.
    pub mass_kg: f64,
    /// Apple counts per diameter class (see [`size_class_names`]).
    pub size_classes: Vec<u64>,
}

/// Sums the apples of a block (radii in metres) at the given density (kg/m³).
pub fn block_yield(radii_m: impl IntoIterator<Item = f64>, density_kg_m3: f64) -> BlockYield {
    let mut size_classes = vec![0u64; n_size_classes()];
    let (mut n, mut dsum, mut vol) = (0usize, 0.0, 0.0);
    for r in radii_m {
        if !(r.is_finite() && r > 0.0) {
            continue;
        }
        n += 1;
        let d_mm = 2000.0 * r;
        dsum += d_mm;
        vol += sphere_volume(r);
        size_classes[size_class(d_mm)] += 1;
    }
    BlockYield {
        apples: n,
        mean_diameter_mm: if n > 0 { dsum / n as f64 } else { 0.0 },
        volume_m3: vol,
        density_kg_m3,
        mass_kg: vol * density_kg_m3,
        size_classes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn densities_case_insensitive_and_unknown_lists_known() {
        let p = YieldParams::default();
        assert_eq!(p.density(Some("gala")).unwrap(), 1459.73);
        assert_eq!(p.density(Some(" JONAPRINCE ")).unwrap(), 1465.39);
        let e = p.density(Some("Fuji")).unwrap_err().to_string();
        assert!(
            e.contains("Fuji") && e.contains("Gala") && e.contains("Jonaprince"),
            "{e}"
        );
        assert!(p.density(None).is_err());
        let p = YieldParams {
            default_density: Some(1400.0),
            ..p
        };
        assert_eq!(p.density(Some("Fuji")).unwrap(), 1400.0);
        assert_eq!(p.density(None).unwrap(), 1400.0);
    }

    #[test]
    fn config_entries_add_to_builtin_table() {
        let p: YieldParams = toml::from_str("[densities]\nFuji = 1400.5\ngala = 1500.0\n").unwrap();
        assert_eq!(p.density(Some("fuji")).unwrap(), 1400.5);
        assert_eq!(p.density(Some("Gala")).unwrap(), 1500.0);
        assert_eq!(p.density(Some("Jonaprince")).unwrap(), 1465.39);
        assert_eq!(p.densities.len(), 3);
        assert!(p.check().is_ok());
        let bad: YieldParams = toml::from_str("[densities]\nFuji = -3.0\n").unwrap();
        assert!(bad.check().is_err());
        let dup = YieldParams {
            densities: BTreeMap::from([("a".into(), 1.0), ("A".into(), 2.0)]),
            default_density: None,
        };
        assert!(dup.check().is_err());
        assert!(toml::from_str::<YieldParams>("densitys = 3").is_err());
    }

    #[test]
    fn volume_mass_and_classes() {
        // A 4.25 cm apple: V = 4/3 π 0.0425³ = 3.21555e-4 m³.
        assert!((sphere_volume(0.0425) - 3.215_551e-4).abs() < 1e-10);
        let y = block_yield([0.043, 0.043, 0.021, f64::NAN], 1459.73);
        assert_eq!(y.apples, 3);
        assert!((y.mean_diameter_mm - (86.0 + 86.0 + 42.0) / 3.0).abs() < 1e-9);
        let want_v = 2.0 * sphere_volume(0.043) + sphere_volume(0.021);
        assert!((y.volume_m3 - want_v).abs() < 1e-15);
        assert!((y.mass_kg - want_v * 1459.73).abs() < 1e-12);
        let names = size_class_names();
        assert_eq!(names.len(), n_size_classes());
        assert_eq!(names[0], "dia_lt35mm");
        assert_eq!(names[1], "dia_35_40mm");
        assert_eq!(names.last().unwrap(), "dia_ge120mm");
        let i85 = names.iter().position(|n| n == "dia_85_90mm").unwrap();
        let i40 = names.iter().position(|n| n == "dia_40_45mm").unwrap();
        assert_eq!(y.size_classes[i85], 2);
        assert_eq!(y.size_classes[i40], 1);
        assert_eq!(y.size_classes.iter().sum::<u64>(), 3);
        assert_eq!(size_class(10.0), 0);
        assert_eq!(size_class(120.0), n_size_classes() - 1);
        let empty = block_yield([], 1000.0);
        assert_eq!(
            (empty.apples, empty.mean_diameter_mm, empty.mass_kg),
            (0, 0.0, 0.0)
        );
    }
}
