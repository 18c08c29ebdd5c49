//! Cloud writers shared by every command: LAS 1.2 (point format 2 or 3), LAS 1.4 (point format 7),
//! LAZ (chosen by the `.laz` extension) and binary little-endian PLY, all with 16-bit colour.
//!
//! Writing is streamed ([`CloudWriter`]: create → `write_chunk` … → `finish`) and atomic: points go
//! to a temporary file in the target folder that is renamed into place by `finish`; an error or a
//! dropped writer leaves nothing behind, and an existing output is refused without `force`.
//!
//! Point records are encoded column-wise into raw bytes and handed to the `las` crate in bulk
//! (`Writer::write_points`), which keeps the header statistics and, for LAZ, compresses in parallel.
//!
//! CRS: LAS 1.2 files get a GeoTIFF GeoKeyDirectory (VLR 34735, ProjectedCSTypeGeoKey = EPSG code)
//! and, when the WKT of the code is known ([`orchard_core::crs::wkt_for_epsg`]) or given, an OGC WKT
//! VLR (record 2112). LAS 1.4 files get the WKT VLR and the global-encoding WKT bit (the 1.4 rule);
//! when no WKT is available they fall back to the GeoKeyDirectory. PLY has no CRS field: the EPSG
//! code goes into a `comment crs EPSG:n` header line.
//!
//! Optional per-point extras: a classification byte (the LAS classification field, or a `uchar
//! classification` PLY property) and a u32 label (a LAS extra-bytes dimension described by an
//! extra-bytes VLR, record 4, or a `uint` PLY property), e.g. apple ids for CloudCompare.
//! Return number and number of returns are written as 1 of 1; GPS time as 0.

use crate::atomic::AtomicFile;
use orchard_core::cloud::PointChunk;
use orchard_core::crs::{wkt_for_epsg, Crs};
use orchard_core::{check, Error, Result};
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// LAS point data record formats the writer produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum LasPointFormat {
    /// LAS 1.2, point format 2 (xyz, intensity, classification, RGB; 26 bytes).
    Las12Format2,
    /// LAS 1.2, point format 3 (format 2 + GPS time; 34 bytes). The default.
    Las12Format3,
    /// LAS 1.4, point format 7 (extended flags, GPS time, RGB; 36 bytes).
    Las14Format7,
}

impl LasPointFormat {
    fn id(self) -> u8 {
        match self {
            LasPointFormat::Las12Format2 => 2,
            LasPointFormat::Las12Format3 => 3,
            LasPointFormat::Las14Format7 => 7,
        }
    }
    fn is_14(self) -> bool {
        matches!(self, LasPointFormat::Las14Format7)
    }
    fn base_len(self) -> usize {
        match self {
            LasPointFormat::Las12Format2 => 26,
            LasPointFormat::Las12Format3 => 34,
            LasPointFormat::Las14Format7 => 36,
        }
    }
}

/// How to write a cloud. `Default` gives LAS 1.2 format 3, 1 mm scale, automatic offset, no CRS.
#[derive(Debug, Clone, PartialEq)]
pub struct WriteOptions {
    /// CRS to record in the file (EPSG code and/or WKT).
    pub crs: Option<Crs>,
    /// Coordinate resolution per axis, metres (LAS scale factors). 0.001 = 1 mm.
    pub scale: [f64; 3],
    /// LAS offset per axis, metres; `None` = the first chunk's minimum rounded down to 1 km.
    pub offset: Option<[f64; 3]>,
    /// LAS point record format (ignored for PLY).
    pub point_format: LasPointFormat,
    /// Write a per-point classification (values passed to [`CloudWriter::write_chunk_with`]);
    /// in LAS the field always exists and is [`WriteOptions::default_class`] when not given.
    pub classification: bool,
    /// Classification of points written without one (LAS class 1 = unclassified).
    pub default_class: u8,
    /// Name of an extra u32 per-point dimension (LAS extra bytes / PLY property), e.g. "apple_id".
    pub label_name: Option<String>,
    /// LAS header "generating software" field (max 32 bytes).
    pub generating_software: String,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            crs: None,
            scale: [0.001; 3],
            offset: None,
            point_format: LasPointFormat::Las12Format3,
            classification: false,
            default_class: 1,
            label_name: None,
            generating_software: format!("orchard {}", env!("CARGO_PKG_VERSION")),
        }
    }
}

impl WriteOptions {
    /// Options with a CRS given by its EPSG code, everything else default.
    pub fn with_epsg(code: u32) -> Self {
        WriteOptions {
            crs: Some(Crs::from_epsg(code)),
            ..Default::default()
        }
    }

