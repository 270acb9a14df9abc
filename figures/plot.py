#!/usr/bin/env python3
"""Draw the figures of `debunch reproduce` (model.md §8: the paper's Fig. 3-14) from its CSV files.

Usage: /usr/bin/python3 figures/plot.py [--jobs N] DIR

DIR is the output directory of `debunch reproduce`; the figures go to DIR/figures/ as PNG
and SVG. --jobs N draws N figures at a time (processes). Needs matplotlib and numpy (Debian: apt-get install python3-matplotlib). Reads:

  rewards_M1.csv ... rewards_M5.csv        Fig. 3
  exp-4.2/visits_<c>.csv, schedule.csv,    Fig. 4-7 (trajectories of the representative seed)
  exp-4.2/deviation_by_visit.csv           Fig. 4-7 (spread over seeds)
  volume_cost.csv                          Fig. 8
  exp-4.3/forces_bus9.csv, ...             Fig. 9, 10
  exp-4.4/...                              Fig. 11-14
  experiments.csv, claims.csv, exp-*/evaluation_seeds.csv   summary_peaks
  passengers/<id>/visits_<c>.csv, waits.csv passengers_load, passengers_waits (beyond the paper)
"""
import csv
import os
import sys

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

# Readable at the size a paper prints a full-width figure (about 7 in).
plt.rcParams.update({
    "font.size": 9,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 7.5,
    "legend.framealpha": 0.9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "savefig.dpi": 200,
    "svg.fonttype": "none",
})

NAMES = {
    "none": "no control",
    "schedule": "schedule-based holding",
    "headway": "headway-based holding",
    "drl": "proposed (drl, M5)",
    "holding-only": "holding only",
    "cruise-only": "cruise speed only",
    "signal-only": "signal priority only",
}
FORCE_LABEL = {"hold": "holding $u_b$ (s)", "signal": "signal adjustment $u_k$ (s)",
               "cruise": "cruise adjustment $u_c$ (s)"}
FORCE_COLOR = {"hold": "tab:blue", "signal": "tab:red", "cruise": "tab:green"}
H = 300.0  # planned headway of the Table 2 line (s); read from schedule.csv when possible


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(x):
    return float(x) if x not in ("", None) else np.nan


def save(fig, out, stem):
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(out, f"{stem}.{ext}"), bbox_inches="tight")
    plt.close(fig)
    print(f"wrote figures/{stem}.png and .svg")


class Experiment:
    def __init__(self, root, eid):
        self.dir = os.path.join(root, f"exp-{eid}")
        self.id = eid
        info = {r["experiment"]: r for r in read(os.path.join(root, "experiments.csv"))}[eid]
        self.seed = int(info["representative_seed"])
        self.seeds = int(info["seeds"])
        self.scenario = info["scenario"]
        self.claims = {r["controller"]: r for r in read(os.path.join(root, "claims.csv"))
                       if r["experiment"] == eid}
        self.dev = {}
        for r in read(os.path.join(self.dir, "deviation_by_visit.csv")):
            key = (r["controller"], r["deviation"])
            self.dev.setdefault(key, []).append(r)
        self.forces = {}
        fpath = os.path.join(self.dir, "forces_bus9.csv")
        if os.path.exists(fpath):
            for r in read(fpath):
                self.forces.setdefault((r["controller"], r["force"]), []).append(r)

    def visits(self, controller):
        rows = read(os.path.join(self.dir, f"visits_{controller}.csv"))
        buses = max(int(r["bus"]) for r in rows) + 1
        visits = max(int(r["visit"]) for r in rows) + 1
        cols = ["arrival", "departure", "scheduled_arrival", "headway",
                "schedule_deviation", "headway_deviation"]
        data = {c: np.full((buses, visits), np.nan) for c in cols}
        for r in rows:
            i, p = int(r["bus"]), int(r["visit"])
            for c in cols:
                data[c][i, p] = num(r[c])
        return data

    def schedule(self):
        rows = read(os.path.join(self.dir, "schedule.csv"))
        buses = max(int(r["bus"]) for r in rows) + 1
        visits = max(int(r["visit"]) for r in rows) + 1
        arr = np.full((buses, visits), np.nan)
        dep = np.full((buses, visits), np.nan)
        for r in rows:
            i, p = int(r["bus"]), int(r["visit"])
            arr[i, p] = num(r["scheduled_arrival"])
            dep[i, p] = num(r["scheduled_departure"])
        return arr, dep


