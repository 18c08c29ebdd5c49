//! Coordinate reference systems as files state them: WKT (LAS VLR 2112, .prj, GeoPackage),
//! GeoTIFF keys (LAS VLR 34735–34737), GeoJSON `crs` members. We do not reproject; we only find
//! out whether two inputs agree, by EPSG code when one can be found, else by WKT text.

use serde::Serialize;

/// A coordinate reference system as an input file states it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Default)]
pub struct Crs {
    /// EPSG code, when stated or recognisable.
    pub epsg: Option<u32>,
    /// The WKT text, when the file holds one.
    pub wkt: Option<String>,
    /// A human-readable name (from the WKT or the GeoTIFF citation).
    pub name: Option<String>,
}

impl Crs {
    /// A CRS known only by its EPSG code.
    pub fn from_epsg(code: u32) -> Self {
        Crs {
            epsg: Some(code),
            wkt: None,
            name: epsg_name(code).map(str::to_string),
        }
    }

    /// Parses what we need from WKT 1 (OGC or ESRI dialect) or WKT 2.
    pub fn from_wkt(wkt: &str) -> Option<Self> {
        let wkt = wkt.trim_matches(|c: char| c == '\0' || c.is_whitespace());
        if wkt.is_empty() {
            return None;
        }
        let name = first_quoted(wkt);
        let epsg = outer_epsg(wkt).or_else(|| name.as_deref().and_then(epsg_from_name));
        Some(Crs {
            epsg,
            wkt: Some(wkt.to_string()),
            name,
        })
    }

    /// Parses a GeoJSON / OGC CRS name such as `EPSG:25833`, `urn:ogc:def:crs:EPSG::25833`,
    /// or `urn:ogc:def:crs:OGC:1.3:CRS84` (= EPSG:4326 with lon/lat order).
    pub fn from_name(s: &str) -> Option<Self> {
        let t = s.trim();
        if t.ends_with("CRS84") {
            return Some(Crs::from_epsg(4326));
        }
        let upper = t.to_ascii_uppercase();
        if let Some(pos) = upper.rfind("EPSG") {
            let digits: String = upper[pos + 4..]
                .chars()
                .skip_while(|c| !c.is_ascii_digit())
                .take_while(|c| c.is_ascii_digit())
                .collect();
            if let Ok(code) = digits.parse() {
                return Some(Crs::from_epsg(code));
            }
        }
        None
    }

    /// A short label for messages: `EPSG:25833 (ETRS89 / UTM zone 33N)` or the WKT name.
    pub fn label(&self) -> String {
        match (self.epsg, &self.name) {
            (Some(c), Some(n)) => format!("EPSG:{c} ({n})"),
            (Some(c), None) => format!("EPSG:{c}"),
            (None, Some(n)) => n.clone(),
            (None, None) => "unnamed CRS".to_string(),
        }
    }

    /// True when the CRS is geographic (degrees), e.g. EPSG:4326.
    pub fn is_geographic(&self) -> bool {
        match self.epsg {
            Some(c) => matches!(c, 4326 | 4258 | 4269 | 4267 | 4979 | 4937),
            None => self
                .wkt
                .as_deref()
                .map(|w| {
                    w.trim_start().starts_with("GEOGCS") || w.trim_start().starts_with("GEOGCRS")
                })
                .unwrap_or(false),
        }
    }

    /// True when the CRS's linear unit is a foot (international or US survey), recognised from
    /// the WKT's last `UNIT` (the projected CRS's own) or a name such as `… (ftUS)`.
    pub fn is_in_feet(&self) -> bool {
        let footish = |n: &str| {
            let n = n.to_ascii_lowercase();
            n.contains("foot") || n.contains("feet") || n == "ft" || n.contains("ftus")
        };
        if let Some(w) = &self.wkt {
            if let Some(pos) = w.rfind("UNIT[") {
                if let Some(name) = first_quoted(&w[pos..]) {
                    return footish(&name);
                }
            }
        }
        self.name.as_deref().is_some_and(|n| {
            let l = n.to_ascii_lowercase();
            l.contains("(ft") || l.contains("ftus") || l.contains(" feet") || l.contains(" foot")
        })
    }

