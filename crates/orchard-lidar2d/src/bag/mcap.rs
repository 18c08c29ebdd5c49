//! ROS 2 MCAP files, read with the `mcap` crate's sans-I/O linear reader: the file is read in
//! pieces the reader asks for, chunks (uncompressed, zstd or lz4) are decompressed one at a time,
//! so memory stays at about one chunk whatever the file's size. The topics come from the summary
//! section at the end of the file; a file without one (cut short, or written without a summary)
//! is scanned once for its channels first.

use super::source::{wanted_index, MessageSource, PassEnd, Storage, Topic, Visit};
use super::types::normalise_type;
use ::mcap::records::Record;
use ::mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use orchard_core::{Error, Result};
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// The magic bytes that open and close an MCAP file.
pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";
/// Footer record (opcode, length, three fields) plus the closing magic.
const FOOTER_AND_MAGIC: u64 = 1 + 8 + 20 + 8;

/// An MCAP file open for reading.
pub struct McapSource {
    path: PathBuf,
    topics: Vec<Topic>,
}

/// Schemas and channels seen so far, turned into topics.
#[derive(Default)]
struct Catalog {
    schemas: HashMap<u16, (String, String, Vec<u8>)>,
    /// Channel id → topic name.
    channels: HashMap<u16, String>,
    topics: Vec<Topic>,
}

impl Catalog {
    /// Takes in a schema or channel record; other records are ignored.
    fn add(&mut self, rec: &Record) {
        match rec {
            Record::Schema { header, data } => {
                self.schemas.insert(
                    header.id,
                    (header.name.clone(), header.encoding.clone(), data.to_vec()),
                );
            }
            Record::Channel(c) => {
                self.channels.insert(c.id, c.topic.clone());
                if self.topics.iter().any(|t| t.name == c.topic) {
                    return;
                }
                let (msg_type, definition) = match self.schemas.get(&c.schema_id) {
                    Some((name, enc, data)) => (
                        normalise_type(name),
                        matches!(enc.as_str(), "ros2msg" | "ros1msg")
                            .then(|| String::from_utf8_lossy(data).into_owned()),
                    ),
                    None => (String::new(), None),
                };
                self.topics.push(Topic {
                    name: c.topic.clone(),
                    msg_type,
                    encoding: c.message_encoding.clone(),
                    hash: c.metadata.get("topic_type_hash").cloned(),
                    definition,
                });
            }
            _ => {}
        }
    }
}

impl McapSource {
    /// Opens an MCAP file and lists its topics.
    pub fn open(path: &Path) -> Result<Self> {
        let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut magic = [0u8; 8];
        if f.read_exact(&mut magic).is_err() || magic != MAGIC {
            return Err(Error::bad_input(path, "not an MCAP file (no MCAP magic)"));
        }
        let topics = match read_summary(&mut f) {
            Some(cat) if !cat.topics.is_empty() => cat.topics,
            _ => {
                // No summary: one pass over the records for the channels.
                let mut cat = Catalog::default();
                let _ = linear_pass(path, &mut |rec| {
                    cat.add(rec);
                    Ok(())
                });
                cat.topics
            }
        };
        Ok(McapSource {
            path: path.to_path_buf(),
            topics,
        })
    }
}

/// The summary section's schemas and channels, if the footer points to one that parses.
fn read_summary(f: &mut std::fs::File) -> Option<Catalog> {
    let len = f.seek(SeekFrom::End(0)).ok()?;
    if len < 8 + FOOTER_AND_MAGIC {
        return None;
    }
    f.seek(SeekFrom::Start(len - FOOTER_AND_MAGIC)).ok()?;
    let mut tail = [0u8; FOOTER_AND_MAGIC as usize];
    f.read_exact(&mut tail).ok()?;
    if &tail[29..] != MAGIC || tail[0] != ::mcap::records::op::FOOTER {
        return None;
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().ok()?);
    let end = len - FOOTER_AND_MAGIC;
    if summary_start == 0 || summary_start >= end {
        return None;
    }
    f.seek(SeekFrom::Start(summary_start)).ok()?;
    let mut buf = vec![0u8; (end - summary_start) as usize];
    f.read_exact(&mut buf).ok()?;
    let mut cat = Catalog::default();
    let mut at = 0usize;
    while at + 9 <= buf.len() {
        let op = buf[at];
        let n = u64::from_le_bytes(buf[at + 1..at + 9].try_into().ok()?) as usize;
        // checked: a corrupt length would overflow
        let next = at.checked_add(9)?.checked_add(n)?;
        let body = buf.get(at + 9..next)?;
        if op == ::mcap::records::op::SCHEMA || op == ::mcap::records::op::CHANNEL {
            if !super::mcap_fields::prefixes_fit(op, body) {
                return None;
            }
            cat.add(&::mcap::parse_record(op, body).ok()?);
        }
        at = next;
    }
    Some(cat)
}

