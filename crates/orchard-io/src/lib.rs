//! Reading and writing files: clouds (LAS/LAZ/PLY), block polygons, CRS, atomic outputs, whole-file
//! checksums.

pub mod atomic;
pub mod checksum;
pub mod copc;
pub mod copc_write;
pub mod dbf_header;
pub mod file_set;
pub mod las;
mod laz_count;
mod os;
pub mod output_set;
pub mod ply;
pub mod polygons;
pub mod reader;
pub mod records;
pub mod shp_records;
pub mod write;
pub mod write_polygons;

pub use reader::CloudReader;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Once;

static QUIET_PANICS: AtomicUsize = AtomicUsize::new(0);
static HOOK: Once = Once::new();

/// While alive, panics (from third-party decoders we contain with `catch_unwind`) print
/// nothing; the caller turns them into an error that names the file.
pub struct QuietPanics;

impl QuietPanics {
    /// Silences panic messages until the value is dropped (a count, so guards may nest).
    #[allow(clippy::new_without_default)] // a guard with an effect, not a plain value
    #[must_use]
    pub fn new() -> Self {
        HOOK.call_once(|| {
            let default = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if QUIET_PANICS.load(Ordering::SeqCst) == 0 {
                    default(info);
                }
            }));
        });
        QUIET_PANICS.fetch_add(1, Ordering::SeqCst);
        QuietPanics
    }
}

impl Drop for QuietPanics {
    fn drop(&mut self) {
        QUIET_PANICS.fetch_sub(1, Ordering::SeqCst);
    }
}