    /// Whether two stated CRSs are the same: `Some(true/false)` when it can be decided (both
    /// EPSG codes known, or identical WKT), `None` when it cannot.
    pub fn same_as(&self, other: &Crs) -> Option<bool> {
        match (self.epsg, other.epsg) {
            (Some(a), Some(b)) => Some(a == b),
            _ => match (&self.wkt, &other.wkt) {
                (Some(a), Some(b)) if a == b => Some(true),
                _ => None,
            },
        }
    }
}

/// Decodes a GeoTIFF GeoKeyDirectory (VLR 34735, u16 values) and returns the CRS it names.
pub fn from_geotiff_keys(keys: &[u16]) -> Option<Crs> {
    if keys.len() < 4 {
        return None;
    }
    let n = keys[3] as usize;
    let mut projected = None;
    let mut geographic = None;
    for k in 0..n {
        let base = 4 + 4 * k;
        if base + 3 >= keys.len() {
            break;
        }
        let (id, loc, _count, value) = (keys[base], keys[base + 1], keys[base + 2], keys[base + 3]);
        if loc != 0 {
            continue; // value stored elsewhere; codes we use are inline
        }
        match id {
            3072 if value != 0 && value != 32767 => projected = Some(value as u32),
            2048 if value != 0 && value != 32767 => geographic = Some(value as u32),
            _ => {}
        }
    }
    projected.or(geographic).map(Crs::from_epsg)
}

/// The EPSG code in the outermost AUTHORITY["EPSG","n"] (WKT 1) or ID["EPSG",n] (WKT 2): the last
/// one at nesting depth 1.
fn outer_epsg(wkt: &str) -> Option<u32> {
    let bytes = wkt.as_bytes();
    let mut depth = 0i32;
    let mut found = None;
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'[' | b'(' => depth += 1,
            b']' | b')' => depth -= 1,
            _ => {
                if depth == 1 {
                    let rest = &wkt[i..];
                    let upper: String = rest
                        .chars()
                        .take(12)
                        .collect::<String>()
                        .to_ascii_uppercase();
                    if upper.starts_with("AUTHORITY[") || upper.starts_with("ID[") {
                        let inner = &rest[rest.find('[').unwrap_or(0) + 1..];
                        let end = inner.find(']').unwrap_or(inner.len());
                        let parts: Vec<&str> = inner[..end]
                            .split(',')
                            .map(|s| s.trim().trim_matches('"'))
                            .collect();
                        if parts.len() >= 2 && parts[0].eq_ignore_ascii_case("EPSG") {
                            found = parts[1].parse().ok();
                        }
                    }
                }
            }
        }
        i += 1;
    }
    found
}

fn first_quoted(wkt: &str) -> Option<String> {
    let start = wkt.find('"')? + 1;
    let end = wkt[start..].find('"')? + start;
    Some(wkt[start..end].to_string())
}

fn normalise(name: &str) -> String {
    name.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .collect::<String>()
        .to_ascii_lowercase()
        .replace("etrs1989", "etrs89")
        .replace("wgs1984", "wgs84")
}

/// Recognises common ESRI/OGC names of CRSs that .prj files give without an EPSG code.
fn epsg_from_name(name: &str) -> Option<u32> {
    let n = normalise(name);
    if n == "gcswgs84" || n == "wgs84" {
        return Some(4326);
    }
    if n == "gcsetrs89" || n == "etrs89" {
        return Some(4258);
    }
    for (prefix, base) in [("etrs89utmzone", 25800u32), ("wgs84utmzone", 32600)] {
        if let Some(rest) = n.strip_prefix(prefix) {
            let zone: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            let hemi = rest[zone.len()..].chars().next();
            if let Ok(z) = zone.parse::<u32>() {
                if (1..=60).contains(&z) {
                    return match (base, hemi) {
                        (32600, Some('s')) => Some(32700 + z),
                        (_, Some('n')) | (_, None) => Some(base + z),
                        _ => None,
                    };
                }
            }
        }
    }
    None
}

fn epsg_name(code: u32) -> Option<&'static str> {
    Some(match code {
        4326 => "WGS 84",
        4258 => "ETRS89",
        25832 => "ETRS89 / UTM zone 32N",
        25833 => "ETRS89 / UTM zone 33N",
        2154 => "RGF93 v1 / Lambert-93",
        2056 => "CH1903+ / LV95",
        _ => return None,
    })
}

