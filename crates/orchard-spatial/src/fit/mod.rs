//! Geometric model fitting on point sets (metres).
//!
//! [`sphere`] fits apples: a RANSAC search with a 4-point minimal solver, then an algebraic and a
//! geometric least-squares refinement on the inliers.

pub mod sphere;
