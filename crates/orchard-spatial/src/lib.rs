//! Spatial search, clustering and shape fits shared by the UAV and 2D LiDAR pipelines.
//!
//! A k-d tree ([`index`]) and fixed-radius neighbour search ([`neighbours`]), DBSCAN and k-means
//! ([`cluster`]), and RANSAC sphere and circle fits ([`fit`]); all in metres, all seeded where random.

pub mod cluster;
pub mod fit;
pub mod index;
pub mod neighbours;
