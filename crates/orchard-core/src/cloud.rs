//! Point clouds in memory: chunks of points as structure-of-arrays, and what a file says of itself.
//!
//! Coordinates are always f64 world coordinates (scale and offset applied): an absolute UTM
//! northing of 5.8e6 m has only ~0.5 m resolution in f32. Kernels centre on a local origin.

use serde::Serialize;
use std::path::PathBuf;

/// A chunk of points as structure of arrays. `rgb` is empty when the cloud has no colour.
#[derive(Debug, Clone, Default)]
pub struct PointChunk {
    /// Easting / x, metres (or the file's unit), world coordinates.
    pub x: Vec<f64>,
    /// Northing / y, world coordinates.
    pub y: Vec<f64>,
    /// Height / z, world coordinates.
    pub z: Vec<f64>,
    /// Raw colour as stored in the file (16-bit fields, or 8-bit PLY values widened to u16).
    pub rgb: Vec<[u16; 3]>,
}

impl PointChunk {
    /// Number of points in the chunk.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the chunk holds no point.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Empties the chunk, keeping its allocations for reuse.
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.rgb.clear();
    }

    /// Appends one point (colour only if the chunk carries colour).
    pub fn push(&mut self, x: f64, y: f64, z: f64, rgb: Option<[u16; 3]>) {
        self.x.push(x);
        self.y.push(y);
        self.z.push(z);
        if let Some(c) = rgb {
            self.rgb.push(c);
        }
    }

    /// The points' positions as `[x, y, z]` rows (metres), for code that takes points as arrays
    /// (the detector, kd-trees).
    pub fn positions(&self) -> Vec<[f64; 3]> {
        (0..self.len())
            .map(|i| [self.x[i], self.y[i], self.z[i]])
            .collect()
    }

    /// True when the chunk carries one colour per point.
    pub fn has_colour(&self) -> bool {
        !self.rgb.is_empty() && self.rgb.len() == self.x.len()
    }
}

/// How a file stores colour, found once per file (many writers put 0–255 in 16-bit fields).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ColourDepth {
    /// Values 0–255 (8-bit PLY, or 8-bit values in LAS 16-bit fields).
    Bits8,
    /// Values 0–65535 (including 8-bit × 256 or × 257).
    Bits16,
}

impl ColourDepth {
    /// Decides from the largest channel value seen: ≤ 255 means 8-bit values.
    pub fn from_max(max: u16) -> Self {
        if max <= 255 {
            ColourDepth::Bits8
        } else {
            ColourDepth::Bits16
        }
    }

    /// The value that stands for full intensity.
    pub fn full_scale(self) -> f32 {
        match self {
            ColourDepth::Bits8 => 255.0,
            ColourDepth::Bits16 => 65535.0,
        }
    }

    /// Normalises a raw colour to [0, 1] per channel.
    pub fn normalise(self, rgb: [u16; 3]) -> [f32; 3] {
        let s = 1.0 / self.full_scale();
        [
            (rgb[0] as f32 * s).min(1.0),
            (rgb[1] as f32 * s).min(1.0),
            (rgb[2] as f32 * s).min(1.0),
        ]
    }
}

/// Axis-aligned bounds, world coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    /// Minimum x, y, z.
    pub min: [f64; 3],
    /// Maximum x, y, z.
    pub max: [f64; 3],
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds::empty()
    }
}

impl Bounds {
    /// Bounds that contain nothing; grow them with [`Bounds::grow`].
    pub fn empty() -> Self {
        Bounds {
            min: [f64::INFINITY; 3],
            max: [f64::NEG_INFINITY; 3],
        }
    }

    /// Extends the bounds to contain the point.
    pub fn grow(&mut self, p: [f64; 3]) {
        for (k, v) in p.into_iter().enumerate() {
            self.min[k] = self.min[k].min(v);
            self.max[k] = self.max[k].max(v);
        }
    }

    /// True when no point was ever added.
    pub fn is_empty(&self) -> bool {
        self.min[0] > self.max[0]
    }

    /// True when the 2D footprints of the two bounds overlap (touching counts).
    pub fn overlaps_xy(&self, other: &Bounds) -> bool {
        !(self.is_empty() || other.is_empty())
            && self.min[0] <= other.max[0]
            && other.min[0] <= self.max[0]
            && self.min[1] <= other.max[1]
            && other.min[1] <= self.max[1]
    }
}

/// The kind of file a cloud came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CloudFormat {
    /// ASPRS LAS or LAZ (COPC is LAZ with an index).
    Las {
        /// "1.2", "1.4", …
        version: String,
        /// Point data record format 0–10.
        point_format: u8,
        /// LAZ-compressed.
        compressed: bool,
        /// A COPC file (cloud-optimised point cloud).
        copc: bool,
    },
    /// Stanford PLY.
    Ply {
        /// "ascii", "binary_little_endian" or "binary_big_endian".
        encoding: String,
    },
}

/// What a cloud file says of itself, read from its header (and the first chunk for colour depth).
#[derive(Debug, Clone, Serialize)]
pub struct CloudInfo {
    /// The file.
    pub path: PathBuf,
    /// Format details.
    pub format: CloudFormat,
    /// Point count the header declares.
    pub point_count: u64,
    /// Bounds the header declares (LAS) or computed while reading (PLY: filled after a full read).
    pub bounds: Bounds,
    /// Coordinate reference system, when the file names one.
    pub crs: Option<crate::crs::Crs>,
    /// True when points carry RGB.
    pub has_colour: bool,
    /// Colour depth, found from the first chunk of points.
    pub colour_depth: Option<ColourDepth>,
    /// Names of dimensions beyond x, y, z and colour (LAS extra bytes, PLY properties).
    pub extra_dims: Vec<String>,
    /// LAS scale factors per axis (coordinate resolution), so outputs keep the input's.
    pub scale: Option<[f64; 3]>,
    /// LAS offsets per axis.
    pub offset: Option<[f64; 3]>,
    /// What a user should know about the file itself (e.g. more point records than the
    /// header declares); empty for a sound file.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}
