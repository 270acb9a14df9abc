#!/usr/bin/env python3
"""Figures of a `debunch sweep` (read from DIR/sweep.csv).

Usage: /usr/bin/python3 figures/sweep.py [--measure NAME] [--title TEXT] [--prefix NAME] DIR

One swept key: DIR/<prefix>.png/.svg, a line per controller against the swept value with
its 95% confidence band, for four measures (the chosen one first). Two swept keys:
DIR/<prefix>_heatmap.png/.svg, a heat map of the chosen measure's mean per controller
(one colour scale for all). Numeric values are placed by value, others evenly in order.
The prefix defaults to "sweep".
"""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FIXED = ["controller", "measure", "mean", "ci_low", "ci_high"]
LABELS = {
    "max_abs_schedule_deviation": "peak |schedule deviation| (s)",
    "max_abs_headway_deviation": "peak |headway deviation| (s)",
    "rms_schedule_deviation": "RMS schedule deviation (s)",
    "rms_headway_deviation": "RMS headway deviation (s)",
    "headway_cv": "headway coefficient of variation",
    "excess_wait_time": "excess wait time (s)",
    "bunching_share": "share of headways < H/4",
    "total_cost": "total cost",
}


def numeric(values):
    try:
        return [float(v) for v in values]
    except ValueError:
        return None


def unique(seq):
    out = []
    for v in seq:
        if v not in out:
            out.append(v)
    return out


def read(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        keys = header[: len(header) - len(FIXED)]
        if header[len(keys):] != FIXED:
            sys.exit(f"{path}: not a sweep.csv (columns {header})")
        rows = [dict(zip(header, r)) for r in reader]
    return keys, rows


def line_figure(keys, rows, measure, title, out):
    key = keys[0]
    values = unique(r[key] for r in rows)
    xs = numeric(values)
    pos = np.array(xs if xs is not None else range(len(values)), dtype=float)
    controllers = unique(r["controller"] for r in rows)
    measures = [measure] + [m for m in ["max_abs_headway_deviation", "rms_headway_deviation",
                                        "rms_schedule_deviation", "excess_wait_time"] if m != measure][:3]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharex=True)
    for ax, m in zip(axes.flat, measures):
        for i, c in enumerate(controllers):
            sel = {r[key]: r for r in rows if r["controller"] == c and r["measure"] == m}
            mean = np.array([float(sel[v]["mean"]) for v in values])
            lo = np.array([float(sel[v]["ci_low"]) for v in values])
            hi = np.array([float(sel[v]["ci_high"]) for v in values])
            color = f"C{i % 10}"
            ax.plot(pos, mean, marker="o", markersize=3, color=color, label=c)
            ax.fill_between(pos, lo, hi, color=color, alpha=0.2, linewidth=0)
        ax.set_ylabel(LABELS.get(m, m), fontsize=9)
        ax.grid(alpha=0.3)
        if xs is None:
            ax.set_xticks(pos, values)
    for ax in axes[-1]:
        ax.set_xlabel(key)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title or f"sweep over {key}: mean and 95% confidence band over seeds", fontsize=11)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(f"{out}.{ext}", dpi=130)
    plt.close(fig)


def heatmap_figure(keys, rows, measure, title, out):
    ky, kx = keys[0], keys[1]
    yv = unique(r[ky] for r in rows)
    xv = unique(r[kx] for r in rows)
    controllers = unique(r["controller"] for r in rows)
    grids = []
    for c in controllers:
        sel = {(r[ky], r[kx]): float(r["mean"]) for r in rows if r["controller"] == c and r["measure"] == measure}
        grids.append(np.array([[sel[(y, x)] for x in xv] for y in yv]))
    vmin = min(g.min() for g in grids)
    vmax = max(g.max() for g in grids)
    cols = min(len(controllers), 4)
    nrows = (len(controllers) + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(3.3 * cols + 1.4, 3.3 * nrows + 0.6), squeeze=False,
                             layout="constrained")
    for ax in axes.flat[len(controllers):]:
        ax.axis("off")
    im = None
    for i, (ax, c, g) in enumerate(zip(axes.flat, controllers, grids)):
        im = ax.imshow(g, origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis")
        ax.set_xticks(range(len(xv)), xv, fontsize=7, rotation=45)
        ax.set_yticks(range(len(yv)), yv, fontsize=7)
        ax.set_xlabel(kx, fontsize=8)
        if i % cols == 0:
            ax.set_ylabel(ky, fontsize=8)
        ax.set_title(c, fontsize=10)
        if len(xv) * len(yv) <= 64:
            for (i, j), v in np.ndenumerate(g):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=6,
                        color="white" if v < (vmin + vmax) / 2 else "black")
    fig.colorbar(im, ax=axes.ravel().tolist(), label=LABELS.get(measure, measure))
    fig.suptitle(title or f"{LABELS.get(measure, measure)}: mean over seeds", fontsize=11)
    for ext in ("png", "svg"):
        fig.savefig(f"{out}_heatmap.{ext}", dpi=130)
    plt.close(fig)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--measure", default="rms_headway_deviation")
    p.add_argument("--title", default="")
    p.add_argument("--prefix", default="sweep")
    p.add_argument("dir")
    a = p.parse_args()
    keys, rows = read(os.path.join(a.dir, "sweep.csv"))
    if not any(r["measure"] == a.measure for r in rows):
        sys.exit(f"sweep.py: no measure {a.measure} in {a.dir}/sweep.csv")
    out = os.path.join(a.dir, a.prefix)
    if len(keys) == 1:
        line_figure(keys, rows, a.measure, a.title, out)
        print(f"wrote {out}.png and .svg")
    elif len(keys) == 2:
        heatmap_figure(keys, rows, a.measure, a.title, out)
        print(f"wrote {out}_heatmap.png and .svg")
    else:
        print(f"sweep.py: {len(keys)} swept keys; figures show 1 or 2")


if __name__ == "__main__":
    main()
