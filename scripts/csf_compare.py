#!/usr/bin/env python3
"""Compare `orchard ground` with the authors' CSF (PyPI package `cloth-simulation-filter`).

Runs both on the same cloud with the same parameters and reports label agreement (ground vs
not ground), the confusion table and, optionally, agreement of both with a truth. Coordinates
are multiplied by --unit-m before the Python CSF sees them, exactly as orchard does internally,
so both simulate in metres with the same constants.

Timing (--repeat N, best of N for every figure) compares the same job on both sides: read the
LAS file, filter, produce per-point labels.
- orchard: the whole `orchard --quiet ground --cloud C` run (process start, both passes over
  the file, cloth, labels counted; no output file), CPU = user + system of the child process.
- Python: laspy read + coordinate array, CSF (setPointCloud + do_filtering), and turning the
  package's ground index list into a per-point label array, each timed (wall and CPU of this
  process); the figures are reported per part and summed.
Ratios are given against the Python filtering alone and against the whole Python job.

Truth: --truth-in-input (the input's classification, 2 = ground) or --truth-labels labels.bin
of `orchard synth`. --diagnose breaks the errors down by truth class and by height above the
cloth (the Python package's exported cloth, which agrees with orchard's to > 99.9 %).
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import laspy
import numpy as np
import CSF

CLASS_NAMES = ["ground", "wood", "leaf", "plate", "tag", "red_leaf", "fallen_apple",
               "crabapple", "outlier"]


def child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_orchard(a, extra):
    cmd = [a.orchard, "--quiet", "ground", "--cloud", a.cloud] + orchard_options(a) + extra
    w0, c0 = time.perf_counter(), child_cpu()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - w0, child_cpu() - c0


def orchard_options(a):
    o = ["--unit-m", str(a.unit_m), "--resolution", str(a.resolution),
         "--rigidness", str(a.rigidness), "--class-threshold", str(a.class_threshold),
         "--iterations", str(a.iterations), "--refine-threshold", str(a.refine_threshold)]
    if a.no_slope_smooth:
        o.append("--no-slope-smooth")
    return o


def clocks():
    return time.perf_counter(), time.process_time()


def python_job(a, export_cloth=False):
    """Read, filter, label: returns (labels, xyz, {part: (wall, cpu)})."""
    w0, c0 = clocks()
    src = laspy.read(a.cloud)
    xyz = np.column_stack([np.asarray(src.x), np.asarray(src.y), np.asarray(src.z)]) * a.unit_m
    w1, c1 = clocks()
    csf = CSF.CSF()
    csf.params.bSloopSmooth = not a.no_slope_smooth
    csf.params.cloth_resolution = a.resolution
    csf.params.rigidness = a.rigidness
    csf.params.time_step = a.time_step
    csf.params.class_threshold = a.class_threshold
    csf.params.interations = a.iterations
    csf.setPointCloud(xyz)
    ground, off = CSF.VecInt(), CSF.VecInt()
    csf.do_filtering(ground, off, export_cloth)
    w2, c2 = clocks()
    labels = np.zeros(len(xyz), dtype=bool)
    labels[np.asarray(ground, dtype=np.int64)] = True
    w3, c3 = clocks()
    parts = {"read": (w1 - w0, c1 - c0), "filter": (w2 - w1, c2 - c1),
             "labels": (w3 - w2, c3 - c2)}
    return labels, xyz, src, parts


def height_above_cloth(xyz, path):
    """Height of every point above the exported cloth (bilinear, as the package classifies)."""
    cn = np.loadtxt(path)
    xs = np.unique(np.round(cn[:, 0], 6))
    ys = np.unique(np.round(cn[:, 1], 6))
    res = xs[1] - xs[0]
    grid = np.full((len(ys), len(xs)), np.nan)
    grid[np.round((cn[:, 1] - ys[0]) / res).astype(int),
         np.round((cn[:, 0] - xs[0]) / res).astype(int)] = cn[:, 2]
    fx, fy = (xyz[:, 0] - xs[0]) / res, (xyz[:, 1] - ys[0]) / res
    c = np.clip(np.floor(fx).astype(int), 0, len(xs) - 2)
    r = np.clip(np.floor(fy).astype(int), 0, len(ys) - 2)
    sx, sy = fx - c, fy - r
    z = (grid[r, c] * (1 - sx) * (1 - sy) + grid[r + 1, c] * (1 - sx) * sy
         + grid[r + 1, c + 1] * sx * sy + grid[r, c + 1] * sx * (1 - sy))
    return xyz[:, 2] - z


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cloud", required=True, help="input LAS/LAZ")
    ap.add_argument("--orchard", required=True, help="the orchard binary")
    ap.add_argument("--unit-m", type=float, default=1.0, help="metres per cloud unit")
    ap.add_argument("--resolution", type=float, default=0.5, help="cloth resolution, m")
    ap.add_argument("--rigidness", type=int, default=2)
    ap.add_argument("--time-step", type=float, default=0.65)
    ap.add_argument("--class-threshold", type=float, default=0.5, help="m")
    ap.add_argument("--iterations", type=int, default=600)
    ap.add_argument("--no-slope-smooth", action="store_true")
    ap.add_argument("--refine-threshold", type=float, default=0.0,
                    help="orchard's ground refinement, m (0 = off; the package has none)")
    ap.add_argument("--truth-in-input", action="store_true",
                    help="the input's classification is the truth (2 = ground)")
    ap.add_argument("--truth-labels",
                    help="labels.bin of `orchard synth` (u32 per point: 0 ground, 3 plate and "
                         "6 fallen apple lie on the ground, >= 1000 apples, bit 31 shifted copy)")
    ap.add_argument("--repeat", type=int, default=0,
                    help="time both jobs this many times (best of N); 0 = no timing")
    ap.add_argument("--diagnose", action="store_true",
                    help="errors by truth class and height above the cloth")
    ap.add_argument("--json", help="write the figures here as JSON")
    a = ap.parse_args()
    # The package writes into the working directory, so the script works in a temporary one.
    a.cloud, a.orchard = os.path.abspath(a.cloud), os.path.abspath(a.orchard)
    if a.truth_labels:
        a.truth_labels = os.path.abspath(a.truth_labels)

    work = tempfile.mkdtemp()
    labelled = os.path.join(work, "labels.las")
    run_orchard(a, ["--out", labelled, "--force"])
    here = os.getcwd()
    os.chdir(work)  # the package writes cloth_nodes.txt into the working directory
    py_ground, xyz, src, _ = python_job(a, export_cloth=a.diagnose)
    os.chdir(here)
    ours_ground = np.asarray(laspy.read(labelled).classification) == 2
    n = len(xyz)
    if len(ours_ground) != n:
        sys.exit(f"point counts differ: {n} in the cloud, {len(ours_ground)} labelled")

    out = {
        "cloud": a.cloud,
        "points": n,
        "refine_threshold_m": a.refine_threshold,
        "agreement": float(np.mean(py_ground == ours_ground)),
        "both_ground": int(np.sum(py_ground & ours_ground)),
        "python_only_ground": int(np.sum(py_ground & ~ours_ground)),
        "orchard_only_ground": int(np.sum(~py_ground & ours_ground)),
        "both_not_ground": int(np.sum(~py_ground & ~ours_ground)),
        "python_ground_fraction": float(np.mean(py_ground)),
        "orchard_ground_fraction": float(np.mean(ours_ground)),
    }
    truth, cls, names = None, None, None
    if a.truth_in_input:
        cls = np.asarray(src.classification).astype(np.int64)
        truth = cls == 2
        names = {int(k): f"class_{k}" for k in np.unique(cls)}
    if a.truth_labels:
        lab = np.fromfile(a.truth_labels, dtype="<u4")
        if len(lab) != n:
            sys.exit(f"{a.truth_labels}: {len(lab)} labels for {n} points")
        base = (lab & np.uint32(0x7FFFFFFF)).astype(np.int64)
        truth = np.isin(base, [0, 3, 6])
        apple = base >= 1000
        cls = np.where(apple, 9, base)
        names = dict(enumerate(CLASS_NAMES + ["apple"]))
        keep = base != 8  # outliers are displaced off every surface
        out["orchard_vs_truth_without_outliers"] = float(np.mean((ours_ground == truth)[keep]))
        out["python_vs_truth_without_outliers"] = float(np.mean((py_ground == truth)[keep]))
        out["apple_points"] = int(np.sum(apple))
        out["apple_points_orchard_ground"] = int(np.sum(apple & ours_ground))
        out["apple_points_python_ground"] = int(np.sum(apple & py_ground))
    if truth is not None:
        out["truth_ground_fraction"] = float(np.mean(truth))
        out["orchard_vs_truth"] = float(np.mean(ours_ground == truth))
        out["python_vs_truth"] = float(np.mean(py_ground == truth))
        out["orchard_ground_missed"] = int(np.sum(truth & ~ours_ground))
        out["orchard_false_ground"] = int(np.sum(~truth & ours_ground))
        out["python_ground_missed"] = int(np.sum(truth & ~py_ground))
        out["python_false_ground"] = int(np.sum(~truth & py_ground))
    if a.diagnose and truth is not None:
        d = height_above_cloth(xyz, os.path.join(work, "cloth_nodes.txt"))
        for k, name in names.items():
            m = cls == k
            if m.any():
                out[f"false_ground_{name}"] = (f"orchard {int(np.sum(m & ours_ground & ~truth))}, "
                                               f"python {int(np.sum(m & py_ground & ~truth))} "
                                               f"of {int(m.sum())}")
        for who, g in (("orchard", ours_ground), ("python", py_ground)):
            for what, m in (("false_ground", g & ~truth), ("missed", truth & ~g)):
                if m.any():
                    q = np.quantile(d[m], [0, 0.1, 0.5, 0.9, 1])
                    out[f"{who}_{what}_height_above_cloth_m_q0_10_50_90_100"] = \
                        " ".join(f"{v:.3f}" for v in q)
        q = np.quantile(d[truth], [0.001, 0.01, 0.5, 0.99, 0.999])
        out["truth_ground_height_above_cloth_m_q0.1_1_50_99_99.9"] = \
            " ".join(f"{v:.3f}" for v in q)

    if a.repeat > 0:
        best_o = [float("inf")] * 2
        best_p = {}
        for _ in range(a.repeat):
            w, c = run_orchard(a, [])
            best_o = [min(best_o[0], w), min(best_o[1], c)]
            os.chdir(work)
            _, _, _, parts = python_job(a)
            os.chdir(here)
            for k, (w, c) in parts.items():
                bw, bc = best_p.get(k, (float("inf"), float("inf")))
                best_p[k] = (min(bw, w), min(bc, c))
        job_w = sum(w for w, _ in best_p.values())
        job_c = sum(c for _, c in best_p.values())
        out["orchard_job_wall_s"] = best_o[0]
        out["orchard_job_cpu_s"] = best_o[1]
        for k, (w, c) in best_p.items():
            out[f"python_{k}_wall_s"] = w
            out[f"python_{k}_cpu_s"] = c
        out["python_job_wall_s"] = job_w
        out["python_job_cpu_s"] = job_c
        out["ratio_cpu_vs_python_filter"] = best_p["filter"][1] / best_o[1]
        out["ratio_cpu_vs_python_job"] = job_c / best_o[1]
        out["ratio_wall_vs_python_filter"] = best_p["filter"][0] / best_o[0]
        out["ratio_wall_vs_python_job"] = job_w / best_o[0]
    for k, v in out.items():
        print(f"{k}: {v:.4f}" if isinstance(v, float) else f"{k}: {v}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
