#!/usr/bin/env python3
"""The ablation of the learner's options, measured and drawn.

Usage: /usr/bin/python3 figures/learn_ablation.py [--debunch build/debunch] [--episodes N]
       [--seeds S] [--out DIR] [--plot-only]

Trains one model per variant (seed 1, 2 workers), evaluates each beside mpc on the
evaluation lines (common random numbers, seeds 0 ... S-1) and writes DIR/ablation.csv
(variant,line,controller,total_cost,mpc_total_cost,ratio) and DIR/ablation.png (cost over
mpc's, log scale, per variant and line). Variants:
  paper          --preset default (the M5 recipe), trained on beijing-line-16-train
  extended       + --observation extended
  extended-cost  + --reward cost
  multi          + --scenarios (the robust preset's lines)
  multi-bc       + --clone 16 (behaviour cloning from mpc first)
  residual       + --residual --validate-every 1 (--preset robust --algorithm ppo)
"""
import argparse
import csv
import os
import subprocess
import sys
import time

LINES = ["beijing-line-16", "beijing-line-16-high-volume", "HELD:10001", "HELD:10002"]
MULTI = "beijing-line-16,beijing-line-16-volume,beijing-line-16-high-volume,random:6"


def variants(episodes):
    base = ["--episodes", str(episodes), "--downstream", "5", "--seed", "1"]
    single = base + ["--scenario", "beijing-line-16-train"]
    multi = base + ["--scenarios", MULTI]
    return [
        ("paper", single + ["--preset", "default"]),
        ("extended", single + ["--observation", "extended"]),
        ("extended-cost", single + ["--observation", "extended", "--reward", "cost"]),
        ("multi", multi + ["--observation", "extended", "--reward", "cost"]),
        ("multi-bc", multi + ["--observation", "extended", "--reward", "cost", "--clone", "16"]),
        ("residual", base + ["--preset", "robust", "--algorithm", "ppo"]),  # the PPO residual recipe
    ]


def run(cmd):
    t = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stdout}{r.stderr}")
    return time.time() - t


def total_cost(path, controller):
    with open(path) as f:
        for row in csv.DictReader(f):
            if row["controller"] == controller and row["measure"] == "total_cost":
                return float(row["mean"])
    raise SystemExit(f"{path}: no total_cost for {controller}")


def measure(args):
    os.makedirs(args.out, exist_ok=True)
    lines = {}
    for line in LINES:
        if line.startswith("HELD:"):
            seed = line.split(":")[1]
            path = os.path.join(args.out, f"random-{seed}.toml")
            run([args.debunch, "scenario", "random", "--seed", seed, "--out", path])
            lines[f"random-{seed}"] = path
        else:
            lines[line] = line
    rows, timing = [], []
    for name, flags in variants(args.episodes):
        out = os.path.join(args.out, name)
        secs = run([args.debunch, "train", "-q", "--workers", "2", "--out", out] + flags)
        timing.append((name, secs))
        model = os.path.join(out, "model.json")
        for line, scen in lines.items():
            ev = os.path.join(out, "eval-" + line)
            run([args.debunch, "evaluate", "--scenario", scen, "-c", "mpc,drl", "--model", model,
                 "--seeds", str(args.seeds), "--out", ev])
            f = os.path.join(ev, "evaluation.csv")
            c, m = total_cost(f, "drl"), total_cost(f, "mpc")
            rows.append((name, line, c, m, c / m))
        print(f"{name}: trained in {secs:.1f} s", file=sys.stderr)
    with open(os.path.join(args.out, "ablation.csv"), "w") as f:
        f.write("variant,line,total_cost,mpc_total_cost,ratio\n")
        for r in rows:
            f.write(f"{r[0]},{r[1]},{r[2]:.6g},{r[3]:.6g},{r[4]:.6g}\n")
    with open(os.path.join(args.out, "ablation_timing.csv"), "w") as f:
        f.write("variant,train_seconds\n")
        for n, s in timing:
            f.write(f"{n},{s:.1f}\n")


def plot(args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    rows = list(csv.DictReader(open(os.path.join(args.out, "ablation.csv"))))
    names = list(dict.fromkeys(r["variant"] for r in rows))
    lines = list(dict.fromkeys(r["line"] for r in rows))
    fig, ax = plt.subplots(figsize=(9, 4.2))
    width = 0.8 / len(lines)
    for i, line in enumerate(lines):
        vals = [next(float(r["ratio"]) for r in rows if r["variant"] == n and r["line"] == line) for n in names]
        ax.bar(np.arange(len(names)) + (i - (len(lines) - 1) / 2) * width, vals, width, label=line)
    ax.axhline(1.0, color="k", lw=1, ls="--")
    ax.text(len(names) - 0.5, 1.0, " mpc", va="bottom", ha="right")
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(names)), names)
    ax.set_ylabel("total cost / mpc's (log scale)")
    ax.set_title(f"Learner ablation: {args.seeds} seeds per line, common random numbers")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "ablation.png"), dpi=120)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--debunch", default="build/debunch")
    p.add_argument("--episodes", type=int, default=600)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--out", default="out/ablation")
    p.add_argument("--plot-only", action="store_true")
    args = p.parse_args()
    if not args.plot_only:
        measure(args)
    plot(args)


if __name__ == "__main__":
    main()
