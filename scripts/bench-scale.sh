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
# Orchards are made once under $BENCH_DIR (default target/bench) as LAS, seed 1.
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
    timed "synth $preset las" "$BIN" -q synth "${args[@]}" --seed 1 --format las --out "$dir" --force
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
if [ "$part" = tiled ]; then
  n=${1:-10}
  dir=$(orchard_las big)
  out="$WORK/tiled-$n"
  mkdir -p "$out"
  trap 'rm -rf "$out"' EXIT
  # Each tile is the big orchard shifted by 130 m in x (its extent is 120 m), block ids
  # prefixed with the tile; GPS time (bytes 20..28 of a format 3 record) is dropped.
  python3 - "$dir" "$out" "$n" <<'PY'
import json, struct, sys
import numpy as np
src, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
shift_m = 130.0
with open(f"{src}/cloud.las", "rb") as f:
    head = bytearray(f.read(375))
    (data_at,) = struct.unpack_from("<I", head, 96)
    assert head[104] == 3 and struct.unpack_from("<H", head, 105)[0] == 34, "expects LAS point format 3"
    f.seek(0)
    prefix = bytearray(f.read(data_at))
count = struct.unpack_from("<I", prefix, 107)[0]
scale_x = struct.unpack_from("<d", prefix, 131)[0]
prefix[104] = 2
struct.pack_into("<H", prefix, 105, 26)
struct.pack_into("<I", prefix, 107, count * n)
by_return = struct.unpack_from("<5I", prefix, 111)
struct.pack_into("<5I", prefix, 111, *[c * n for c in by_return])
max_x = struct.unpack_from("<d", prefix, 179)[0]
struct.pack_into("<d", prefix, 179, max_x + (n - 1) * shift_m)
step = int(round(shift_m / scale_x))
keep = np.r_[0:20, 28:34]
with open(f"{out}/cloud.las", "wb") as w:
    w.write(prefix)
    for t in range(n):
        with open(f"{src}/cloud.las", "rb") as f:
            f.seek(data_at)
            while True:
                buf = f.read(34 * (1 << 22))
                if not buf:
                    break
                rec = np.frombuffer(buf, dtype=np.uint8).reshape(-1, 34)[:, keep].copy()
                rec[:, 0:4].view("<i4")[:, 0] += t * step
                w.write(rec.tobytes())
g = json.load(open(f"{src}/blocks.geojson"))
def moved(c, dx):
    return [moved(v, dx) for v in c] if isinstance(c[0], list) else [c[0] + dx, *c[1:]]
feats = []
for t in range(n):
    for f in g["features"]:
        f2 = json.loads(json.dumps(f))
        f2["properties"]["block_id"] = f"T{t + 1:02d}-{f['properties']['block_id']}"
        f2["geometry"]["coordinates"] = moved(f["geometry"]["coordinates"], t * shift_m)
        feats.append(f2)
g["features"] = feats
json.dump(g, open(f"{out}/blocks.geojson", "w"))
PY
  ls -l "$out/cloud.las"
  timed "process big tiled x$n" "$BIN" -q process --cloud "$out/cloud.las" --blocks "$out/blocks.geojson" --out "$WORK/scale-out" --force
fi
