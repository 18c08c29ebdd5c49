//! Stanford PLY clouds (ascii, binary little and big endian), streamed in chunks.
//!
//! The header is parsed with ply-rs-bw (the maintained fork of ply-rs: it keeps the header
//! grammar up to date and exposes the reader so the body can be streamed); the body is decoded
//! here, because ply-rs builds one map per vertex and holds the whole file in memory, which a
//! 10⁸-point dense cloud cannot afford. Binary vertices without list properties take a fast path:
//! fixed-size records decoded by offset. x/y/z may be any scalar type; colour is read from
//! `red/green/blue` or `diffuse_red/…`, as uchar (8-bit), ushort (16-bit) or float (0–1, or 0–255 as some exporters write it: told
//! apart by the largest value of the first chunk).
//! Other properties (normals, alpha, scalars) and other elements (faces) are skipped.
//! PLY has no CRS field: a `comment crs EPSG:n` (or `obj_info crs …`) header line, as this
//! project's writer puts it, names one. Binary vertices also offer their records for reading by
//! position on many threads ([`PlySource::records`]).

use crate::records::{PointRecords, RecordFile};
use orchard_core::cloud::{Bounds, CloudFormat, CloudInfo, ColourDepth, PointChunk};
use orchard_core::{Error, Result};
use ply_rs_bw::parser::{Parser, Reader as PlyReader};
use ply_rs_bw::ply::{DefaultElement, Encoding, Header, PropertyType, ScalarType as PlyScalar};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// The coarsest step between representable vertex coordinates accepted (cloud units, 1 mm in
/// metres): a LAS file's usual scale. [`PlySource::open`] refuses coarser ones.
pub const MAX_COORDINATE_STEP: f64 = 1e-3;

/// PLY scalar types (a `Copy` mirror of ply-rs-bw's `ScalarType`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    Char,
    UChar,
    Short,
    UShort,
    Int,
    UInt,
    Float,
    Double,
}

impl From<&PlyScalar> for Scalar {
    fn from(t: &PlyScalar) -> Self {
        match t {
            PlyScalar::Char => Scalar::Char,
            PlyScalar::UChar => Scalar::UChar,
            PlyScalar::Short => Scalar::Short,
            PlyScalar::UShort => Scalar::UShort,
            PlyScalar::Int => Scalar::Int,
            PlyScalar::UInt => Scalar::UInt,
            PlyScalar::Float => Scalar::Float,
            PlyScalar::Double => Scalar::Double,
        }
    }
}

fn scalar_size(t: Scalar) -> usize {
    match t {
        Scalar::Char | Scalar::UChar => 1,
        Scalar::Short | Scalar::UShort => 2,
        Scalar::Int | Scalar::UInt | Scalar::Float => 4,
        Scalar::Double => 8,
    }
}

#[inline(always)]
fn decode_scalar(t: Scalar, b: &[u8], big_endian: bool) -> f64 {
    macro_rules! num {
        ($ty:ty, $n:expr) => {{
            let mut a = [0u8; $n];
            a.copy_from_slice(&b[..$n]);
            if big_endian {
                <$ty>::from_be_bytes(a) as f64
            } else {
                <$ty>::from_le_bytes(a) as f64
            }
        }};
    }
    match t {
        Scalar::Char => b[0] as i8 as f64,
        Scalar::UChar => b[0] as f64,
        Scalar::Short => num!(i16, 2),
        Scalar::UShort => num!(u16, 2),
        Scalar::Int => num!(i32, 4),
        Scalar::UInt => num!(u32, 4),
        Scalar::Float => num!(f32, 4),
        Scalar::Double => num!(f64, 8),
    }
}

/// One property of an element, as the decoder needs it.
#[derive(Debug, Clone, Copy)]
enum Prop {
    Scalar(Scalar),
    List(Scalar, Scalar),
}

/// An element declared in the header.
#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    props: Vec<(String, Prop)>,
}

/// How colour values map to 16-bit raw values.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ColourKind {
    /// uchar / char: stored as 0–255 (depth 8-bit).
    Byte,
    /// ushort / short / int: stored as is (depth found from the data).
    Wide,
    /// float / double, in [0, 1] or in [0, 255]: stored as value × 255, so that [0, 1] reads
    /// as 8-bit and [0, 255] as 16-bit colour ([`ColourDepth::from_max`]).
    Unit,
}

