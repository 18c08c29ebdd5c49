//! ROS 1 bags (format 2.0): a sequence of records, each a header of `name=value` fields and a data
//! block. Messages live in chunk records (uncompressed, lz4 or bz2; anything else is refused
//! with a hint), read one chunk at a time. The topics come from the connection records of the index at the end of
//! the file; a bag without an index (not closed, or cut short) is scanned once for them first.

use super::source::{wanted_index, MessageSource, PassEnd, Storage, Topic, Visit};
use super::types::normalise_type;
use orchard_core::{Error, Result};
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The line that opens a ROS 1 bag.
pub const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

const OP_MESSAGE: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
const OP_CONNECTION: u8 = 0x07;

/// Largest header or chunk accepted, bytes (a corrupt length is an error, not an allocation).
const MAX_RECORD: usize = 1 << 30;

/// A ROS 1 bag open for reading.
pub struct Ros1Source {
    path: PathBuf,
    /// Where the index section starts (0: the bag has none).
    index_pos: u64,
    topics: Vec<Topic>,
}

/// The `name=value` fields of a record header or connection header.
fn fields(buf: &[u8]) -> std::result::Result<HashMap<&str, &[u8]>, String> {
    let mut out = HashMap::new();
    let mut at = 0usize;
    while at < buf.len() {
        let n = buf
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")) as usize)
            .ok_or("a header field length is cut off")?;
        let f = buf
            .get(at + 4..at + 4 + n)
            .ok_or("a header field runs past its header")?;
        let eq = f
            .iter()
            .position(|&b| b == b'=')
            .ok_or("a header field has no `=`")?;
        let name = std::str::from_utf8(&f[..eq]).map_err(|_| "a header field name is not text")?;
        out.insert(name, &f[eq + 1..]);
        at += 4 + n;
    }
    Ok(out)
}

fn field_u32(h: &HashMap<&str, &[u8]>, name: &str) -> std::result::Result<u32, String> {
    h.get(name)
        .and_then(|v| v.get(..4))
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
        .ok_or_else(|| format!("header field `{name}` missing"))
}

fn field_str(h: &HashMap<&str, &[u8]>, name: &str) -> String {
    h.get(name)
        .map(|v| String::from_utf8_lossy(v).into_owned())
        .unwrap_or_default()
}

/// One record: its header bytes and data bytes (buffers reused between records).
struct RecordReader<R> {
    r: R,
    header: Vec<u8>,
    data: Vec<u8>,
}

/// What reading the next record gave.
enum Next {
    Record,
    /// Clean end of file at a record boundary.
    End,
    /// The file ends, or holds nonsense, inside a record.
    Broken(String),
}

impl<R: Read> RecordReader<R> {
    fn next(&mut self) -> std::io::Result<Next> {
        let mut len = [0u8; 4];
        match read_full(&mut self.r, &mut len)? {
            0 => return Ok(Next::End),
            4 => {}
            _ => return Ok(Next::Broken("the file ends inside a record length".into())),
        }
        for (buf, what) in [(0, "header"), (1, "data")] {
            if buf == 1 {
                match read_full(&mut self.r, &mut len)? {
                    4 => {}
                    _ => return Ok(Next::Broken("the file ends inside a record".into())),
                }
            }
            let n = u32::from_le_bytes(len) as usize;
            if n > MAX_RECORD {
                return Ok(Next::Broken(format!("a record {what} claims {n} bytes")));
            }
            let b = if buf == 0 {
                &mut self.header
            } else {
                &mut self.data
            };
            // Read as the bytes arrive: a length the file does not hold costs no allocation.
            b.clear();
            let got = (&mut self.r).take(n as u64).read_to_end(b)?;
            if got < n {
                return Ok(Next::Broken(format!(
                    "the file ends inside a record's {what} ({got} of {n} bytes)"
                )));
            }
        }
        Ok(Next::Record)
    }
}

/// Reads until `buf` is full or the end of the file; returns the bytes read.
fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// A callback on one record: its op code, header bytes and data bytes.
type OnRecord<'f> = dyn FnMut(u8, &[u8], &[u8]) -> Result<()> + 'f;

/// A connection record as a topic, with its connection id.
fn connection(header: &[u8], data: &[u8]) -> std::result::Result<(u32, Topic), String> {
    let h = fields(header)?;
    let id = field_u32(&h, "conn")?;
    let c = fields(data)?;
    let md5 = field_str(&c, "md5sum");
    let def = field_str(&c, "message_definition");
    Ok((
        id,
        Topic {
            name: field_str(&h, "topic"),
            msg_type: normalise_type(&field_str(&c, "type")),
            encoding: "ros1".into(),
            hash: (!md5.is_empty()).then_some(md5),
            definition: (!def.is_empty()).then_some(def),
        },
    ))
}

