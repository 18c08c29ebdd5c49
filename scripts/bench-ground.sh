#!/usr/bin/env bash
# Ground filter speed (not a test): `orchard ground` on the medium synthetic orchard (LAS, LAZ,
# PLY), both passes, labels only and with a labelled LAS written; then the same job against the
# authors' Python package (scripts/csf-compare.sh, which sets up its virtual environment on first
# use) unless NO_PYTHON=1.
#   scripts/bench-ground.sh            (BENCH_DIR defaults to target/bench, made by scripts/bench.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
BIN=target/release/orchard
WORK=${BENCH_DIR:-target/bench}
RUNS=${RUNS:-5}
timed() { # label, command...
  local label=$1; shift
  /usr/bin/time -f "$label: %e s wall, %U s user + %S s sys, %M KB peak RSS" "$@" >/dev/null
}
for f in medium-las/cloud.las medium/cloud.laz medium-ply/cloud.ply; do
  [ -f "$WORK/$f" ] || { echo "missing $WORK/$f: run scripts/bench.sh first"; exit 1; }
  cat "$WORK/$f" > /dev/null
  for i in $(seq "$RUNS"); do
    timed "ground $f run $i" $BIN --quiet ground --cloud "$WORK/$f" --stats "$WORK/ground-stats.json" --force
  done
  timed "ground $f --out run 1" $BIN --quiet ground --cloud "$WORK/$f" --out "$WORK/ground-out.las" --force
done
if [ "${NO_PYTHON:-0}" != 1 ]; then
  ORCHARD=$BIN scripts/csf-compare.sh "$WORK/medium-las/cloud.las" --refine-threshold 0.2 --repeat 5 \
    | grep -E 'agreement|_s:|ratio'
fi
