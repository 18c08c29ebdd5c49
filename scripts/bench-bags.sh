#!/usr/bin/env bash
# Bag reading speed and memory.
#
# 1. Reading: writes a large uncompressed MCAP of synthetic 2000-beam LaserScans (with
#    intensities; N messages, default 66000 = about 1.06 GB) with scripts/make-bags.py, then
#    - streams it through the bag reader, decoding every message (examples/read_bag.rs): messages/s;
#    - the reader example under /usr/bin/time -v: peak memory (max RSS) of the decoding pass;
#    - `orchard info` on it under /usr/bin/time -v: wall time and peak memory of one pass.
# 2. Registration memory: simulates the paper scene (seed 42, 2000 beams a scan) and writes
#    patrol.mcap, the run driven up and back its alley until P scans (default 110000, about
#    1.07 GB, with /odom at 20 Hz), then `orchard lidar2d run --scans patrol.mcap` under
#    /usr/bin/time -v: peak memory (max RSS) and wall time of the streamed registration and tree
#    finding. With BEFORE=path/to/an/older/orchard, the same on a patrol of BEFORE_SCANS scans
#    (default 10000) for both binaries (an older one holding every scan needs far more memory).
# The bags are deleted at the end. Needs Python with rosbags (see scripts/make-bags.py).
#
#   scripts/bench-bags.sh [N] [P]
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-66000}
P=${2:-110000}
cargo build --release --quiet
cargo build --release --quiet --example read_bag
tmp=$(mktemp -d "${TMPDIR:-/tmp}/bench-bags.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
peak() { /usr/bin/time -v "$@" 2> "$tmp/time.txt" | tail -3; grep -E "Maximum resident|Elapsed|User time|System time" "$tmp/time.txt"; }
python3 scripts/make-bags.py --large "$N" --out "$tmp"
ls -l "$tmp/large.mcap"
echo "== read_bag: every message decoded, valid beams built (fastest of 3)"
./target/release/examples/read_bag "$tmp/large.mcap" 3
echo "== read_bag: peak memory"
peak ./target/release/examples/read_bag "$tmp/large.mcap" 1
echo "== orchard info: one pass, peak memory"
peak ./target/release/orchard info "$tmp/large.mcap"
rm -f "$tmp/large.mcap"

./target/release/orchard --quiet --seed 42 lidar2d simulate --out "$tmp/sim"
python3 scripts/make-bags.py --sim "$tmp/sim" --patrol "$P" --out "$tmp"
ls -l "$tmp/patrol.mcap"
echo "== lidar2d run on patrol.mcap ($P scans): peak memory"
peak ./target/release/orchard --quiet lidar2d run --scans "$tmp/patrol.mcap" --out "$tmp/run"
if [ -n "${BEFORE:-}" ]; then
  S=${BEFORE_SCANS:-10000}
  rm -f "$tmp/patrol.mcap"
  python3 scripts/make-bags.py --sim "$tmp/sim" --patrol "$S" --out "$tmp"
  ls -l "$tmp/patrol.mcap"
  for bin in "$BEFORE" ./target/release/orchard; do
    echo "== $bin lidar2d run on patrol.mcap ($S scans): peak memory"
    peak "$bin" --quiet lidar2d run --scans "$tmp/patrol.mcap" --out "$tmp/run-$(basename "$(dirname "$bin")")" --force
  done
  for f in poses.csv map.csv trees.csv rows.csv; do cmp "$tmp"/run-*/"$f" && echo "$f identical"; done
fi
