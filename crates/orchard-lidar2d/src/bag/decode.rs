//! Decoding of the two message types the scan reader needs, `sensor_msgs/LaserScan` and
//! `nav_msgs/Odometry`, from their two wire formats:
//!
//! - **CDR** (ROS 2): a 4-byte encapsulation header (`00 01` = little-endian CDR, `00 00` =
//!   big-endian), then each primitive aligned to its own size counted from the end of that header;
//!   strings are a `u32` length that includes a trailing NUL, then the bytes; sequences a `u32`
//!   count, then the elements. `std_msgs/Header` is `stamp` (`int32 sec`, `uint32 nanosec`) and
//!   `frame_id`.
//! - **ROS 1**: little-endian, packed (no alignment); strings are a `u32` length and the bytes
//!   without NUL; `std_msgs/Header` is `uint32 seq`, `stamp` (`uint32 secs`, `uint32 nsecs`) and
//!   `frame_id`.
//!
//! Only the fields the reader uses are decoded: every message is still checked to hold at least
//! those bytes, so a truncated or foreign message is an error, never a panic.

/// Which wire format a message is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    /// ROS 2 CDR with its encapsulation header.
    Cdr,
    /// ROS 1 serialization.
    Ros1,
}

/// A cursor over one serialized message.
struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Where alignment is counted from (after the CDR encapsulation header).
    origin: usize,
    /// CDR aligns primitives; ROS 1 does not.
    align: bool,
    /// Big-endian CDR.
    big: bool,
}

impl<'a> Cursor<'a> {
    fn new(buf: &'a [u8], wire: Wire) -> Result<Self, String> {
        match wire {
            Wire::Ros1 => Ok(Cursor {
                buf,
                pos: 0,
                origin: 0,
                align: false,
                big: false,
            }),
            Wire::Cdr => {
                if buf.len() < 4 {
                    return Err(format!(
                        "{} bytes: too short for a CDR encapsulation header",
                        buf.len()
                    ));
                }
                let big = match (buf[0], buf[1]) {
                    (0, 1) => false,
                    (0, 0) => true,
                    (a, b) => {
                        return Err(format!(
                            "CDR encapsulation {a:#04x} {b:#04x} is not plain CDR (00 00 or 00 01)"
                        ))
                    }
                };
                Ok(Cursor {
                    buf,
                    pos: 4,
                    origin: 4,
                    align: true,
                    big,
                })
            }
        }
    }