def trajectory(ax, exp, controller, headway):
    v = exp.visits(controller)
    s_arr, s_dep = exp.schedule()
    buses, visits = v["arrival"].shape
    hours = 3600.0
    for i in range(buses):
        # Scheduled: dashed, through scheduled arrivals and departures.
        xs, ys = [], []
        for p in range(visits):
            xs += [s_arr[i, p], s_dep[i, p]] if p + 1 < visits else [s_arr[i, p]]
            ys += [p, p] if p + 1 < visits else [p]
        ax.plot(np.array(xs) / hours, ys, ls=(0, (3, 2)), color="#f0b400", lw=1.0,
                label="scheduled" if i == 0 else None, zorder=3)
        xs, ys = [], []
        for p in range(visits):
            xs += [v["arrival"][i, p], v["departure"][i, p]] if p + 1 < visits else [v["arrival"][i, p]]
            ys += [p, p] if p + 1 < visits else [p]
        ax.plot(np.array(xs) / hours, ys, color="#14307a", lw=0.9,
                label="actual" if i == 0 else None, zorder=2)
    # Bunching: arrivals with headway below 0.25 H (visits p >= 1).
    h = v["headway"]
    bi, bp = np.nonzero(h[:, 1:] < 0.25 * headway)
    bp = bp + 1
    ax.scatter(v["arrival"][bi, bp] / hours, bp, s=28, facecolors="none", edgecolors="red", lw=1.0,
               label=f"bunching: headway < 0.25 H ({len(bp)})", zorder=4)
    # Trajectories of consecutive buses crossing (the follower arrives first).
    cx, cy = [], []
    for i in range(buses - 1):
        ahead = v["arrival"][i + 1] < v["arrival"][i]
        for p in range(1, visits):
            if ahead[p] and not ahead[p - 1]:
                cx.append(v["arrival"][i + 1, p])
                cy.append(p)
    ax.scatter(np.array(cx) / hours, cy, marker="x", s=30, color="red", lw=1.2,
               label=f"trajectories cross ({len(cx)})", zorder=5)
    n = (visits - 1) // 2 if visits > 21 else visits - 1
    for y in range(0, visits, n if n > 0 else 1):
        ax.axhline(y, color="grey", lw=0.5, alpha=0.5, zorder=0)
    ax.set_xlabel("time since the first dispatch (h)")
    ax.set_ylabel("station sequence (visit p)")
    ax.set_ylim(-0.5, visits - 0.5)
    ax.set_yticks(range(0, visits, 5))
    ax.legend(loc="upper left", ncol=2)


def bound_of(exp, controller, which):
    c = exp.claims.get(controller)
    if not c:
        return None, None
    return float(c["schedule_bound" if which == "schedule" else "headway_bound"]), c["claim"]


