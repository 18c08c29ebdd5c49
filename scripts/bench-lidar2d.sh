#!/usr/bin/env bash
# The 2D LiDAR part of the benchmarks: the paper's Table 5 over 100 seeded runs per scene, the
# baselines on the paper and hard scenes, registration of the real BreezySLAM log, registration
# alone per scan on simulated runs, and the criterion benches (ICP per scan, LAPO-DBSCAN per run). Run from the project root.
set -euo pipefail
cargo build --release --quiet
cargo build --release --quiet --example lidar2d_timing
B=target/release/orchard
OUT=${OUT:-target/bench-lidar2d}
mkdir -p "$OUT"
RUNS=${RUNS:-100}
for scene in paper long hard; do
  echo "== $scene, lapo-dbscan, $RUNS runs"
  $B lidar2d evaluate --scene "$scene" --runs "$RUNS" --quiet --force --csv "$OUT/eval-$scene.csv"
done
# A second seed range, never looked at while choosing parameters.
RUNS2=${RUNS2:-100}
for scene in paper long hard; do
  echo "== $scene, lapo-dbscan, $RUNS2 runs from seed 1000"
  $B --seed 1000 lidar2d evaluate --scene "$scene" --runs "$RUNS2" --quiet --force --csv "$OUT/eval-$scene-1000.csv"
done
for scene in paper hard; do
  for method in dbscan lapo; do
    echo "== $scene, $method baseline, $RUNS runs"
    $B lidar2d evaluate --scene "$scene" --method "$method" --runs "$RUNS" --quiet
  done
done
EXP2=../shared/data/real/copyleft/scan2d/exp2.dat
if [ -f "$EXP2" ]; then
  echo "== exp2.dat registration (indoor log: row bands off)"
  $B lidar2d register --scans "$EXP2" --bands off --out "$OUT/exp2" --force
fi
# Registration alone (in process: no CSV parsing), the fastest of 5 repeats, ms per scan.
for run in "paper 42" "long 53" "long 81" "hard 42"; do
  echo "== registration alone, $run"
  target/release/examples/lidar2d_timing $run 5
done
cargo bench --bench lidar2d
