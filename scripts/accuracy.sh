#!/usr/bin/env bash
# Accuracy of the default `orchard process` on orchards with truth, one table row per orchard:
# our own synth (seeds and presets, including the harder flight) and the independent generator's
# orchards in ../shared/data/foreign/uav/ (settings are chosen on our synth and only reported there).
# The harder flights get a second row with the paper's method as this tool runs it
# (`--config configs/paper.toml --ground none`: the paper's colour rule, DBSCAN, RANSAC, no
# radius prior, no ground handling), to check the default never falls below it.
#
# Usage: scripts/accuracy.sh [WORKDIR] [-- extra process flags, e.g. --ground none]
#   WORKDIR (default: a temporary folder) keeps the generated orchards and runs, so a second call
#   reuses the orchards. Needs jq. ORCHARD=path/to/binary scores that binary instead of building;
#   EVALUATOR=path/to/binary scores with another build's `evaluate` (e.g. a new one on an old run).
#
# Columns: P, R, F1 over all yield apples; P, R, F1 over apples >= 25 % seen; radius MAE (mm);
# R^2 of the block mass (line truth ~ estimate) against the seen-crop mass (mass_visible25_kg)
# and against the full harvest.
# A second table says which part makes the block masses disagree with the seen crop: the R^2
# against it of block masses rebuilt from the parts that `evaluate` splits them into (A matched
# apples >= 25 % seen, A* the same at their true mass, B matched apples < 25 % seen, C false
# positives, D missed apples >= 25 % seen; `mass_parts` of `evaluate --json`).
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-}
[[ $# -gt 0 ]] && shift
[[ "${1:-}" == "--" ]] && shift
extra=("$@")
if [[ -z "$work" ]]; then
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
fi
mkdir -p "$work"
if [[ -n "${ORCHARD:-}" ]]; then
    B=$ORCHARD # a binary given by the caller (e.g. an older build to compare with)
else
    cargo build --release --quiet
    B=./target/release/orchard
fi

# The harder flight of our synth: coarse (1.5-2.5 points/cm^2, spacing 6-8 mm), noisy (5-7 mm),
# leafy, immature colour, low sun and wind smear, reddish-brown bark on most trees and low bark
# limbs of apple-like radius (the `hard` preset, crates/orchard-synth/src/hard.rs, tile/wood.rs).
synth_sets=(
    "synth medium seed 5|--preset medium --seed 5"
    "synth medium seed 7|--preset medium --seed 7"
    "synth small seed 11|--preset small --seed 11"
    "synth hard seed 5|--preset medium --hard --seed 5"
    "synth hard seed 7|--preset medium --hard --seed 7"
)
foreign=../shared/data/foreign/uav

row() { # name truth_dir run_dir
    jq -r --arg n "$1" '
      def f(x): if x == null then "–" else (x * 1000 | round / 1000 | tostring) end;
      def mm(x): if x == null then "–" else (x * 10000 | round / 10 | tostring) end;
      "| \($n) | \(f(.all.precision)) | \(f(.all.recall)) | \(f(.all.f1)) | \(f(.visible25.precision)) | \(f(.visible25.recall)) | \(f(.visible25.f1)) | \(mm(.radius_mae_m)) | \(f(.mass_vs_visible25.r2_linear)) | \(f(.mass_vs_harvest.r2_linear)) |"
    ' "$3/eval.json"
}

run_one() { # name truth_dir cloud blocks [process flags instead of the extra ones]
    local name=$1 truth=$2 cloud=$3 blocks=$4
    shift 4
    local flags=("${extra[@]}")
    [[ $# -gt 0 ]] && flags=("$@")
    local out="$work/run-${name//[^A-Za-z0-9]/_}"
    $B --quiet --force process --cloud "$cloud" --blocks "$blocks" --out "$out" "${flags[@]}" >/dev/null
    ${EVALUATOR:-$B} --quiet evaluate --truth "$truth" --apples "$out/apples.csv" --blocks "$out/blocks.csv" --json >"$out/eval.json"
    row "$name" "$truth" "$out"
    runs+=("$name|$out")
}
runs=()

echo "| orchard | P all | R all | F1 all | P ≥25 % | R ≥25 % | F1 ≥25 % | radius MAE mm | mass R² vs seen | mass R² vs harvest |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for s in "${synth_sets[@]}"; do
    name=${s%%|*}
    read -r -a flags <<<"${s#*|}"
    dir="$work/${name// /_}"
    [[ -f "$dir/harvest.csv" ]] || $B --quiet --force synth "${flags[@]}" --out "$dir" >/dev/null
    run_one "$name" "$dir" "$dir/cloud.laz" "$dir/blocks.shp"
    if [[ $name == *hard* ]]; then
        run_one "$name, paper's method" "$dir" "$dir/cloud.laz" "$dir/blocks.shp" \
            --config configs/paper.toml --ground none
    fi
done
for set in small_3001 medium_3003; do
    dir="$foreign/$set"
    if [[ ! -f "$dir/cloud.laz" ]]; then
        echo "| foreign $set | (missing: $dir) |"
        continue
    fi
    run_one "foreign $set" "$dir" "$dir/cloud.laz" "$dir/blocks.shp"
done

echo
echo "| orchard | R² A+B+C (estimate) | A*+B+C (true radii) | A+B (no false positives) | A+C (no weakly seen) | A (seen matched only) | A+B+C+D (misses added) |"
echo "|---|---|---|---|---|---|---|"
for r in "${runs[@]}"; do
    jq -r --arg n "${r%%|*}" '
      def f(x): if x == null then "–" else (x * 1000 | round / 1000 | tostring) end;
      .mass_parts.r2_vs_visible25 as $m
      | "| \($n) | \(f($m.detections)) | \(f($m.true_radii)) | \(f($m.no_false_positives)) | \(f($m.no_weakly_seen)) | \(f($m.seen_matched_only)) | \(f($m.misses_added)) |"
    ' "${r#*|}/eval.json"
done