/// Reads every record of the file in order (chunks opened), calling `f` on each. Returns why it
/// stopped early, if it did. A panic of the mcap reader (its chunk bookkeeping subtracts a
/// record's length from what is left of the chunk without a check: a corrupt length overflows,
/// which panics where overflow checks are on) stops the read like a corrupt record.
fn linear_pass(path: &Path, f: &mut dyn FnMut(&Record) -> Result<()>) -> Result<Option<String>> {
    let quiet = orchard_io::QuietPanics::new();
    let read = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        linear_pass_unguarded(path, f)
    }));
    drop(quiet);
    read.unwrap_or_else(|_| {
        Ok(Some(
            "the MCAP reader failed on a corrupt record (a record longer than its chunk)".into(),
        ))
    })
}

/// [`linear_pass`] without its guard against the mcap reader's panics.
fn linear_pass_unguarded(
    path: &Path,
    f: &mut dyn FnMut(&Record) -> Result<()>,
) -> Result<Option<String>> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    // No record is longer than the file: the limit keeps a corrupt length field from making
    // the reader allocate by it (a fuzzed 8 kB bag asked for exabytes).
    let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let limit = usize::try_from(file_len).unwrap_or(usize::MAX).max(1 << 16);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(limit),
    );
    let mut offset = 0u64;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = file
                    .read(reader.insert(need.max(1 << 16)))
                    .map_err(|e| Error::io(path, e))?;
                offset += n as u64;
                reader.notify_read(n);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                if !super::mcap_fields::is_decoded(opcode) {
                    continue;
                }
                if !super::mcap_fields::prefixes_fit(opcode, data) {
                    return Ok(Some(format!(
                        "a record (opcode 0x{opcode:02x}) near byte {offset} has a field longer than the record itself: corrupt"
                    )));
                }
                match ::mcap::parse_record(opcode, data) {
                    Ok(rec) => f(&rec)?,
                    Err(e) => return Ok(Some(format!("bad record near byte {offset}: {e}"))),
                }
            }
            Err(e) => {
                let what = match e {
                    ::mcap::McapError::UnexpectedEof | ::mcap::McapError::UnexpectedEoc => {
                        "the file ends in the middle of a record (cut short?)".to_string()
                    }
                    e => e.to_string(),
                };
                return Ok(Some(format!("{what}; stopped near byte {offset}")));
            }
        }
    }
    Ok(None)
}

impl MessageSource for McapSource {
    fn storage(&self) -> Storage {
        Storage::Mcap
    }

    fn topics(&self) -> &[Topic] {
        &self.topics
    }

    fn pass(&mut self, wanted: &[&str], visit: &mut Visit) -> Result<PassEnd> {
        let mut channels: HashMap<u16, Option<usize>> = HashMap::new();
        let mut messages = 0u64;
        let stopped = linear_pass(&self.path, &mut |rec| {
            match rec {
                Record::Channel(c) => {
                    channels.insert(c.id, wanted_index(wanted, &c.topic));
                }
                Record::Message { header, data } => {
                    if let Some(Some(k)) = channels.get(&header.channel_id) {
                        messages += 1;
                        visit(*k, header.log_time as i64, data)?;
                    }
                }
                _ => {}
            }
            Ok(())
        })?;
        Ok(PassEnd { messages, stopped })
    }
}