impl ColourKind {
    /// The colour depth of a file of this kind whose largest raw colour value is `max`.
    fn depth(self, max: u16) -> ColourDepth {
        match self {
            ColourKind::Byte => ColourDepth::Bits8,
            ColourKind::Unit | ColourKind::Wide => ColourDepth::from_max(max),
        }
    }
}

/// How a colour value of the file becomes a raw 16-bit value.
#[inline(always)]
fn colour_value(kind: ColourKind, v: f64) -> u16 {
    match kind {
        ColourKind::Unit => (v.clamp(0.0, 257.0) * 255.0).round() as u16,
        // signed char colours (seen in VCG exports) are reinterpreted as unsigned bytes
        ColourKind::Byte => (v as i64).rem_euclid(256) as u16,
        ColourKind::Wide => v.clamp(0.0, 65535.0) as u16,
    }
}

/// The vertex records of a binary PLY without list properties, read by position
/// ([`RecordFile`]); decoded exactly as the chunk reader decodes them.
pub struct PlyRecords {
    file: RecordFile,
    /// Type and byte offset within the record of x, y, z.
    xyz: [(Scalar, usize); 3],
    /// Type and byte offset of red, green, blue.
    rgb: Option<[(Scalar, usize); 3]>,
    big_endian: bool,
    colour_kind: ColourKind,
}

impl PointRecords for PlyRecords {
    fn file(&self) -> &RecordFile {
        &self.file
    }

    #[inline(always)]
    fn xyz(&self, rec: &[u8]) -> [f64; 3] {
        let big = self.big_endian;
        let [(tx, ox), (ty, oy), (tz, oz)] = self.xyz;
        [
            decode_scalar(tx, &rec[ox..], big),
            decode_scalar(ty, &rec[oy..], big),
            decode_scalar(tz, &rec[oz..], big),
        ]
    }

    #[inline(always)]
    fn rgb(&self, rec: &[u8]) -> [u16; 3] {
        let Some([(tr, or), (tg, og), (tb, ob)]) = self.rgb else {
            return [0; 3];
        };
        let (big, kind) = (self.big_endian, self.colour_kind);
        [
            colour_value(kind, decode_scalar(tr, &rec[or..], big)),
            colour_value(kind, decode_scalar(tg, &rec[og..], big)),
            colour_value(kind, decode_scalar(tb, &rec[ob..], big)),
        ]
    }
}

/// A PLY file opened for chunked reading of its vertices.
pub struct PlySource {
    path: PathBuf,
    reader: BufReader<File>,
    encoding: Encoding,
    vertex: Element,
    /// Property indices of x, y, z and (optionally) r, g, b within the vertex element.
    xyz: [usize; 3],
    rgb: Option<[usize; 3]>,
    colour_kind: ColourKind,
    /// Byte offsets of each scalar property for the fast path, and the record size.
    fixed: Option<(Vec<usize>, usize)>,
    /// Byte offset of the first vertex (binary files).
    vertex_offset: Option<u64>,
    remaining: usize,
    /// The vertex element is the file's last: whatever follows its data is surplus.
    vertex_last: bool,
    info: CloudInfo,
    pending: Option<PointChunk>,
    line: String,
    bytes: Vec<u8>,
}

