//! `orchard config`: print the effective configuration.

use super::Common;

/// Arguments of `orchard config`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Prints the effective configuration (defaults < `--config` < flags) as TOML, then checks
/// it: a value no stage accepts is an error naming its key (exit 1), so a config file can be
/// checked before a long run.
pub fn run(_args: &Args, common: &Common) -> anyhow::Result<()> {
    let cfg = common.load_config()?;
    out!("{}", cfg.try_to_toml()?);
    cfg.check()?;
    Ok(())
}