    fn check(&self) -> Result<()> {
        for s in self.scale {
            check::positive("scale", s)?;
        }
        if let Some(o) = self.offset {
            if o.iter().any(|v| !v.is_finite()) {
                return Err(Error::param("offset", "must be finite"));
            }
        }
        if let Some(n) = &self.label_name {
            if n.is_empty() || n.len() > 32 || !n.is_ascii() {
                return Err(Error::param(
                    "label_name",
                    format!("must be 1–32 ASCII characters, got {n:?}"),
                ));
            }
        }
        Ok(())
    }
}

/// Output container, chosen from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloudFileKind {
    /// `.las`
    Las,
    /// `.laz`
    Laz,
    /// `.ply` (binary little endian)
    Ply,
}

impl CloudFileKind {
    /// The kind of `path` by its extension (case-insensitive); an error for anything else.
    pub fn from_path(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("las") => Ok(CloudFileKind::Las),
            Some("laz") => Ok(CloudFileKind::Laz),
            Some("ply") => Ok(CloudFileKind::Ply),
            _ => Err(Error::bad_input(
                path,
                "unknown cloud extension: use .las, .laz or .ply",
            )),
        }
    }
}

enum Sink {
    /// LAS/LAZ writer, created at the first chunk (its offset may come from the data).
    Las {
        writer: Option<las::Writer<BufWriter<File>>>,
        compressed: bool,
    },
    Ply {
        out: BufWriter<File>,
        count_pos: u64,
    },
}

/// A streaming cloud writer: [`CloudWriter::create`], any number of
/// [`CloudWriter::write_chunk`] calls, then [`CloudWriter::finish`]. Dropped without `finish`,
/// nothing appears at the target path.
pub struct CloudWriter {
    path: PathBuf,
    opts: WriteOptions,
    file: Option<AtomicFile>,
    sink: Sink,
    count: u64,
    buf: Vec<u8>,
}

impl std::fmt::Debug for CloudWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CloudWriter")
            .field("path", &self.path)
            .field("count", &self.count)
            .finish()
    }
}

const PLY_COUNT_WIDTH: usize = 20;

impl CloudWriter {
    /// Starts writing `path` (.las/.laz/.ply). Fails when it exists and `force` is false, when
    /// the extension is unknown, or when the options are invalid.
    pub fn create(path: &Path, opts: &WriteOptions, force: bool) -> Result<Self> {
        opts.check()?;
        let kind = CloudFileKind::from_path(path)?;
        let mut file = AtomicFile::create(path, force)?;
        let handle = file.file().try_clone().map_err(|e| Error::io(path, e))?;
        let sink = match kind {
            CloudFileKind::Las | CloudFileKind::Laz => Sink::Las {
                writer: None,
                compressed: kind == CloudFileKind::Laz,
            },
            CloudFileKind::Ply => {
                let mut out = BufWriter::with_capacity(1 << 20, handle);
                let count_pos = write_ply_header(&mut out, opts).map_err(|e| Error::io(path, e))?;
                Sink::Ply { out, count_pos }
            }
        };
        Ok(CloudWriter {
            path: path.to_path_buf(),
            opts: opts.clone(),
            file: Some(file),
            sink,
            count: 0,
            buf: Vec::new(),
        })
    }

    /// Points written so far.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Writes a chunk of points (classification = the default class, label = 0).
    pub fn write_chunk(&mut self, chunk: &PointChunk) -> Result<()> {
        self.write_chunk_with(chunk, None, None)
    }

