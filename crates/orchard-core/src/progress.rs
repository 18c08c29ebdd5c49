//! Progress of long work, reported through a trait so that the library never draws anything.
//!
//! The command line implements [`Progress`] with terminal bars; a program that calls the library
//! passes [`Silent`] or its own implementation.

/// Receives the progress of long stages (points read, points labelled).
pub trait Progress: Sync {
    /// Starts a stage of `total` units named `label`; the stage ends when the handle is dropped.
    fn stage(&self, total: u64, label: &str) -> Box<dyn ProgressStage>;
}

/// One running stage, advanced by the units of work done.
pub trait ProgressStage: Send + Sync {
    /// Adds `units` to the work done.
    fn advance(&self, units: u64);
}

/// Reports nothing: for library callers and quiet runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn stage(&self, _total: u64, _label: &str) -> Box<dyn ProgressStage> {
        Box::new(Silent)
    }
}

impl ProgressStage for Silent {
    fn advance(&self, _units: u64) {}
}