impl PlySource {
    /// Opens a PLY file, parses its header, skips elements before `vertex`, reads a first chunk.
    pub fn open(path: &Path, chunk_size: usize) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let mut ply_reader = PlyReader::new(BufReader::new(file));
        let header = Parser::<DefaultElement>::new()
            .read_header(&mut ply_reader)
            .map_err(|e| Error::bad_input(path, format!("invalid PLY header: {e}")))?;
        let mut reader = ply_reader.into_inner();
        let elements = header_elements(&header);
        let vpos = vertex_position(path, &elements)?;
        let vertex = elements[vpos].clone();
        let xyz = xyz_props(path, &vertex)?;
        let (rgb, colour_kind) = colour_props(path, &vertex)?;
        let encoding = header.encoding;
        let mut line = String::new();
        for e in &elements[..vpos] {
            skip_element(path, &mut reader, encoding, e, &mut line)?;
        }
        let vertex_offset = if encoding == Encoding::Ascii {
            None
        } else {
            use std::io::Seek;
            reader.stream_position().ok()
        };
        let fixed = fixed_layout(&vertex, encoding);
        let vertex_last = vpos + 1 == elements.len();
        let mut info = ply_info(path, &header, &elements, &vertex, xyz, rgb);
        if let (true, Some((_, rec)), Some(at)) = (vertex_last, &fixed, vertex_offset) {
            let file_len = std::fs::metadata(path)
                .map_err(|e| Error::io(path, e))?
                .len();
            let need = at.saturating_add((vertex.count as u64).saturating_mul(*rec as u64));
            let extra = file_len.saturating_sub(need) / (*rec).max(1) as u64;
            info.warnings
                .extend(extra_vertices_warning(path, vertex.count, extra));
        }
        let src = PlySource {
            path: path.to_path_buf(),
            reader,
            encoding,
            remaining: vertex.count,
            vertex_last,
            vertex,
            xyz,
            rgb,
            colour_kind,
            fixed,
            vertex_offset,
            info,
            pending: None,
            line,
            bytes: Vec::new(),
        };
        src.with_colour_depth(chunk_size)
    }

    /// Sets the colour depth (when the type leaves it open, from the largest value of the
    /// first chunk) and, for files not read by position, decodes that chunk as pending.
    fn with_colour_depth(mut self, chunk_size: usize) -> Result<Self> {
        let src = &mut self;
        // Binary vertices all present: nothing is decoded here, the colour depth (when the
        // type leaves it open) comes from the first chunk's records read by position.
        if let Some(records) = src.records()? {
            let (max, axis) = records.max_abs_coordinate(chunk_size as u64)?;
            src.check_precision(max, axis)?;
            if src.rgb.is_some() {
                // float colour may be 0–1 or 0–255: like wide integers, only the data say
                let max = if src.colour_kind != ColourKind::Byte {
                    records.max_colour(chunk_size as u64)?
                } else {
                    0
                };
                src.info.colour_depth = Some(src.colour_kind.depth(max));
            }
            return Ok(self);
        }
        let mut first = PointChunk::default();
        src.decode_next(chunk_size, &mut first)?;
        let (max, axis) = [&first.x, &first.y, &first.z]
            .iter()
            .enumerate()
            .flat_map(|(axis, v)| v.iter().map(move |c| (c.abs(), axis)))
            .filter(|(v, _)| v.is_finite())
            .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
        src.check_precision(max, axis)?;
        if src.rgb.is_some() {
            let max = first
                .rgb
                .iter()
                .map(|c| c[0].max(c[1]).max(c[2]))
                .max()
                .unwrap_or(0);
            src.info.colour_depth = Some(src.colour_kind.depth(max));
        }
        src.pending = Some(first);
        Ok(self)
    }

    /// An error when binary vertex coordinates, at the largest magnitude `max` of the first
    /// chunk (on `axis`), are stored too coarsely for apples: a step between representable
    /// values (bounded by `max` × the type's epsilon) above [`MAX_COORDINATE_STEP`]. A float (32-bit) PLY in UTM coordinates steps by 0.03 to
    /// 0.5 m; a double one near 10¹⁵ by 0.1 m. Both would give wrong answers without a word.
    fn check_precision(&self, max: f64, axis: usize) -> Result<()> {
        // ASCII values are read at full (f64) precision whatever type the header names: the
        // digits written decide, and they are not judged here.
        if self.encoding == Encoding::Ascii {
            return Ok(());
        }
        let t = match self.vertex.props[self.xyz[axis]].1 {
            Prop::Scalar(t) | Prop::List(_, t) => t,
        };
        let (eps, kind) = match t {
            Scalar::Float => (f32::EPSILON as f64, "float (32-bit)"),
            Scalar::Double => (f64::EPSILON, "double"),
            _ => return Ok(()),
        };
        let step = max * eps;
        if step > MAX_COORDINATE_STEP {
            return Err(Error::bad_input(
                &self.path,
                format!(
                    "the vertex coordinates are stored as {kind}: at |{}| = {max:.3e} they step by up to {step:.3} units, too coarse for apples (clusters of 1.5 cm); export the cloud with a local origin (e.g. CloudCompare's global shift) or with double coordinates",
                    ["x", "y", "z"][axis]
                ),
            ));
        }
        Ok(())
    }

    /// What the file says of itself (bounds are not in a PLY header: empty until computed).
    pub fn info(&self) -> &CloudInfo {
        &self.info
    }

    /// Reads up to `max` vertices into `out` (cleared first); returns how many; 0 at the end.
    pub fn read_chunk(&mut self, max: usize, out: &mut PointChunk) -> Result<usize> {
        if let Some(first) = self.pending.take() {
            *out = first;
            return Ok(out.len());
        }
        self.decode_next(max, out)
    }

    fn colour_value(&self, v: f64) -> u16 {
        colour_value(self.colour_kind, v)
    }

    /// The vertex records for reading by position on many threads: binary vertices without
    /// list properties, all present in the file; `None` otherwise (ascii, lists, or a file
    /// too short, which the chunk reader then reports).
    pub fn records(&self) -> Result<Option<PlyRecords>> {
        let (Some((offsets, rec)), Some(at)) = (&self.fixed, self.vertex_offset) else {
            return Ok(None);
        };
        let file = RecordFile::open(&self.path, at, *rec, self.vertex.count as u64)?;
        let need = at.saturating_add((self.vertex.count as u64).saturating_mul(*rec as u64));
        if file.file_len()? < need {
            return Ok(None);
        }
        let field = |i: usize| match self.vertex.props[i].1 {
            Prop::Scalar(t) | Prop::List(_, t) => (t, offsets[i]),
        };
        Ok(Some(PlyRecords {
            file,
            xyz: self.xyz.map(field),
            rgb: self.rgb.map(|c| c.map(field)),
            big_endian: self.encoding == Encoding::BinaryBigEndian,
            colour_kind: self.colour_kind,
        }))
    }

    fn truncated(&self, done: usize) -> Error {
        Error::bad_input(
            &self.path,
            format!(
                "truncated: header says {} vertices, data ended after {}",
                self.vertex.count,
                self.vertex.count - self.remaining + done
            ),
        )
    }

    fn decode_next(&mut self, max: usize, out: &mut PointChunk) -> Result<usize> {
        out.clear();
        let n = max.min(self.remaining);
        if n == 0 {
            return Ok(0);
        }
        match self.encoding {
            Encoding::Ascii => self.decode_ascii(n, out)?,
            _ => {
                if self.fixed.is_some() {
                    self.decode_fixed(n, out)?
                } else {
                    self.decode_binary_lists(n, out)?
                }
            }
        }
        self.remaining -= n;
        if self.remaining == 0 && self.vertex_last && self.encoding == Encoding::Ascii {
            let extra = self.count_surplus_lines()?;
            let w = extra_vertices_warning(&self.path, self.vertex.count, extra);
            self.info.warnings.extend(w);
        }
        Ok(n)
    }

    /// Reads the next line of an ascii file into `self.line`; `false` at the end of the file.
    fn next_line(&mut self) -> Result<bool> {
        self.line.clear();
        let got = self
            .reader
            .read_line(&mut self.line)
            .map_err(|e| Error::io(&self.path, e))?;
        Ok(got > 0)
    }

    /// Counts the non-blank lines after the last declared vertex of an ascii file.
    fn count_surplus_lines(&mut self) -> Result<u64> {
        let mut n = 0;
        loop {
            if !self.next_line()? {
                return Ok(n);
            }
            if !self.line.trim().is_empty() {
                n += 1;
            }
        }
    }

    fn decode_fixed(&mut self, n: usize, out: &mut PointChunk) -> Result<()> {
        let (offsets, rec) = self.fixed.clone().unwrap_or_default();
        let big = self.encoding == Encoding::BinaryBigEndian;
        self.bytes.resize(n * rec, 0);
        read_exact_or(&mut self.reader, &mut self.bytes)
            .map_err(|got| self.truncated(got / rec.max(1)))?;
        let types: Vec<Scalar> = self
            .vertex
            .props
            .iter()
            .map(|(_, p)| match p {
                Prop::Scalar(t) => *t,
                Prop::List(_, t) => *t,
            })
            .collect();
        let [ix, iy, iz] = self.xyz;
        let (tx, ty, tz) = (types[ix], types[iy], types[iz]);
        let (ox, oy, oz) = (offsets[ix], offsets[iy], offsets[iz]);
        out.x.reserve(n);
        out.y.reserve(n);
        out.z.reserve(n);
        for r in self.bytes.chunks_exact(rec) {
            out.x.push(decode_scalar(tx, &r[ox..], big));
            out.y.push(decode_scalar(ty, &r[oy..], big));
            out.z.push(decode_scalar(tz, &r[oz..], big));
        }
        if let Some([ir, ig, ib]) = self.rgb {
            out.rgb.reserve(n);
            let (tr, tg, tb) = (types[ir], types[ig], types[ib]);
            let (or, og, ob) = (offsets[ir], offsets[ig], offsets[ib]);
            for r in self.bytes.chunks_exact(rec) {
                let c = [
                    self.colour_value(decode_scalar(tr, &r[or..], big)),
                    self.colour_value(decode_scalar(tg, &r[og..], big)),
                    self.colour_value(decode_scalar(tb, &r[ob..], big)),
                ];
                out.rgb.push(c);
            }
        }
        Ok(())
    }

    fn decode_binary_lists(&mut self, n: usize, out: &mut PointChunk) -> Result<()> {
        let big = self.encoding == Encoding::BinaryBigEndian;
        let mut values = vec![0.0f64; self.vertex.props.len()];
        let mut buf = [0u8; 8];
        for done in 0..n {
            for (k, (_, p)) in self.vertex.props.iter().enumerate() {
                match *p {
                    Prop::Scalar(t) => {
                        let s = scalar_size(t);
                        read_exact_or(&mut self.reader, &mut buf[..s])
                            .map_err(|_| self.truncated(done))?;
                        values[k] = decode_scalar(t, &buf, big);
                    }
                    Prop::List(ti, t) => {
                        let s = scalar_size(ti);
                        read_exact_or(&mut self.reader, &mut buf[..s])
                            .map_err(|_| self.truncated(done))?;
                        let len = decode_scalar(ti, &buf, big).max(0.0) as u64;
                        // Skipped as the bytes arrive: a corrupt length costs no allocation.
                        let want = len.saturating_mul(scalar_size(t) as u64);
                        let skipped =
                            std::io::copy(&mut (&mut self.reader).take(want), &mut std::io::sink())
                                .unwrap_or(0);
                        if skipped < want {
                            return Err(self.truncated(done));
                        }
                    }
                }
            }
            self.push_values(&values, out);
        }
        Ok(())
    }

    fn decode_ascii(&mut self, n: usize, out: &mut PointChunk) -> Result<()> {
        let mut values = vec![0.0f64; self.vertex.props.len()];
        for done in 0..n {
            if !self.next_line()? {
                return Err(self.truncated(done));
            }
            let mut tokens = self.line.split_ascii_whitespace();
            let vertex_no = self.vertex.count - self.remaining + done;
            let bad = |what: &str| {
                Error::bad_input(
                    &self.path,
                    format!(
                        "vertex {vertex_no}: {what} (line: {:?})",
                        self.line.trim_end()
                    ),
                )
            };
            for (k, (_, p)) in self.vertex.props.iter().enumerate() {
                let mut next = || -> Result<f64> {
                    let t = tokens.next().ok_or_else(|| bad("too few values"))?;
                    t.parse::<f64>().map_err(|_| bad("not a number"))
                };
                match p {
                    Prop::Scalar(_) => values[k] = next()?,
                    Prop::List(..) => {
                        let len = next()?.max(0.0) as usize;
                        for _ in 0..len {
                            next()?;
                        }
                    }
                }
            }
            if tokens.next().is_some() {
                return Err(bad("more values than the header declares"));
            }
            self.push_values(&values, out);
        }
        Ok(())
    }

    fn push_values(&self, values: &[f64], out: &mut PointChunk) {
        let [ix, iy, iz] = self.xyz;
        out.x.push(values[ix]);
        out.y.push(values[iy]);
        out.z.push(values[iz]);
        if let Some([r, g, b]) = self.rgb {
            out.rgb.push([
                self.colour_value(values[r]),
                self.colour_value(values[g]),
                self.colour_value(values[b]),
            ]);
        }
    }
}

