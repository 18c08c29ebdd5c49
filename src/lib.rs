//! # orchard
//!
//! Apple yield from the dense RGB point cloud of one UAV flight (Hobart et al., Drones 2025, 9, 60)
//! and fruit-tree positions from 2D LiDAR scans of an orchard robot (Wang et al., Agriculture 2022,
//! 12, 914), as one library with a thin command-line front end (`orchard`).
//!
//! Data flows one way: read → (ground) → clip → colour filter → cluster → split → fit → yield → write.
//! Every stage is a module with its own parameters struct; [`config::Config`] composes them.
//!
//! The work lives in the workspace's crates (see ARCHITECTURE.md), from the bottom up:
//! `orchard-core` (errors, CRS, blocks, point chunks, progress), `orchard-spatial` (search,
//! clustering, fits), `orchard-io` (files), `orchard-plot` (figures), the stages in
//! `orchard-uav`, `orchard-lidar2d` and `orchard-synth`; this crate holds the pipelines
//! (`process`, `sweep`, `evaluate`, `plan`) and the configuration, and re-exports the crates
//! under one name.
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub use orchard_core::{
    block_index, blocks, cloud, crs, error, progress, reproject, Error, Result,
};
pub use orchard_io as io;
pub use orchard_lidar2d as lidar2d;
pub use orchard_spatial::{cluster, fit, index, neighbours};
pub use orchard_synth as synth;
pub use orchard_uav::{calibrate, clip, colour, detect, ground, unseen, yields};

pub mod config;
pub mod evaluate;
pub mod plan;
pub mod process;
pub mod sweep;
