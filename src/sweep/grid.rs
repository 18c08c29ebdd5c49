//! The parameter grid of a sweep: config parameters by their config path, each with a list of
//! values, and the settings (one effective [`Config`] per combination) it expands to.
//!
//! # File format
//! A grid file is TOML whose leaves are lists of values, named either by a quoted dotted path or
//! by nesting (both forms may be mixed):
//!
//! ```toml
//! "detect.dbscan.eps" = [0.010, 0.012, 0.015, 0.018, 0.020]   # metres
//! [detect.dbscan]
//! min_pts = [6, 8, 10]
//! ```
//!
//! A single value instead of a list fixes that parameter for every setting. Names are resolved
//! against the config: a full path (`detect.ransac.threshold`), a short alias (`eps`, `min_pts`,
//! `minPts`), or any unambiguous last part of a path (`saturation_min`, `ransac.threshold`).
//! An unknown name is an error listing the valid ones; an ambiguous one lists its candidates.
//!
//! # Applying a value
//! Every combination is applied to the effective config by writing the value into the config's
//! TOML form and deserialising it back, so every config parameter is sweepable without code per
//! parameter, and the config's own rules (types, `deny_unknown_fields`) apply. An integer given
//! for a real-valued parameter is taken as that real number.
//!
//! # Order
//! Parameters keep the order of the file (the first two are the heatmap's axes); settings are
//! the Cartesian product with the first parameter varying slowest, numbered from 0.

use crate::config::Config;
use orchard_core::{Error, Result};
use serde::de::{Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use std::fmt;
use std::path::Path;

/// Short names the paper and the issue use, mapped to their config paths.
pub const ALIASES: [(&str, &str); 4] = [
    ("eps", "detect.dbscan.eps"),
    ("min_pts", "detect.dbscan.min_pts"),
    ("minPts", "detect.dbscan.min_pts"),
    ("minpts", "detect.dbscan.min_pts"),
];

/// Most settings a grid may expand to (a typo like a 10⁶-value list should not start a week-long
/// run).
pub const MAX_SETTINGS: usize = 100_000;

/// One swept parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct GridParam {
    /// The parameter's full config path, e.g. `detect.dbscan.eps`.
    pub name: String,
    /// The name as written in the grid file (an alias or a path).
    pub written: String,
    /// Its values, in file order.
    pub values: Vec<toml::Value>,
}

/// A parameter grid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Grid {
    /// The swept parameters, in file order.
    pub params: Vec<GridParam>,
}

/// One combination of the grid, applied to the base config.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// Position in the grid's Cartesian product (first parameter slowest), from 0.
    pub index: usize,
    /// The value of each grid parameter (same order as [`Grid::params`]).
    pub values: Vec<toml::Value>,
    /// The effective config of this setting.
    pub config: Config,
}

/// A TOML tree that keeps the order of the document's keys.
enum Node {
    Leaf(Vec<toml::Value>, bool),
    Table(Vec<(String, Node)>),
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Node;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table of parameter names and lists of values")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> std::result::Result<Node, A::Error> {
                let mut out = Vec::new();
                while let Some(k) = m.next_key::<String>()? {
                    out.push((k, m.next_value::<Node>()?));
                }
                Ok(Node::Table(out))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut s: A) -> std::result::Result<Node, A::Error> {
                let mut out = Vec::new();
                while let Some(v) = s.next_element::<toml::Value>()? {
                    out.push(v);
                }
                Ok(Node::Leaf(out, true))
            }
            fn visit_bool<E>(self, v: bool) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(vec![toml::Value::Boolean(v)], false))
            }
            fn visit_i64<E>(self, v: i64) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(vec![toml::Value::Integer(v)], false))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<Node, E> {
                let v = i64::try_from(v).map_err(|_| E::custom("integer too large"))?;
                Ok(Node::Leaf(vec![toml::Value::Integer(v)], false))
            }
            fn visit_f64<E>(self, v: f64) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(vec![toml::Value::Float(v)], false))
            }
            fn visit_str<E>(self, v: &str) -> std::result::Result<Node, E> {
                Ok(Node::Leaf(vec![toml::Value::String(v.to_string())], false))
            }
        }
        d.deserialize_any(V)
    }
}