/// Fills `buf` completely, or returns how many bytes were read before the end.
fn read_exact_or(r: &mut impl Read, buf: &mut [u8]) -> std::result::Result<(), usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => return Err(got),
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return Err(got),
        }
    }
    Ok(())
}

/// The header's elements with their properties, in file order.
fn header_elements(header: &Header) -> Vec<Element> {
    header
        .elements
        .values()
        .map(|e| Element {
            name: e.name.clone(),
            count: e.count,
            props: e
                .properties
                .values()
                .map(|p| {
                    let prop = match &p.data_type {
                        PropertyType::Scalar(t) => Prop::Scalar(t.into()),
                        PropertyType::List(i, t) => Prop::List(i.into(), t.into()),
                    };
                    (p.name.clone(), prop)
                })
                .collect(),
        })
        .collect()
}

/// Position of the vertex element: `vertex` by convention; some writers call it `point`.
fn vertex_position(path: &Path, elements: &[Element]) -> Result<usize> {
    elements
        .iter()
        .position(|e| e.name == "vertex")
        .or_else(|| elements.iter().position(|e| e.name == "point"))
        .ok_or_else(|| Error::bad_input(path, "PLY file has no vertex (or point) element"))
}

/// Position of the first of `names` among the vertex properties.
fn find_prop(vertex: &Element, names: &[&str]) -> Option<usize> {
    names
        .iter()
        .find_map(|n| vertex.props.iter().position(|(pn, _)| pn == n))
}

