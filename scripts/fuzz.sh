#!/usr/bin/env bash
# Runs one fuzz target of fuzz/ (see fuzz/README.md) with AFL++ for SECONDS seconds:
#
#   scripts/fuzz.sh TARGET SECONDS     TARGET: las ply shapefile geojson gpkg_wkb scan_csv bag, or all
#
# Installs cargo-afl when it is missing and builds AFL++ with it once (`cargo afl config
# --build`). The inputs are the generated seeds (fuzz/seeds/TARGET, from fuzz/make-seeds.sh), the
# saved corpus (fuzz/corpus/TARGET) and, unless FUZZ_SHARED=0, the small files of
# ../shared/data/real that the target reads (never copied into the repository). AFL's state goes
# to fuzz/out/TARGET (not committed). Each crash or hang found is copied to
# fuzz/regressions/TARGET/, named by its hash, where tests/fuzz_regressions.rs replays it,
# unless it was made from a shared file (fuzz/own_inputs.py): that one stays in fuzz/out, and
# its cause gets a synthetic test instead.
# FUZZ_NICE sets the fuzzer's niceness (default 19: it yields to everything else).
# FUZZ_SAVE_CORPUS=1 replaces fuzz/corpus/TARGET by the run's queue, minimised with afl-cmin.
# Prints one line per target: executions, coverage (AFL's bitmap share and edges), crashes,
# hangs. Before fuzzing, every saved input is replayed through the instrumented binary (overflow
# checks on); one that fails makes the run fail. Exits 1 then, or when the fuzzing found a new
# crash or hang (FUZZ_NEW_CRASHES_FAIL=0, FUZZ_HANGS_FAIL=0: reported and kept only, as CI does:
# what a 30-s run finds differs from run to run, and a slow machine can time out an input that
# is merely slow; the replay of the saved inputs is what CI holds fixed).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
targets=(las ply shapefile geojson gpkg_wkb scan_csv bag)
[ $# -eq 2 ] || { echo "usage: scripts/fuzz.sh TARGET|all SECONDS" >&2; exit 2; }
want=$1
secs=$2
if [ "$want" = all ]; then run=("${targets[@]}"); else run=("$want"); fi
for t in "${run[@]}"; do
  [[ " ${targets[*]} " == *" $t "* ]] || { echo "unknown target $t (one of: ${targets[*]})" >&2; exit 2; }
done

export PATH="$HOME/.cargo/bin:$PATH"
if ! cargo afl --version >/dev/null 2>&1; then
  echo "installing cargo-afl"
  cargo install --quiet --locked cargo-afl
fi
# AFL++ itself, built from the source cargo-afl ships (once per cargo-afl version).
if ! cfg=$(cargo afl config --build 2>&1) && ! grep -q "already built" <<<"$cfg"; then
  echo "$cfg" >&2
  exit 1
fi
(cd fuzz && cargo afl build --release --quiet --bins)

# AFL's start-up checks that a shared or container machine cannot satisfy.
export AFL_SKIP_CPUFREQ=1 AFL_NO_AFFINITY=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1
export AFL_NO_UI=1 AFL_SKIP_CRASHES=1 AFL_IGNORE_SEED_PROBLEMS=1
scratch=$(mktemp -d "${FUZZ_TMP:-/dev/shm}/orchard-fuzz.XXXXXX" 2>/dev/null || mktemp -d)
trap 'rm -rf "$scratch"' EXIT
export TMPDIR=$scratch

shared=../shared/data/real
small() { find "$@" -maxdepth 1 -type f -size -64k 2>/dev/null || true; }

# Fills folder $2 with the inputs of target $1.
gather() {
  local t=$1 in=$2 f
  mkdir -p "$in"
  for d in "fuzz/seeds/$t" "fuzz/corpus/$t" "fuzz/regressions/$t"; do
    [ -d "$d" ] && find "$d" -type f -exec cp {} "$in/" \;
  done
  [ "${FUZZ_SHARED:-1}" = 1 ] && [ -d "$shared" ] || return 0
  case $t in
    las) for f in $(small "$shared/las" "$shared/las_formats" "$shared/las_broken"); do cp "$f" "$in/shared-$(basename "$f")"; done ;;
    ply) for f in $(small "$shared/ply"); do cp "$f" "$in/shared-$(basename "$f")"; done ;;
    geojson) for f in $(small "$shared/vector" | grep -E '\.(geo)?json$'); do cp "$f" "$in/shared-$(basename "$f")"; done ;;
    scan_csv) for f in $(small "$shared/scan2d"); do cp "$f" "$in/shared-$(basename "$f")"; done ;;
    shapefile)
      # The target's input: the .shp's length (u16, little-endian), the .shp, then the .dbf.
      for f in $(small "$shared/vector" | grep '\.shp$'); do
        local n dbf=${f%.shp}.dbf
        n=$(stat -c %s "$f")
        { printf "\\x$(printf %02x $((n & 255)))\\x$(printf %02x $((n >> 8)))"; cat "$f"; [ -f "$dbf" ] && cat "$dbf"; } > "$in/shared-$(basename "$f").seed"
      done ;;
    bag) for f in $(small tests/data/bags/bad); do cp "$f" "$in/fixture-$(basename "$f")"; done ;;
  esac
}

