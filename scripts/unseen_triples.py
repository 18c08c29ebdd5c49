#!/usr/bin/env python3
"""Weighs every 3 blocks of an orchard and scores the calibration's predictions of the others:
for each triple of blocks, `orchard calibrate --harvest` on those three alone, then how many of
the other blocks' harvests lie inside their 95 % prediction interval (`predictions.csv`,
role = predicted), and which model the calibration chose.

    scripts/unseen_triples.py ORCHARD_BINARY BLOCKS.csv HARVEST.csv [PREDICTOR]

PREDICTOR is mass_total_kg (default) or mass_kg. Plain Python 3, no packages."""
import csv
import itertools
import os
import re
import subprocess
import sys
import tempfile


def main(args):
    if len(args) not in (3, 4):
        sys.exit(__doc__)
    binary, est, harvest = args[:3]
    predictor = args[3] if len(args) == 4 else "mass_total_kg"
    h = {r["block_id"]: float(r["mass_kg"]) for r in csv.DictReader(open(harvest))}
    ids = [r["block_id"] for r in csv.DictReader(open(est)) if r["block_id"] in h]
    tmp = tempfile.mkdtemp()
    sheet, out = os.path.join(tmp, "three.csv"), os.path.join(tmp, "cal")
    inside = total = 0
    widths, by_model = [], {}
    for tri in itertools.combinations(ids, 3):
        with open(sheet, "w") as f:
            f.write("block_id,mass_kg\n" + "".join(f"{i},{h[i]}\n" for i in tri))
        r = subprocess.run([binary, "--quiet", "calibrate", "--estimates", est, "--harvest", sheet,
                            "--predictor", predictor, "--out", out, "--force"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            print("calibrate failed on", tri, r.stderr[:300])
            continue
        toml = open(os.path.join(out, "calibration.toml")).read()
        chosen = re.search(r'chosen = "([^"]+)"', toml).group(1)
        k = n = 0
        for row in csv.DictReader(open(os.path.join(out, "predictions.csv"))):
            if row["role"] != "predicted" or row["block_id"] not in h:
                continue
            lo, hi, t = float(row["lower_kg"]), float(row["upper_kg"]), h[row["block_id"]]
            n += 1
            k += lo <= t <= hi
            widths.append((hi - lo) / 2 / t)
        inside += k
        total += n
        m = by_model.setdefault(chosen, [0, 0, 0])
        m[0] += 1
        m[1] += k
        m[2] += n
    widths.sort()
    print(f"{predictor}: {inside}/{total} predictions inside their 95 % interval "
          f"({100 * inside / total:.1f} %), median half-width {100 * widths[len(widths) // 2]:.0f} % "
          f"of the harvest")
    for name, (t, k, n) in sorted(by_model.items()):
        print(f"  chosen {name}: {t} triples, {k}/{n} inside ({100 * k / n:.1f} %)")


if __name__ == "__main__":
    main(sys.argv[1:])
