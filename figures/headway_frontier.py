#!/usr/bin/env python3
"""The least RMS headway deviation a causal controller can reach at a given RMS schedule
deviation, on a finite chain of arrivals that starts at the dummy bus (docs/frontier.md),
against measured controllers.

Usage: /usr/bin/python3 figures/headway_frontier.py [--out FILE.png] [--chain N | --chain LINE=N]...
           [--lines DIR]... [--blind F] BENCHMARK.csv...

The model (docs/frontier.md has the derivation and the assumptions). At one station the
arrivals k = 1 ... n (n = buses x loops) form a chain. Arrival k carries the delay eps_k
drawn on its last move (independent, std sigma, the noise floor), so e_k = p_k + eps_k with
p_k fixed by what was known at the decision. Its headway deviation is d_k = e_k - e_{k-1},
and the first arrival is measured against a dummy bus on schedule: e_0 = 0, d_1 = e_1.
A step is "blind" when the decision was taken before the leader reached the station, so
p_k cannot use eps_{k-1}; `blind` is the fraction of the steps k >= 2 that are.

With lambda = alpha / (1 - alpha)^2, 0 <= alpha < 1, every causal controller has

    mean e^2 + lambda mean d^2 >= (sigma^2 / n) sum_{k=1..n} [1 + lambda + lambda b_k + (1 - b_{k+1}) a_{k+1}]

(b_k the blind fraction of step k, b_1 = b_{n+1} = 0), where a_{n+1} = 0 and
a_k = lambda (1 + a_{k+1}) / (1 + lambda + a_{k+1}), in closed form
a_k = alpha (1 - alpha^(2m)) / ((1 - alpha)(1 + alpha^(2m+1))) with m = n + 1 - k.
Equality holds for the rule p_k = g_k E[e_{k-1} | known], g_k = alpha (1 + alpha^(2m+1)) /
(1 + alpha^(2m+3)) with m = n - k, whatever the blind steps. The frontier is the curve of
that rule's (RMS e, RMS d) over alpha; n = inf gives the stationary curve
(RMS e)^2 = 1 + (1 - f) alpha^2 / (1 - alpha^2), (RMS d)^2 = 1 + f + (1 - f)(1 - alpha)/(1 + alpha),
which at f = 0 is the old 2/sqrt(3) = 1.1547 at alpha = 1/2.

The script prints, for every (line, controller) row of the benchmark CSVs (the clairvoyant
bound left out: it sees the delays), how far its RMS d lies above the frontier of its
line's chain at its RMS e, and draws the rows and the frontiers. The chain length of a line
is read from its scenario file (buses x loops): the built-in scenarios/ folder, and every
--lines DIR (a benchmark's DIR/lines holds its generated lines), or given by --chain. The
CSV's ratios are means over seeds of per-seed RMS values, which sit below the pooled RMS
the frontier bounds (Jensen): a row a little below its frontier is no proof of a violation.
"""
import argparse
import csv
import math
import pathlib
import sys

SOURCE_DIR = pathlib.Path(__file__).resolve().parents[1]
EQUAL_STATIONARY = 2 / math.sqrt(3)


def _blind_steps(n, blind):
    """b[k] for k = 0 ... n + 1: the blind fraction of step k (0 at k = 1 and k = n + 1)."""
    if isinstance(blind, (int, float)):
        b = [float(blind)] * (n + 2)
    else:
        b = [0.0] + [float(x) for x in blind] + [0.0]
        if len(b) != n + 2:
            raise ValueError(f"blind: {n} values expected, got {len(b) - 2}")
    b[0] = b[1] = b[n + 1] = 0.0  # the first arrival's leader is the dummy: nothing to miss
    if any(not 0.0 <= x <= 1.0 for x in b):
        raise ValueError("blind fractions must lie in [0, 1]")
    return b


def lam_of(alpha):
    """The weight lambda on mean d^2 whose optimal stationary gain is alpha."""
    return alpha / (1.0 - alpha) ** 2


def riccati(alpha, n):
    """a[k], k = 0 ... n + 1 (a[0] unused): the value of a known e_{k-1} = 1 to the costs from k on."""
    m = [n + 1 - k for k in range(n + 2)]
    return [alpha * (1 - alpha ** (2 * mm)) / ((1 - alpha) * (1 + alpha ** (2 * mm + 1))) for mm in m]


