//! The base layer of orchard: the types every other crate uses, and that use nothing of ours.
//!
//! Errors ([`Error`], [`Result`]), coordinate reference systems ([`crs`]), tree blocks and their
//! polygon index ([`blocks`], [`block_index`]), their reprojection ([`reproject`]), point chunks as structure of arrays ([`cloud`]),
//! the [`progress`] trait through which long work reports without drawing anything, the seeds
//! and random draws of every seeded stage ([`random`]), the canonical point order of the
//! order-sensitive stages ([`point_order`]) and the parameter checks ([`check`]).

pub mod block_index;
pub mod blocks;
pub mod check;
pub mod cloud;
pub mod crs;
pub mod error;
pub mod floor;
pub mod point_order;
pub mod progress;
pub mod random;
pub mod reproject;

pub use error::{Error, Result};
