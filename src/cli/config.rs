//! `orchard config`: print the effective configuration.

use super::Common;

/// Arguments of `orchard config`.
#[derive(Debug, clap::Args)]
pub struct Args {}

/// Prints the effective configuration (defaults < `--config` < flags) as TOML.
pub fn run(_args: &Args, common: &Common) -> anyhow::Result<()> {
    let cfg = common.load_config()?;
    out!("{}", cfg.try_to_toml()?);
    Ok(())
}
