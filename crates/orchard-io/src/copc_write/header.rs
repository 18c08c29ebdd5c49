//! The bytes around the points of a COPC file: the LAS 1.4 header, the VLRs and EVLRs, the
//! COPC info and the hierarchy page.

use super::{Entries, Spilled, HEADER_LEN};
use crate::copc::{CopcInfo, VoxelKey, ENTRY_LEN, INFO_RECORD_ID, USER_ID};
use orchard_core::{Error, Result};
use std::collections::HashSet;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

/// The COPC info of the finished file: the root cube, the hierarchy page's place and size (the
/// page is the first EVLR, after its 60-byte header) and the GPS time range.
pub(super) fn copc_info(
    entries: &Entries,
    page_len: usize,
    center: [f64; 3],
    halfsize: f64,
    start_of_evlrs: u64,
    spilled: &Spilled,
) -> CopcInfo {
    let root_points = entries.get(&VoxelKey::ROOT).map_or(0, |e| e.2);
    CopcInfo {
        center,
        halfsize,
        spacing: 2.0 * halfsize / (root_points.max(1) as f64).sqrt(),
        root_hier_offset: start_of_evlrs + 60,
        root_hier_size: page_len as u64,
        gpstime_minimum: spilled.gps[0],
        gpstime_maximum: spilled.gps[1],
    }
}

/// A VLR (54-byte header) or, with `extended`, an EVLR (60-byte header), as bytes.
pub(super) fn vlr_bytes(
    user: &str,
    record: u16,
    description: &str,
    data: &[u8],
    extended: bool,
) -> Vec<u8> {
    let mut b = Vec::with_capacity(60 + data.len());
    b.extend_from_slice(&0u16.to_le_bytes());
    let mut u = [0u8; 16];
    u[..user.len().min(16)].copy_from_slice(&user.as_bytes()[..user.len().min(16)]);
    b.extend_from_slice(&u);
    b.extend_from_slice(&record.to_le_bytes());
    if extended {
        b.extend_from_slice(&(data.len() as u64).to_le_bytes());
    } else {
        b.extend_from_slice(&(data.len() as u16).to_le_bytes());
    }
    let mut d = [0u8; 32];
    d[..description.len().min(32)]
        .copy_from_slice(&description.as_bytes()[..description.len().min(32)]);
    b.extend_from_slice(&d);
    b.extend_from_slice(data);
    b
}

/// The fields of the LAS 1.4 header that depend on what was written.
pub(super) struct HeaderFields<'a> {
    pub(super) src: &'a las::Header,
    /// The input header's creation day of year and year (bytes 90..94), kept as they are.
    pub(super) created: [u8; 4],
    pub(super) format: u8,
    pub(super) record_len: u16,
    pub(super) offset_to_points: u32,
    pub(super) n_vlrs: u32,
    pub(super) spilled: &'a Spilled,
    pub(super) start_of_evlrs: u64,
    pub(super) n_evlrs: u32,
    pub(super) wkt: bool,
}

/// The 375-byte LAS 1.4 header.
pub(super) fn header_bytes(h: &HeaderFields) -> Vec<u8> {
    let mut b = Vec::with_capacity(HEADER_LEN);
    b.extend_from_slice(b"LASF");
    b.extend_from_slice(&h.src.file_source_id().to_le_bytes());
    let gps_standard = matches!(h.src.gps_time_type(), las::GpsTimeType::Standard);
    let encoding = u16::from(gps_standard) | if h.wkt { 16 } else { 0 };
    b.extend_from_slice(&encoding.to_le_bytes());
    b.extend_from_slice(&[0u8; 16]); // GUID
    b.extend_from_slice(&[1, 4]);
    let mut sys = [0u8; 32];
    let s = h.src.system_identifier().as_bytes();
    sys[..s.len().min(32)].copy_from_slice(&s[..s.len().min(32)]);
    b.extend_from_slice(&sys);
    let mut soft = [0u8; 32];
    let name = concat!("orchard index ", env!("CARGO_PKG_VERSION")).as_bytes();
    soft[..name.len().min(32)].copy_from_slice(&name[..name.len().min(32)]);
    b.extend_from_slice(&soft);
    b.extend_from_slice(&h.created); // the input's creation day and year
    b.extend_from_slice(&(HEADER_LEN as u16).to_le_bytes());
    b.extend_from_slice(&h.offset_to_points.to_le_bytes());
    b.extend_from_slice(&h.n_vlrs.to_le_bytes());
    b.push(h.format | 0x80); // bit 7: LAZ-compressed
    b.extend_from_slice(&h.record_len.to_le_bytes());
    b.extend_from_slice(&[0u8; 4 + 20]); // legacy counts: zero for formats 6-10
    let t = h.src.transforms();
    for v in [
        t.x.scale, t.y.scale, t.z.scale, t.x.offset, t.y.offset, t.z.offset,
    ] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    let s = h.spilled;
    let world = |a: usize, v: i32| {
        let tr = [t.x, t.y, t.z][a];
        tr.offset + tr.scale * v as f64
    };
    for a in 0..3 {
        let (lo, hi) = if s.count == 0 {
            (0.0, 0.0)
        } else {
            (world(a, s.min[a]), world(a, s.max[a]))
        };
        b.extend_from_slice(&hi.to_le_bytes());
        b.extend_from_slice(&lo.to_le_bytes());
    }
    b.extend_from_slice(&0u64.to_le_bytes()); // waveform data
    b.extend_from_slice(&h.start_of_evlrs.to_le_bytes());
    b.extend_from_slice(&h.n_evlrs.to_le_bytes());
    b.extend_from_slice(&s.count.to_le_bytes());
    for n in s.by_return {
        b.extend_from_slice(&n.to_le_bytes());
    }
    debug_assert_eq!(b.len(), HEADER_LEN);
    b
}

