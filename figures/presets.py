#!/usr/bin/env python3
"""Reward curves of training runs side by side (README: default vs paper preset).

Usage: /usr/bin/python3 figures/presets.py OUT.png LABEL=rewards.csv [LABEL=rewards.csv ...]

Each rewards.csv is a `debunch train` reward log (episode,mean_reward,min_reward,max_reward);
the thin line is the per-episode mean reward, the thick one its 50-episode moving average.
Writes OUT.png and the same name with .svg.
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(argv):
    if len(argv) < 3 or any("=" not in a for a in argv[2:]):
        sys.exit(__doc__)
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for arg, color in zip(argv[2:], ["tab:orange", "tab:blue", "tab:green", "tab:red"]):
        label, path = arg.rsplit("=", 1)
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        ep = np.array([float(r["episode"]) for r in rows])
        mean = np.array([float(r["mean_reward"]) for r in rows])
        ax.plot(ep, mean, color=color, alpha=0.25, linewidth=0.6)
        w = 50
        if len(mean) >= w:
            avg = np.convolve(mean, np.ones(w) / w, mode="valid")
            ax.plot(ep[w - 1:], avg, color=color, linewidth=1.8, label=label)
        else:
            ax.plot(ep, mean, color=color, linewidth=1.8, label=label)
    ax.set_xlabel("training episode")
    ax.set_ylabel("mean reward per move, exp(-c)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    out = argv[1]
    fig.savefig(out, dpi=150)
    fig.savefig(out.rsplit(".", 1)[0] + ".svg")


if __name__ == "__main__":
    main(sys.argv)