/// The records of one (decompressed) chunk: calls `f(op, header, data)` on each, stops at the
/// first record cut off.
fn chunk_records(mut buf: &[u8], f: &mut OnRecord) -> Result<Option<String>> {
    while !buf.is_empty() {
        let take = |b: &[u8]| -> Option<(usize, usize)> {
            let n = u32::from_le_bytes(b.get(..4)?.try_into().ok()?) as usize;
            (b.len() >= 4 + n).then_some((4, 4 + n))
        };
        let Some((h0, h1)) = take(buf) else {
            return Ok(Some("a chunk ends inside a record header".into()));
        };
        let Some((d0, d1)) = take(&buf[h1..]) else {
            return Ok(Some("a chunk ends inside a record's data".into()));
        };
        let header = &buf[h0..h1];
        let data = &buf[h1 + d0..h1 + d1];
        let op = fields(header)
            .ok()
            .and_then(|h| h.get("op").and_then(|v| v.first().copied()));
        match op {
            Some(op) => f(op, header, data)?,
            None => return Ok(Some("a record in a chunk has no `op` field".into())),
        }
        buf = &buf[h1 + d1..];
    }
    Ok(None)
}

impl Ros1Source {
    /// Opens a ROS 1 bag and lists its topics.
    pub fn open(path: &Path) -> Result<Self> {
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut magic = [0u8; 13];
        if f.read_exact(&mut magic).is_err() || magic != MAGIC {
            return Err(Error::bad_input(
                path,
                "not a ROS 1 bag of format 2.0 (no `#ROSBAG V2.0` line)",
            ));
        }
        let mut rr = RecordReader {
            r: BufReader::new(f),
            header: Vec::new(),
            data: Vec::new(),
        };
        let index_pos = match rr.next().map_err(|e| Error::io(path, e))? {
            Next::Record => {
                let h = fields(&rr.header).map_err(|e| Error::bad_input(path, e))?;
                if h.get("op").and_then(|v| v.first()) != Some(&OP_BAG_HEADER) {
                    return Err(Error::bad_input(path, "the first record is no bag header"));
                }
                h.get("index_pos")
                    .and_then(|v| v.get(..8))
                    .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
                    .unwrap_or(0)
            }
            Next::End => return Err(Error::bad_input(path, "the bag ends after its first line")),
            Next::Broken(why) => {
                return Err(Error::bad_input(
                    path,
                    format!("the bag header record is cut off: {why}"),
                ))
            }
        };
        let mut src = Ros1Source {
            path: path.to_path_buf(),
            index_pos,
            topics: Vec::new(),
        };
        let mut conns: Vec<Topic> = Vec::new();
        let mut add = |t: Topic| {
            if !conns.iter().any(|c| c.name == t.name) {
                conns.push(t);
            }
        };
        let mut indexed = false;
        if index_pos > 0 {
            let mut f = rr.r.into_inner();
            if f.seek(SeekFrom::Start(index_pos)).is_ok() {
                let mut ir = RecordReader {
                    r: BufReader::new(f),
                    header: Vec::new(),
                    data: Vec::new(),
                };
                while let Ok(Next::Record) = ir.next() {
                    let is_conn = fields(&ir.header)
                        .ok()
                        .and_then(|h| h.get("op").and_then(|v| v.first().copied()))
                        == Some(OP_CONNECTION);
                    if is_conn {
                        if let Ok((_, t)) = connection(&ir.header, &ir.data) {
                            add(t);
                            indexed = true;
                        }
                    }
                }
            }
        }
        if !indexed {
            let stopped = src.records(&mut |op, h, d| {
                if op == OP_CONNECTION {
                    if let Ok((_, t)) = connection(h, d) {
                        add(t);
                    }
                }
                Ok(())
            })?;
            if let (true, Some(why)) = (conns.is_empty(), stopped) {
                return Err(Error::bad_input(
                    path,
                    format!(
                        "{why}: cut short before its first complete chunk, so no topic can be read"
                    ),
                ));
            }
        }
        src.topics = conns;
        Ok(src)
    }

