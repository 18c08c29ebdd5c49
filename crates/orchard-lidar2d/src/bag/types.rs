//! The two message types the scan reader decodes, and the check that a topic recorded as one of
//! them really is it: by the ROS 1 `md5sum`, the ROS 2 type hash (RIHS01), or the fields of the
//! recorded message definition, whichever the bag carries.

/// A message type the reader decodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Known {
    /// `sensor_msgs/msg/LaserScan`.
    LaserScan,
    /// `nav_msgs/msg/Odometry`.
    Odometry,
}

/// `sensor_msgs/msg/LaserScan`, in the ROS 2 spelling.
pub const LASER_SCAN: &str = "sensor_msgs/msg/LaserScan";
/// `nav_msgs/msg/Odometry`, in the ROS 2 spelling.
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";

impl Known {
    /// The type a normalised type name names, if the reader decodes it.
    pub fn from_type(name: &str) -> Option<Known> {
        match name {
            LASER_SCAN => Some(Known::LaserScan),
            ODOMETRY => Some(Known::Odometry),
            _ => None,
        }
    }

    /// The type's ROS 2 name.
    pub fn name(self) -> &'static str {
        match self {
            Known::LaserScan => LASER_SCAN,
            Known::Odometry => ODOMETRY,
        }
    }

    /// The ROS 1 md5sum of the definition (unchanged since ROS 1's first releases).
    fn md5(self) -> &'static str {
        match self {
            Known::LaserScan => "90c7ef2dc6895d81024acba2ac42f369",
            Known::Odometry => "cd5e73d190d741a2f92e81eda573aca7",
        }
    }

    /// The ROS 2 type description hash (RIHS01), as Iron and later record it.
    fn rihs01(self) -> &'static str {
        match self {
            Known::LaserScan => {
                "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"
            }
            Known::Odometry => {
                "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
            }
        }
    }

    /// The top-level fields `(type, name)`; a type ending in `/` is matched by its last part.
    fn fields(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Known::LaserScan => &[
                ("/Header", "header"),
                ("float32", "angle_min"),
                ("float32", "angle_max"),
                ("float32", "angle_increment"),
                ("float32", "time_increment"),
                ("float32", "scan_time"),
                ("float32", "range_min"),
                ("float32", "range_max"),
                ("float32[]", "ranges"),
                ("float32[]", "intensities"),
            ],
            Known::Odometry => &[
                ("/Header", "header"),
                ("string", "child_frame_id"),
                ("/PoseWithCovariance", "pose"),
                ("/TwistWithCovariance", "twist"),
            ],
        }
    }
}

/// A type name in the ROS 2 spelling (`pkg/msg/Name`): ROS 1's `pkg/Name` gains the `msg`.
pub fn normalise_type(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => name.to_string(),
    }
}

/// The top-level fields of a `.msg` definition text (ROS 1, or ROS 2 `ros2msg`): the lines before
/// the first `===` separator, comments and constants left out.
fn top_fields(definition: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in definition.lines() {
        if line.starts_with("===") {
            break;
        }
        let line = line.split('#').next().unwrap_or("").trim();
        let mut tok = line.split_whitespace();
        let (Some(ty), Some(name)) = (tok.next(), tok.next()) else {
            continue;
        };
        if name.contains('=') || tok.next().is_some_and(|t| t.starts_with('=')) {
            continue; // a constant
        }
        out.push((ty.to_string(), name.to_string()));
    }
    out
}

/// What a bag says about a topic's type beyond its name.
#[derive(Debug, Clone, Default)]
pub struct TypeEvidence<'a> {
    /// ROS 1 md5sum or ROS 2 RIHS01 type hash, if recorded.
    pub hash: Option<&'a str>,
    /// The message definition text (`.msg` syntax), if recorded.
    pub definition: Option<&'a str>,
}

/// Checks a topic recorded as `known` against what the bag says of its type: the definition's
/// fields when there is a `.msg` definition, and the hash when there is one. `Err` says what
/// differs.
pub fn check(known: Known, ev: &TypeEvidence) -> Result<(), String> {
    if let Some(def) = ev.definition.filter(|d| !d.trim().is_empty()) {
        let idl = def.starts_with("===") && def.contains("IDL:");
        let got = top_fields(def);
        let want = known.fields();
        let same = got.len() == want.len()
            && got.iter().zip(want).all(|((gt, gn), (wt, wn))| {
                gn == wn
                    && match wt.strip_prefix('/') {
                        Some(last) => gt.rsplit('/').next() == Some(last),
                        None => gt == wt,
                    }
            });
        if !idl && !same {
            let names: Vec<String> = got.iter().map(|(t, n)| format!("{t} {n}")).collect();
            return Err(format!(
                "its recorded definition ({}) is not {}'s ({})",
                names.join("; "),
                known.name(),
                want.iter().map(|(_, n)| *n).collect::<Vec<_>>().join(", ")
            ));
        }
    }
    match ev
        .hash
        .map(str::trim)
        .filter(|h| !h.is_empty() && *h != "*")
    {
        Some(h) if h.starts_with("RIHS01_") && h != known.rihs01() => Err(format!(
            "its type hash {h} is not {}'s ({})",
            known.name(),
            known.rihs01()
        )),
        Some(h) if !h.starts_with("RIHS") && h.len() == 32 && h != known.md5() => Err(format!(
            "its md5sum {h} is not {}'s ({})",
            known.name(),
            known.md5()
        )),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCAN_DEF: &str = "# Single scan\nstd_msgs/Header header # stamp\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n================\nMSG: std_msgs/Header\nuint32 seq\n";

    #[test]
    fn names_normalise() {
        assert_eq!(normalise_type("sensor_msgs/LaserScan"), LASER_SCAN);
        assert_eq!(normalise_type(LASER_SCAN), LASER_SCAN);
        assert_eq!(Known::from_type(ODOMETRY), Some(Known::Odometry));
    }

    #[test]
    fn definitions_and_hashes_are_checked() {
        let ok = TypeEvidence {
            hash: None,
            definition: Some(SCAN_DEF),
        };
        assert!(check(Known::LaserScan, &ok).is_ok());
        let other = "std_msgs/Header header\nfloat64 x\nint8 FOO=3\nfloat64 y\n";
        let e = check(
            Known::LaserScan,
            &TypeEvidence {
                hash: None,
                definition: Some(other),
            },
        )
        .unwrap_err();
        assert!(e.contains("float64 x; float64 y"), "{e}");
        assert!(check(
            Known::LaserScan,
            &TypeEvidence {
                hash: Some("0123456789abcdef0123456789abcdef"),
                definition: None,
            }
        )
        .unwrap_err()
        .contains("md5sum"));
        assert!(check(
            Known::Odometry,
            &TypeEvidence {
                hash: Some(Known::Odometry.rihs01()),
                definition: None,
            }
        )
        .is_ok());
        assert!(check(
            Known::Odometry,
            &TypeEvidence {
                hash: Some(Known::LaserScan.rihs01()),
                definition: None,
            }
        )
        .is_err());
        assert!(check(Known::Odometry, &TypeEvidence::default()).is_ok());
    }
}
