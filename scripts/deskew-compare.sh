#!/usr/bin/env bash
# Deskewing on our simulated scenes: for each scene and seed, `orchard lidar2d simulate` (1000
# beams a scan, as the bag fixtures), written as one MCAP by scripts/make-bags.py twice: as
# simulated (every beam of a scan cast from one pose, while the bag's time_increment claims a
# 0.1 s sweep) and swept (`--sweep`: beam i as if taken i/n of the way to the next scan's pose).
# Each is run with and without --deskew; the trees and poses are scored against the simulator's
# truth: matched trees (nearest truth within 0.5 m), mean tree-centre error, pose RMS.
#
#   scripts/deskew-compare.sh [SEEDS...]     (default seeds 42 43 44; scenes paper long hard)
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${*:-42 43 44}
cargo build --release --quiet
bin=./target/release/orchard
tmp=$(mktemp -d "${TMPDIR:-/tmp}/deskew.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
score() { # truth folder, run folder
  python3 - "$1" "$2" <<'PY'
import csv, math, sys
t, r = sys.argv[1], sys.argv[2]
rows = lambda p: list(csv.DictReader(open(p)))
truth = [(float(x['x']), float(x['y'])) for x in rows(f'{t}/truth_trees.csv')]
found = [(float(x['x']), float(x['y'])) for x in rows(f'{r}/trees.csv')]
errs = []
for f in found:
    d = min(math.dist(f, q) for q in truth)
    if d <= 0.5:
        errs.append(d)
tp = {x['frame']: (float(x['x']), float(x['y'])) for x in rows(f'{t}/truth_poses.csv')}
pe = [math.dist(tp[x['frame']], (float(x['x']), float(x['y']))) for x in rows(f'{r}/poses.csv')]
print(f"{len(errs)}/{len(truth)} matched, {len(found) - len(errs)} false, centre error "
      f"{1000 * sum(errs) / max(len(errs), 1):.1f} mm, pose RMS "
      f"{1000 * math.sqrt(sum(e * e for e in pe) / len(pe)):.1f} mm")
PY
}
for scene in paper long hard; do
  for seed in $seeds; do
    d="$tmp/$scene-$seed"
    $bin --quiet --config tests/data/bags/sim.toml --seed "$seed" lidar2d simulate --scene "$scene" --out "$d/sim" > /dev/null
    n=$(($(cut -d, -f1 "$d/sim/truth_poses.csv" | tail -1) + 1))
    for kind in plain sweep; do
      flag=(); [ "$kind" = sweep ] && flag=(--sweep)
      python3 scripts/make-bags.py --sim "$d/sim" --patrol "$n" "${flag[@]}" --out "$d/$kind"
      for desk in off on; do
        extra=(); [ "$desk" = on ] && extra=(--deskew)
        $bin --quiet --config tests/data/bags/sim.toml --seed "$seed" lidar2d run \
          --scans "$d/$kind/patrol.mcap" "${extra[@]}" --out "$d/$kind-$desk" > /dev/null 2>&1
        echo "$scene seed $seed, $kind scans, deskew $desk: $(score "$d/sim" "$d/$kind-$desk")"
      done
    done
  done
done
