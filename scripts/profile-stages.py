#!/usr/bin/env python3
"""Per-stage CPU shares of an `orchard process` run from a `perf record --call-graph dwarf` file.

Each sample goes to the first stage (leaf frame first) whose function names match; the shares
times the run's CPU time (user + sys) give seconds per stage. Used by
`scripts/bench-scale.sh stages`; the figures go to BENCHMARKS.md by hand.
    scripts/profile-stages.py perf.data
"""
import collections
import subprocess
import sys

# (stage, substrings of a frame's function name); the first frame, leaf first, that matches
# any rule decides. Inlined code is named after the function it was inlined into, so DBSCAN's
# grid passes (inlined into the detector's pass loop) count as "detect: DBSCAN".
RULES = [
    ("unseen: sample sort + copy", ["CanopySample::points", "point_order::sorted_points"]),
    ("unseen: model", ["unseen::estimate_block", "Hedge::from_sample", "estimate_unseen"]),
    ("detect: order sort", ["point_order::sort_points"]),
    ("detect: DBSCAN", ["dbscan_cells", "cluster::dbscan", "RadiusGrid", "Detector::run"]),
    ("detect: k-means split", ["kmeans::kmeans", "split_parts", "lloyd"]),
    ("detect: RANSAC, refine, tests", ["fit_sphere", "fit_part", "refine_geometric",
                                       "candidate::", "detect::prior", "detect::refit"]),
    ("detect: other", ["detect_block", "Detector", "detect::", "detect_blocks"]),
    ("clip: canopy sample", ["CanopySample", "unseen::sample::", "merge_all"]),
    ("clip: merge partials", ["clip::merge"]),
    ("clip: colour filter", ["is_red", "colour::"]),
    ("clip: locate block", ["BlockIndex", "BlockShape"]),
    ("clip: local-ground raster", ["LowRaster"]),
    ("read + decode (+ clip loop)", ["clip_records", "clip_slice", "clip_chunks", "clip::",
                                     "records::", "las::", "laz::", "reader::"]),
    ("write outputs", ["process::write", "process::plot", "orchard_plot", "write::", "png",
                       "deflate", "miniz", "serde_json", "csv::"]),
    ("drop low red points", ["drop_low", "GroundSurface"]),
]


# Stages that call shared helpers (the canonical sort): decided by an ancestor frame first.
ANCESTORS = [
    ("unseen: sample sort + copy", "CanopySample::points"),
    ("unseen: sample sort + copy", "point_order::sorted_points"),
]


def main() -> None:
    out = subprocess.run(["perf", "script", "-i", sys.argv[1], "-F", "ip,sym"],
                         capture_output=True, text=True, check=True).stdout
    counts: collections.Counter = collections.Counter()
    total = 0
    stack: list = []

    def flush() -> None:
        nonlocal total
        if not stack:
            return
        total += 1
        # a stage named by an ancestor wins over a shared helper at the leaf (the sort)
        for stage, anchor in ANCESTORS:
            if any(anchor in frame for frame in stack):
                counts[stage] += 1
                return
        for frame in stack:
            for stage, subs in RULES:
                if any(s in frame for s in subs):
                    counts[stage] += 1
                    return
        counts["other (allocator, kernel, runtime)"] += 1

    for line in out.splitlines():
        if not line.strip():
            flush()
            stack = []
            continue
        parts = line.strip().split(None, 1)
        stack.append(parts[1] if len(parts) > 1 else "")
    flush()
    for stage, n in sorted(counts.items(), key=lambda kv: -kv[1]):
        print(f"{100 * n / total:5.1f} %  {stage}")
    print(f"({total} samples)")


if __name__ == "__main__":
    main()
