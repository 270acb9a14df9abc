#!/usr/bin/env python3
"""Two-direction GTFS lines with and without the far-end timepoint (docs/gtfs.md).

Usage:
  /usr/bin/python3 figures/timepoints_before_after.py --feeds DIR [--debunch build/debunch]
      [--routes 20,10,14,6,9,21,1] [--date 20260610] [--from 10:00] [--to 14:00] [--seeds 20]
      [--work out/timepoints] [--table WORK/timepoints_before_after.md]
      [--figure docs/figures/timepoints_time_space.png] [--figure-route 20]

DIR must hold county-connection/ (the County Connection GTFS feed, GPL-3.0: it is read
from there and never copied). For every route the script imports the scenario twice with
`debunch import-gtfs`, once with `--timepoints none` (imports before timepoints) and once
with the default (`joints`: the station where the later direction begins is a timepoint
holding the layover, model.md §10 step 7), runs `debunch evaluate` with every controller
that needs no model file on the same seeds, and writes a Markdown table of the total cost
and of the RMS schedule and headway deviations divided by the noise floor (model.md §7).
For --figure-route it also simulates seed 0 with the controller `none` in both modes and
draws the time-space diagram of visits.csv, the two modes side by side.
Needs numpy and matplotlib (Debian: apt-get install python3-matplotlib).
"""
import argparse
import csv
import os
import re
import subprocess
import sys
import tomllib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

CONTROLLERS = ["none", "schedule", "headway", "backward", "two-way", "mpc", "drl-robust"]
MODES = ["none", "joints"]  # --timepoints


def run(cmd):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if p.returncode != 0:
        sys.exit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stdout}")
    return p.stdout


def import_route(a, route, mode, out):
    cmd = [a.debunch, "import-gtfs", os.path.join(a.feeds, "county-connection"), "--route", route,
           "--date", a.date, "--from", a.from_, "--to", a.to, "--name", f"cc-{route}", "--out", out]
    if mode != "joints":
        cmd += ["--timepoints", mode]
    return run(cmd)


def evaluate(a, scenario, out):
    run([a.debunch, "evaluate", "--scenario", scenario, "--controllers", ",".join(CONTROLLERS),
         "--seeds", str(a.seeds), "--out", out])
    means = {}
    with open(os.path.join(out, "evaluation.csv")) as f:
        for row in csv.DictReader(f):
            means[(row["controller"], row["measure"])] = float(row["mean"])
    # The noise floor is printed at the end of evaluation.md (model.md §6, §7).
    text = open(os.path.join(out, "evaluation.md")).read()
    m = re.search(r"Noise floor \(RMS std of the delay on a move\): ([0-9.eE+-]+) s", text)
    if not m:
        sys.exit(f"{out}/evaluation.md: no noise floor line")
    floor = float(m.group(1))
    res = {}
    for c in CONTROLLERS:
        res[c] = {
            "cost": means[(c, "total_cost")],
            "e": means[(c, "rms_schedule_deviation")] / floor,
            "d": means[(c, "rms_headway_deviation")] / floor,
        }
    return res, floor


def fmt_cost(x):
    return f"{x:,.0f}".replace(",", " ")


def scenario_facts(path):
    with open(path, "rb") as f:
        s = tomllib.load(f)
    st = s["stations"]
    tp = st.get("timepoint", [False] * len(st["run_time"]))
    if not isinstance(tp, list):
        tp = [False] * len(st["run_time"])
    return s, [j for j, x in enumerate(tp) if x]


def summary_lines(text, key):
    return [ln.strip() for ln in text.splitlines() if ln.strip().startswith(key)]


def pieces(points):
    """Splits a list of (t, y) at each wrap back to station 0 into line pieces."""
    out, cur = [], []
    for t, y, wrap in points:
        if wrap and cur:
            out.append(cur)
            cur = []
        cur.append((t, y))
    if cur:
        out.append(cur)
    return out


