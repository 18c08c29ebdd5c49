//! # orchard
//!
//! Apple yield from the dense RGB point cloud of one UAV flight (Hobart et al., Drones 2025, 9, 60)
//! and fruit-tree positions from 2D LiDAR scans of an orchard robot (Wang et al., Agriculture 2022,
//! 12, 914), as one library with a thin command-line front end (`orchard`).
//!
//! Data flows one way: read → (ground) → clip → colour filter → cluster → split → fit → yield → write.
//! Every stage is a module with its own parameters struct; [`config::Config`] composes them.
#![deny(missing_docs)]

pub mod block_index;
pub mod blocks;
pub mod calibrate;
pub mod cli;
pub mod clip;
pub mod cloud;
pub mod cluster;
pub mod colour;
pub mod config;
pub mod crs;
pub mod detect;
pub mod error;
pub mod evaluate;
pub mod fit;
pub mod ground;
pub mod index;
pub mod io;
pub mod lidar2d;
pub mod neighbours;
pub mod plan;
pub mod process;
pub mod progress;
pub mod sweep;
pub mod synth;
pub mod unseen;
pub mod yields;

pub use error::{Error, Result};