/// The WKT (OGC WKT 1) we write for EPSG:25833, the synthetic orchards' CRS; other codes are
/// written as an EPSG reference only.
pub fn wkt_for_epsg(code: u32) -> Option<&'static str> {
    match code {
        25833 => Some(WKT_25833),
        _ => None,
    }
}

const WKT_25833: &str = r#"PROJCS["ETRS89 / UTM zone 33N",GEOGCS["ETRS89",DATUM["European_Terrestrial_Reference_System_1989",SPHEROID["GRS 1980",6378137,298.257222101,AUTHORITY["EPSG","7019"]],TOWGS84[0,0,0,0,0,0,0],AUTHORITY["EPSG","6258"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],AUTHORITY["EPSG","4258"]],PROJECTION["Transverse_Mercator"],PARAMETER["latitude_of_origin",0],PARAMETER["central_meridian",15],PARAMETER["scale_factor",0.9996],PARAMETER["false_easting",500000],PARAMETER["false_northing",0],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AXIS["Easting",EAST],AXIS["Northing",NORTH],AUTHORITY["EPSG","25833"]]"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feet_are_recognised_from_the_projected_unit() {
        let ft = r#"PROJCS["NAD83 / Oregon GIC Lambert (ft)",GEOGCS["NAD83",DATUM["North_American_Datum_1983",SPHEROID["GRS 1980",6378137,298.257222101]],UNIT["degree",0.0174532925199433]],PROJECTION["Lambert_Conformal_Conic_2SP"],UNIT["foot",0.3048],AUTHORITY["EPSG","2992"]]"#;
        assert!(Crs::from_wkt(ft).unwrap().is_in_feet());
        let us = r#"PROJCS["x",GEOGCS["NAD83",UNIT["degree",0.01745]],UNIT["US survey foot",0.3048006096012192]]"#;
        assert!(Crs::from_wkt(us).unwrap().is_in_feet());
        assert!(!Crs::from_wkt(WKT_25833).unwrap().is_in_feet());
        assert!(!Crs::from_epsg(25833).is_in_feet());
        let named = Crs {
            name: Some("NAD83 / Oregon GIC Lambert (ft)".into()),
            ..Default::default()
        };
        assert!(named.is_in_feet());
    }

    #[test]
    fn epsg_from_wkt_uses_outer_authority() {
        let c = Crs::from_wkt(WKT_25833).unwrap();
        assert_eq!(c.epsg, Some(25833));
        assert_eq!(c.name.as_deref(), Some("ETRS89 / UTM zone 33N"));
    }

    #[test]
    fn esri_prj_names() {
        let prj = r#"PROJCS["WGS_1984_UTM_Zone_18N",GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],UNIT["Meter",1.0]]"#;
        assert_eq!(Crs::from_wkt(prj).unwrap().epsg, Some(32618));
        let geo = r#"GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137,298.257223563]],PRIMEM["Greenwich",0],UNIT["Degree",0.017453292519943295]]"#;
        let c = Crs::from_wkt(geo).unwrap();
        assert_eq!(c.epsg, Some(4326));
        assert!(c.is_geographic());
        assert_eq!(epsg_from_name("ETRS_1989_UTM_Zone_33N"), Some(25833));
    }

    #[test]
    fn names_and_keys() {
        assert_eq!(
            Crs::from_name("urn:ogc:def:crs:EPSG::2154").unwrap().epsg,
            Some(2154)
        );
        assert_eq!(Crs::from_name("EPSG:25833").unwrap().epsg, Some(25833));
        assert_eq!(
            Crs::from_name("urn:ogc:def:crs:OGC:1.3:CRS84")
                .unwrap()
                .epsg,
            Some(4326)
        );
        // GeoKeyDirectory: header (1,1,0,2), GTModelType=1, ProjectedCSType=26915
        let keys = [1u16, 1, 0, 2, 1024, 0, 1, 1, 3072, 0, 1, 26915];
        assert_eq!(from_geotiff_keys(&keys).unwrap().epsg, Some(26915));
        assert!(Crs::from_wkt("").is_none());
        let a = Crs::from_epsg(25833);
        assert_eq!(a.same_as(&Crs::from_epsg(4326)), Some(false));
        assert_eq!(a.same_as(&Crs::default()), None);
    }
}