def time_space(a, facts, visits, out_png, route):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), sharey=True, sharex=True)
    colors = plt.cm.tab10(np.arange(10))
    for ax, mode in zip(axes, MODES):
        s, tps = facts[mode]
        st = s["stations"]
        n = len(st["run_time"])
        length = st["length"] if isinstance(st["length"], list) else [st["length"]] * n
        run_time = st["run_time"]
        along = np.concatenate([[0.0], np.cumsum(length)]) / 1000.0
        rows = list(csv.DictReader(open(visits[mode])))
        by_bus = {}
        for r in rows:
            by_bus.setdefault(int(r["bus"]), []).append(r)
        for b, rs in sorted(by_bus.items()):
            rs.sort(key=lambda r: int(r["visit"]))
            real, plan = [], []
            for k, r in enumerate(rs):
                j = int(r["station"])
                arr, t = float(r["arrival"]), float(r["scheduled_arrival"])
                real.append((arr / 60, along[j], j == 0))
                plan.append((t / 60, along[j], j == 0))
                if k + 1 < len(rs):
                    nxt = rs[k + 1]
                    dep = float(r["departure"])
                    t_next = float(nxt["scheduled_arrival"])
                    real.append((dep / 60, along[j], False))
                    plan.append(((t_next - run_time[j]) / 60, along[j], False))
                    if int(nxt["station"]) == 0:  # the move back to station 0 ends at the loop's length
                        real.append((float(nxt["arrival"]) / 60, along[n], False))
                        plan.append((t_next / 60, along[n], False))
            for pc in pieces(plan):
                ax.plot(*zip(*pc), ":", lw=0.6, color="0.5", zorder=1)
            for i, pc in enumerate(pieces(real)):
                ax.plot(*zip(*pc), "-", lw=1.0, color=colors[b % 10], label=f"bus {b}" if i == 0 else None, zorder=2)
        ids = st.get("id", [])
        names = st.get("name", [])
        slack = st["slack"] if isinstance(st["slack"], list) else [st["slack"]] * n
        # The layover station (the timepoint of the default import) in both panels.
        for j in facts["joints"][1]:
            marked = j in tps
            where = f"station {j}" + (f" {names[j]}" if names else (f" ({ids[j]})" if ids else ""))
            text = (f"timepoint: {where}, layover {slack[j]:g} s" if marked
                    else f"{where}, layover {slack[j]:g} s, no timepoint")
            ax.axhline(along[j], color="tab:red" if marked else "0.35", lw=0.8, ls="--", zorder=0)
            ax.text(0.99, along[j], text, transform=ax.get_yaxis_transform(), fontsize=7, ha="right",
                    va="bottom", color="tab:red" if marked else "0.25",
                    bbox=dict(boxstyle="square,pad=0.1", fc="white", ec="none", alpha=0.85), zorder=3)
        title = {"none": "--timepoints none (as imported before timepoints)",
                 "joints": "default (--timepoints joints): a timepoint where direction 1 starts"}[mode]
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("time (min)")
        ax.grid(alpha=0.3, lw=0.5)
    st0 = facts["joints"][0]["stations"]
    axes[0].set_ylabel("km along the loop from station 0" + (f"\n({st0['name'][0]})" if st0.get("name") else ""))
    axes[1].plot([], [], ":", color="0.5", lw=0.6, label="timetable")
    axes[1].legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"County Connection route {route}, {a.date} {a.from_}-{a.to}: controller none, seed 0", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_png, dpi=160)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--feeds", required=True, help="folder holding county-connection/")
    ap.add_argument("--debunch", default=None, help="the executable (default build/debunch, else build/apps/debunch)")
    ap.add_argument("--routes", default="20,10,14,6,9,21,1")
    ap.add_argument("--date", default="20260610")
    ap.add_argument("--from", dest="from_", default="10:00")
    ap.add_argument("--to", default="14:00")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--work", default="out/timepoints")
    ap.add_argument("--table", default=None, help="the Markdown table (default WORK/timepoints_before_after.md)")
    ap.add_argument("--figure", default="docs/figures/timepoints_time_space.png")
    ap.add_argument("--figure-route", default="20")
    a = ap.parse_args()
    if a.debunch is None:
        a.debunch = next((p for p in ("build/debunch", "build/apps/debunch") if os.path.exists(p)), "debunch")
    if not os.path.isdir(os.path.join(a.feeds, "county-connection")):
        sys.exit(f"{a.feeds}/county-connection: no such folder")
    os.makedirs(a.work, exist_ok=True)
    if a.table is None:
        a.table = os.path.join(a.work, "timepoints_before_after.md")
    routes = a.routes.split(",")
    results, facts_all, notes = {}, {}, []
    for r in routes:
        for mode in MODES:
            scen = os.path.join(a.work, f"cc-{r}-{mode}.toml")
            summary = import_route(a, r, mode, scen)
            facts_all[(r, mode)] = scenario_facts(scen)
            if mode == "joints":
                s = facts_all[(r, mode)][0]
                notes.append((r, s, summary_lines(summary, "joint "), summary_lines(summary, "timepoints:")))
            results[(r, mode)], _ = evaluate(a, scen, os.path.join(a.work, f"eval-{r}-{mode}"))
            print(f"route {r}, --timepoints {mode}: done", flush=True)

    out = []
    out.append(f"County Connection, {a.date} {a.from_}-{a.to}, {a.seeds} seeds (0..{a.seeds - 1}), "
               "every controller on the same draws; mean over seeds. Each cell: `--timepoints none` → default "
               "(`joints`).\n")
    out.append("| route | N | M | H (s) | timepoints (station: slack s) |")
    out.append("|---|---|---|---|---|")
    for r, s, joints, tps in notes:
        st = s["stations"]
        tp = [j for j in facts_all[(r, "joints")][1]]
        slack = st["slack"] if isinstance(st["slack"], list) else [st["slack"]] * len(st["run_time"])
        ids = st.get("id", [str(j) for j in range(len(st["run_time"]))])
        cell = ", ".join(f"{j} ({ids[j]}): {slack[j]:g}" for j in tp) or "none"
        out.append(f"| {r} | {len(st['run_time'])} | {s['service']['buses']} | {s['service']['headway']:g} | {cell} |")
    out.append("")
    out.append("| route | controller | total cost | RMS e / floor | RMS d / floor |")
    out.append("|---|---|---|---|---|")
    for r in routes:
        for c in CONTROLLERS:
            x, y = results[(r, "none")][c], results[(r, "joints")][c]
            out.append(f"| {r} | {c} | {fmt_cost(x['cost'])} → {fmt_cost(y['cost'])} | "
                       f"{x['e']:.2f} → {y['e']:.2f} | {x['d']:.2f} → {y['d']:.2f} |")
    text = "\n".join(out) + "\n"
    os.makedirs(os.path.dirname(a.table) or ".", exist_ok=True)
    with open(a.table, "w") as f:
        f.write(text)
    print(text)
    for r, s, joints, tps in notes:
        print(f"route {r}:", *joints, *tps, sep="\n  ")

    if a.figure:
        r = a.figure_route
        visits, facts = {}, {}
        for mode in MODES:
            scen = os.path.join(a.work, f"cc-{r}-{mode}.toml")
            if (r, mode) not in facts_all:
                import_route(a, r, mode, scen)
                facts_all[(r, mode)] = scenario_facts(scen)
            d = os.path.join(a.work, f"sim-{r}-{mode}")
            run([a.debunch, "simulate", "--scenario", scen, "--controller", "none", "--seed", "0", "--out", d])
            visits[mode] = os.path.join(d, "visits.csv")
            facts[mode] = facts_all[(r, mode)]
        os.makedirs(os.path.dirname(a.figure) or ".", exist_ok=True)
        time_space(a, facts, visits, a.figure, r)
        print(f"wrote {a.figure}")


if __name__ == "__main__":
    main()
