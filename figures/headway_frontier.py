#!/usr/bin/env python3
"""The least RMS headway deviation a causal controller can reach at a given RMS schedule
deviation (README, "Why RMS e and d cannot both be <= 1.15x the floor"), against measured
controllers.

Usage: /usr/bin/python3 figures/headway_frontier.py [--out FILE.png] BENCHMARK.csv...

Each arrival carries the delay drawn on its last move, independent of everything a
controller knew when the bus left (std sigma, the noise floor): e_k = p_k + eps_k, so
Var e = Var p + sigma^2. With d_k = e_k - e_{k-1} (SPEC 2.4: d = h - H against the leader),
Cauchy-Schwarz gives Var d >= (sqrt(Var e) - sqrt(Var e - sigma^2))^2 + sigma^2, i.e.

    (RMS e / sigma)^2 = 1 / (1 - alpha^2)  =>  (RMS d / sigma)^2 >= 2 / (1 + alpha),

with equality for p_k = alpha e_{k-1};
so both equal 2/sqrt(3) = 1.1547 at alpha = 1/2: no causal controller has both at or below
that. The script prints, for every (line, controller) row of the benchmark CSVs (the
clairvoyant bound left out: it sees the delays), how far its RMS d lies above the frontier
at its RMS e, and draws the rows and the frontier.
"""
import argparse
import csv
import math
import sys


def frontier_d(e):
    """Least RMS d / sigma at RMS e / sigma = e (infinite below e = 1: the floor)."""
    if e <= 1.0:
        return math.inf
    alpha = math.sqrt(1.0 - 1.0 / (e * e))
    return math.sqrt(2.0 / (1.0 + alpha))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+", help="benchmark.csv files of debunch benchmark")
    ap.add_argument("--out", help="write the figure here (.png, and .svg beside it)")
    args = ap.parse_args()
    rows = []
    for path in args.csv:
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                if r["controller"] == "clairvoyant" or not r["rms_schedule_over_floor"]:
                    continue
                e, d = float(r["rms_schedule_over_floor"]), float(r["rms_headway_over_floor"])
                rows.append((d / frontier_d(e), r["line"], r["controller"], e, d))
    if not rows:
        sys.exit("no benchmark rows with RMS e and d over the floor")
    rows.sort()
    print(f"frontier at equal e and d: {2 / math.sqrt(3):.4f} x the noise floor")
    print(f"{len(rows)} rows; below the frontier: {sum(1 for r in rows if r[0] < 1)}")
    print("closest rows (RMS d over the frontier's, line, controller, RMS e, RMS d):")
    for ratio, line, ctl, e, d in rows[:5]:
        print(f"  {ratio:.4f}  {line}  {ctl}  {e:.3f}  {d:.3f}")
    if not args.out:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5.2))
    es = [1.0 + 0.002 * i for i in range(1, 1500)]
    ax.plot(es, [frontier_d(e) for e in es], color="black", lw=2, label="frontier: least RMS d at each RMS e")
    ax.fill_between([1.0, 1.15], 1.0, 1.15, color="tab:red", alpha=0.25, label="target: both ≤ 1.15")
    ax.plot([2 / math.sqrt(3)], [2 / math.sqrt(3)], "o", color="black")
    ax.annotate("2/√3 = 1.155", (2 / math.sqrt(3), 2 / math.sqrt(3)), xytext=(1.28, 1.2),
                arrowprops={"arrowstyle": "->"})
    colors = {"mpc": "tab:blue", "drl-robust": "tab:orange", "drl": "tab:green", "two-way": "tab:purple",
              "schedule": "tab:brown"}
    for ctl, color in colors.items():
        pts = [(e, d) for _, _, c, e, d in rows if c == ctl]
        if pts:
            ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=18, color=color, label=ctl, alpha=0.8)
    ax.set_xlim(1.0, 2.5)
    ax.set_ylim(1.0, 2.5)
    ax.set_xlabel("RMS schedule deviation e / noise floor")
    ax.set_ylabel("RMS headway deviation d / noise floor")
    ax.set_title("RMS e and d of measured controllers, and the causal frontier")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    if args.out.endswith(".png"):
        fig.savefig(args.out[:-4] + ".svg")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
