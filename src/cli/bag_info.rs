//! `orchard info BAG`: a ROS bag's storage, time span and topics (type, count, rate; beam count,
//! angle range and step for LaserScan topics).

use orchard::lidar2d::bag;
use serde_json::{json, Value};
use std::path::Path;

/// The bag's description as JSON (`kind: "bag"`); stopped reads become warnings.
pub fn describe(path: &Path) -> orchard_core::Result<Value> {
    let s = bag::describe(path)?;
    for w in &s.stopped {
        errln!("warning: {w}");
    }
    let mut v = serde_json::to_value(&s).unwrap_or(Value::Null);
    v["kind"] = json!("bag");
    Ok(v)
}

/// Prints a bag's description as text, one line per topic.
pub fn print_text(v: &Value) -> anyhow::Result<()> {
    outln!("{}", v["path"].as_str().unwrap_or("?"));
    outln!("  {:<14} {}", "kind", "bag");
    outln!(
        "  {:<14} {}",
        "storage",
        v["storage"].as_str().unwrap_or("?")
    );
    if let Some(files) = v["files"].as_array() {
        outln!("  {:<14} {}", "files", files.len());
    }
    outln!("  {:<14} {}", "messages", v["messages"]);
    if let Some(t) = v["start_s"].as_f64() {
        outln!("  {:<14} {t:.3} s (epoch)", "start");
    }
    outln!(
        "  {:<14} {:.3} s",
        "duration",
        v["duration_s"].as_f64().unwrap_or(0.0)
    );
    for t in v["topics"].as_array().into_iter().flatten() {
        let rate = match t["rate_hz"].as_f64() {
            Some(r) => format!("{r:.2} Hz"),
            None => "-".to_string(),
        };
        outln!(
            "  topic {} ({}, {}): {} messages, {}",
            t["name"].as_str().unwrap_or("?"),
            t["type"].as_str().unwrap_or("?"),
            t["encoding"].as_str().unwrap_or("?"),
            t["count"],
            rate
        );
        let l = &t["laser"];
        if l.is_object() {
            let f = |k: &str| l[k].as_f64().unwrap_or(f64::NAN);
            outln!(
                "    {} beams, angles {:.6} .. {:.6} rad, step {:.6} rad ({:.4}°), ranges {} .. {} m, frame {}",
                l["beams"],
                f("angle_min_rad"),
                f("angle_max_rad"),
                f("angle_increment_rad"),
                f("angle_increment_rad").to_degrees(),
                f("range_min_m"),
                f("range_max_m"),
                l["frame_id"].as_str().unwrap_or("?")
            );
        }
    }
    for s in v["stopped"].as_array().into_iter().flatten() {
        outln!("  stopped        {}", s.as_str().unwrap_or("?"));
    }
    Ok(())
}
