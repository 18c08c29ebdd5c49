#!/usr/bin/env bash
# Regenerates the committed bag fixtures in tests/data/bags/ from our own simulated run (the paper
# scene, seed 42, 1000 beams a scan: tests/data/bags/sim.toml), with scripts/make-bags.py.
# Needs Python with `pip install rosbags mcap zstandard lz4`; the tests need only the committed
# fixtures.
#
#   scripts/make-bags.sh
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --quiet
out=tests/data/bags
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
./target/release/orchard --quiet --config "$out/sim.toml" --seed 42 lidar2d simulate --out "$tmp/sim"
python3 scripts/make-bags.py --sim "$tmp/sim" --out "$tmp/bags"
rm -rf "$out/paper_db3" "$out/bad"
cp -r "$tmp/bags/." "$out/"
du -ah "$out" | sort -k2