    /// Writes a chunk with optional per-point classification and label (each as long as the
    /// chunk). Points without colour are written black.
    pub fn write_chunk_with(
        &mut self,
        chunk: &PointChunk,
        classification: Option<&[u8]>,
        labels: Option<&[u32]>,
    ) -> Result<()> {
        let n = chunk.len();
        if chunk.y.len() != n
            || chunk.z.len() != n
            || !(chunk.rgb.is_empty() || chunk.rgb.len() == n)
        {
            return Err(Error::Mismatch(format!(
                "{}: point chunk columns differ in length",
                self.path.display()
            )));
        }
        if classification.is_some_and(|c| c.len() != n) || labels.is_some_and(|l| l.len() != n) {
            return Err(Error::Mismatch(format!(
                "{}: classification/label columns differ in length from the points ({n})",
                self.path.display()
            )));
        }
        if let Some(i) = (0..n).find(|&i| {
            !(chunk.x[i].is_finite() && chunk.y[i].is_finite() && chunk.z[i].is_finite())
        }) {
            return Err(Error::bad_input(
                &self.path,
                format!(
                    "point {} has a non-finite coordinate",
                    self.count + i as u64
                ),
            ));
        }
        if n == 0 {
            return Ok(());
        }
        match &mut self.sink {
            Sink::Las { writer, compressed } => {
                if writer.is_none() {
                    let file = self.file.as_mut().ok_or_else(|| closed(&self.path))?;
                    let handle = file
                        .file()
                        .try_clone()
                        .map_err(|e| Error::io(&self.path, e))?;
                    *writer = Some(open_las(
                        handle,
                        &self.opts,
                        *compressed,
                        chunk,
                        &self.path,
                    )?);
                }
                let w = writer.as_mut().ok_or_else(|| closed(&self.path))?;
                let header = w.header();
                let transforms = *header.transforms();
                let format = *header.point_format();
                encode_las(
                    &mut self.buf,
                    chunk,
                    classification,
                    labels,
                    &self.opts,
                    &transforms,
                    &self.path,
                    self.count,
                )?;
                let data = las::PointDataBuilder::new()
                    .with_format(format)
                    .with_transforms(transforms)
                    .build_from_bytes(std::mem::take(&mut self.buf))
                    .map_err(|e| Error::bad_input(&self.path, e.to_string()))?;
                w.write_points(&data)
                    .map_err(|e| Error::bad_input(&self.path, format!("writing points: {e}")))?;
            }
            Sink::Ply { out, .. } => {
                encode_ply(&mut self.buf, chunk, classification, labels, &self.opts);
                out.write_all(&self.buf)
                    .map_err(|e| Error::io(&self.path, e))?;
            }
        }
        self.count += n as u64;
        Ok(())
    }

    /// Completes the file (header statistics, LAZ chunk table, PLY vertex count), renames it
    /// into place, and returns the number of points written.
    pub fn finish(mut self) -> Result<u64> {
        let path = self.path.clone();
        match &mut self.sink {
            Sink::Las { writer, compressed } => {
                if writer.is_none() {
                    let file = self.file.as_mut().ok_or_else(|| closed(&path))?;
                    let handle = file.file().try_clone().map_err(|e| Error::io(&path, e))?;
                    *writer = Some(open_las(
                        handle,
                        &self.opts,
                        *compressed,
                        &PointChunk::default(),
                        &path,
                    )?);
                }
                if let Some(w) = writer.take() {
                    let mut inner = w
                        .into_inner()
                        .map_err(|e| Error::bad_input(&path, format!("closing LAS writer: {e}")))?;
                    inner.flush().map_err(|e| Error::io(&path, e))?;
                }
            }
            Sink::Ply { out, count_pos } => {
                out.flush().map_err(|e| Error::io(&path, e))?;
                let f = out.get_mut();
                f.seek(SeekFrom::Start(*count_pos))
                    .map_err(|e| Error::io(&path, e))?;
                write!(f, "{:0width$}", self.count, width = PLY_COUNT_WIDTH)
                    .map_err(|e| Error::io(&path, e))?;
                f.flush().map_err(|e| Error::io(&path, e))?;
            }
        }
        let file = self.file.take().ok_or_else(|| closed(&path))?;
        file.commit()?;
        Ok(self.count)
    }
}

fn closed(path: &Path) -> Error {
    Error::bad_input(path, "writer already finished")
}

/// Writes one chunk to `path` in one call (classification and label columns optional; they are
/// written when the options ask for them).
pub fn write_cloud(
    path: &Path,
    chunk: &PointChunk,
    opts: &WriteOptions,
    force: bool,
) -> Result<u64> {
    let mut w = CloudWriter::create(path, opts, force)?;
    w.write_chunk(chunk)?;
    w.finish()
}

/// Like [`write_cloud`], with per-point classification and/or labels.
pub fn write_cloud_with(
    path: &Path,
    chunk: &PointChunk,
    classification: Option<&[u8]>,
    labels: Option<&[u32]>,
    opts: &WriteOptions,
    force: bool,
) -> Result<u64> {
    let mut w = CloudWriter::create(path, opts, force)?;
    w.write_chunk_with(chunk, classification, labels)?;
    w.finish()
}

fn auto_offset(chunk: &PointChunk) -> [f64; 3] {
    let mut o = [0.0; 3];
    for (k, col) in [&chunk.x, &chunk.y, &chunk.z].into_iter().enumerate() {
        let m = col.iter().copied().fold(f64::INFINITY, f64::min);
        o[k] = if m.is_finite() {
            (m / 1000.0).floor() * 1000.0
        } else {
            0.0
        };
    }
    o
}