def deviation(ax, exp, controller, which):
    """Deviation by visit: the representative seed's buses, the median and 5-95% band over
    all buses and seeds, and the paper's bound. Returns legend handles."""
    v = exp.visits(controller)
    col = "schedule_deviation" if which == "schedule" else "headway_deviation"
    y = v[col]
    buses, visits = y.shape
    cmap = plt.get_cmap("viridis")
    for i in range(buses):
        ax.plot(range(visits), y[i], color=cmap(i / max(1, buses - 1)), lw=0.7, alpha=0.75, zorder=2)
    rows = exp.dev[(controller, which)]
    p = np.array([int(r["visit"]) for r in rows])
    lo = np.array([num(r["p05"]) for r in rows])
    med = np.array([num(r["p50"]) for r in rows])
    hi = np.array([num(r["p95"]) for r in rows])
    ax.fill_between(p, lo, hi, color="grey", alpha=0.3, lw=0, zorder=1)
    ax.plot(p, med, color="black", lw=1.6, zorder=3)
    handles = [
        Line2D([], [], color=cmap(0.5), lw=1.0, label=f"seed {exp.seed}: each of the {buses} buses (colour)"),
        Line2D([], [], color="black", lw=1.6, label="median over all seeds and buses"),
        Patch(color="grey", alpha=0.3, label=f"5-95% over {exp.seeds} seeds and all buses"),
    ]
    bound, text = bound_of(exp, controller, which)
    if bound is not None:
        for sgn in (1, -1):
            ax.axhline(sgn * bound, color="red", ls=":", lw=1.2, zorder=4)
        handles.append(Line2D([], [], color="red", ls=":", lw=1.2, label=f"paper's claim: {text} (±)"))
    ax.axhline(0, color="black", lw=0.5, zorder=0)
    ax.set_xlabel("station sequence (visit p)")
    ax.set_ylabel("schedule deviation e (s)" if which == "schedule" else "headway deviation d (s)")
    ax.set_xlim(0, visits - 1)
    ax.set_xticks(range(0, visits, 5))
    return handles


def forces(ax, exp, controller, names, volume_axis=False):
    """Bus 9's forces by visit: the representative seed (line), the 5-95% band over seeds,
    the feasible range (one force) and the volume cost (grey bars). Returns legend handles."""
    rows0 = exp.forces[(controller, names[0])]
    visits = np.array([int(r["visit"]) for r in rows0])
    handles = []
    for name in names:
        rows = exp.forces[(controller, name)]
        rep = np.array([num(r["representative"]) for r in rows])
        lo = np.array([num(r["p05"]) for r in rows])
        hi = np.array([num(r["p95"]) for r in rows])
        color = FORCE_COLOR[name]
        ax.fill_between(visits, lo, hi, color=color, alpha=0.18, lw=0)
        ax.plot(visits, rep, color=color, lw=1.2, marker="o", ms=2.8)
        handles.append(Line2D([], [], color=color, lw=1.2, marker="o", ms=2.8,
                              label=f"{FORCE_LABEL[name].split(' (')[0]}, seed {exp.seed}"))
        if len(names) == 1:
            rlo = np.array([num(r["lo"]) for r in rows])
            rhi = np.array([num(r["hi"]) for r in rows])
            ax.step(visits, rlo, where="mid", color="dimgrey", ls=":", lw=1.1)
            ax.step(visits, rhi, where="mid", color="dimgrey", ls=":", lw=1.1)
            pad = 0.06 * max(1.0, np.nanmax(rhi) - np.nanmin(rlo))
            ax.set_ylim(np.nanmin(rlo) - pad, np.nanmax(rhi) + pad)
    handles.append(Patch(color="grey", alpha=0.35, label=f"5-95% over {exp.seeds} seeds (band)"))
    if len(names) == 1:
        handles.append(Line2D([], [], color="dimgrey", ls=":", lw=1.1, label="feasible range on the segment"))
    ax.axhline(0, color="black", lw=0.5)
    ax.set_xlabel("station sequence (visit p)")
    ax.set_ylabel(FORCE_LABEL[names[0]] if len(names) == 1 else "control force (s)")
    ax.set_xlim(visits[0] - 0.5, visits[-1] + 0.5)
    ax.set_xticks(range(0, int(visits[-1]) + 1, 5))
    if volume_axis:
        q = np.array([num(r["volume_cost"]) for r in rows0])
        ax2 = ax.twinx()
        ax2.bar(visits, q, width=0.8, color="grey", alpha=0.18, zorder=0)
        ax2.set_ylabel("volume cost $q_j$ (bars)", color="dimgrey")
        ax2.grid(False)
        ax2.set_ylim(0, max(1.0, q.max()) * 1.15)
        ax.set_zorder(ax2.get_zorder() + 1)
        ax.patch.set_visible(False)
        handles.append(Patch(color="grey", alpha=0.18, label="volume cost of the segment (right axis)"))
    return handles