/// Positions of the x, y and z properties (which must be scalars).
fn xyz_props(path: &Path, vertex: &Element) -> Result<[usize; 3]> {
    let find = |names: &[&str]| find_prop(vertex, names);
    let xyz = match (find(&["x"]), find(&["y"]), find(&["z"])) {
        (Some(x), Some(y), Some(z)) => [x, y, z],
        _ => {
            return Err(Error::bad_input(
                path,
                "PLY vertex element lacks x, y or z properties",
            ))
        }
    };
    for &i in &xyz {
        if let Prop::List(..) = vertex.props[i].1 {
            return Err(Error::bad_input(
                path,
                "PLY x/y/z must be scalar properties",
            ));
        }
    }
    Ok(xyz)
}

/// Positions of the colour properties, when all three are there, and how their values map to
/// 16-bit raw values (the widest kind of the three).
fn colour_props(path: &Path, vertex: &Element) -> Result<(Option<[usize; 3]>, ColourKind)> {
    let find = |names: &[&str]| find_prop(vertex, names);
    let rgb = match (
        find(&["red", "diffuse_red", "r"]),
        find(&["green", "diffuse_green", "g"]),
        find(&["blue", "diffuse_blue", "b"]),
    ) {
        (Some(r), Some(g), Some(b)) => Some([r, g, b]),
        _ => None,
    };
    let mut colour_kind = ColourKind::Byte;
    if let Some(c) = rgb {
        let kinds: Vec<ColourKind> = c
            .iter()
            .map(|&i| match vertex.props[i].1 {
                Prop::Scalar(Scalar::Char | Scalar::UChar) => Ok(ColourKind::Byte),
                Prop::Scalar(Scalar::Float | Scalar::Double) => Ok(ColourKind::Unit),
                Prop::Scalar(_) => Ok(ColourKind::Wide),
                Prop::List(..) => Err(()),
            })
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| Error::bad_input(path, "PLY colour must be scalar properties"))?;
        colour_kind = if kinds.contains(&ColourKind::Unit) {
            ColourKind::Unit
        } else if kinds.contains(&ColourKind::Wide) {
            ColourKind::Wide
        } else {
            ColourKind::Byte
        };
    }
    Ok((rgb, colour_kind))
}

