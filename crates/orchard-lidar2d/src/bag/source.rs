//! What every bag storage gives the scan reader: its topics, and its messages one at a time in
//! file order, through a callback (nothing but the current record or chunk is held in memory).

use super::decode::Wire;
use orchard_core::Result;

/// The storage a bag file uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// ROS 2 MCAP (`.mcap`).
    Mcap,
    /// ROS 2 sqlite3 (`.db3`).
    Sqlite3,
    /// ROS 1 bag format 2.0 (`.bag`).
    Ros1,
}

impl std::fmt::Display for Storage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Storage::Mcap => "mcap",
            Storage::Sqlite3 => "sqlite3",
            Storage::Ros1 => "ros1",
        })
    }
}

/// One topic of a bag as the storage records it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Topic {
    /// Topic name, e.g. `/scan`.
    pub name: String,
    /// Message type, ROS 2 spelling (`sensor_msgs/msg/LaserScan`).
    pub msg_type: String,
    /// Serialization as recorded (`cdr`, `ros1`, …).
    pub encoding: String,
    /// The recorded type hash (ROS 1 md5sum, ROS 2 RIHS01), if any.
    pub hash: Option<String>,
    /// The recorded message definition (`.msg` text), if any.
    pub definition: Option<String>,
}

impl Topic {
    /// The wire format of the topic's messages, if the reader knows it.
    pub fn wire(&self) -> Option<Wire> {
        match self.encoding.as_str() {
            "cdr" => Some(Wire::Cdr),
            "ros1" => Some(Wire::Ros1),
            _ => None,
        }
    }
}

/// How a pass over the messages ended.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PassEnd {
    /// Messages of the wanted topics read.
    pub messages: u64,
    /// Why the pass stopped before the end of the file (truncated or corrupt), if it did.
    pub stopped: Option<String>,
}

/// A message handed to a pass's callback: the index of its topic in the list the pass was given,
/// its record (log) time in nanoseconds, and its serialized bytes.
pub type Visit<'f> = dyn FnMut(usize, i64, &[u8]) -> Result<()> + 'f;

/// A bag file open for reading.
pub trait MessageSource {
    /// The storage kind.
    fn storage(&self) -> Storage;
    /// The topics the file declares (in its summary or index, or found by a first pass).
    fn topics(&self) -> &[Topic];
    /// Reads the messages of the topics named in `wanted`, in file order, calling `visit` with
    /// each one's index in `wanted`. A file that ends early or is corrupt after its start ends the
    /// pass with [`PassEnd::stopped`] set; an error from `visit` ends it with that error.
    fn pass(&mut self, wanted: &[&str], visit: &mut Visit) -> Result<PassEnd>;
}

/// For each id of a storage's topics (connection or channel), the index in `wanted` of its
/// topic name.
pub(crate) fn wanted_index(wanted: &[&str], topic: &str) -> Option<usize> {
    wanted.iter().position(|w| *w == topic)
}
