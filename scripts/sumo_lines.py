#!/usr/bin/python3
"""Runs `debunch sumo` on many lines and prints a table (docs/sumo.md, "Lines it runs").

The lines: the hand-set ones in scenarios/examples/sumo-lines/, the generated lines of
`debunch scenario random --seed 4000001 ... 4000020` and every built-in scenario. On each
line the network is generated and calibrated once (small settings: --rounds, --seeds), then
the controllers (default none, schedule, mpc) run on it, one `debunch sumo` each. A line is
ok when every run exits 0 with no teleport; a failed run's last `debunch:` line is printed.

    scripts/sumo_lines.py [--debunch build/apps/debunch] [--out out/sumo-lines]
                          [--rounds 2] [--seeds 2] [--jobs 2] [--only NAME,...]
                          [--skip-random] [--skip-builtin] [--markdown FILE]
"""
import argparse
import concurrent.futures
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILTIN = sorted(f[:-5] for f in os.listdir(os.path.join(ROOT, "scenarios")) if f.endswith(".toml"))
HAND = os.path.join(ROOT, "scenarios", "examples", "sumo-lines")


def last_message(log):
    try:
        with open(log, encoding="utf-8", errors="replace") as f:
            lines = [l.strip() for l in f if l.startswith("debunch: ")]
        return lines[-1][9:] if lines else ""
    except OSError:
        return ""


def run_line(args, name, scenario):
    out = os.path.join(args.out, name)
    os.makedirs(out, exist_ok=True)
    net = os.path.join(out, "sumo")
    start = time.time()
    row = {"line": name, "rounds": "-", "worst": "-", "ok": True, "why": ""}
    for c in args.controllers.split(","):
        log = os.path.join(out, c + ".log")
        cmd = [args.debunch, "sumo", "--scenario", scenario, "-c", c, "--seed", "1", "--out", os.path.join(out, c),
               "--net", net, "--calibration-rounds", str(args.rounds), "--calibration-seeds", str(args.seeds)]
        with open(log, "w") as f:
            rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT)
        teleports = None
        try:
            with open(os.path.join(out, c, "summary.json")) as f:
                teleports = json.load(f).get("teleports")
        except (OSError, ValueError):
            pass
        if rc != 0 or teleports:
            row["ok"] = False
            why = last_message(log) or "exit %d" % rc
            if rc == 0:
                why = "%s teleports" % teleports
            row["why"] = "%s: %s (exit %d)" % (c, why, rc)
            break
    try:
        with open(os.path.join(net, "calibration.json")) as f:
            cal = json.load(f)
        row["rounds"] = cal["rounds"]
        row["worst"] = "%.2f%%" % (100 * cal["max_relative_error"])
    except (OSError, ValueError, KeyError):
        pass
    row["time"] = time.time() - start
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--debunch", default=os.path.join(ROOT, "build", "apps", "debunch"))
    ap.add_argument("--out", default=os.path.join("out", "sumo-lines"))
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2, help="lines at a time")
    ap.add_argument("--controllers", default="none,schedule,mpc")
    ap.add_argument("--only", default="", help="comma-separated line names")
    ap.add_argument("--skip-random", action="store_true")
    ap.add_argument("--skip-builtin", action="store_true")
    ap.add_argument("--markdown", default="", help="also write the table to this file")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    lines = [(f[:-5], os.path.join(HAND, f)) for f in sorted(os.listdir(HAND)) if f.endswith(".toml")]
    if not args.skip_random:
        for seed in range(4000001, 4000021):
            path = os.path.join(args.out, "random-%d.toml" % seed)
            subprocess.check_call([args.debunch, "scenario", "random", "--seed", str(seed), "--out", path],
                                  stdout=subprocess.DEVNULL)
            lines.append(("random-%d" % seed, os.path.abspath(path)))
    if not args.skip_builtin:
        lines += [(b, b) for b in BUILTIN]
    if args.only:
        keep = set(args.only.split(","))
        lines = [l for l in lines if l[0] in keep]
    rows = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = {pool.submit(run_line, args, n, s): n for n, s in lines}
        for fut in concurrent.futures.as_completed(futures):
            r = fut.result()
            rows.append(r)
            print("%-28s %s %6.0f s %s" % (r["line"], "ok" if r["ok"] else "FAIL", r["time"], r["why"]),
                  file=sys.stderr, flush=True)
    order = {n: k for k, (n, _) in enumerate(lines)}
    rows.sort(key=lambda r: order[r["line"]])
    table = ["| line | rounds | worst segment error | time (s) | result |", "|---|---|---|---|---|"]
    for r in rows:
        table.append("| %s | %s | %s | %.0f | %s |" % (r["line"], r["rounds"], r["worst"], r["time"],
                                                    "ok" if r["ok"] else "fail: " + r["why"]))
    text = "\n".join(table) + "\n"
    print(text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text)
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
