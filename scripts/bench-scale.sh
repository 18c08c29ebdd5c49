#!/usr/bin/env bash
# Scale benchmarks of issue 19 (not tests): time and peak memory of `clip` and `process` against
# the number of points and of blocks, and reading by block from COPC. One line per run on
# stdout (wall, user + sys CPU, peak RSS); the figures go to BENCHMARKS.md by hand.
#   scripts/bench-scale.sh points [PRESET...]  # tiny small medium paper big (big: paper × 16 rows,
#                                              # 105 M points, 3.6 GB as LAS; delete it after)
#   scripts/bench-scale.sh blocks [N...]       # the medium orchard's row cut into N blocks (1 10 100 1000)
#   scripts/bench-scale.sh copc [PRESET] [ID]  # index PRESET (default big), then one block
#                                              # (default R2-B07) from the COPC vs the LAS
#   scripts/bench-scale.sh stages [PRESET]     # CPU per stage of `process` (default medium):
#                                              # perf record --call-graph dwarf, then
#                                              # scripts/profile-stages.py
#   scripts/bench-scale.sh tiled [N]           # the big orchard tiled N times (default 10: 1.05·10⁹
#                                              # points) side by side in x, as LAS point format 2
#                                              # (26 bytes a point: 27 GB for 10 tiles), then
#                                              # `process` on it; the tiled files are deleted after
#   scripts/bench-scale.sh tiled-plan [N] [PRESET] [BLOCKS]  # PRESET (default big) tiled N
#                                              # times (default 10), then `plan` into tasks of
#                                              # ~BLOCKS blocks (default 250), the tasks one after
#                                              # another, `merge`, and the merged blocks.csv
#                                              # checked against the untiled run; deleted after
# Orchards are made once under $BENCH_DIR (default target/bench) as LAS, seed 1.
# `tiled` and `tiled-plan` need python3 with numpy (Debian: apt-get install python3-numpy).
set -euo pipefail
cd "$(dirname "$0")/.."
[ -n "${BIN:-}" ] || cargo build --release --quiet
BIN=${BIN:-target/release/orchard}
WORK=${BENCH_DIR:-target/bench}
mkdir -p "$WORK"
part=${1:-points}
shift || true

timed() { # label, command...: wall time, CPU time and peak memory of one run (its own
  # stderr goes to $WORK/last-stderr.txt, shown when it fails)
  local label=$1; shift
  if ! /usr/bin/time -o "$WORK/last-time.txt" -f "$label: %e s wall, %U s user + %S s sys, %M KB peak RSS" "$@" >/dev/null 2>"$WORK/last-stderr.txt"; then
    cat "$WORK/last-stderr.txt" >&2; return 1
  fi
  cat "$WORK/last-time.txt"
}

orchard_las() { # preset -> folder holding cloud.las and blocks.geojson (made when missing)
  local preset=$1 dir="$WORK/$1-las" args=(--preset "$1")
  [ "$preset" = big ] && args=(--preset paper --rows 16)
  if [ ! -f "$dir/cloud.las" ]; then
    # its time line goes to stderr: stdout is the folder
    timed "synth $preset las" "$BIN" -q synth "${args[@]}" --seed 1 --format las --out "$dir" --force >&2
  fi
  echo "$dir"
}

# The block polygons of DIR/blocks.geojson replaced by N equal slices of the row's oriented
# bounding rectangle (every point of the old blocks inside exactly one new block).
sliced_blocks() { # dir, n, out
  python3 - "$1/blocks.geojson" "$2" "$3" <<'PY'
import json, math, sys
src, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
g = json.load(open(src))
rings = [f["geometry"]["coordinates"][0][0] if f["geometry"]["type"] == "MultiPolygon"
         else f["geometry"]["coordinates"][0] for f in g["features"]]
p0, p1 = rings[0][0], rings[0][1]
ux, uy = p1[0] - p0[0], p1[1] - p0[1]
norm = math.hypot(ux, uy); ux, uy = ux / norm, uy / norm
pts = [c for r in rings for c in r]
u = [(c[0] - p0[0]) * ux + (c[1] - p0[1]) * uy for c in pts]
v = [-(c[0] - p0[0]) * uy + (c[1] - p0[1]) * ux for c in pts]
u0, u1, v0, v1 = min(u) - 0.01, max(u) + 0.01, min(v) - 0.01, max(v) + 0.01
xy = lambda a, b: [p0[0] + a * ux - b * uy, p0[1] + a * uy + b * ux]
feats = []
for i in range(n):
    a, b = u0 + (u1 - u0) * i / n, u0 + (u1 - u0) * (i + 1) / n
    ring = [xy(a, v0), xy(b, v0), xy(b, v1), xy(a, v1), xy(a, v0)]
    feats.append({"type": "Feature", "properties": {"block_id": f"S{i + 1:04d}", "cultivar": "Gala", "row": 1},
                  "geometry": {"type": "Polygon", "coordinates": [ring]}})
g["features"] = feats
json.dump(g, open(out, "w"))
PY
}