def optimal_gains(alpha, n):
    """g[k], k = 1 ... n (index 0 unused): the optimal gain on the leader's known deviation."""
    return [0.0] + [alpha * (1 + alpha ** (2 * (n - k) + 1)) / (1 + alpha ** (2 * (n - k) + 3))
                    for k in range(1, n + 1)]


def rule_moments(gains, blind=0.0):
    """mean e^2 and mean d^2 (sigma = 1, exact) of p_k = gains[k] E[e_{k-1} | known], e_0 = 0.

    gains[1 ... n] (gains[0] unused). With blind fraction b_k the known part m_k of e_{k-1}
    misses eps_{k-1} with probability b_k, and everything is linear in b_k, so a fraction
    is the average over where the blind steps fall."""
    n = len(gains) - 1
    b = _blind_steps(n, blind)
    M = 0.0  # E m_k^2
    se = sd = 0.0
    for k in range(1, n + 1):
        g = gains[k]
        se += g * g * M + 1.0
        sd += (1.0 - g) ** 2 * M + 1.0 + b[k]
        M = g * g * M + (1.0 - b[k + 1])
    return se / n, sd / n


def constant_rule(alpha, n):
    """Closed form of mean e^2, mean d^2 for p_k = alpha e_{k-1} (no blind steps), e_0 = 0."""
    q = alpha * alpha

    def s(m):  # sum_{k=1..m} (1 - q^k) / (1 - q)
        return (m - q * (1 - q ** m) / (1 - q)) / (1 - q) if q < 1 else m * (m + 1) / 2

    return s(n) / n, 1.0 + (1.0 - alpha) ** 2 * s(n - 1) / n


def weighted_bound(alpha, n, blind=0.0):
    """Least mean e^2 + lambda mean d^2 (sigma = 1) of any causal controller, lambda = lam_of(alpha)."""
    lam = lam_of(alpha)
    if math.isinf(n):
        f = float(blind)
        return 1.0 / (1.0 - alpha) ** 2 + f * (lam - alpha / (1.0 - alpha))
    b = _blind_steps(n, blind)
    a = riccati(alpha, n)
    return sum(1 + lam + lam * b[k] + (1 - b[k + 1]) * a[k + 1] for k in range(1, n + 1)) / n


def optimal_point(alpha, n, blind=0.0):
    """(mean e^2, mean d^2) of the optimal rule at weight lam_of(alpha): a point of the frontier."""
    if alpha >= 1.0:  # lambda = inf: follow the leader fully, e a random walk
        if math.isinf(n):
            return math.inf, 1.0 + float(blind)
        return rule_moments([0.0] + [1.0] * n, blind)
    if math.isinf(n):
        f = float(blind)
        return 1.0 + (1 - f) * alpha ** 2 / (1 - alpha ** 2), 1.0 + f + (1 - f) * (1 - alpha) / (1 + alpha)
    return rule_moments(optimal_gains(alpha, n), blind)


def frontier_d(e, n, blind=0.0):
    """Least RMS d / sigma at RMS e / sigma = e on a chain of n arrivals (n = math.inf: stationary).

    Infinite below e = 1 (the floor); beyond the largest RMS e of the frontier (finite n) the
    least RMS d of all."""
    if e < 1.0:
        return math.inf
    target = e * e
    lo, hi = 0.0, 1.0
    if not math.isinf(n) and optimal_point(1.0, n, blind)[0] <= target:
        return math.sqrt(optimal_point(1.0, n, blind)[1])
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        if optimal_point(mid, n, blind)[0] < target:
            lo = mid
        else:
            hi = mid
    return math.sqrt(optimal_point(0.5 * (lo + hi), n, blind)[1])


def equal_point(n, blind=0.0):
    """(RMS e / sigma = RMS d / sigma, alpha): where the frontier crosses e = d."""
    lo, hi = 0.0, 1.0 - 1e-12
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        E, D = optimal_point(mid, n, blind)
        if E < D:
            lo = mid
        else:
            hi = mid
    alpha = 0.5 * (lo + hi)
    E, D = optimal_point(alpha, n, blind)
    return math.sqrt(0.5 * (E + D)), alpha