/// Writes over the placeholders at the start of the file: the LAS `header`, the COPC info
/// (after the info VLR's 54-byte header) and the chunk table's offset (at the start of the
/// point data), then flushes.
pub(super) fn write_start(
    w: &mut (impl Write + Seek),
    header: &[u8],
    info: &CopcInfo,
    offset_to_points: u64,
    table_at: u64,
) -> std::io::Result<()> {
    w.seek(SeekFrom::Start(0))?;
    w.write_all(header)?;
    w.seek(SeekFrom::Start(HEADER_LEN as u64 + 54))?;
    w.write_all(&info.to_bytes())?;
    w.seek(SeekFrom::Start(offset_to_points))?;
    w.write_all(&(table_at as i64).to_le_bytes())?;
    w.flush()
}

/// The VLRs written before the points and the EVLRs written after the hierarchy.
pub(super) struct Vlrs {
    /// COPC info (zeros, set at the end), LASzip, then the input's other VLRs.
    pub(super) vlrs: Vec<u8>,
    pub(super) n_vlrs: u32,
    /// Whether the input holds an OGC WKT CRS (header global encoding bit 4).
    pub(super) wkt: bool,
    /// The input's VLRs too long for a VLR, as EVLRs.
    pub(super) evlrs: Vec<u8>,
    /// EVLRs in all, the hierarchy included.
    pub(super) n_evlrs: u32,
}

impl Vlrs {
    /// The VLRs of an output of `header`'s points with LASzip VLR `laz_vlr` and the root cube
    /// `center`, `halfsize`; `output` names the file in errors.
    pub(super) fn new(
        header: &las::Header,
        laz_vlr: &laz::LazVlr,
        center: [f64; 3],
        halfsize: f64,
        output: &Path,
    ) -> Result<Vlrs> {
        let mut laz_bytes = Vec::new();
        laz_vlr
            .write_to(&mut laz_bytes)
            .map_err(|e| Error::io(output, e))?;
        let mut vlrs = vlr_bytes(
            USER_ID,
            INFO_RECORD_ID,
            "COPC info",
            &CopcInfo {
                center,
                halfsize,
                spacing: 0.0,
                root_hier_offset: 0,
                root_hier_size: 0,
                gpstime_minimum: 0.0,
                gpstime_maximum: 0.0,
            }
            .to_bytes(),
            false,
        );
        vlrs.extend(vlr_bytes(
            crate::copc::LASZIP_USER_ID,
            crate::copc::LASZIP_RECORD_ID,
            "laz variable chunks",
            &laz_bytes,
            false,
        ));
        let mut v = Vlrs {
            vlrs,
            n_vlrs: 2,
            wkt: false,
            evlrs: Vec::new(),
            n_evlrs: 1,
        };
        for r in header.all_vlrs() {
            let user = r.user_id.trim_end_matches('\0');
            if user == USER_ID || user == crate::copc::LASZIP_USER_ID {
                continue;
            }
            v.wkt |= user == "LASF_Projection" && r.record_id == 2112;
            if r.data.len() <= u16::MAX as usize {
                v.vlrs
                    .extend(vlr_bytes(user, r.record_id, &r.description, &r.data, false));
                v.n_vlrs += 1;
            } else {
                v.evlrs
                    .extend(vlr_bytes(user, r.record_id, &r.description, &r.data, true));
                v.n_evlrs += 1;
            }
        }
        Ok(v)
    }
}

/// The hierarchy page (one entry per node, and per ancestor of one, with no points when it
/// holds none) and its keys in order.
pub(super) fn hierarchy_page(entries: &Entries) -> (Vec<u8>, Vec<VoxelKey>) {
    let mut all: HashSet<VoxelKey> = entries.keys().copied().collect();
    for &k in entries.keys() {
        let mut p = k;
        while p.level > 0 {
            p = p.parent();
            all.insert(p);
        }
    }
    let mut keys: Vec<VoxelKey> = all.into_iter().collect();
    keys.sort();
    let mut page = Vec::with_capacity(keys.len() * ENTRY_LEN);
    for k in &keys {
        let (off, size, n) = entries.get(k).copied().unwrap_or((0, 0, 0));
        for v in [k.level, k.x, k.y, k.z] {
            page.extend_from_slice(&v.to_le_bytes());
        }
        page.extend_from_slice(&off.to_le_bytes());
        page.extend_from_slice(&size.to_le_bytes());
        page.extend_from_slice(&n.to_le_bytes());
    }
    (page, keys)
}

/// The creation day of year and year of a LAS header (bytes 90..94), as stored.
pub(super) fn creation_date(input: &Path) -> Result<[u8; 4]> {
    use std::io::Read;
    let mut h = [0u8; 94];
    std::fs::File::open(input)
        .and_then(|mut f| f.read_exact(&mut h))
        .map_err(|e| Error::io(input, e))?;
    Ok([h[90], h[91], h[92], h[93]])
}