def bottom_legend(fig, handles, ncol=2):
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
               frameon=False, fontsize=8)


def fig_rewards(root, out):
    fig, ax = plt.subplots(figsize=(6.8, 3.6), layout="constrained")
    cmap = plt.get_cmap("plasma")
    drawn = 0
    for k in range(1, 6):
        path = os.path.join(root, f"rewards_M{k}.csv")
        if not os.path.exists(path):
            continue
        rows = read(path)
        ep = np.array([int(r["episode"]) for r in rows])
        r = np.array([num(r["mean_reward"]) for r in rows])
        color = cmap((k - 1) / 5.0)
        ax.plot(ep, r, color=color, lw=0.5, alpha=0.3)
        w = min(50, len(r))
        smooth = np.convolve(r, np.ones(w) / w, mode="valid")
        ax.plot(ep[w - 1:], smooth, color=color, lw=1.6, label=f"M{k} (k = {k})")
        drawn += 1
    if drawn == 0:
        ax.text(0.5, 0.5, "no reward logs (models reused without rewards.csv)", ha="center",
                transform=ax.transAxes)
    ax.set_xlabel("training episode")
    ax.set_ylabel("mean reward per move, exp(-c)")
    ax.set_title("Fig. 3. Reward per training episode on beijing-line-16-train (thick: moving average, 50 episodes)")
    ax.legend(loc="lower right")
    save(fig, out, "fig03_rewards")


def fig_general(root, out, controller, stem, number):
    exp = Experiment(root, "4.2")
    s_arr, _ = exp.schedule()
    headway = float(np.nanmedian(np.diff(s_arr[:, 0]))) if s_arr.shape[0] > 1 else H
    fig = plt.figure(figsize=(7.2, 7.8), layout="constrained")
    gs = fig.add_gridspec(2, 2, height_ratios=[1.35, 1.0])
    ax = fig.add_subplot(gs[0, :])
    trajectory(ax, exp, controller, headway)
    ax.set_title(f"(a) trajectories, seed {exp.seed}")
    ax_b = fig.add_subplot(gs[1, 0])
    handles = deviation(ax_b, exp, controller, "schedule")
    ax_b.set_title("(b) schedule deviation")
    ax_c = fig.add_subplot(gs[1, 1])
    deviation(ax_c, exp, controller, "headway")
    ax_c.set_title("(c) headway deviation")
    fig.suptitle(f"Fig. {number}. {NAMES[controller]} on {exp.scenario}", fontsize=10)
    bottom_legend(fig, handles)
    save(fig, out, stem)


def fig_volume(root, out):
    rows = read(os.path.join(root, "volume_cost.csv"))
    st = np.array([int(r["station"]) for r in rows])
    t3 = np.array([num(r["table3"]) for r in rows])
    t4 = np.array([num(r["table4"]) for r in rows])
    fig, ax = plt.subplots(figsize=(6.8, 3.0), layout="constrained")
    ax.bar(st - 0.2, t3, width=0.4, color="tab:blue", label="Table 3 (Section 4.3)")
    ax.bar(st + 0.2, t4, width=0.4, color="tab:orange", alpha=0.6, label="Table 4 (Section 4.4)")
    ax.plot(st, t3, color="tab:blue", lw=1.0, marker="o", ms=3)
    ax.set_xticks(st)
    ax.set_xlabel("station (numbered from 1, as in the paper)")
    ax.set_ylabel("volume cost $q_j$")
    ax.set_title("Fig. 8. Volume cost per station")
    ax.legend(loc="upper left")
    save(fig, out, "fig08_volume_cost")