/// Byte offsets of each vertex property and the record size, for binary vertices without
/// list properties (the fast path); `None` otherwise.
fn fixed_layout(vertex: &Element, encoding: Encoding) -> Option<(Vec<usize>, usize)> {
    if encoding == Encoding::Ascii {
        None
    } else {
        let mut offsets = Vec::new();
        let mut off = 0;
        let mut ok = true;
        for (_, p) in &vertex.props {
            match p {
                Prop::Scalar(t) => {
                    offsets.push(off);
                    off += scalar_size(*t);
                }
                Prop::List(..) => ok = false,
            }
        }
        ok.then_some((offsets, off))
    }
}

/// The warning for `extra` vertices after the header's `declared` count: they are not read, as
/// plyfile and PDAL read only the vertices a header declares.
fn extra_vertices_warning(path: &Path, declared: usize, extra: u64) -> Option<String> {
    (extra > 0).then(|| {
        format!(
            "{}: the header declares {declared} vertices but {extra} more vertex record(s) follow them; only the declared {declared} are read (as plyfile and PDAL do); if the header is stale, correct its `element vertex` line",
            path.display()
        )
    })
}

/// What the header says of the file: format, point count, CRS comment, colour, and the
/// properties and elements that are skipped.
fn ply_info(
    path: &Path,
    header: &Header,
    elements: &[Element],
    vertex: &Element,
    xyz: [usize; 3],
    rgb: Option<[usize; 3]>,
) -> CloudInfo {
    let extra_dims = vertex
        .props
        .iter()
        .enumerate()
        .filter(|(i, _)| !xyz.contains(i) && !rgb.is_some_and(|c| c.contains(i)))
        .map(|(_, (n, _))| n.clone())
        .chain(
            elements
                .iter()
                .filter(|e| e.name != vertex.name)
                .map(|e| format!("element {} ({})", e.name, e.count)),
        )
        .collect();
    CloudInfo {
        path: path.to_path_buf(),
        format: CloudFormat::Ply {
            encoding: match header.encoding {
                Encoding::Ascii => "ascii",
                Encoding::BinaryLittleEndian => "binary_little_endian",
                Encoding::BinaryBigEndian => "binary_big_endian",
            }
            .to_string(),
        },
        point_count: vertex.count as u64,
        bounds: Bounds::empty(),
        crs: header
            .comments
            .iter()
            .chain(&header.obj_infos)
            .find_map(|c| c.trim().strip_prefix("crs "))
            .and_then(orchard_core::crs::Crs::from_name),
        has_colour: rgb.is_some(),
        colour_depth: None,
        extra_dims,
        scale: None,
        offset: None,
        warnings: Vec::new(),
    }
}

