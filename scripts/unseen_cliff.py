#!/usr/bin/env python3
"""Where the detection cliff lies, per block, against the canopy's ray depths: reads the output of
`cargo run --release --example unseen_depths -- CLOUD BLOCKS TRUTH_APPLES.csv APPLES.csv` (its
TRU, DET and RAY lines) and prints, per block, the empirical cliff d50 (the shallowest 2-cm depth
bin of truth apples' fronts, with at least 5 apples, in which fewer than half have >= 25 % of their
surface seen), the ray depths l50 and l75 (quantiles of the canopy points' depths) and the share of
detected apples deeper than 0.48 * l75 (the cliff on our synth); then, pooled, how well d50
follows l50 and l75 (R² and mean ratio).

    scripts/unseen_cliff.py DUMP.txt [DUMP.txt ...]

Plain Python 3, no packages."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from unseen_score import r2  # noqa: E402


def parse(path):
    blocks = {}
    for line in open(path):
        t = line.split()
        if len(t) < 2 or t[0] not in ("TRU", "DET", "RAY"):
            continue
        b = blocks.setdefault(t[1], {})
        if t[0] == "TRU":
            b["tru"] = [tuple(map(float, x.split(":"))) for x in t[3:]]
        elif t[0] == "DET":
            b["det"] = [float(x.split(":")[0]) for x in t[2:]]
        else:
            b["ray"] = [float(x) for x in t[2:]]  # percentiles 1..99
    return {k: v for k, v in blocks.items() if {"tru", "det", "ray"} <= v.keys()}


def cliff(tru):
    """Centre of the shallowest 2-cm bin (1-cm steps) where under half the apples are seen."""
    for i in range(40):
        lo = i * 0.01
        sel = [v for d, _, v in tru if lo <= d < lo + 0.02]
        if len(sel) >= 5 and sum(v >= 0.25 for v in sel) / len(sel) < 0.5:
            return lo + 0.01
    return None


def main(paths):
    if not paths:
        sys.exit(__doc__)
    rows = []
    for path in paths:
        for bid, b in parse(path).items():
            d50 = cliff(b["tru"])
            l50, l75 = b["ray"][49], b["ray"][74]
            deep = sum(d > 0.48 * l75 for d in b["det"]) / max(len(b["det"]), 1)
            shown = "-" if d50 is None else f"{d50:.2f}"
            print(f"{path} {bid}: d50 {shown} m, l50 {l50:.3f}, l75 {l75:.3f}, "
                  f"detected deeper than 0.48 l75: {100 * deep:.0f} %")
            if d50 is not None:
                rows.append((d50, l50, l75, deep))
    d = [r[0] for r in rows]
    print(f"blocks with a cliff: {len(rows)}; d50 {min(d):.2f}-{max(d):.2f} m")
    for k, name in ((1, "l50"), (2, "l75")):
        x = [r[k] for r in rows]
        ratio = sum(a / b for a, b in zip(d, x)) / len(x)
        print(f"d50 against {name}: R² {r2(x, d):.2f}, mean d50/{name} {ratio:.2f}")
    deep = [r[3] for r in rows]
    print(f"detected deeper than 0.48 l75: {100 * min(deep):.0f}-{100 * max(deep):.0f} % of a block")


if __name__ == "__main__":
    main(sys.argv[1:])
