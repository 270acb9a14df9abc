"""Timepoints (model.md §2.4) through Python: a controller is told `timepoint`, and an early
bus never leaves a timepoint before its scheduled departure, in simulate() and in Env."""
import numpy as np

import debunch

# Three stations, H = 100 s, station 1 a timepoint with 40 s of slack (its layover).
SCENARIO = """name = "tiny-timepoint"
[service]
buses = 3
headway = 100
loops = 2
[stations]
run_time = [50, 60, 70]
demand_rate = [0.1, 0.2, 0.0]
slack = [0, 40, 0]
timepoint = [false, true, false]
"""


def scenario_file(tmp_path):
    path = tmp_path / "tiny-timepoint.toml"
    path.write_text(SCENARIO)
    return str(path)


def test_the_context_says_timepoint_and_early_buses_wait(tmp_path):
    path = scenario_file(tmp_path)
    told = []

    def none(ctx):
        told.append((ctx.station, ctx.timepoint, ctx.ready, ctx.scheduled_departure))
        return (0.0, 0.0, 0.0)

    table = debunch.simulate(none, path, 3)
    assert told and all(tp == (station == 1) for station, tp, _, _ in told)
    # At the timepoint: departure = max(ready, scheduled departure), the hold column 0.
    at = np.asarray(table["station"]) == 1
    moves = at & ~np.isnan(np.asarray(table["departure"], dtype=float))
    dep = np.asarray(table["departure"], dtype=float)[moves]
    ready = [r for s, _, r, _ in told if s == 1]
    sched = [d for s, _, _, d in told if s == 1]
    assert len(ready) == moves.sum()
    # Compare as sets of (ready, scheduled) pairs: the context's order is event order.
    expected = sorted(max(r, d) for r, d in zip(ready, sched))
    assert np.allclose(sorted(dep), expected, atol=1e-9)
    assert any(d > r + 1e-6 for r, d in zip(ready, sched)), "no bus was early: the test would not see the rule"
    assert np.all(np.asarray(table["hold"], dtype=float)[moves] == 0.0)


def test_env_holds_the_timepoint_too(tmp_path):
    path = scenario_file(tmp_path)
    env = debunch.Env(path, seed=3)
    env.reset()
    done = False
    while not done:
        _, _, done, _, _ = env.step([0.0, 0.0, 0.0])
    env_table = env.visits()
    sim_table = debunch.simulate("none", path, 3)
    assert np.array_equal(np.asarray(env_table["departure"], dtype=float),
                          np.asarray(sim_table["departure"], dtype=float), equal_nan=True)
    # The rule itself, on Env's records: the scheduled departure at station 1 is
    # t + beta_1 H + s_1 = t + 20 + 40 s.
    st = np.asarray(env_table["station"])
    dep = np.asarray(env_table["departure"], dtype=float)
    t = np.asarray(env_table["scheduled_arrival"], dtype=float)
    rows = (st == 1) & ~np.isnan(dep)
    assert rows.any() and np.all(dep[rows] >= t[rows] + 60.0 - 1e-9)