    /// `n` bytes after aligning to `align` (CDR only).
    fn take(&mut self, n: usize, align: usize, what: &str) -> Result<&'a [u8], String> {
        if self.align && align > 1 {
            let rel = self.pos - self.origin;
            self.pos += (align - rel % align) % align;
        }
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(end) => {
                let s = &self.buf[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(format!(
                "message ends ({} bytes) before the end of its field `{what}`",
                self.buf.len()
            )),
        }
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        let b: [u8; 4] = self.take(4, 4, what)?.try_into().expect("4 bytes");
        Ok(if self.big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    fn f32(&mut self, what: &str) -> Result<f32, String> {
        self.u32(what).map(f32::from_bits)
    }

    fn f64(&mut self, what: &str) -> Result<f64, String> {
        let b: [u8; 8] = self.take(8, 8, what)?.try_into().expect("8 bytes");
        Ok(f64::from_bits(if self.big {
            u64::from_be_bytes(b)
        } else {
            u64::from_le_bytes(b)
        }))
    }

    fn string(&mut self, what: &str) -> Result<String, String> {
        let n = self.u32(what)? as usize;
        let raw = self.take(n, 1, what)?;
        let raw = match self.align {
            // CDR counts the trailing NUL.
            true => raw.strip_suffix(&[0]).unwrap_or(raw),
            false => raw,
        };
        Ok(String::from_utf8_lossy(raw).into_owned())
    }

    /// Header stamp in nanoseconds since the epoch, and the frame id.
    fn header(&mut self, wire: Wire) -> Result<(i64, String), String> {
        if wire == Wire::Ros1 {
            self.u32("header.seq")?;
        }
        let sec = self.u32("header.stamp.sec")?;
        let nsec = self.u32("header.stamp.nanosec")?;
        let sec = match wire {
            Wire::Cdr => sec as i32 as i64,
            Wire::Ros1 => sec as i64,
        };
        let frame = self.string("header.frame_id")?;
        Ok((sec * 1_000_000_000 + nsec as i64, frame))
    }
}

/// A decoded `sensor_msgs/LaserScan` (angles in radians, ranges in metres, times in seconds).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LaserScan {
    /// Header stamp: the time of the first beam, nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// The sensor's frame id.
    pub frame_id: String,
    /// Angle of the first beam, radians.
    pub angle_min: f32,
    /// Angle of the last beam, radians.
    pub angle_max: f32,
    /// Angle between beams, radians.
    pub angle_increment: f32,
    /// Time between beams, seconds.
    pub time_increment: f32,
    /// Time between scans, seconds.
    pub scan_time: f32,
    /// Shortest valid range, metres.
    pub range_min: f32,
    /// Longest valid range, metres.
    pub range_max: f32,
    /// Ranges, metres (`inf`, `NaN` or outside `range_min..=range_max` = no return).
    pub ranges: Vec<f32>,
}

impl LaserScan {
    /// Decodes a LaserScan into `self`, reusing the range buffer (the intensities that follow are
    /// not read).
    pub fn decode_into(&mut self, data: &[u8], wire: Wire) -> Result<(), String> {
        let mut c = Cursor::new(data, wire)?;
        let (stamp, frame) = c.header(wire)?;
        self.stamp_ns = stamp;
        self.frame_id = frame;
        self.angle_min = c.f32("angle_min")?;
        self.angle_max = c.f32("angle_max")?;
        self.angle_increment = c.f32("angle_increment")?;
        self.time_increment = c.f32("time_increment")?;
        self.scan_time = c.f32("scan_time")?;
        self.range_min = c.f32("range_min")?;
        self.range_max = c.f32("range_max")?;
        let n = c.u32("ranges")? as usize;
        let raw = c.take(n.saturating_mul(4), 4, "ranges")?;
        self.ranges.clear();
        self.ranges.reserve(n);
        let big = c.big;
        self.ranges.extend(raw.chunks_exact(4).map(|b| {
            let b: [u8; 4] = b.try_into().expect("4 bytes");
            f32::from_bits(if big {
                u32::from_be_bytes(b)
            } else {
                u32::from_le_bytes(b)
            })
        }));
        Ok(())
    }

    /// Decodes a LaserScan.
    pub fn decode(data: &[u8], wire: Wire) -> Result<Self, String> {
        let mut s = LaserScan::default();
        s.decode_into(data, wire)?;
        Ok(s)
    }
}

/// The planar part of a decoded `nav_msgs/Odometry`: the pose of `child_frame_id` in the
/// odometry frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OdometryPose {
    /// Header stamp, nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// Position x, metres.
    pub x: f64,
    /// Position y, metres.
    pub y: f64,
    /// Heading (yaw of the orientation quaternion), radians.
    pub yaw: f64,
}

