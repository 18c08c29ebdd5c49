#!/usr/bin/env python3
"""Scores the whole-crop estimate of `orchard process` against a harvest (no harvest data is used
by the estimate itself): R² of a linear fit and relative bias of mass_kg and mass_total_kg against
the harvest's mass_kg, leave-one-out R² of a through-origin calibration, and how many blocks'
95 % interval covers the harvest, and per block how the estimated seen share follows the true one.

    scripts/unseen_score.py HARVEST.csv BLOCKS.csv [HARVEST.csv BLOCKS.csv ...]

Several pairs are pooled (e.g. three synthetic seeds). Plain Python 3, no packages."""
import csv
import math
import sys


def r2(x, y):
    n = len(x)
    mx, my = sum(x) / n, sum(y) / n
    sxy = sum((a - mx) * (b - my) for a, b in zip(x, y))
    sxx = sum((a - mx) ** 2 for a in x)
    syy = sum((b - my) ** 2 for b in y)
    return sxy * sxy / (sxx * syy) if sxx > 0 and syy > 0 else float("nan")


def slope(x, y):
    mx, my = sum(x) / len(x), sum(y) / len(y)
    return sum((a - mx) * (b - my) for a, b in zip(x, y)) / sum((a - mx) ** 2 for a in x)


def loo_origin_r2(x, y):
    """R² (1 - SSE/SST) of leave-one-out predictions of a through-origin fit y = k x."""
    pred = []
    for i in range(len(x)):
        sxy = sum(a * b for j, (a, b) in enumerate(zip(x, y)) if j != i)
        sxx = sum(a * a for j, a in enumerate(x) if j != i)
        pred.append(sxy / sxx * x[i])
    my = sum(y) / len(y)
    sse = sum((p - b) ** 2 for p, b in zip(pred, y))
    sst = sum((b - my) ** 2 for b in y)
    return 1 - sse / sst


def main(args):
    if len(args) < 2 or len(args) % 2:
        sys.exit(__doc__)
    seen, total, lo, hi, truth, missing, ray_depth = [], [], [], [], [], [], []
    for harvest, blocks in zip(args[::2], args[1::2]):
        h = {r["block_id"]: float(r["mass_kg"]) for r in csv.DictReader(open(harvest))}
        for r in csv.DictReader(open(blocks)):
            if r["block_id"] not in h:
                continue
            if not r.get("mass_total_kg"):
                missing.append((r["block_id"], r.get("mass_total_note", "")))
                continue
            seen.append(float(r["mass_kg"]))
            total.append(float(r["mass_total_kg"]))
            lo.append(float(r["mass_total_lo_kg"]))
            hi.append(float(r["mass_total_hi_kg"]))
            truth.append(h[r["block_id"]])
            ray_depth.append(float(r["ray_depth_m"]) if r.get("ray_depth_m") else None)
    n = len(truth)
    print(f"blocks scored: {n}; without an estimate: {len(missing)} {missing}")
    for name, x in [("mass_kg", seen), ("mass_total_kg", total)]:
        bias = sum(x) / sum(truth) - 1
        print(
            f"{name:14s} R² {r2(x, truth):.3f}  relative bias {100 * bias:+.1f} %  "
            f"LOO through-origin R² {loo_origin_r2(x, truth):.3f}"
        )
    cover = sum(1 for a, b, t in zip(lo, hi, truth) if a <= t <= b)
    width = sum((b - a) / t for a, b, t in zip(lo, hi, truth)) / n
    print(f"95 % interval covers the harvest in {cover}/{n} blocks ({100 * cover / n:.0f} %), "
          f"mean width {100 * width:.0f} % of the harvest")
    share = [s / t for s, t in zip(seen, truth)]
    print(f"true seen share (detected mass / harvest) {min(share):.2f}-{max(share):.2f}")
    est = [s / m for s, m in zip(seen, total)]
    print(f"estimated seen share (mass_kg / mass_total_kg) {min(est):.2f}-{max(est):.2f}: "
          f"against the true one slope {slope(share, est):.2f}, R² {r2(share, est):.2f}")
    miss = [math.log(t / m) for t, m in zip(truth, total)]
    print(f"log(harvest / mass_total_kg) against the true seen share: slope "
          f"{slope(share, miss):.2f}, R² {r2(share, miss):.2f}")
    ray = [d for d in ray_depth if d is not None]
    if len(ray) == n:
        print(f"true seen share against ray_depth_m: R² {r2(ray, share):.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
