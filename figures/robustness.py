#!/usr/bin/env python3
"""Robustness figure: total cost against a shifted condition.

Usage: /usr/bin/python3 figures/robustness.py [--measure NAME] ROOT

ROOT holds the `debunch sweep` outputs of scripts/robustness.sh, one folder per line:
  ROOT/<line>/delay_std/sweep.csv        disturbance.delay.std
  ROOT/<line>/volume_shift/sweep.csv     disturbance.delay.volume_shift
  ROOT/<line>/demand_noise/<w>/sweep.csv disturbance.demand.min = -w, max = w (one point each)
  ROOT/<line>/buses/sweep.csv            service.buses
Writes ROOT/robustness.png and .svg: one row per line, one panel per condition, a line per
controller (mean over seeds, 95% confidence band), log scale, the nominal value dashed.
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
# folder, swept key read as x, axis label, nominal value of the built-in lines
CONDITIONS = [
    ("delay_std", "disturbance.delay.std", "delay std σ (s)", 10.0),
    ("volume_shift", "disturbance.delay.volume_shift", "volume shift κ of the delay mean (s)", 10.0),
    ("demand_noise", "disturbance.demand.max", "demand noise half-width (s of dwell per s)", 0.02),
    ("buses", "service.buses", "buses on the line (18: at H = 316 s)", None),
]
LABELS = {"total_cost": "total cost Σc", "rms_headway_deviation": "RMS headway deviation (s)",
          "rms_schedule_deviation": "RMS schedule deviation (s)"}


def read(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        if header[len(header) - len(FIXED):] != FIXED:
            sys.exit(f"{path}: not a sweep.csv (columns {header})")
        return [dict(zip(header, r)) for r in reader]


def rows_of(folder):
    """Rows of a condition: its sweep.csv, or the sweep.csv of every subfolder."""
    direct = os.path.join(folder, "sweep.csv")
    if os.path.exists(direct):
        return read(direct)
    rows = []
    if os.path.isdir(folder):
        for sub in sorted(os.listdir(folder)):
            path = os.path.join(folder, sub, "sweep.csv")
            if os.path.exists(path):
                rows += read(path)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--measure", default="total_cost")
    ap.add_argument("root")
    args = ap.parse_args()
    lines = sorted(d for d in os.listdir(args.root) if os.path.isdir(os.path.join(args.root, d)))
    lines = [d for d in lines if any(os.path.exists(os.path.join(args.root, d, c[0])) for c in CONDITIONS)]
    if not lines:
        sys.exit(f"{args.root}: no sweep folders (run scripts/robustness.sh)")
    controllers = []
    for d in lines:
        for c in CONDITIONS:
            for r in rows_of(os.path.join(args.root, d, c[0])):
                if r["controller"] not in controllers:
                    controllers.append(r["controller"])
    colors = {c: f"C{i % 10}" for i, c in enumerate(controllers)}
    fig, axes = plt.subplots(len(lines), len(CONDITIONS), figsize=(4.0 * len(CONDITIONS), 3.4 * len(lines)),
                             squeeze=False)
    for row, d in enumerate(lines):
        nominal_buses = None
        for col, (folder, key, label, nominal) in enumerate(CONDITIONS):
            ax = axes[row][col]
            rows = [r for r in rows_of(os.path.join(args.root, d, folder)) if r["measure"] == args.measure]
            if not rows:
                ax.set_visible(False)
                continue
            for c in controllers:
                pts = sorted((float(r[key]), float(r["mean"]), float(r["ci_low"]), float(r["ci_high"]))
                             for r in rows if r["controller"] == c)
                if not pts:
                    continue
                x, m, lo, hi = (np.array(v) for v in zip(*pts))
                ax.plot(x, m, marker="o", markersize=3, color=colors[c], label=c)
                ax.fill_between(x, lo, hi, color=colors[c], alpha=0.18, linewidth=0)
            if folder == "buses":
                xs = sorted({float(r[key]) for r in rows})
                nominal_buses = xs[len(xs) // 2]
                ax.set_xticks(xs)
            mark = nominal if nominal is not None else nominal_buses
            if mark is not None:
                ax.axvline(mark, color="0.5", linestyle="--", linewidth=0.8)
            ax.set_yscale("log")
            ax.set_xlabel(label, fontsize=9)
            if col == 0:
                ax.set_ylabel(f"{d}\n{LABELS.get(args.measure, args.measure)}", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            ax.tick_params(labelsize=8)
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.965), ncol=len(labels), fontsize=9,
               frameon=False)
    fig.suptitle("Controllers under conditions they were not tuned for (dashed: the line's nominal value); "
                 "mean over seeds, 95% band", fontsize=10, y=0.995)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(args.root, f"robustness.{ext}"), dpi=120)
    print(f"wrote {os.path.join(args.root, 'robustness.png')} and .svg")


if __name__ == "__main__":
    main()