impl OdometryPose {
    /// Decodes an Odometry message's stamp and planar pose (the covariance and twist that follow
    /// are not read).
    pub fn decode(data: &[u8], wire: Wire) -> Result<Self, String> {
        let mut c = Cursor::new(data, wire)?;
        let (stamp_ns, _) = c.header(wire)?;
        c.string("child_frame_id")?;
        let x = c.f64("pose.pose.position.x")?;
        let y = c.f64("pose.pose.position.y")?;
        c.f64("pose.pose.position.z")?;
        let qx = c.f64("pose.pose.orientation.x")?;
        let qy = c.f64("pose.pose.orientation.y")?;
        let qz = c.f64("pose.pose.orientation.z")?;
        let qw = c.f64("pose.pose.orientation.w")?;
        let yaw = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
        Ok(OdometryPose {
            stamp_ns,
            x,
            y,
            yaw,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CDR LaserScan as rosbags serialises it (hand-built: header, 7 floats, 3 ranges, no
    /// intensities), frame id "laser".
    fn cdr_scan() -> Vec<u8> {
        let mut b = vec![0, 1, 0, 0];
        b.extend(1_700_000_000i32.to_le_bytes());
        b.extend(250_000_000u32.to_le_bytes());
        b.extend(6u32.to_le_bytes());
        b.extend(b"laser\0");
        b.extend([0, 0]); // align to 4 (offset 18 -> 20 after the header)
        for v in [-1.5f32, 1.5, 1.5, 0.001, 0.1, 0.05, 30.0] {
            b.extend(v.to_le_bytes());
        }
        b.extend(3u32.to_le_bytes());
        for v in [1.0f32, f32::INFINITY, 2.5] {
            b.extend(v.to_le_bytes());
        }
        b.extend(0u32.to_le_bytes());
        b
    }

    #[test]
    fn cdr_laser_scan_with_padding() {
        let s = LaserScan::decode(&cdr_scan(), Wire::Cdr).unwrap();
        assert_eq!(s.stamp_ns, 1_700_000_000_250_000_000);
        assert_eq!(s.frame_id, "laser");
        assert_eq!(s.angle_min, -1.5);
        assert_eq!(s.angle_increment, 1.5);
        assert_eq!(s.range_max, 30.0);
        assert_eq!(s.ranges.len(), 3);
        assert!(s.ranges[1].is_infinite());
        assert_eq!(s.ranges[2], 2.5);
    }

    #[test]
    fn ros1_laser_scan_unaligned() {
        let mut b = Vec::new();
        b.extend(7u32.to_le_bytes()); // seq
        b.extend(10u32.to_le_bytes());
        b.extend(5u32.to_le_bytes());
        b.extend(3u32.to_le_bytes());
        b.extend(b"abc"); // no NUL, no padding
        for v in [0.0f32, 1.0, 0.5, 0.0, 0.1, 0.0, 10.0] {
            b.extend(v.to_le_bytes());
        }
        b.extend(2u32.to_le_bytes());
        b.extend(3.0f32.to_le_bytes());
        b.extend(4.0f32.to_le_bytes());
        let s = LaserScan::decode(&b, Wire::Ros1).unwrap();
        assert_eq!(s.stamp_ns, 10_000_000_005);
        assert_eq!(s.frame_id, "abc");
        assert_eq!(s.ranges, vec![3.0, 4.0]);
        assert_eq!(s.angle_increment, 0.5);
    }

    #[test]
    fn truncated_and_foreign_messages_are_errors() {
        let full = cdr_scan();
        for cut in [0, 3, 10, 30, full.len() - 9] {
            let e = LaserScan::decode(&full[..cut], Wire::Cdr).unwrap_err();
            assert!(e.contains("ends") || e.contains("short"), "{cut}: {e}");
        }
        let mut bad = full.clone();
        bad[1] = 7;
        assert!(LaserScan::decode(&bad, Wire::Cdr)
            .unwrap_err()
            .contains("encapsulation"));
        // A range count far past the end.
        let mut huge = full;
        let at = 4 + 8 + 4 + 6 + 2 + 28;
        huge[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(LaserScan::decode(&huge, Wire::Cdr).is_err());
    }

    #[test]
    fn odometry_yaw_from_quaternion() {
        let yaw = 2.5f64;
        let mut b = vec![0, 1, 0, 0];
        b.extend(1i32.to_le_bytes());
        b.extend(2u32.to_le_bytes());
        b.extend(5u32.to_le_bytes());
        b.extend(b"odom\0");
        b.extend([0, 0, 0]); // to 4
        b.extend(10u32.to_le_bytes());
        b.extend(b"base_link\0");
        b.extend([0, 0]); // offset 34 -> 36 -> align 8 -> 40
        while (b.len() - 4) % 8 != 0 {
            b.push(0);
        }
        for v in [
            3.0f64,
            -4.0,
            0.0,
            0.0,
            0.0,
            (yaw / 2.0).sin(),
            (yaw / 2.0).cos(),
        ] {
            b.extend(v.to_le_bytes());
        }
        let o = OdometryPose::decode(&b, Wire::Cdr).unwrap();
        assert_eq!(o.stamp_ns, 1_000_000_002);
        assert_eq!((o.x, o.y), (3.0, -4.0));
        assert!((o.yaw - yaw).abs() < 1e-12);
        assert!(OdometryPose::decode(&b[..b.len() - 1], Wire::Cdr).is_err());
    }
}