fn open_las(
    handle: File,
    opts: &WriteOptions,
    compressed: bool,
    first: &PointChunk,
    path: &Path,
) -> Result<las::Writer<BufWriter<File>>> {
    let offset = opts.offset.unwrap_or_else(|| auto_offset(first));
    let mut format = las::point::Format::new(opts.point_format.id())
        .map_err(|e| Error::param("point_format", e.to_string()))?;
    if opts.label_name.is_some() {
        format.extra_bytes = 4;
    }
    format.is_compressed = compressed;
    let mut b = las::Builder::default();
    b.version = if opts.point_format.is_14() {
        las::Version::new(1, 4)
    } else {
        las::Version::new(1, 2)
    };
    b.point_format = format;
    b.transforms = las::Vector {
        x: las::Transform {
            scale: opts.scale[0],
            offset: offset[0],
        },
        y: las::Transform {
            scale: opts.scale[1],
            offset: offset[1],
        },
        z: las::Transform {
            scale: opts.scale[2],
            offset: offset[2],
        },
    };
    b.date = None;
    b.generating_software = opts.generating_software.chars().take(31).collect();
    b.system_identifier = "orchard".to_string();
    if let Some(crs) = &opts.crs {
        let wkt = crs
            .wkt
            .clone()
            .or_else(|| crs.epsg.and_then(wkt_for_epsg).map(str::to_string));
        let write_geotiff = !opts.point_format.is_14() || wkt.is_none();
        if write_geotiff {
            if let Some(code) = crs.epsg {
                b.vlrs.push(geotiff_vlr(code, &crs.is_geographic()));
            }
        }
        if let Some(w) = wkt {
            let mut data = w.into_bytes();
            data.push(0);
            b.vlrs.push(las::Vlr {
                user_id: "LASF_Projection".into(),
                record_id: 2112,
                description: "OGC WKT coordinate system".into(),
                data,
            });
            b.has_wkt_crs = opts.point_format.is_14();
        }
    }
    if let Some(name) = &opts.label_name {
        b.vlrs.push(extra_bytes_vlr(name));
    }
    let header = b
        .into_header()
        .map_err(|e| Error::param("point_format", e.to_string()))?;
    let out = BufWriter::with_capacity(1 << 20, handle);
    las::Writer::new(out, header)
        .map_err(|e| Error::bad_input(path, format!("starting LAS writer: {e}")))
}

/// GeoKeyDirectory: version 1.1.0, model type, raster type, CRS code, linear unit metre.
fn geotiff_vlr(code: u32, geographic: &bool) -> las::Vlr {
    let code16 = u16::try_from(code).unwrap_or(32767);
    let mut keys: Vec<u16> = vec![1, 1, 0, 0];
    if *geographic {
        keys.extend([1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, code16]);
    } else {
        keys.extend([
            1024, 0, 1, 1, 1025, 0, 1, 1, 3072, 0, 1, code16, 3076, 0, 1, 9001,
        ]);
    }
    keys[3] = ((keys.len() - 4) / 4) as u16;
    let data = keys.iter().flat_map(|k| k.to_le_bytes()).collect();
    las::Vlr {
        user_id: "LASF_Projection".into(),
        record_id: 34735,
        description: "GeoTIFF GeoKeyDirectoryTag".into(),
        data,
    }
}

/// Extra-bytes VLR (LASF_Spec record 4) describing one u32 dimension (data type 6).
fn extra_bytes_vlr(name: &str) -> las::Vlr {
    let mut d = vec![0u8; 192];
    d[2] = 6; // unsigned long
    d[3] = 0; // no options
    d[4..4 + name.len()].copy_from_slice(name.as_bytes());
    let desc = b"per-point label";
    d[160..160 + desc.len()].copy_from_slice(desc);
    las::Vlr {
        user_id: "LASF_Spec".into(),
        record_id: 4,
        description: "Extra bytes".into(),
        data: d,
    }
}

fn quantise(v: f64, t: &las::Transform, path: &Path, idx: u64) -> Result<i32> {
    let q = ((v - t.offset) / t.scale).round();
    if q < i32::MIN as f64 || q > i32::MAX as f64 {
        return Err(Error::bad_input(
            path,
            format!(
                "point {idx}: coordinate {v} does not fit the LAS scale {} and offset {}; \
                 set a larger scale or a closer offset",
                t.scale, t.offset
            ),
        ));
    }
    Ok(q as i32)
}