fn skip_element(
    path: &Path,
    reader: &mut BufReader<File>,
    encoding: Encoding,
    e: &Element,
    line: &mut String,
) -> Result<()> {
    let short = || Error::bad_input(path, format!("truncated in element {}", e.name));
    let big = encoding == Encoding::BinaryBigEndian;
    for _ in 0..e.count {
        if encoding == Encoding::Ascii {
            line.clear();
            if reader.read_line(line).map_err(|err| Error::io(path, err))? == 0 {
                return Err(short());
            }
            continue;
        }
        let mut buf = [0u8; 8];
        for (_, p) in &e.props {
            match *p {
                Prop::Scalar(t) => {
                    read_exact_or(reader, &mut buf[..scalar_size(t)]).map_err(|_| short())?
                }
                Prop::List(ti, t) => {
                    read_exact_or(reader, &mut buf[..scalar_size(ti)]).map_err(|_| short())?;
                    let len = decode_scalar(ti, &buf, big).max(0.0) as usize;
                    let mut skip = vec![0u8; len * scalar_size(t)];
                    read_exact_or(reader, &mut skip).map_err(|_| short())?;
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::CloudReader;

    #[test]
    fn list_properties_of_vertices_are_skipped_and_a_corrupt_length_is_a_truncation() {
        let dir = tempfile::tempdir().unwrap();
        let head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty list uint double extra\nproperty float y\nproperty float z\nend_header\n";
        let body = |lens: [u32; 3]| {
            let mut b = head.as_bytes().to_vec();
            for (i, n) in lens.into_iter().enumerate() {
                b.extend_from_slice(&(i as f32).to_le_bytes());
                b.extend_from_slice(&n.to_le_bytes());
                for _ in 0..n.min(4) {
                    b.extend_from_slice(&9.5f64.to_le_bytes());
                }
                b.extend_from_slice(&(10.0 + i as f32).to_le_bytes());
                b.extend_from_slice(&2.0f32.to_le_bytes());
            }
            b
        };
        let p = dir.path().join("lists.ply");
        std::fs::write(&p, body([2, 0, 1])).unwrap();
        let (_, pts) = CloudReader::read_all(&p).unwrap();
        assert_eq!(pts.x, [0.0, 1.0, 2.0]);
        assert_eq!(pts.y, [10.0, 11.0, 12.0]);
        // The second vertex's list claims 4·10⁹ doubles (32 GB) in a file of a few bytes.
        std::fs::write(&p, body([2, 4_000_000_000, 1])).unwrap();
        let e = CloudReader::read_all(&p).unwrap_err().to_string();
        assert!(e.contains("lists.ply") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn coordinates_stored_too_coarsely_for_apples_are_an_error_naming_the_type_and_axis() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, ty: &str, format: &str, pts: &[[f64; 3]]| {
            let head = format!("ply\nformat {format} 1.0\nelement vertex {}\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\nend_header\n", pts.len());
            let mut b = head.into_bytes();
            for p in pts {
                for v in p {
                    match (format, ty) {
                        ("ascii", _) => b.extend_from_slice(format!("{v} ").as_bytes()),
                        (_, "float") => b.extend_from_slice(&(*v as f32).to_le_bytes()),
                        _ => b.extend_from_slice(&v.to_le_bytes()),
                    }
                }
                if format == "ascii" {
                    b.push(b'\n');
                }
            }
            let path = dir.path().join(name);
            std::fs::write(&path, b).unwrap();
            path
        };
        // UTM northings as binary float (32-bit): steps of 0.5 m.
        let utm = [
            [512_000.0, 5_800_000.0, 230.0],
            [512_001.0, 5_800_001.25, 231.0],
        ];
        let p = write("utm.ply", "float", "binary_little_endian", &utm);
        let e = CloudReader::read_all(&p).unwrap_err().to_string();
        assert!(
            e.contains("utm.ply") && e.contains("float (32-bit)") && e.contains("|y|"),
            "{e}"
        );
        // ASCII text keeps its digits whatever type the header names: read exactly.
        let p = write("utm.ply", "float", "ascii", &utm);
        assert_eq!(
            CloudReader::read_all(&p).unwrap().1.y,
            [5_800_000.0, 5_800_001.25]
        );
        // The same in double is fine; a double near 1e15 is not.
        let p = write("utm64.ply", "double", "binary_little_endian", &utm);
        assert_eq!(CloudReader::read_all(&p).unwrap().1.len(), 2);
        let far = [[1.0e15, 2.0, 3.0]];
        let p = write("far.ply", "double", "binary_little_endian", &far);
        let e = CloudReader::read_all(&p).unwrap_err().to_string();
        assert!(e.contains("double") && e.contains("|x|"), "{e}");
        // Local coordinates in float (a shifted export) read as before.
        let local = [[12.5, 340.25, 2.0], [13.0, 341.0, 2.5]];
        let p = write("local.ply", "float", "binary_little_endian", &local);
        assert_eq!(CloudReader::read_all(&p).unwrap().1.y, [340.25, 341.0]);
    }

    #[test]
    fn vertices_beyond_the_header_count_are_left_unread_with_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let head = |n: usize, format: &str| {
            format!("ply\nformat {format} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\nend_header\n")
        };
        // binary: 5 records, 3 declared
        let mut bin = head(3, "binary_little_endian").into_bytes();
        for i in 0..5 {
            for v in [i as f32, 1.0, 2.0] {
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
        let p = dir.path().join("b.ply");
        std::fs::write(&p, &bin).unwrap();
        let (info, pts) = CloudReader::read_all(&p).unwrap();
        assert_eq!(pts.len(), 3);
        assert_eq!(info.warnings.len(), 1, "{:?}", info.warnings);
        assert!(info.warnings[0].contains("declares 3 vertices but 2 more"));
        // ascii: 4 lines (and a blank one), 2 declared; the warning comes at the end of the read
        let p = dir.path().join("a.ply");
        std::fs::write(&p, head(2, "ascii") + "0 0 0\n1 1 1\n2 2 2\n3 3 3\n\n").unwrap();
        let (info, pts) = CloudReader::read_all(&p).unwrap();
        assert_eq!(pts.len(), 2);
        assert_eq!(info.warnings.len(), 1, "{:?}", info.warnings);
        assert!(info.warnings[0].contains("declares 2 vertices but 2 more"));
        // exactly the declared count: no warning
        std::fs::write(&p, head(2, "ascii") + "0 0 0\n1 1 1\n").unwrap();
        assert!(CloudReader::read_all(&p).unwrap().0.warnings.is_empty());
    }
}