    /// Calls `f(op, header, data)` on every record of the data section, chunks opened; returns
    /// why it stopped early, if it did.
    fn records(&self, f: &mut OnRecord) -> Result<Option<String>> {
        let path = &self.path;
        let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        file.seek(SeekFrom::Start(MAGIC.len() as u64))
            .map_err(|e| Error::io(path, e))?;
        let mut rr = RecordReader {
            r: BufReader::with_capacity(1 << 16, file),
            header: Vec::new(),
            data: Vec::new(),
        };
        let mut pos = MAGIC.len() as u64;
        let mut plain = Vec::new();
        loop {
            if self.index_pos > 0 && pos >= self.index_pos {
                return Ok(None);
            }
            let next = rr.next().map_err(|e| Error::io(path, e))?;
            let cut = match next {
                Next::End if self.index_pos > 0 => {
                    return Ok(Some(format!(
                        "the file ends at byte {pos}, before its index (at byte {}): cut short",
                        self.index_pos
                    )))
                }
                Next::End => return Ok(None),
                Next::Record => None,
                Next::Broken(why) => Some(why),
            };
            pos += 8 + rr.header.len() as u64 + rr.data.len() as u64;
            let h = match fields(&rr.header) {
                Ok(h) => h,
                Err(e) => return Ok(Some(format!("{e} (near byte {pos})"))),
            };
            let op = h.get("op").and_then(|v| v.first().copied());
            if op == Some(OP_CHUNK) {
                let comp = field_str(&h, "compression");
                let size = field_u32(&h, "size").unwrap_or(0) as usize;
                let body: &[u8] = match comp.as_str() {
                    "none" => &rr.data,
                    "lz4" if cut.is_none() => {
                        plain.clear();
                        let dec = lz4::Decoder::new(&rr.data[..]);
                        match dec.and_then(|mut d| d.read_to_end(&mut plain)) {
                            Ok(_) => &plain,
                            Err(e) => {
                                return Ok(Some(format!(
                                    "an lz4 chunk does not decompress ({e}; near byte {pos})"
                                )))
                            }
                        }
                    }
                    "bz2" if cut.is_none() => {
                        plain.clear();
                        // At most MAX_RECORD bytes: a corrupt chunk is not an allocation.
                        let dec = bzip2::read::BzDecoder::new(&rr.data[..]);
                        match dec.take(MAX_RECORD as u64 + 1).read_to_end(&mut plain) {
                            Ok(_) => &plain,
                            Err(e) => {
                                return Ok(Some(format!(
                                    "a bz2 chunk does not decompress ({e}; near byte {pos})"
                                )))
                            }
                        }
                    }
                    "lz4" | "bz2" => &[],
                    other => {
                        return Err(Error::bad_input(
                            path,
                            format!(
                                "chunks compressed with `{other}` are not supported (none, lz4 \
                                 and bz2 are); `rosbag decompress` the bag first"
                            ),
                        ))
                    }
                };
                if cut.is_none() && body.len() != size {
                    return Ok(Some(format!(
                        "a chunk holds {} bytes, its header says {size} (near byte {pos})",
                        body.len()
                    )));
                }
                if let Some(why) = chunk_records(body, f)? {
                    return Ok(Some(cut.unwrap_or(why)));
                }
            } else if cut.is_none() {
                if let Some(op) = op {
                    f(op, &rr.header, &rr.data)?;
                }
            }
            if let Some(why) = cut {
                return Ok(Some(why));
            }
        }
    }
}

impl MessageSource for Ros1Source {
    fn storage(&self) -> Storage {
        Storage::Ros1
    }

    fn topics(&self) -> &[Topic] {
        &self.topics
    }

    fn pass(&mut self, wanted: &[&str], visit: &mut Visit) -> Result<PassEnd> {
        let mut conns: HashMap<u32, Option<usize>> = HashMap::new();
        let mut messages = 0u64;
        let path = self.path.clone();
        let stopped = self.records(&mut |op, h, d| {
            match op {
                OP_CONNECTION => {
                    if let Ok((id, t)) = connection(h, d) {
                        conns.insert(id, wanted_index(wanted, &t.name));
                    }
                }
                OP_MESSAGE => {
                    let hf = fields(h).ok();
                    let conn = hf.as_ref().and_then(|hf| field_u32(hf, "conn").ok());
                    let time = hf.as_ref().and_then(|hf| {
                        hf.get("time").and_then(|v| v.get(..8)).map(|b| {
                            let s = u32::from_le_bytes(b[..4].try_into().expect("4"));
                            let ns = u32::from_le_bytes(b[4..].try_into().expect("4"));
                            s as i64 * 1_000_000_000 + ns as i64
                        })
                    });
                    match (conn, time) {
                        (Some(c), Some(t)) => {
                            if let Some(Some(k)) = conns.get(&c) {
                                messages += 1;
                                visit(*k, t, d)?;
                            }
                        }
                        _ => {
                            return Err(Error::bad_input(
                                &path,
                                format!(
                                    "message record {} has no `conn` or `time` field",
                                    messages + 1
                                ),
                            ))
                        }
                    }
                }
                _ => {}
            }
            Ok(())
        })?;
        Ok(PassEnd { messages, stopped })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_longer_than_the_file_is_cut_off_without_allocating_its_length() {
        // A header length of 1 GB followed by 20 bytes.
        let mut bytes = (1u32 << 30).to_le_bytes().to_vec();
        bytes.extend_from_slice(&[7u8; 20]);
        let mut rr = RecordReader {
            r: &bytes[..],
            header: Vec::new(),
            data: Vec::new(),
        };
        match rr.next().unwrap() {
            Next::Broken(why) => assert!(why.contains("(20 of 1073741824 bytes)"), "{why}"),
            _ => panic!("a cut record was read"),
        }
        assert_eq!(rr.header, [7u8; 20]);
        assert!(rr.header.capacity() < 1 << 20, "{}", rr.header.capacity());
    }
}
