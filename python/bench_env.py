#!/usr/bin/python3
"""Throughput of the Python environments: steps per second.

    PYTHONPATH=build/python /usr/bin/python3 python/bench_env.py [--scenario NAME] [--seconds S]

Measures, on one scenario (default beijing-line-16: 19 buses x 40 moves = 760 steps per
episode), with a fixed action (so the policy costs nothing):

- Env.step in a Python loop (one simulator);
- 16 Env in a plain Python for-loop (one step of each per round);
- VecEnv(16).step, one batched call per round, with 1 thread and with every hardware thread;
- evaluate(): the built-in `headway` (C++) and the same rule as a Python callable.

A "step" is one bus decision of one simulator; episodes restart automatically.
"""
import argparse
import os
import time

import numpy as np

import debunch


def timed(fn, seconds, repeats=3):
    """Calls fn() (which returns the steps it made) for `seconds`, split into `repeats`
    rounds; the best round's steps/s (the least disturbed by other processes)."""
    fn()  # warm up
    best = 0.0
    for _ in range(repeats):
        steps, start = 0, time.perf_counter()
        while True:
            steps += fn()
            elapsed = time.perf_counter() - start
            if elapsed >= seconds / repeats:
                break
        best = max(best, steps / elapsed)
    return best


def bench_env(scenario, seconds):
    env = debunch.Env(scenario, seed=0)
    env.reset()
    action = np.zeros(3)
    chunk = 10_000

    def run():
        step, reset = env.step, env.reset
        for _ in range(chunk):
            if step(action)[2]:
                reset()
        return chunk
    return timed(run, seconds)


def bench_env_loop(scenario, n, seconds):
    envs = [debunch.Env(scenario, seed=k) for k in range(n)]
    for e in envs:
        e.reset()
    action = np.zeros(3)
    rounds = 1_000

    def run():
        for _ in range(rounds):
            for e in envs:
                if e.step(action)[2]:
                    e.reset()
        return rounds * n
    return timed(run, seconds)


def bench_vec(scenario, n, threads, seconds):
    vec = debunch.VecEnv(n, scenario, seed=0, threads=threads)
    vec.reset()
    actions = np.zeros((n, 3))
    rounds = 1_000

    def run():
        step = vec.step
        for _ in range(rounds):
            step(actions)
        return rounds * n
    return timed(run, seconds), vec.threads


def bench_evaluate(scenario, controller, seeds):
    s = debunch.Scenario(scenario)
    best = 0.0
    for _ in range(3):
        start = time.perf_counter()
        debunch.evaluate(controller, s, seeds, visits=False, threads=1)
        best = max(best, seeds * s.buses * s.moves_per_bus / (time.perf_counter() - start))
    return best


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="beijing-line-16")
    p.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    p.add_argument("--n", type=int, default=16, help="environments for the batched runs")
    a = p.parse_args()

    env = bench_env(a.scenario, a.seconds)
    loop = bench_env_loop(a.scenario, a.n, a.seconds)
    vec1, _ = bench_vec(a.scenario, a.n, 1, a.seconds)
    vecn, threads = bench_vec(a.scenario, a.n, 0, a.seconds)

    def python_headway(ctx):
        return (ctx.slack + 0.5 * (ctx.planned_headway - ctx.headway), 0.0, 0.0)
    ev_cpp = bench_evaluate(a.scenario, "headway", 200)
    ev_py = bench_evaluate(a.scenario, python_headway, 20)

    rows = [
        ("Env.step in a Python loop", env),
        (f"{a.n} x Env in a Python for-loop", loop),
        (f"VecEnv({a.n}).step, 1 thread", vec1),
        (f"VecEnv({a.n}).step, {threads} threads", vecn),
        ("evaluate('headway'), C++ controller, 1 thread", ev_cpp),
        ("evaluate(python_headway), Python callable", ev_py),
    ]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"Scenario {a.scenario}, {os.cpu_count()} hardware threads, load average {load:.1f}, "
          f"numpy {np.__version__}\n")
    print("| what | steps/s | vs Python for-loop |")
    print("|---|---|---|")
    for name, rate in rows:
        print(f"| {name} | {rate:,.0f} | {rate / loop:.1f}x |")


if __name__ == "__main__":
    main()
