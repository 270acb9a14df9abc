#!/usr/bin/env python3
"""Time-space diagrams of the same controller and seed in both worlds, side by side
(docs/sumo.md): the abstract corridor (`debunch simulate`) and SUMO (`debunch sumo`).

Usage: figures/sumo_compare.py ABSTRACT_VISITS SUMO_VISITS OUT.png [--title TEXT]

Each panel draws every bus's trajectory: visit index (stations passed) against time, the
dwell and hold as a vertical run at the stop. Needs matplotlib (python3-matplotlib).
"""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

plt.rcParams.update({"font.size": 8, "axes.titlesize": 9, "axes.grid": True, "grid.alpha": 0.3,
                     "savefig.dpi": 200})


def trajectories(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    buses = {}
    for r in rows:
        b = int(r["bus"])
        p = int(r["visit"])
        pts = buses.setdefault(b, [])
        pts.append((float(r["arrival"]) / 60, p))
        if r["departure"]:
            pts.append((float(r["departure"]) / 60, p))
    return buses


def panel(ax, path, title):
    buses = trajectories(path)
    cmap = plt.get_cmap("viridis", max(len(buses), 2))
    for b, pts in sorted(buses.items()):
        ax.plot([t for t, _ in pts], [p for _, p in pts], color=cmap(b), lw=0.8)
    ax.set_title(title)
    ax.set_xlabel("time (min)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("abstract")
    ap.add_argument("sumo")
    ap.add_argument("out")
    ap.add_argument("--title", default="")
    a = ap.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(9, 4), sharey=True, sharex=True)
    panel(axes[0], a.abstract, "abstract corridor (model.md §2)")
    panel(axes[1], a.sumo, "SUMO")
    axes[0].set_ylabel("visit (stations passed)")
    if a.title:
        fig.suptitle(a.title)
    fig.tight_layout()
    fig.savefig(a.out)


if __name__ == "__main__":
    main()
