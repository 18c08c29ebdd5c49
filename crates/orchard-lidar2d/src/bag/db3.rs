//! ROS 2 sqlite3 bags (`.db3`), read with `rusqlite`: the `topics` table lists the topics, the
//! `messages` table holds one row per message, read in time-stamp order one row at a time.
//! `message_definitions` (rosbag2 since Iron) gives the definitions, when present.

use super::source::{wanted_index, MessageSource, PassEnd, Storage, Topic, Visit};
use super::types::normalise_type;
use orchard_core::{Error, Result};
use rusqlite::{Connection, OpenFlags};
use std::path::{Path, PathBuf};

/// The magic bytes of an sqlite3 database file.
pub const MAGIC: &[u8] = b"SQLite format 3\0";

/// A `.db3` bag open for reading.
pub struct Db3Source {
    path: PathBuf,
    conn: Connection,
    /// Topic id in the `topics` table, per topic.
    ids: Vec<i64>,
    topics: Vec<Topic>,
}

fn sql_err(path: &Path, what: &str, e: rusqlite::Error) -> Error {
    Error::bad_input(path, format!("{what}: {e}"))
}

fn has_column(conn: &Connection, table: &str, column: &str) -> bool {
    conn.prepare(&format!("SELECT {column} FROM {table} LIMIT 0"))
        .is_ok()
}

impl Db3Source {
    /// Opens a `.db3` bag (read-only) and lists its topics; a database without rosbag2's
    /// `topics` and `messages` tables is an error.
    pub fn open(path: &Path) -> Result<Self> {
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| sql_err(path, "cannot open as an sqlite3 database", e))?;
        let tables: Vec<String> = conn
            .prepare("SELECT name FROM sqlite_master WHERE type = 'table'")
            .and_then(|mut s| {
                s.query_map([], |r| r.get::<_, String>(0))?
                    .collect::<std::result::Result<Vec<_>, _>>()
            })
            .map_err(|e| sql_err(path, "not a readable sqlite3 database", e))?;
        let missing: Vec<&str> = ["topics", "messages"]
            .into_iter()
            .filter(|t| !tables.iter().any(|x| x == t))
            .collect();
        if !missing.is_empty() {
            return Err(Error::bad_input(
                path,
                format!(
                    "an sqlite3 database but not a ROS 2 bag: no `{}` table (tables: {})",
                    missing.join("`, `"),
                    if tables.is_empty() {
                        "none".to_string()
                    } else {
                        tables.join(", ")
                    }
                ),
            ));
        }
        let hash_col = if has_column(&conn, "topics", "type_description_hash") {
            "type_description_hash"
        } else {
            "''"
        };
        let mut ids = Vec::new();
        let mut topics: Vec<Topic> = Vec::new();
        {
            let mut st = conn
                .prepare(&format!(
                    "SELECT id, name, type, serialization_format, {hash_col} FROM topics ORDER BY id"
                ))
                .map_err(|e| sql_err(path, "the topics table is not rosbag2's", e))?;
            let rows = st
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                        r.get::<_, String>(4)?,
                    ))
                })
                .map_err(|e| sql_err(path, "cannot read the topics table", e))?;
            for row in rows {
                let (id, name, ty, fmt, hash) =
                    row.map_err(|e| sql_err(path, "cannot read the topics table", e))?;
                ids.push(id);
                topics.push(Topic {
                    name,
                    msg_type: normalise_type(&ty),
                    encoding: fmt,
                    hash: (!hash.is_empty()).then_some(hash),
                    definition: None,
                });
            }
        }
        if tables.iter().any(|t| t == "message_definitions") {
            if let Ok(mut st) = conn.prepare(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions",
            ) {
                let defs: Vec<(String, String, String)> = st
                    .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))
                    .map(|rows| rows.filter_map(|r| r.ok()).collect())
                    .unwrap_or_default();
                for (ty, enc, def) in defs {
                    if enc != "ros2msg" {
                        continue;
                    }
                    let ty = normalise_type(&ty);
                    for t in topics.iter_mut().filter(|t| t.msg_type == ty) {
                        t.definition = Some(def.clone());
                    }
                }
            }
        }
        Ok(Db3Source {
            path: path.to_path_buf(),
            conn,
            ids,
            topics,
        })
    }
}

impl MessageSource for Db3Source {
    fn storage(&self) -> Storage {
        Storage::Sqlite3
    }

    fn topics(&self) -> &[Topic] {
        &self.topics
    }

    fn pass(&mut self, wanted: &[&str], visit: &mut Visit) -> Result<PassEnd> {
        let want: Vec<(i64, usize)> = self
            .ids
            .iter()
            .zip(&self.topics)
            .filter_map(|(id, t)| wanted_index(wanted, &t.name).map(|k| (*id, k)))
            .collect();
        let mut end = PassEnd::default();
        if want.is_empty() {
            return Ok(end);
        }
        let list: Vec<String> = want.iter().map(|(id, _)| id.to_string()).collect();
        let path = &self.path;
        let mut st = self
            .conn
            .prepare(&format!(
                "SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({}) \
                 ORDER BY timestamp, id",
                list.join(",")
            ))
            .map_err(|e| sql_err(path, "the messages table is not rosbag2's", e))?;
        let mut rows = st
            .query([])
            .map_err(|e| sql_err(path, "cannot read the messages table", e))?;
        loop {
            let row = match rows.next() {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    end.stopped = Some(format!("sqlite3: {e}"));
                    break;
                }
            };
            let got = (|| -> rusqlite::Result<(i64, i64, &[u8])> {
                Ok((row.get(0)?, row.get(1)?, row.get_ref(2)?.as_blob()?))
            })();
            match got {
                Ok((id, t, data)) => {
                    end.messages += 1;
                    let k = want.iter().find(|w| w.0 == id).map(|w| w.1);
                    if let Some(k) = k {
                        visit(k, t, data)?;
                    }
                }
                Err(e) => {
                    end.stopped = Some(format!(
                        "message row {} is not rosbag2's: {e}",
                        end.messages + 1
                    ));
                    break;
                }
            }
        }
        Ok(end)
    }
}
