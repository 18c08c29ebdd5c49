#!/usr/bin/env bash
# Regenerates the committed seeds of the fuzz targets in fuzz/seeds/TARGET/: clouds, polygons,
# GeoPackage blobs and scan files from examples/fuzz_seeds.rs (orchard's own writers, and the
# committed sample's blocks), and ROS bags of a three-scan run from scripts/make-bags.py (needs
# Python with `pip install rosbags mcap zstandard lz4`; skipped with a message without it).
# Every seed stays small (AFL mutates small inputs fastest); none is a copy of a shared file.
#
#   fuzz/make-seeds.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$HOME/.cargo/bin:$PATH"
rm -rf fuzz/seeds
cargo run --release --quiet --example fuzz_seeds -- fuzz/seeds
rm -rf fuzz/seeds/.tmp

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if python3 -c 'import rosbags, mcap, zstandard, lz4' 2>/dev/null; then
  mkdir -p "$tmp/sim"
  {
    echo "frame,t_s,angle_rad,range_m"
    for f in 0 1 2; do
      for b in 0 1 2 3 4 5 6 7 8; do
        awk -v f="$f" -v b="$b" 'BEGIN { printf "%d,%.1f,%.4f,%.3f\n", f, f / 10, -1 + b / 4, (b == 4 ? 0 : 2 + b / 10 + f / 100) }'
      done
    done
  } > "$tmp/sim/scans.csv"
  printf 't_s,x,y,yaw\n0.0,0,0,0\n0.1,0.05,0,0.01\n0.2,0.1,0,0.02\n' > "$tmp/sim/odometry.csv"
  python3 scripts/make-bags.py --sim "$tmp/sim" --out "$tmp/bags" >/dev/null
  # The single-file bags only (a rosbag2 folder is not one input); under 16 KB each.
  find "$tmp/bags" -type f \( -name '*.mcap' -o -name '*.bag' -o -name '*.db3' \) -size -16k \
    -exec sh -c 'for f; do cp "$f" "fuzz/seeds/bag/$(basename "$(dirname "$f")")-$(basename "$f")"; done' _ {} +
else
  echo "no Python rosbags/mcap: bag seeds not regenerated" >&2
fi
du -ab fuzz/seeds | sort -k2
