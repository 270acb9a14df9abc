#!/usr/bin/env python3
"""Draw a line's map, and optionally its time-space diagram (`debunch plot-line`).

Usage: debunch plot-line --scenario S --out line.png [--visits visits.csv]
(debunch passes the stations as JSON on standard input:
{"name", "description", "stations": [{"id", "name", "lat", "lon", "length"}], "visits", "out"}).

The map draws the stops at their coordinates (east-north metres around the line's centre),
the loop in station order with arrows in the direction of travel, station 0 (the terminal)
marked, and the stop names. With visits (a `debunch simulate` visits.csv), a second panel
draws every bus's trajectory against distance along the line, the axis labelled with the
station names. Needs matplotlib and numpy (Debian: apt-get install python3-matplotlib).
"""
import csv
import json
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

plt.rcParams.update({
    "font.size": 8,
    "axes.titlesize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "savefig.dpi": 200,
    "svg.fonttype": "none",
})


def label(st):
    return st["name"] or st["id"] or ""


def draw_map(ax, stations, title):
    lat0 = np.mean([s["lat"] for s in stations])
    lon0 = np.mean([s["lon"] for s in stations])
    k = math.pi / 180 * 6371000.0
    x = np.array([(s["lon"] - lon0) * k * math.cos(lat0 * math.pi / 180) for s in stations])
    y = np.array([(s["lat"] - lat0) * k for s in stations])
    n = len(stations)
    xs, ys = np.append(x, x[0]), np.append(y, y[0])
    ax.plot(xs, ys, "-", color="tab:blue", lw=1.2, zorder=1)
    for j in range(n):  # direction of travel: an arrow in the middle of each segment
        a, b = j, (j + 1) % n
        dx, dy = x[b] - x[a], y[b] - y[a]
        if math.hypot(dx, dy) < 1e-6:
            continue
        mx, my = x[a] + 0.5 * dx, y[a] + 0.5 * dy
        ax.annotate("", xy=(mx + 0.05 * dx, my + 0.05 * dy), xytext=(mx - 0.05 * dx, my - 0.05 * dy),
                    arrowprops=dict(arrowstyle="-|>", color="tab:blue", lw=1.0, mutation_scale=9), zorder=2)
    ax.scatter(x, y, s=14, color="white", edgecolor="black", linewidth=0.8, zorder=3)
    ax.scatter([x[0]], [y[0]], s=60, marker="s", color="tab:red", zorder=4, label="station 0 (terminal)")
    # Names: beside each stop, pushed away from the line's centre; overlapping ones skipped.
    placed = []
    span = max(np.ptp(x), np.ptp(y), 1.0)
    for j in range(n):
        px, py = x[j], y[j]
        if any(math.hypot(px - qx, py - qy) < 0.035 * span for qx, qy in placed):
            continue
        placed.append((px, py))
        ang = math.atan2(py - np.mean(y), px - np.mean(x))
        ax.annotate(f"{j} {label(stations[j])}", (px, py), xytext=(6 * math.cos(ang), 6 * math.sin(ang)),
                    textcoords="offset points", fontsize=5.5, ha="left" if math.cos(ang) >= 0 else "right",
                    va="center", zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7)


def draw_time_space(ax, stations, visits_path):
    n = len(stations)
    along = np.concatenate([[0.0], np.cumsum([s["length"] for s in stations])]) / 1000.0
    with open(visits_path, newline="") as f:
        rows = list(csv.DictReader(f))
    buses = sorted({int(r["bus"]) for r in rows})
    cmap = plt.get_cmap("viridis", max(len(buses), 2))
    for b in buses:
        rs = [r for r in rows if int(r["bus"]) == b]
        ts, ds = [], []
        for r in rs:
            p = int(r["visit"])
            j = p % n
            if j == 0 and ts:  # back at the terminal: arrive at the loop's end, then start again
                ts.append(float(r["arrival"]) / 60)
                ds.append(along[n])
                ax.plot(ts, ds, color=cmap(b), lw=0.8)
                ts, ds = [], []
            ts.append(float(r["arrival"]) / 60)
            ds.append(along[j])
            if r["departure"]:
                ts.append(float(r["departure"]) / 60)
                ds.append(along[j])
        ax.plot(ts, ds, color=cmap(b), lw=0.8)
    ticks = list(range(n)) + [n]
    ax.set_yticks([along[j] for j in ticks])
    ax.set_yticklabels([f"{j % n} {label(stations[j % n])}" for j in ticks], fontsize=5)
    ax.set_xlabel("time (min)")
    ax.set_ylabel("station (distance along the line)")
    ax.set_title("time-space diagram, one line per bus")


def main():
    data = json.load(sys.stdin)
    st = data["stations"]
    if data.get("visits"):
        fig, axes = plt.subplots(1, 2, figsize=(13, 6.5), gridspec_kw={"width_ratios": [1.1, 1]})
        draw_map(axes[0], st, data["name"])
        draw_time_space(axes[1], st, data["visits"])
    else:
        fig, ax = plt.subplots(figsize=(7.5, 6.5))
        draw_map(ax, st, data["name"])
    fig.tight_layout()
    fig.savefig(data["out"])
    plt.close(fig)


if __name__ == "__main__":
    main()
