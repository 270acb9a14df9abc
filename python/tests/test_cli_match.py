"""The Python module and the `debunch` CLI give exactly the same runs and measures."""
import csv
import json

import numpy as np
import pytest

import debunch
from conftest import assert_tables_identical, read_visits_csv

CASES = [
    ("none", "beijing-line-16", 0),
    ("schedule", "beijing-line-16", 7),
    ("headway", "beijing-line-16", 3),
    ("headway", "beijing-line-16-train", 11),
    ("none", "beijing-line-16-high-volume", 5),
] + [(c, "beijing-line-16-volume", 2)
     for c in ("backward", "two-way", "mpc") if c in debunch.controllers()]


@pytest.mark.parametrize("controller,scenario,seed", CASES)
def test_simulate_matches_cli_exactly(run_cli, tmp_path, controller, scenario, seed):
    out = tmp_path / "run"
    run_cli("simulate", "--controller", controller, "--scenario", scenario, "--seed", seed,
            "--out", out)
    expected = read_visits_csv(out / "visits.csv")
    got = debunch.simulate(controller, scenario, seed)
    assert tuple(got) == debunch.VISITS_COLUMNS
    assert got["bus"].dtype == np.int64 and got["arrival"].dtype == np.float64
    assert_tables_identical(got, expected)

    # summary.json holds the measures of that run: the same numbers from evaluate().
    summary = json.loads((out / "summary.json").read_text())
    result = debunch.evaluate(controller, scenario, [seed])
    assert result.scenario_hash == summary["scenario_hash"]
    for name in debunch.MEASURES:
        assert result.measures[name] == summary[name], name
        assert result.per_seed[name][0] == summary[name], name
    visits = dict(result.visits)
    assert np.all(visits.pop("seed") == seed)
    assert_tables_identical(visits, expected)


def test_downstream_matches_cli(run_cli, tmp_path):
    run_cli("simulate", "--controller", "headway", "--seed", 4, "--downstream", 2, "--out", tmp_path)
    expected = read_visits_csv(tmp_path / "visits.csv")
    assert_tables_identical(debunch.simulate("headway", seed=4, downstream=2), expected)


def test_trace_replay_matches_cli(run_cli, tmp_path):
    # A trace written from the seed-3 draws of the training scenario, with a few changes.
    scenario = debunch.Scenario("beijing-line-16-train")
    table = debunch.simulate("none", scenario, 3)
    moves = ~np.isnan(table["delay"])
    rows = sorted(zip(table["bus"][moves], table["visit"][moves], table["delay"][moves] * 1.5,
                      table["demand_noise"][moves]))
    trace = tmp_path / "trace.csv"
    with open(trace, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["bus", "visit", "delay", "demand_noise"])
        for b, v, d, n in rows:
            w.writerow([b, v, repr(float(d)), repr(float(n))])
    run_cli("simulate", "--controller", "schedule", "--scenario", "beijing-line-16-train",
            "--trace", trace, "--out", tmp_path / "run")
    expected = read_visits_csv(tmp_path / "run" / "visits.csv")
    got = debunch.simulate("schedule", "beijing-line-16-train", trace=str(trace))
    assert_tables_identical(got, expected)
    # The environment replays the same trace.
    env = debunch.Env("beijing-line-16-train", trace=trace)
    env.reset()
    done = False
    while not done:
        _, _, done, _, _ = env.step([0.0, 0.0, 0.0])
    assert_tables_identical(env.visits(), debunch.simulate("none", "beijing-line-16-train",
                                                           trace=trace))


def test_evaluate_matches_cli_evaluate(run_cli, tmp_path):
    run_cli("evaluate", "--controllers", "none,headway", "--scenario", "beijing-line-16-train",
            "--seeds", 6, "--seed", 10, "--out", tmp_path)
    per_seed = {}
    with open(tmp_path / "evaluation_seeds.csv", newline="") as f:
        for row in csv.DictReader(f):
            per_seed.setdefault(row["controller"], {}).setdefault(row["measure"], []).append(
                (int(row["seed"]), float(row["value"])))
    means = {}
    with open(tmp_path / "evaluation.csv", newline="") as f:
        for row in csv.DictReader(f):
            means[(row["controller"], row["measure"])] = (
                float(row["mean"]), float(row["ci_low"]), float(row["ci_high"]))
    for controller in ("none", "headway"):
        r = debunch.evaluate(controller, "beijing-line-16-train", range(10, 16), visits=False)
        assert r.visits is None
        assert list(r.seeds) == list(range(10, 16))
        for name in debunch.MEASURES:
            seeds, values = zip(*sorted(per_seed[controller][name]))
            assert list(seeds) == list(r.seeds)
            assert list(r.per_seed[name]) == list(values), (controller, name)
            assert (r.measures[name], r.ci_low[name], r.ci_high[name]) == \
                means[(controller, name)], (controller, name)


def test_learned_controller_matches_cli(run_cli, tmp_path):
    """A model trained by `debunch train` runs the same from Python (path or model=)."""
    run_cli("train", "--scenario", "beijing-line-16-train", "--downstream", 2, "--episodes", 2,
            "--workers", 1, "--seed", 1, "--out", tmp_path / "model")
    model = tmp_path / "model" / "model.json"
    run_cli("simulate", "--controller", "drl", "--model", model, "--seed", 3, "--out",
            tmp_path / "run")
    expected = read_visits_csv(tmp_path / "run" / "visits.csv")
    assert_tables_identical(debunch.simulate(str(model), "beijing-line-16", 3), expected)
    assert_tables_identical(debunch.simulate("drl", "beijing-line-16", 3, model=str(model)),
                            expected)
    r = debunch.evaluate(model, "beijing-line-16", [3])  # a pathlib.Path works too
    assert r.controller == "drl"
    assert np.array_equal(r.visits["arrival"], expected["arrival"])
