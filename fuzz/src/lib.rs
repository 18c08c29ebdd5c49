//! Fuzz targets for orchard's readers: see `harness`.

#[path = "harness.rs"]
pub mod harness;