# Replaces fuzz/corpus/$1 by the queue $2 minimised with afl-cmin, leaving out every input
# made from a shared file (fuzz/own_inputs.py): the shared data is never copied into the
# repository.
save_corpus() {
  local t=$1 queue=$2 keep=fuzz/out/$1/cmin-in min=fuzz/out/$1/cmin-out cmin
  cmin=$(ls "$HOME"/.local/share/afl.rs/rustc-"$(rustc --version | awk '{print $2}')"-*/afl.rs-*/afl/bin/afl-cmin.bash 2>/dev/null | tail -1)
  [ -n "$cmin" ] || { echo "$t: afl-cmin.bash not found; corpus not saved" >&2; return 0; }
  mkdir -p "$keep"
  python3 fuzz/own_inputs.py "$queue" "$queue"/id:* | while read -r f; do cp "$f" "$keep/"; done
  rm -rf "$min"
  AFL_SKIP_BIN_CHECK=1 "$cmin" -i "$keep" -o "$min" -m 2048 -t 2000 -- "fuzz/target/release/$t" 2>&1 | tr "\r" "\n" | grep -v Processing > "fuzz/out/$t/cmin.log" || true
  if [ -d "$min" ] && [ -n "$(ls -A "$min")" ]; then
    rm -rf "fuzz/corpus/$t"
    mkdir -p "fuzz/corpus/$t"
    for f in "$min"/*; do cp "$f" "fuzz/corpus/$t/$(sha256sum "$f" | cut -c1-16)"; done
    echo "$t: corpus of $(ls "fuzz/corpus/$t" | wc -l) inputs ($(du -sh "fuzz/corpus/$t" | cut -f1)) saved in fuzz/corpus/$t"
  else
    echo "$t: afl-cmin kept nothing; corpus not saved" >&2
  fi
}

status=0
for t in "${run[@]}"; do
  out=fuzz/out/$t
  in=$scratch/in-$t
  gather "$t" "$in"
  rm -rf "$out"
  mkdir -p "$out"
  # Every saved input (seeds, corpus, regressions, small shared files) through the instrumented
  # binary first, one process each, under the fuzzer's limits: this build has overflow checks
  # and debug assertions, so it catches what the release replay (tests/fuzz_regressions.rs)
  # cannot. A failure here is a regression and always fails the run.
  replayed=0 replay_failed=0
  for f in "$in"/*; do
    [ -f "$f" ] || continue
    replayed=$((replayed + 1))
    if ! (ulimit -v 2097152; timeout 20 "fuzz/target/release/$t" < "$f" > /dev/null 2> "$out/replay.err"); then
      replay_failed=$((replay_failed + 1))
      echo "$t: saved input $(basename "$f") fails: $(grep -m1 -E 'panicked at|memory allocation' "$out/replay.err" || echo 'killed or timed out')" >&2
    fi
  done
  echo "$t: $replayed saved inputs replayed, $replay_failed failed"
  [ "$replay_failed" -gt 0 ] && status=1
  # nice: the fuzzer shares the machine with builds and tests (FUZZ_NICE, default 19).
  nice -n "${FUZZ_NICE:-19}" cargo afl fuzz -i "$in" -o "$out" -V "$secs" -m 2048 -t 2000 \
    "fuzz/target/release/$t" > "$out/afl.log" 2>&1 || true
  stats=$out/default/fuzzer_stats
  if [ ! -f "$stats" ]; then
    echo "$t: afl-fuzz did not start; see $out/afl.log" >&2
    tail -20 "$out/afl.log" >&2
    status=1
    continue
  fi
  get() { awk -F' *: *' -v k="$1" '$1 == k { print $2 }' "$stats"; }
  found=0
  failing=0
  shared_only=0
  # the crashes and hangs made from our own seeds, in one pass over the queue's lineage
  own=$(python3 fuzz/own_inputs.py "$out/default/queue" "$out/default"/crashes/id:* "$out/default"/hangs/id:* 2>/dev/null || true)
  for kind in crashes hangs; do
    for f in "$out/default/$kind"/id:*; do
      [ -f "$f" ] || continue
      found=$((found + 1))
      if { [ "$kind" = crashes ] && [ "${FUZZ_NEW_CRASHES_FAIL:-1}" = 1 ]; } || { [ "$kind" = hangs ] && [ "${FUZZ_HANGS_FAIL:-1}" = 1 ]; }; then
        failing=$((failing + 1))
      fi
      # Kept as a regression input only when made from the repository's own seeds (never a
      # copy of shared data): make a synthetic test for the others.
      grep -qxF "$f" <<<"$own" || { shared_only=$((shared_only + 1)); continue; }
      mkdir -p "fuzz/regressions/$t"
      cp "$f" "fuzz/regressions/$t/$kind-$(sha256sum "$f" | cut -c1-16)"
    done
  done
  echo "$t: $(get execs_done) execs in $(get run_time) s ($(get execs_per_sec)/s), coverage $(get bitmap_cvg) of the map ($(get edges_found) of $(get total_edges) edges), corpus $(get corpus_count), crashes $(get saved_crashes), hangs $(get saved_hangs)"
  if [ "$found" -gt 0 ]; then
    echo "$t: $found crash/hang input(s), $((found - shared_only)) copied to fuzz/regressions/$t/ ($shared_only made from shared files stay in $out only)" >&2
  fi
  [ "$failing" -gt 0 ] && status=1
  if [ "${FUZZ_SAVE_CORPUS:-0}" = 1 ]; then
    save_corpus "$t" "$out/default/queue"
  fi
done
exit $status
