//! Clustering kernels shared by the UAV and 2D LiDAR pipelines.

pub mod dbscan;
pub mod kmeans;

/// Cluster labels, one per point: `Some(cluster)` or `None` for noise.
pub type Labels = Vec<Option<u32>>;