def fig_forces_table3(root, out):
    exp = Experiment(root, "4.3")
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 7.6), sharex=True, layout="constrained")
    for ax, name, tag in zip(axes, ("hold", "signal", "cruise"), "abc"):
        handles = forces(ax, exp, "drl", [name], volume_axis=True)
        ax.set_title(f"({tag}) {FORCE_LABEL[name].split(' (')[0]}")
        if ax is not axes[-1]:
            ax.set_xlabel("")
    fig.suptitle(f"Fig. 9. Control forces of bus 9, proposed controller, Table 3 volumes (seed {exp.seed})",
                 fontsize=10)
    handles[0] = Line2D([], [], color="black", lw=1.2, marker="o", ms=2.8,
                        label=f"force on seed {exp.seed} (line)")
    bottom_legend(fig, handles)
    save(fig, out, "fig09_forces_bus9")


def fig_deviations_table3(root, out):
    exp = Experiment(root, "4.3")
    fig, axes = plt.subplots(1, 2, figsize=(7.2, 3.4), layout="constrained")
    handles = deviation(axes[0], exp, "drl", "schedule")
    axes[0].set_title("(a) schedule deviation")
    deviation(axes[1], exp, "drl", "headway")
    axes[1].set_title("(b) headway deviation")
    fig.suptitle(f"Fig. 10. Proposed controller under Table 3 volumes ({exp.scenario}), seed {exp.seed}",
                 fontsize=10)
    bottom_legend(fig, handles)
    save(fig, out, "fig10_deviations_table3")


def fig_single(root, out, controller, names, stem, number):
    """Fig. 11-14: deviations under Table 4 and bus 9's force(s), one panel per force."""
    exp = Experiment(root, "4.4")
    n = len(names)
    fig = plt.figure(figsize=(7.2, 5.4 + 1.9 * n), layout="constrained")
    gs = fig.add_gridspec(1 + n, 2, height_ratios=[2.0] + [1.15] * n)
    ax_a = fig.add_subplot(gs[0, 0])
    handles = deviation(ax_a, exp, controller, "schedule")
    ax_a.set_title("(a) schedule deviation")
    ax_b = fig.add_subplot(gs[0, 1])
    deviation(ax_b, exp, controller, "headway")
    ax_b.set_title("(b) headway deviation")
    force_handles = []
    first = None
    for k, name in enumerate(names):
        ax = fig.add_subplot(gs[1 + k, :], sharex=first)
        first = first or ax
        fh = forces(ax, exp, controller, [name])
        label = FORCE_LABEL[name].split(" (")[0]
        ax.set_title(f"({chr(ord('c') + k)}) {label} of bus 9, seed {exp.seed}")
        if k + 1 < n:
            ax.set_xlabel("")
        force_handles = fh[1:]
    handles += [Line2D([], [], color="black", lw=1.2, marker="o", ms=2.8,
                       label=f"bus 9's force on seed {exp.seed} (line)")] + force_handles
    fig.suptitle(f"Fig. {number}. {NAMES[controller]} under Table 4 volumes ({exp.scenario})", fontsize=10)
    bottom_legend(fig, handles, ncol=2)
    save(fig, out, stem)


