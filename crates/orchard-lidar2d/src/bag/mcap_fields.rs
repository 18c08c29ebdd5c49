//! The length prefixes inside the MCAP records orchard decodes (Schema, Channel, Message),
//! checked against the record's own length before the `mcap` crate parses it: the crate
//! allocates each string or byte field by its 32-bit prefix before it reads, so a corrupt
//! prefix in a small record would ask for gigabytes. Field layout from the MCAP specification
//! (mcap.dev/spec): strings and byte arrays are a u32 little-endian length then the bytes; a
//! map is a u32 byte length then key–value string pairs.

/// Whether record `opcode` is one orchard decodes; the others are skipped unparsed.
pub fn is_decoded(opcode: u8) -> bool {
    use ::mcap::records::op;
    matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE)
}

/// Whether every length prefix in record `body` of type `opcode` fits in the record.
pub fn prefixes_fit(opcode: u8, body: &[u8]) -> bool {
    use ::mcap::records::op;
    let mut r = Fields { body, at: 0 };
    match opcode {
        // id, name, encoding, data
        op::SCHEMA => r.skip(2) && r.prefixed() && r.prefixed() && r.prefixed(),
        // id, schema id, topic, message encoding, metadata map
        op::CHANNEL => r.skip(4) && r.prefixed() && r.prefixed() && r.map(),
        // channel id, sequence, log time, publish time; the data is the rest
        op::MESSAGE => r.skip(22),
        _ => true,
    }
}

/// A read position in a record's body.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl Fields<'_> {
    /// Moves on `n` bytes when they are there.
    fn skip(&mut self, n: usize) -> bool {
        match self.at.checked_add(n) {
            Some(end) if end <= self.body.len() => {
                self.at = end;
                true
            }
            _ => false,
        }
    }

    /// Reads a u32 length and moves past that many bytes.
    fn prefixed(&mut self) -> bool {
        let Some(len) = self.len() else {
            return false;
        };
        self.skip(len)
    }

    /// A map: its u32 byte length, then string pairs that must end exactly there.
    fn map(&mut self) -> bool {
        let Some(len) = self.len() else {
            return false;
        };
        let Some(end) = self.at.checked_add(len).filter(|&e| e <= self.body.len()) else {
            return false;
        };
        let mut inner = Fields {
            body: &self.body[..end],
            at: self.at,
        };
        while inner.at < end {
            if !(inner.prefixed() && inner.prefixed()) {
                return false;
            }
        }
        self.at = end;
        true
    }

    /// Reads a u32 little-endian length.
    fn len(&mut self) -> Option<usize> {
        let b = self.body.get(self.at..self.at.checked_add(4)?)?;
        self.at += 4;
        Some(u32::from_le_bytes(b.try_into().ok()?) as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::mcap::records::op;

    fn string(s: &str) -> Vec<u8> {
        let mut b = (s.len() as u32).to_le_bytes().to_vec();
        b.extend_from_slice(s.as_bytes());
        b
    }

    fn channel(metadata: &[(&str, &str)]) -> Vec<u8> {
        let mut b = vec![1, 0, 2, 0];
        b.extend(string("/scan"));
        b.extend(string("ros1"));
        let map: Vec<u8> = metadata
            .iter()
            .flat_map(|(k, v)| [string(k), string(v)].concat())
            .collect();
        b.extend((map.len() as u32).to_le_bytes());
        b.extend(map);
        b
    }

    #[test]
    fn well_formed_records_fit() {
        assert!(prefixes_fit(op::CHANNEL, &channel(&[])));
        assert!(prefixes_fit(
            op::CHANNEL,
            &channel(&[("a", "b"), ("cd", "")])
        ));
        let mut schema = vec![3, 0];
        schema.extend(string("sensor_msgs/LaserScan"));
        schema.extend(string("ros1msg"));
        schema.extend(string("float32 angle_min"));
        assert!(prefixes_fit(op::SCHEMA, &schema));
        assert!(prefixes_fit(op::MESSAGE, &[0u8; 22]));
    }

    #[test]
    fn a_length_beyond_the_record_does_not_fit() {
        // The topic's length says 4 GB in a 20-byte record.
        let mut c = channel(&[]);
        c[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(!prefixes_fit(op::CHANNEL, &c));
        // A map whose pairs run past its own length.
        let mut c = channel(&[("key", "value")]);
        let at = c.len() - 16 - 4;
        c[at..at + 4].copy_from_slice(&10u32.to_le_bytes());
        assert!(!prefixes_fit(op::CHANNEL, &c));
        // Cut short.
        assert!(!prefixes_fit(op::SCHEMA, &[3, 0, 9, 0, 0, 0, b'x']));
        assert!(!prefixes_fit(op::MESSAGE, &[0u8; 21]));
    }
}