def chain_lengths(dirs):
    """{line name: buses x loops} from the scenario files (*.toml) in `dirs`."""
    import tomllib

    out = {}
    for d in dirs:
        for path in sorted(pathlib.Path(d).glob("*.toml")):
            try:
                with open(path, "rb") as f:
                    s = tomllib.load(f)
                out[s.get("name", path.stem)] = int(s["service"]["buses"]) * int(s["service"].get("loops", 1))
            except (KeyError, ValueError, tomllib.TOMLDecodeError):
                continue
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="+", help="benchmark.csv files of debunch benchmark")
    ap.add_argument("--out", help="write the figure here (.png, and .svg beside it)")
    ap.add_argument("--chain", action="append", default=[],
                    help="chain length N (arrivals per station, buses x loops) for lines without a "
                         "scenario file, or LINE=N for one line (repeatable)")
    ap.add_argument("--lines", action="append", default=[],
                    help="a folder of scenario files (e.g. a benchmark's DIR/lines), read for buses x loops")
    ap.add_argument("--blind", type=float, default=0.0,
                    help="fraction of decisions taken before the leader reached the next stop (default 0)")
    args = ap.parse_args()
    if not 0.0 <= args.blind <= 1.0:
        ap.error("--blind must lie in [0, 1]")
    chains = chain_lengths([SOURCE_DIR / "scenarios", *args.lines])
    default_chain = None
    for c in args.chain:
        name, sep, value = c.rpartition("=")
        try:
            n = int(value)
        except ValueError:
            ap.error(f"--chain {c}: N must be a whole number")
        if n < 1:
            ap.error(f"--chain {c}: N must be at least 1")
        if sep:
            chains[name] = n
        else:
            default_chain = n
    rows, unknown = [], set()
    for path in args.csv:
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                if r["controller"] == "clairvoyant" or not r["rms_schedule_over_floor"]:
                    continue
                n = chains.get(r["line"], default_chain)
                if n is None:
                    unknown.add(r["line"])
                    continue
                e, d = float(r["rms_schedule_over_floor"]), float(r["rms_headway_over_floor"])
                rows.append((d / frontier_d(e, n, args.blind), r["line"], r["controller"], e, d, n))
    if unknown:
        print(f"skipped lines of unknown chain length (give --lines DIR or --chain): {', '.join(sorted(unknown))}")
    if not rows:
        sys.exit("no benchmark rows with RMS e and d over the floor")
    rows.sort()
    print(f"frontier at equal e and d: stationary {EQUAL_STATIONARY:.4f} x the noise floor; "
          + "; ".join(f"chain {n}: {equal_point(n, args.blind)[0]:.4f}" for n in sorted({r[5] for r in rows}))
          + (f" (blind fraction {args.blind:g})" if args.blind else ""))
    print(f"{len(rows)} rows; below the frontier: {sum(1 for r in rows if r[0] < 1)}")
    print("closest rows (RMS d over the frontier's, line, controller, RMS e, RMS d, chain):")
    for ratio, line, ctl, e, d, n in rows[:5]:
        print(f"  {ratio:.4f}  {line}  {ctl}  {e:.3f}  {d:.3f}  {n}")
    print("(the CSV's RMS are means over seeds of per-seed RMS, a little below the pooled RMS "
          "the frontier bounds: docs/frontier.md)")
    if not args.out:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5.2))
    es = [1.0 + 0.002 * i for i in range(0, 751)]
    ax.plot(es, [frontier_d(e, math.inf) for e in es], color="black", lw=1.2, ls="--",
            label="stationary limit (old claim)")
    ns = sorted({r[5] for r in rows})
    drawn = sorted({ns[round(i * (len(ns) - 1) / 3)] for i in range(4)})  # at most four, shortest and longest
    for i, n in enumerate(drawn):
        ax.plot(es, [frontier_d(e, n, args.blind) for e in es], lw=2, color=f"C{i}",
                label=f"frontier, chain of {n}" + (f", blind {args.blind:g}" if args.blind else ""))
        q, _ = equal_point(n, args.blind)
        ax.plot([q], [q], "o", color=f"C{i}")
    ax.fill_between([1.0, 1.15], 1.0, 1.15, color="tab:red", alpha=0.2, label="target: both ≤ 1.15")
    markers = {"mpc": "o", "drl-robust": "s", "drl": "^", "two-way": "v", "schedule": "D"}
    for ctl, m in markers.items():
        pts = [(e, d) for _, _, c, e, d, _ in rows if c == ctl]
        if pts:
            ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=18, marker=m, color="gray", label=ctl, alpha=0.8)
    ax.set_xlim(1.0, 2.5)
    ax.set_ylim(1.0, 2.5)
    ax.set_xlabel("RMS schedule deviation e / noise floor")
    ax.set_ylabel("RMS headway deviation d / noise floor")
    ax.set_title("RMS e and d of measured controllers, and the causal frontier of a finite chain")
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    if args.out.endswith(".png"):
        fig.savefig(args.out[:-4] + ".svg")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