def fig_summary(root, out):
    experiments = ["4.2", "4.3", "4.4"]
    claims = {(r["experiment"], r["controller"]): r for r in read(os.path.join(root, "claims.csv"))}
    fig, axes = plt.subplots(len(experiments), 2, figsize=(7.2, 8.6), layout="constrained")
    rng = np.random.default_rng(0)
    for row, eid in enumerate(experiments):
        rows = read(os.path.join(root, f"exp-{eid}", "evaluation_seeds.csv"))
        order = []
        data = {}
        for r in rows:
            c = r["controller"]
            if c not in order:
                order.append(c)
            data.setdefault((c, r["measure"]), []).append(num(r["value"]))
        for col, (measure, label, key) in enumerate([
                ("max_abs_schedule_deviation", "peak |e| (s)", "schedule_bound"),
                ("max_abs_headway_deviation", "peak |d| (s)", "headway_bound")]):
            ax = axes[row, col]
            values = [np.array(data[(c, measure)]) for c in order]
            ax.boxplot(values, whis=(2.5, 97.5), widths=0.55, showfliers=False,
                       medianprops={"color": "black", "lw": 1.4})
            for x, v in enumerate(values, start=1):
                ax.scatter(x + rng.uniform(-0.18, 0.18, len(v)), v, s=4, color="tab:blue", alpha=0.35,
                           lw=0, zorder=3)
            lo = min(float(np.min(v)) for v in values)
            hi = max(float(np.max(v)) for v in values)
            for x, c in enumerate(order, start=1):
                cl = claims.get((eid, c))
                if not cl:
                    continue
                b = float(cl[key])
                lo, hi = min(lo, b), max(hi, b)
                if cl["kind"] == "about":
                    ax.fill_between([x - 0.4, x + 0.4], 0.7 * b, 1.3 * b, color="red", alpha=0.2, lw=0)
                ax.hlines(b, x - 0.4, x + 0.4, color="red", lw=2.0, zorder=4)
            ax.set_yscale("log")
            ax.set_ylim(lo / 1.25, hi * 1.25)
            ticks = [t for t in (5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000) if lo / 1.25 <= t <= hi * 1.25]
            ax.set_yticks(ticks)
            ax.set_yticklabels([str(t) for t in ticks])
            ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_xticks(range(1, len(order) + 1))
            ax.set_xticklabels(order, rotation=30, ha="right", fontsize=7.5)
            ax.set_ylabel(f"{label}, log scale")
            ax.set_title(f"Section {eid}: {label.split(' (')[0]}")
    handles = [Line2D([], [], color="red", lw=2.0, label="paper's claimed bound (band: 'about', +-30%)"),
               Line2D([], [], color="black", lw=1.4, label="median over seeds; box: quartiles; "
                                                            "whiskers: 2.5-97.5%"),
               Line2D([], [], color="tab:blue", marker="o", ls="", ms=3, alpha=0.5, label="one seed")]
    fig.suptitle("Peak deviations of a run, over all seeds (every controller on the same draws)", fontsize=10)
    bottom_legend(fig, handles, ncol=2)
    save(fig, out, "summary_peaks")


# ---- Beyond the paper: passengers (model.md §9) -------------------------------------------

PAX_CONTROLLERS = ["none", "schedule", "headway", "backward", "two-way", "mpc", "drl"]
PAX_TITLE = {"passengers": "unlimited capacity (beijing-line-16-passengers)",
             "crowded": "capacity 70 (beijing-line-16-crowded)"}


def pax_loads(root, pid, controller):
    rows = read(os.path.join(root, "passengers", pid, f"visits_{controller}.csv"))
    buses = max(int(r["bus"]) for r in rows) + 1
    visits = max(int(r["visit"]) for r in rows) + 1
    load = np.full((buses, visits), np.nan)
    for r in rows:
        load[int(r["bus"]), int(r["visit"])] = float(r["load"])
    return load[:, :-1]  # the last visit leaves nobody aboard


def fig_passenger_load(root, out):
    """Load heat strip: visit x bus, colour = riders aboard leaving the stop (representative seed)."""
    shown = [c for c in ["none", "schedule", "headway", "drl"]
             if os.path.exists(os.path.join(root, "passengers", "crowded", f"visits_{c}.csv"))]
    loads = {c: pax_loads(root, "crowded", c) for c in shown}
    top = max(float(np.nanmax(v)) for v in loads.values())
    fig, axes = plt.subplots(len(shown), 1, figsize=(7.0, 1.8 * len(shown) + 0.6), sharex=True,
                             gridspec_kw={"hspace": 0.45})
    axes = np.atleast_1d(axes)
    for ax, c in zip(axes, shown):
        im = ax.imshow(loads[c], aspect="auto", origin="lower", cmap="viridis", vmin=0, vmax=top,
                       interpolation="nearest")
        ax.set_ylabel("bus")
        ax.set_title(f"{NAMES.get(c, c)}: peak load {int(np.nanmax(loads[c]))}, "
                     f"mean {np.nanmean(loads[c]):.1f}", loc="left")
        ax.grid(False)
        n = loads[c].shape[1] // 2
        ax.axvline(n - 0.5, color="white", lw=0.8, ls="--")
    axes[-1].set_xlabel("visit (station index; dashed: the terminal, second loop)")
    cbar = fig.colorbar(im, ax=list(axes), shrink=0.9, pad=0.015)
    cbar.set_label("riders aboard leaving the stop (capacity 70)")
    fig.suptitle("Load along the route and over time, beijing-line-16-crowded, representative seed "
                 "(beyond the paper)", fontsize=10, y=0.95)
    save(fig, out, "passengers_load")