if [ "$part" = points ]; then
  [ $# -gt 0 ] || set -- tiny small medium paper big
  for preset in "$@"; do
    dir=$(orchard_las "$preset")
    n=$("$BIN" info --json "$dir/cloud.las" | python3 -c 'import json,sys; print(json.load(sys.stdin)[0]["point_count"])')
    cat "$dir/cloud.las" > /dev/null # page cache warm
    timed "clip $preset ($n points)" "$BIN" -q clip --cloud "$dir/cloud.las" --blocks "$dir/blocks.geojson" --out "$WORK/scale-out" --force
    timed "process $preset ($n points)" "$BIN" -q process --cloud "$dir/cloud.las" --blocks "$dir/blocks.geojson" --out "$WORK/scale-out" --force
  done
fi
if [ "$part" = blocks ]; then
  [ $# -gt 0 ] || set -- 1 10 100 1000
  dir=$(orchard_las medium)
  for n in "$@"; do
    sliced_blocks "$dir" "$n" "$WORK/blocks-$n.geojson"
    timed "process medium, $n blocks" "$BIN" -q process --cloud "$dir/cloud.las" --blocks "$WORK/blocks-$n.geojson" --out "$WORK/scale-out" --force
  done
fi
if [ "$part" = copc ]; then
  preset=${1:-big} id=${2:-R2-B07}
  dir=$(orchard_las "$preset")
  if [ ! -f "$dir/cloud.copc.laz" ]; then
    timed "index $preset" "$BIN" -q index --cloud "$dir/cloud.las" --out "$dir/cloud.copc.laz" --force
  fi
  for cloud in cloud.copc.laz cloud.las; do
    for cmd in clip process; do
      timed "$cmd $preset --only-blocks $id from $cloud" "$BIN" -q $cmd --cloud "$dir/$cloud" --blocks "$dir/blocks.geojson" --only-blocks "$id" --out "$WORK/scale-out" --force
    done
  done
fi
if [ "$part" = stages ]; then
  preset=${1:-medium}
  dir=$(orchard_las "$preset")
  cat "$dir/cloud.las" > /dev/null # page cache warm
  timed "process $preset" "$BIN" -q process --cloud "$dir/cloud.las" --blocks "$dir/blocks.geojson" --out "$WORK/scale-out" --force
  perf record -q -F 700 --call-graph dwarf,16384 -o "$WORK/perf-stages.data" "$BIN" -q process --cloud "$dir/cloud.las" --blocks "$dir/blocks.geojson" --out "$WORK/scale-out" --force >/dev/null 2>&1
  python3 scripts/profile-stages.py "$WORK/perf-stages.data"
fi
# PRESET's orchard tiled N times side by side in x as LAS point format 2 into OUT (cloud.las,
# blocks.geojson); each tile is the orchard shifted by its extent + 10 m in x, block ids
# prefixed with the tile (T01-…, or T001-… from 100 tiles); GPS time (bytes 20..28 of a format
# 3 record) is dropped.
tile_orchard() { # preset, n, out
  local dir
  python3 -c 'import numpy' 2>/dev/null || { echo "tiling needs python3 with numpy (Debian: apt-get install python3-numpy)" >&2; return 1; }
  dir=$(orchard_las "$1")
  mkdir -p "$3"
  python3 - "$dir" "$3" "$2" <<'PY'
import json, struct, sys
import numpy as np
src, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
with open(f"{src}/cloud.las", "rb") as f:
    head = bytearray(f.read(375))
    (data_at,) = struct.unpack_from("<I", head, 96)
    assert head[104] == 3 and struct.unpack_from("<H", head, 105)[0] == 34, "expects LAS point format 3"
    f.seek(0)
    prefix = bytearray(f.read(data_at))
count = struct.unpack_from("<I", prefix, 107)[0]
scale_x = struct.unpack_from("<d", prefix, 131)[0]
max_x, min_x = struct.unpack_from("<2d", prefix, 179)
shift_m = float(np.ceil(max_x - min_x) + 10.0)
assert count * n < 2**32, "the legacy point count of LAS 1.2 holds at most 2^32 - 1"
prefix[104] = 2
struct.pack_into("<H", prefix, 105, 26)
struct.pack_into("<I", prefix, 107, count * n)
by_return = struct.unpack_from("<5I", prefix, 111)
struct.pack_into("<5I", prefix, 111, *[c * n for c in by_return])
struct.pack_into("<d", prefix, 179, max_x + (n - 1) * shift_m)
step = int(round(shift_m / scale_x))
keep = np.r_[0:20, 28:34]
# the records as format 2, converted once; each tile is them with x moved (LAS x is an int32
# at bytes 0..4 of a record)
with open(f"{src}/cloud.las", "rb") as f:
    f.seek(data_at)
    base = np.frombuffer(f.read(34 * count), dtype=np.uint8).reshape(-1, 34)[:, keep].copy()
base_x = base[:, 0:4].copy().view("<i4")[:, 0]
tile = base.copy()
with open(f"{out}/cloud.las", "wb") as w:
    w.write(prefix)
    for t in range(n):
        tile[:, 0:4].view("<i4")[:, 0] = base_x + t * step
        w.write(tile.data)
g = json.load(open(f"{src}/blocks.geojson"))
def moved(c, dx):
    return [moved(v, dx) for v in c] if isinstance(c[0], list) else [c[0] + dx, *c[1:]]
width = 2 if n < 100 else 3
feats = []
for t in range(n):
    for f in g["features"]:
        f2 = json.loads(json.dumps(f))
        f2["properties"]["block_id"] = f"T{t + 1:0{width}d}-{f['properties']['block_id']}"
        f2["geometry"]["coordinates"] = moved(f["geometry"]["coordinates"], t * shift_m)
        feats.append(f2)
g["features"] = feats
json.dump(g, open(f"{out}/blocks.geojson", "w"))
PY
  ls -l "$3/cloud.las"
}

if [ "$part" = tiled ]; then
  n=${1:-10}
  out="$WORK/tiled-$n"
  trap 'rm -rf "$out"' EXIT
  tile_orchard big "$n" "$out"
  timed "process big tiled x$n" "$BIN" -q process --cloud "$out/cloud.las" --blocks "$out/blocks.geojson" --out "$WORK/scale-out" --force
fi
# The tiled orchard run as a user runs a flight too big for one process: `plan` into tasks of
# about BLOCKS blocks, the tasks one after another (each line of the time is one task), then
# `merge`; the merged blocks.csv is checked against one `process` of the untiled orchard (every
# tile must hold its blocks' points; the other columns are compared and their differences
# printed). The tiled files are deleted after; `df` is printed before, during and after.
#   scripts/bench-scale.sh tiled-plan [N] [PRESET] [BLOCKS]   # default 10 big 250
if [ "$part" = tiled-plan ]; then
  n=${1:-10} preset=${2:-big} per_task=${3:-250}
  out="$WORK/tiled-$preset-$n"
  run="$WORK/tiled-$preset-$n-run"
  trap 'rm -rf "$out" "$run"' EXIT
  df -h "$WORK" | tail -1
  dir=$(orchard_las "$preset")
  timed "process $preset (untiled, for the check)" "$BIN" -q process --cloud "$dir/cloud.las" --blocks "$dir/blocks.geojson" --out "$WORK/tiled-base" --force
  start=$(date +%s)
  tile_orchard "$preset" "$n" "$out"
  echo "tiling: $(($(date +%s) - start)) s wall"
  df -h "$WORK" | tail -1
  blocks=$(python3 -c 'import json,sys; print(len(json.load(open(sys.argv[1]))["features"]))' "$out/blocks.geojson")
  tasks=$(((blocks + per_task - 1) / per_task))
  timed "plan $blocks blocks into $tasks tasks" "$BIN" -q plan --cloud "$out/cloud.las" --blocks "$out/blocks.geojson" --tasks "$tasks" --out "$run" --orchard "$BIN" --force
  python3 -c 'import csv,sys; [print(r["command"]) for r in csv.DictReader(open(sys.argv[1]))]' "$run/tasks.csv" > "$run/commands.txt"
  t=0
  while IFS= read -r cmd; do
    t=$((t + 1))
    timed "task $t of $tasks" sh -c "$cmd"
    df -h "$WORK" | tail -1
  done < "$run/commands.txt"
  timed "merge $tasks parts" "$BIN" -q merge --parts "$run"/parts/* --out "$run/merged" --force
  python3 - "$WORK/tiled-base/blocks.csv" "$run/merged/blocks.csv" "$n" <<'PY'
import csv, sys
base = {r["block_id"]: r for r in csv.DictReader(open(sys.argv[1]))}
merged = list(csv.DictReader(open(sys.argv[2])))
n = int(sys.argv[3])
print(f"merged blocks.csv: {len(merged)} blocks (expected {n} x {len(base)} = {n * len(base)})")
assert len(merged) == n * len(base), "block count"
exact = ["points_in_block", "red_points", "canopy_points"]
sums = {c: 0.0 for c in exact + ["apples", "mass_kg", "mass_total_kg"]}
diff = {}
for r in merged:
    b = base[r["block_id"].split("-", 1)[1]]
    for c in exact:
        assert r[c] == b[c], f"{r['block_id']}: {c} {r[c]} != {b[c]}"
    for c, v in r.items():
        if c != "block_id" and v != b[c]:
            diff[c] = diff.get(c, 0) + 1
    for c in sums:
        sums[c] += float(r[c] or 0)
for c, v in sums.items():
    one = sum(float(b[c] or 0) for b in base.values())
    rel = f", {100 * (v / (one * n) - 1):+.2f} %" if one else ""
    print(f"sum of {c}: {v:.3f} (untiled x {n}: {one * n:.3f}{rel})")
# a tile's block ids are prefixed, so their seeds (run seed + block id) differ from the
# untiled run's: the detections may differ a little, the points may not
print("columns differing from the untiled run (blocks):", diff or "none")
PY
  rm -rf "$out"
  df -h "$WORK" | tail -1
fi