fn flatten(prefix: &str, node: Node, out: &mut Vec<(String, Vec<toml::Value>, bool)>) {
    match node {
        Node::Leaf(v, is_list) => out.push((prefix.to_string(), v, is_list)),
        Node::Table(entries) => {
            for (k, n) in entries {
                let name = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, n, out);
            }
        }
    }
}

/// Every leaf parameter path of a config, in the order `orchard config` prints them (map
/// entries such as `yields.densities.Gala` included).
pub fn valid_names(cfg: &Config) -> Vec<String> {
    let mut out = Vec::new();
    if let Ok(v) = toml_form(cfg) {
        leaves("", &v, &mut out);
    }
    out
}

fn leaves(prefix: &str, v: &toml::Value, out: &mut Vec<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, c) in t {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&name, c, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

/// Resolves a name written in a grid file to a config path (see the module docs).
pub fn resolve_name(written: &str, cfg: &Config) -> Result<String> {
    if let Some((_, path)) = ALIASES.iter().find(|(a, _)| *a == written) {
        return Ok((*path).to_string());
    }
    let names = valid_names(cfg);
    if names.iter().any(|n| n == written) {
        return Ok(written.to_string());
    }
    let suffix = format!(".{written}");
    let matches: Vec<&String> = names.iter().filter(|n| n.ends_with(&suffix)).collect();
    match matches.len() {
        1 => return Ok(matches[0].clone()),
        0 => {}
        _ => {
            return Err(Error::param(
                written,
                format!(
                    "ambiguous grid parameter; write one of {}",
                    matches
                        .iter()
                        .map(|s| s.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ))
        }
    }
    // Not a leaf of the printed config: an optional key (printed only when set, e.g.
    // `yields.default_density`) or a new map entry (`yields.densities.MyCultivar`) is valid when
    // the config accepts it.
    if written.contains('.') && !written.split('.').any(str::is_empty) {
        let probe = toml_form(cfg)
            .ok()
            .and_then(|v| leaf_of(&v, written).cloned());
        let try_value = probe.unwrap_or(toml::Value::Float(1.0));
        if apply(cfg, written, &try_value).is_ok() {
            return Ok(written.to_string());
        }
    }
    Err(unknown_name(written, &names))
}

fn unknown_name(written: &str, names: &[String]) -> Error {
    let aliases: Vec<&str> = ALIASES.iter().map(|(a, _)| *a).collect();
    Error::param(
        written,
        format!(
            "unknown grid parameter; valid names are the config paths {} (aliases: {})",
            names.join(", "),
            aliases.join(", ")
        ),
    )
}

fn leaf_of<'a>(v: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    let mut cur = v;
    for part in path.split('.') {
        cur = cur.as_table()?.get(part)?;
    }
    Some(cur)
}

/// The config's TOML form. TOML integers are 64-bit signed, so a seed of 2⁶³ or more (a valid
/// `--seed`) has none: it is 0 here, and [`apply`] puts the real seed back.
fn toml_form(cfg: &Config) -> std::result::Result<toml::Value, toml::ser::Error> {
    if i64::try_from(cfg.run.seed).is_ok() {
        return toml::Value::try_from(cfg);
    }
    let mut c = cfg.clone();
    c.run.seed = 0;
    toml::Value::try_from(&c)
}

/// The config with the parameter at `path` set to `value` (through its TOML form, see the
/// module docs). Errors name the parameter and the value.
pub fn apply(cfg: &Config, path: &str, value: &toml::Value) -> Result<Config> {
    let seed = (path != "run.seed").then_some(cfg.run.seed);
    apply_toml(cfg, path, value).map(|mut c| {
        if let Some(s) = seed {
            c.run.seed = s;
        }
        c
    })
}

/// [`apply`] on the TOML form.
fn apply_toml(cfg: &Config, path: &str, value: &toml::Value) -> Result<Config> {
    let mut root = toml_form(cfg)
        .map_err(|e| Error::Numeric(format!("cannot represent the config as TOML: {e}")))?;
    let parts: Vec<&str> = path.split('.').collect();
    let (last, head) = parts
        .split_last()
        .ok_or_else(|| Error::param(path, "empty parameter name"))?;
    let mut cur = &mut root;
    for p in head {
        let t = cur
            .as_table_mut()
            .ok_or_else(|| Error::param(path, format!("`{p}` is not a section")))?;
        cur = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
    }
    let table = cur
        .as_table_mut()
        .ok_or_else(|| Error::param(path, "not a config section"))?;
    let v = match (table.get(*last), value) {
        (Some(toml::Value::Table(_)), _) => {
            return Err(Error::param(
                path,
                "names a config section, not a parameter; sweep its keys one by one",
            ))
        }
        (Some(toml::Value::Float(_)), toml::Value::Integer(i)) => toml::Value::Float(*i as f64),
        _ => value.clone(),
    };
    table.insert(last.to_string(), v);
    let text = toml::to_string(&root)
        .map_err(|e| Error::param(path, format!("cannot set {}: {e}", show(value))))?;
    Config::from_toml(&text).map_err(|e| {
        let msg = match e {
            Error::InvalidParam { message, .. } => message,
            other => other.to_string(),
        };
        Error::param(
            path,
            format!(
                "value {} is not accepted: {}",
                show(value),
                msg.lines().last().unwrap_or("").trim()
            ),
        )
    })
}

/// A grid value as text: strings without quotes, numbers and booleans as TOML writes them.
pub fn show(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

impl Grid {
    /// Reads a grid file (see the module docs); names are resolved against `base`.
    pub fn from_file(path: &Path, base: &Config) -> Result<Grid> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Grid::from_toml(&text, base).map_err(|e| match e {
            Error::InvalidParam { name, message } => {
                Error::bad_input(path, format!("grid parameter `{name}`: {message}"))
            }
            Error::BadInput { message, .. } => Error::bad_input(path, message),
            other => other,
        })
    }

    /// Parses grid TOML text; names are resolved against `base`.
    pub fn from_toml(text: &str, base: &Config) -> Result<Grid> {
        let node: Node = toml::from_str(text)
            .map_err(|e| Error::bad_input("grid", format!("not a valid grid: {e}")))?;
        let mut flat = Vec::new();
        flatten("", node, &mut flat);
        if flat.is_empty() {
            return Err(Error::bad_input(
                "grid",
                "the grid names no parameter (write e.g. `\"detect.dbscan.eps\" = [0.012, 0.015]`)",
            ));
        }
        let mut params: Vec<GridParam> = Vec::new();
        for (written, values, _) in flat {
            let name = resolve_name(&written, base)?;
            if values.is_empty() {
                return Err(Error::param(&name, "empty list of values"));
            }
            if let Some(prev) = params.iter().find(|p| p.name == name) {
                return Err(Error::param(
                    &name,
                    format!(
                        "given twice in the grid (as `{}` and `{written}`)",
                        prev.written
                    ),
                ));
            }
            params.push(GridParam {
                name,
                written,
                values,
            });
        }
        Ok(Grid { params })
    }

    /// Number of settings (product of the list lengths).
    pub fn len(&self) -> usize {
        self.params
            .iter()
            .fold(1usize, |a, p| a.saturating_mul(p.values.len()))
    }

    /// Whether the grid has no setting (never true for a parsed grid).
    pub fn is_empty(&self) -> bool {
        self.params.is_empty() || self.len() == 0
    }

    /// The values of setting `index` (first parameter slowest).
    pub fn values_of(&self, index: usize) -> Vec<toml::Value> {
        let mut rest = index;
        let mut out = vec![toml::Value::Boolean(false); self.params.len()];
        for (k, p) in self.params.iter().enumerate().rev() {
            let n = p.values.len();
            out[k] = p.values[rest % n].clone();
            rest /= n;
        }
        out
    }

    /// Every setting applied to `base`, each checked (the stages' `check()`), so a bad value is
    /// an error before any work starts. `ground` says whether the ground filter will run (its
    /// parameters are checked only then).
    pub fn settings(&self, base: &Config, ground: bool) -> Result<Vec<Setting>> {
        let n = self.len();
        if n > MAX_SETTINGS {
            return Err(Error::param(
                "grid",
                format!("{n} settings is more than the {MAX_SETTINGS} a sweep runs"),
            ));
        }
        // Each value is checked once on its own first (clearer errors), then every setting.
        for p in &self.params {
            for v in &p.values {
                let c = apply(base, &p.name, v)?;
                check_config(&c, ground).map_err(|e| with_value(e, &p.name, v))?;
            }
        }
        (0..n)
            .map(|index| {
                let values = self.values_of(index);
                let mut config = base.clone();
                for (p, v) in self.params.iter().zip(&values) {
                    config = apply(&config, &p.name, v)?;
                }
                check_config(&config, ground).map_err(|e| {
                    let what = self
                        .params
                        .iter()
                        .zip(&values)
                        .map(|(p, v)| format!("{} = {}", p.name, show(v)))
                        .collect::<Vec<_>>()
                        .join(", ");
                    match e {
                        Error::InvalidParam { name, message } => {
                            Error::param(name, format!("{message} (in the setting {what})"))
                        }
                        other => other,
                    }
                })?;
                Ok(Setting {
                    index,
                    values,
                    config,
                })
            })
            .collect()
    }
}

fn with_value(e: Error, name: &str, v: &toml::Value) -> Error {
    match e {
        Error::InvalidParam {
            name: inner,
            message,
        } => Error::param(
            inner,
            format!("{message} (grid value {name} = {})", show(v)),
        ),
        other => other,
    }
}

/// Checks every part of a config the sweep's pipeline uses.
pub fn check_config(cfg: &Config, ground: bool) -> Result<()> {
    cfg.detect.check()?;
    cfg.yields.check()?;
    cfg.colour.check()?;
    if ground {
        cfg.ground.check()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_and_nested_names_keep_file_order() {
        let cfg = Config::default();
        let g = Grid::from_toml(
            "\"detect.ransac.threshold\" = [0.006, 0.008]\n[detect.dbscan]\nmin_pts = [6, 8]\neps = [0.01, 0.02, 0.03]\n",
            &cfg,
        )
        .unwrap();
        let names: Vec<&str> = g.params.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "detect.ransac.threshold",
                "detect.dbscan.min_pts",
                "detect.dbscan.eps"
            ]
        );
        assert_eq!(g.len(), 12);
        // first parameter slowest
        let v = g.values_of(5);
        assert_eq!(v[0], toml::Value::Float(0.006));
        assert_eq!(v[1], toml::Value::Integer(8));
        assert_eq!(v[2], toml::Value::Float(0.03));
        let s = g.settings(&cfg, false).unwrap();
        assert_eq!(s.len(), 12);
        assert_eq!(s[5].config.detect.ransac.threshold, 0.006);
        assert_eq!(s[5].config.detect.dbscan.min_pts, 8);
        assert_eq!(s[5].config.detect.dbscan.eps, 0.03);
        assert_eq!(s[11].config.detect.ransac.threshold, 0.008);
        // everything else untouched
        let mut c = s[5].config.clone();
        c.detect.dbscan = cfg.detect.dbscan;
        c.detect.ransac.threshold = cfg.detect.ransac.threshold;
        assert_eq!(c, cfg);
    }

    #[test]
    fn aliases_and_unique_suffixes_resolve() {
        let cfg = Config::default();
        assert_eq!(resolve_name("eps", &cfg).unwrap(), "detect.dbscan.eps");
        assert_eq!(
            resolve_name("minPts", &cfg).unwrap(),
            "detect.dbscan.min_pts"
        );
        assert_eq!(
            resolve_name("saturation_min", &cfg).unwrap(),
            "colour.saturation_min"
        );
        assert_eq!(
            resolve_name("ransac.max_iterations", &cfg).unwrap(),
            "detect.ransac.max_iterations"
        );
        let e = resolve_name("max_iterations", &cfg)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("ambiguous") && e.contains("detect.kmeans.max_iterations"),
            "{e}"
        );
        // optional keys and new map entries are valid when the config takes them
        assert_eq!(
            resolve_name("yields.default_density", &cfg).unwrap(),
            "yields.default_density"
        );
        assert_eq!(
            resolve_name("yields.densities.Elstar", &cfg).unwrap(),
            "yields.densities.Elstar"
        );
    }

    #[test]
    fn unknown_names_list_the_valid_ones() {
        let cfg = Config::default();
        let e = Grid::from_toml("\"detect.dbscan.epsilon\" = [0.01]\n", &cfg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown grid parameter"), "{e}");
        assert!(e.contains("detect.dbscan.eps,"), "{e}");
        assert!(e.contains("colour.value_max"), "{e}");
        let e = Grid::from_toml("nonsense = [1]\n", &cfg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown grid parameter"), "{e}");
    }

    #[test]
    fn a_seed_beyond_toml_integers_sweeps_like_any_seed() {
        let mut cfg = Config::default();
        cfg.run.seed = u64::MAX;
        let g = Grid::from_toml("\"detect.dbscan.eps\" = [0.01, 0.02]\n", &cfg).unwrap();
        let settings = g.settings(&cfg, false).unwrap();
        assert_eq!(settings.len(), 2);
        for s in &settings {
            assert_eq!(s.config.run.seed, u64::MAX);
        }
        assert_eq!(settings[1].config.detect.dbscan.eps, 0.02);
        assert!(valid_names(&cfg).contains(&"detect.dbscan.eps".to_string()));
    }

    #[test]
    fn bad_values_fail_before_work() {
        let cfg = Config::default();
        let g = Grid::from_toml("eps = [0.01, 0.0]\n", &cfg).unwrap();
        let e = g.settings(&cfg, false).unwrap_err().to_string();
        assert!(e.contains("eps") && e.contains("must be > 0"), "{e}");
        let g = Grid::from_toml("min_pts = [0, 6]\n", &cfg).unwrap();
        let e = g.settings(&cfg, false).unwrap_err().to_string();
        assert!(e.contains("min_pts") && e.contains("at least 1"), "{e}");
        let g = Grid::from_toml("min_pts = [6.5]\n", &cfg).unwrap();
        assert!(g.settings(&cfg, false).is_err());
        let g = Grid::from_toml("min_pts = [-3]\n", &cfg).unwrap();
        assert!(g.settings(&cfg, false).is_err());
        let e = Grid::from_toml("eps = []\n", &cfg).unwrap_err().to_string();
        assert!(e.contains("empty list"), "{e}");
        assert!(Grid::from_toml("", &cfg).is_err());
        let e = Grid::from_toml("eps = [0.01]\n\"detect.dbscan.eps\" = [0.02]\n", &cfg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("twice"), "{e}");
        let e = Grid::from_toml("detect = [1]\n", &cfg)
            .unwrap_err()
            .to_string();
        assert!(e.contains("section") || e.contains("unknown"), "{e}");
        // a radius window inverted only in combination
        let g = Grid::from_toml("radius_min = [0.02, 0.07]\n", &cfg).unwrap();
        assert!(g.settings(&cfg, false).is_err());
    }

    #[test]
    fn integers_for_reals_and_scalars_as_fixed_values() {
        let cfg = Config::default();
        let g = Grid::from_toml("\"detect.max_overlap\" = [0, 1]\npasses = 3\n", &cfg).unwrap();
        assert_eq!(g.len(), 2);
        let s = g.settings(&cfg, false).unwrap();
        assert_eq!(s[1].config.detect.max_overlap, 1.0);
        assert_eq!(s[0].config.detect.passes, 3);
    }
}