def fig_passenger_waits(root, out):
    """Distribution of rider waits by controller (representative seed), both scenarios."""
    pids = [p for p in ["passengers", "crowded"] if os.path.exists(os.path.join(root, "passengers", p, "waits.csv"))]
    fig, axes = plt.subplots(1, len(pids), figsize=(7.0, 3.0), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, pid in zip(axes, pids):
        waits = {}
        for r in read(os.path.join(root, "passengers", pid, "waits.csv")):
            waits.setdefault(r["controller"], []).append(float(r["wait"]))
        order = [c for c in PAX_CONTROLLERS if c in waits]
        data = [np.asarray(waits[c]) / 60.0 for c in order]
        ax.boxplot(data, whis=(5, 95), showfliers=False, showmeans=True,
                   meanprops={"marker": "D", "markersize": 3, "markerfacecolor": "tab:red",
                              "markeredgecolor": "tab:red"})
        ax.set_xticks(range(1, len(order) + 1), order, rotation=30)
        ax.axhline(H / 2 / 60.0, color="grey", lw=0.8, ls=":")
        ax.set_title(PAX_TITLE.get(pid, pid))
    axes[0].set_ylabel("rider wait (min)")
    handles = [Line2D([], [], color="grey", ls=":", label="H/2 (riders arriving at random, even headways)"),
               Line2D([], [], color="tab:red", marker="D", ls="", ms=3, label="mean"),
               Patch(facecolor="white", edgecolor="black", label="box: quartiles, whiskers: 5%-95%")]
    fig.suptitle("Waits of every boarded rider, representative seed (beyond the paper)", fontsize=10, y=1.04)
    bottom_legend(fig, handles, ncol=3)
    save(fig, out, "passengers_waits")


def jobs_list(root, out):
    jobs = [(fig_rewards, (root, out))]
    for controller, stem, number in [("none", "fig04_none", 4), ("schedule", "fig05_schedule", 5),
                                     ("headway", "fig06_headway", 6), ("drl", "fig07_drl", 7)]:
        jobs.append((fig_general, (root, out, controller, stem, number)))
    jobs += [(fig_volume, (root, out)), (fig_forces_table3, (root, out)), (fig_deviations_table3, (root, out))]
    for controller, names, stem, number in [
            ("holding-only", ["hold"], "fig11_holding_only", 11),
            ("cruise-only", ["cruise"], "fig12_cruise_only", 12),
            ("signal-only", ["signal"], "fig13_signal_only", 13),
            ("drl", ["hold", "signal", "cruise"], "fig14_proposed_table4", 14)]:
        jobs.append((fig_single, (root, out, controller, names, stem, number)))
    jobs.append((fig_summary, (root, out)))
    if os.path.isdir(os.path.join(root, "passengers")):  # beyond the paper (model.md §9)
        jobs += [(fig_passenger_load, (root, out)), (fig_passenger_waits, (root, out))]
    return jobs


def run_job(job):
    fn, args = job
    fn(*args)


def main(argv):
    args = argv[1:]
    workers = 1
    if len(args) >= 2 and args[0] == "--jobs":
        workers = max(1, int(args[1]))
        args = args[2:]
    if len(args) != 1:
        print(__doc__)
        return 2
    root = args[0]
    out = os.path.join(root, "figures")
    os.makedirs(out, exist_ok=True)
    jobs = jobs_list(root, out)
    if workers > 1:
        import multiprocessing
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            pool.map(run_job, jobs, chunksize=1)
    else:
        for job in jobs:
            run_job(job)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