#[allow(clippy::too_many_arguments)]
fn encode_las(
    buf: &mut Vec<u8>,
    chunk: &PointChunk,
    classification: Option<&[u8]>,
    labels: Option<&[u32]>,
    opts: &WriteOptions,
    t: &las::Vector<las::Transform>,
    path: &Path,
    first_index: u64,
) -> Result<()> {
    let n = chunk.len();
    let fmt = opts.point_format;
    let has_label = opts.label_name.is_some();
    let rec = fmt.base_len() + if has_label { 4 } else { 0 };
    buf.clear();
    buf.resize(n * rec, 0);
    let colour = chunk.has_colour();
    for (i, r) in buf.chunks_exact_mut(rec).enumerate() {
        let idx = first_index + i as u64;
        let x = quantise(chunk.x[i], &t.x, path, idx)?;
        let y = quantise(chunk.y[i], &t.y, path, idx)?;
        let z = quantise(chunk.z[i], &t.z, path, idx)?;
        r[0..4].copy_from_slice(&x.to_le_bytes());
        r[4..8].copy_from_slice(&y.to_le_bytes());
        r[8..12].copy_from_slice(&z.to_le_bytes());
        // intensity 0 at 12..14
        let class = classification.map_or(opts.default_class, |c| c[i]);
        let rgb = if colour { chunk.rgb[i] } else { [0; 3] };
        let rgb_at = match fmt {
            LasPointFormat::Las12Format2 | LasPointFormat::Las12Format3 => {
                r[14] = 0b0000_1001; // return 1 of 1
                r[15] = class.min(31);
                if fmt == LasPointFormat::Las12Format2 {
                    20
                } else {
                    28
                }
            }
            LasPointFormat::Las14Format7 => {
                r[14] = 0b0001_0001; // return 1 of 1
                r[15] = 0;
                r[16] = class;
                30
            }
        };
        r[rgb_at..rgb_at + 2].copy_from_slice(&rgb[0].to_le_bytes());
        r[rgb_at + 2..rgb_at + 4].copy_from_slice(&rgb[1].to_le_bytes());
        r[rgb_at + 4..rgb_at + 6].copy_from_slice(&rgb[2].to_le_bytes());
        if has_label {
            let l = labels.map_or(0, |l| l[i]);
            let b = fmt.base_len();
            r[b..b + 4].copy_from_slice(&l.to_le_bytes());
        }
    }
    Ok(())
}

/// Writes the PLY header with a fixed-width, zero-padded vertex count patched by `finish`;
/// returns the byte position of that count.
fn write_ply_header(out: &mut BufWriter<File>, opts: &WriteOptions) -> std::io::Result<u64> {
    let mut head = String::from("ply\nformat binary_little_endian 1.0\n");
    head.push_str(&format!(
        "comment generated by {}\n",
        opts.generating_software
    ));
    if let Some(code) = opts.crs.as_ref().and_then(|c| c.epsg) {
        head.push_str(&format!("comment crs EPSG:{code}\n"));
    }
    head.push_str("element vertex ");
    let count_pos = head.len() as u64;
    head.push_str(&"0".repeat(PLY_COUNT_WIDTH));
    head.push('\n');
    head.push_str("property double x\nproperty double y\nproperty double z\n");
    head.push_str("property ushort red\nproperty ushort green\nproperty ushort blue\n");
    if opts.classification {
        head.push_str("property uchar classification\n");
    }
    if let Some(name) = &opts.label_name {
        head.push_str(&format!("property uint {name}\n"));
    }
    head.push_str("end_header\n");
    out.write_all(head.as_bytes())?;
    Ok(count_pos)
}

fn encode_ply(
    buf: &mut Vec<u8>,
    chunk: &PointChunk,
    classification: Option<&[u8]>,
    labels: Option<&[u32]>,
    opts: &WriteOptions,
) {
    let n = chunk.len();
    let rec = 30 + usize::from(opts.classification) + if opts.label_name.is_some() { 4 } else { 0 };
    buf.clear();
    buf.reserve(n * rec);
    let colour = chunk.has_colour();
    for i in 0..n {
        buf.extend_from_slice(&chunk.x[i].to_le_bytes());
        buf.extend_from_slice(&chunk.y[i].to_le_bytes());
        buf.extend_from_slice(&chunk.z[i].to_le_bytes());
        let rgb = if colour { chunk.rgb[i] } else { [0; 3] };
        for c in rgb {
            buf.extend_from_slice(&c.to_le_bytes());
        }
        if opts.classification {
            buf.push(classification.map_or(opts.default_class, |c| c[i]));
        }
        if opts.label_name.is_some() {
            buf.extend_from_slice(&labels.map_or(0, |l| l[i]).to_le_bytes());
        }
    }
}

#[cfg(test)]
mod tests;
