#!/usr/bin/env bash
# Bag reading speed and memory: writes a large uncompressed MCAP of synthetic 2000-beam LaserScans
# (with intensities; N messages, default 66000 = about 1.06 GB) with scripts/make-bags.py, then
#  - streams it through the bag reader, decoding every message (examples/read_bag.rs): messages/s;
#  - `orchard info` on it under /usr/bin/time: wall time and peak memory (max RSS) of one pass;
#  - the reader example under /usr/bin/time: peak memory of the decoding pass.
# The bag is deleted at the end. Needs Python with rosbags (see scripts/make-bags.py).
#
#   scripts/bench-bags.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-66000}
cargo build --release --quiet
cargo build --release --quiet --example read_bag
tmp=$(mktemp -d "${TMPDIR:-/tmp}/bench-bags.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
python3 scripts/make-bags.py --large "$N" --out "$tmp"
ls -l "$tmp/large.mcap"
echo "== read_bag: every message decoded, valid beams built (fastest of 3)"
./target/release/examples/read_bag "$tmp/large.mcap" 3
echo "== read_bag: peak memory"
/usr/bin/time -f "wall %e s, user %U s, sys %S s, max RSS %M kB" ./target/release/examples/read_bag "$tmp/large.mcap" 1
echo "== orchard info: one pass, peak memory"
/usr/bin/time -f "wall %e s, user %U s, sys %S s, max RSS %M kB" ./target/release/orchard info "$tmp/large.mcap" | tail -3
