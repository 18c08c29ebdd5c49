#!/usr/bin/env bash
# Speed and memory benchmarks (not tests): builds in release, makes the medium synthetic orchard
# once, then times each stage. Figures go to BENCHMARKS.md by hand.
#   scripts/bench.sh            # everything
#   scripts/bench.sh clip       # one part: clip | process | ground | sweep | lidar2d | criterion
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
BIN=target/release/orchard
WORK=${BENCH_DIR:-target/bench}
mkdir -p "$WORK"
part=${1:-all}

timed() { # label, command...: wall time and peak memory of one run
  local label=$1; shift
  /usr/bin/time -f "$label: %e s wall, %U s user + %S s sys, %M KB peak RSS" "$@" >/dev/null
}

# The medium synthetic orchard (seed 1) as LAZ (synth's default), LAS and binary PLY.
for fmt in laz las ply; do
  dir="$WORK/medium-$fmt"; [ "$fmt" = laz ] && dir="$WORK/medium"
  if [ ! -f "$dir/cloud.$fmt" ]; then
    echo "making the medium synthetic orchard (seed 1) as $fmt..."
    timed "synth medium $fmt" $BIN synth --seed 1 --preset medium --format $fmt --out "$dir" --force --quiet
  fi
done
M="$WORK/medium"

if [ "$part" = all ] || [ "$part" = clip ]; then
  n=$($BIN info --json "$WORK/medium-las/cloud.las" | python3 -c 'import json,sys; print(json.load(sys.stdin)[0]["point_count"])')
  echo "medium orchard: $n points"
  for f in medium-las/cloud.las medium/cloud.laz medium-ply/cloud.ply; do
    cat "$WORK/$f" > /dev/null # page cache warm, as for every run after the first
    blocks="$WORK/$(dirname "$f")/blocks.shp" # each orchard with its own polygons
    for i in 1 2 3 4 5; do timed "clip $f run $i" $BIN clip --cloud "$WORK/$f" --blocks "$blocks" --out "$WORK/clip-out" --force --quiet; done
  done
fi
if [ "$part" = all ] || [ "$part" = process ]; then
  for i in 1 2 3; do timed "process cloud.las run $i" $BIN process --cloud "$WORK/medium-las/cloud.las" --blocks "$WORK/medium-las/blocks.shp" --out "$WORK/process" --force --quiet; done
fi
for p in ground sweep lidar2d; do
  if { [ "$part" = all ] || [ "$part" = $p ]; } && [ -x "scripts/bench-$p.sh" ]; then
    BENCH_DIR="$WORK" scripts/bench-$p.sh
  fi
done
if [ "$part" = all ] || [ "$part" = criterion ]; then
  cargo bench
fi
