#!/usr/bin/python3
"""Evaluate a custom Python controller against the built-in `headway` on the same draws.

    PYTHONPATH=build/python /usr/bin/python3 python/examples/custom_controller.py [SEEDS]

Trains nothing. The custom rule adds the two forces that `headway` does not use:

- hold at the stop as Daganzo (2009): u_b = s_j + 0.5 (H - h);
- ask the next signal for priority and cruise faster when the weighted headway deviation
  d~ says the bus is falling behind the buses ahead (d~ > 0), slower when it is catching
  up: u_k = -0.5 d~, u_c = -0.5 d~ (the simulator clips both to the segment's ranges).

Both controllers run on seeds 0 ... SEEDS-1 (default 20) of beijing-line-16, so every
difference in the table comes from the controllers, not from the draws.
"""
import sys

import debunch


def multi_strategy(ctx):
    hold = ctx.slack + 0.5 * (ctx.planned_headway - ctx.headway)
    behind = ctx.weighted_headway_deviation
    return hold, -0.5 * behind, -0.5 * behind


def main():
    seeds = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    scenario = debunch.Scenario("beijing-line-16")
    custom = debunch.evaluate(multi_strategy, scenario, seeds)
    headway = debunch.evaluate("headway", scenario, seeds)
    print(debunch.format_table([headway, custom]))

    # The per-visit tables are there too, e.g. bus 9's forces in the first run:
    v = custom.visits
    rows = (v["seed"] == 0) & (v["bus"] == 9) & (v["visit"] < 5)
    print("bus 9, seed 0, first visits:  visit  hold  signal  cruise")
    for p, b, k, c in zip(v["visit"][rows], v["hold"][rows], v["signal"][rows], v["cruise"][rows]):
        print(f"{p:>35d} {b + 0.0:5.1f} {k + 0.0:7.1f} {c + 0.0:7.1f}")


if __name__ == "__main__":
    main()
