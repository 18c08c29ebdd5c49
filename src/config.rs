//! Every parameter of both pipelines in one structure: defaults (the papers' values) < config file
//! (TOML, any subset of sections and keys) < command-line flags. Each stage owns its section's
//! struct; this module only composes them. Unknown keys are an error, so typos do not pass silently.

use orchard_core::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The effective configuration of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Run-wide settings (seed).
    pub run: RunParams,
    /// Which polygon attribute columns hold block id, row and cultivar.
    pub blocks: orchard_core::blocks::BlockColumns,
    /// Red (apple-colour) filter thresholds.
    pub colour: orchard_uav::colour::RedFilter,
    /// Apple detection: DBSCAN, split, RANSAC sphere fit, radius window, overlap rule, passes.
    pub detect: orchard_uav::detect::DetectParams,
    /// Cultivar densities and mass.
    pub yields: orchard_uav::yields::YieldParams,
    /// Cloth simulation ground filter.
    pub ground: orchard_uav::ground::CsfParams,
    /// The local-ground height test of `process` (the default ground handling).
    pub local_ground: orchard_uav::ground::local::LocalGroundParams,
    /// The 2D LiDAR tree finder.
    pub lidar2d: orchard_lidar2d::Lidar2dParams,
    /// The unseen-crop model (whole-harvest estimate per block).
    pub unseen: orchard_uav::unseen::UnseenParams,
    /// Resources of `process` (the memory budget of the read). Not serialized: it never
    /// changes a result, so manifests, parts and `orchard config` leave it out.
    #[serde(skip_serializing)]
    pub process: crate::process::spill::ProcessParams,
}

/// Run-wide settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunParams {
    /// Seed of every random stage (RANSAC, k-means, LAPO); results depend on it, not on threads.
    pub seed: u64,
}

impl Default for RunParams {
    fn default() -> Self {
        RunParams { seed: 42 }
    }
}

impl Config {
    /// Reads a TOML config file on top of the defaults.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml(&text).map_err(|e| match e {
            Error::InvalidParam { message, .. } => Error::bad_input(path, message),
            other => other,
        })
    }

    /// Parses TOML text on top of the defaults.
    pub fn from_toml(text: &str) -> Result<Self> {
        let cfg: Config =
            toml::from_str(text).map_err(|e| Error::param("config", e.to_string()))?;
        Ok(cfg)
    }

    /// Defaults, or the file's values on top of them when a path is given.
    pub fn load(path: Option<&Path>) -> Result<Self> {
        match path {
            Some(p) => Self::from_file(p),
            None => Ok(Self::default()),
        }
    }

    /// Checks every section's parameters (each stage's own `check`), so that `orchard config`
    /// can vouch for a file before a long run reads it; errors name the config key.
    pub fn check(&self) -> Result<()> {
        self.colour.check()?;
        self.detect.check()?;
        self.yields.check()?;
        self.ground.check()?;
        self.local_ground.check()?;
        self.unseen.check()?;
        self.lidar2d.check()
    }

    /// The configuration as TOML, as `orchard config` prints it; a value TOML cannot hold (an
    /// integer of 2⁶³ or more, such as a large seed) becomes a comment line instead.
    pub fn to_toml(&self) -> String {
        self.try_to_toml()
            .unwrap_or_else(|e| format!("# cannot print config: {e}\n"))
    }

    /// The configuration as TOML, or an error when a value has no TOML form (TOML integers
    /// are 64-bit signed, so a seed of 2⁶³ or more cannot be written).
    pub fn try_to_toml(&self) -> Result<String> {
        if self.run.seed > i64::MAX as u64 {
            return Err(Error::param(
                "run.seed",
                format!(
                    "{} cannot be written as TOML (its integers stop below 2^63 = {}); use a smaller seed",
                    self.run.seed,
                    1u64 << 63
                ),
            ));
        }
        toml::to_string_pretty(self)
            .map_err(|e| Error::param("config", format!("cannot be written as TOML: {e}")))
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_defaults_pass_every_check_and_a_bad_value_is_named() {
        Config::default().check().unwrap();
        let cfg = Config::from_toml("[detect.small_fruit]\nshare = nan\n").unwrap();
        let e = cfg.check().unwrap_err().to_string();
        assert!(e.contains("detect.small_fruit.share"), "{e}");
        let cfg = Config::from_toml("[unseen]\nviews = 0\n").unwrap();
        assert!(cfg.check().is_err());
    }

    #[test]
    fn a_seed_beyond_toml_integers_is_an_error_not_a_silent_comment() {
        let mut cfg = Config::default();
        cfg.run.seed = u64::MAX;
        let e = cfg.try_to_toml().unwrap_err().to_string();
        assert!(e.contains("cannot be written as TOML"), "{e}");
        assert!(
            e.contains("run.seed") && e.contains(&u64::MAX.to_string()),
            "{e}"
        );
        cfg.run.seed = 7;
        assert!(cfg.try_to_toml().unwrap().contains("seed = 7"));
    }
    use super::*;

    #[test]
    fn committed_default_toml_equals_built_in_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/default.toml");
        let cfg = Config::from_file(&path).unwrap();
        assert_eq!(cfg, Config::default());
        // Every key of the built-in defaults is written out in the file, so it documents them all.
        let text = std::fs::read_to_string(&path).unwrap();
        let file: toml::Table = text.parse().unwrap();
        let built_in: toml::Table = Config::default().to_toml().parse().unwrap();
        fn keys(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
            for (k, v) in t {
                match v.as_table() {
                    Some(sub) => keys(sub, &format!("{prefix}{k}."), out),
                    None => out.push(format!("{prefix}{k}")),
                }
            }
        }
        let (mut want, mut have) = (Vec::new(), Vec::new());
        keys(&built_in, "", &mut want);
        keys(&file, "", &mut have);
        let missing: Vec<_> = want.iter().filter(|k| !have.contains(k)).collect();
        assert!(missing.is_empty(), "configs/default.toml lacks {missing:?}");
    }

    #[test]
    fn partial_file_keeps_other_defaults_and_unknown_keys_fail() {
        let cfg = Config::from_toml("[colour]\nvalue_max = 0.8\n").unwrap();
        assert_eq!(cfg.colour.value_max, 0.8);
        assert_eq!(cfg.colour.hue_low_max, 0.04);
        assert!(Config::from_toml("[colour]\nvalue_mx = 0.8\n").is_err());
        assert!(Config::from_toml("[nonsense]\n").is_err());
    }

    #[test]
    fn printed_config_parses_back() {
        let cfg = Config::default();
        assert_eq!(Config::from_toml(&cfg.to_toml()).unwrap(), cfg);
    }
}
