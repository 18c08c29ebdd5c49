//! Geometric model fitting on point sets (metres).
//!
//! [`sphere`] fits apples: a RANSAC search with a 4-point minimal solver, then an algebraic and a
//! geometric least-squares refinement on the inliers. [`circle`] fits tree crowns in 2D LiDAR
//! maps: the algebraic Kåsa fit, refined by a robust geometric Gauss–Newton.

pub mod circle;
pub mod sphere;
