"""Passenger mode (model.md §9) through the Python module: the same runs as the CLI, the rider
columns and measures, the DecisionContext's load and queue, Env and VecEnv."""
import json

import numpy as np

import debunch
from conftest import assert_tables_identical, read_visits_csv

SCENARIO = "beijing-line-16-crowded"


def test_simulate_and_evaluate_match_cli(run_cli, tmp_path):
    out = tmp_path / "run"
    run_cli("simulate", "--controller", "headway", "--scenario", SCENARIO, "--seed", 4, "--out", out)
    expected = read_visits_csv(out / "visits.csv")
    got = debunch.simulate("headway", SCENARIO, 4)
    assert tuple(got) == debunch.VISITS_COLUMNS + debunch.RIDER_COLUMNS
    assert got["load"].dtype == np.int64
    assert_tables_identical(got, expected, debunch.VISITS_COLUMNS + debunch.RIDER_COLUMNS)
    summary = json.loads((out / "summary.json").read_text())
    result = debunch.evaluate("headway", SCENARIO, [4])
    for name in debunch.MEASURES + debunch.RIDER_MEASURES:
        assert result.measures[name] == summary[name], name
    # load = boardings - alightings so far, per bus; the demand noise is not drawn.
    for bus in range(19):
        rows = got["bus"] == bus
        assert np.array_equal(np.cumsum(got["boardings"][rows] - got["alightings"][rows]), got["load"][rows])
    assert np.all(got["load"] <= 70)
    assert np.nansum(np.abs(got["demand_noise"])) == 0.0
    assert "| passengers_boarded |" in debunch.format_table([result])


def test_paper_mode_has_no_rider_keys():
    r = debunch.evaluate("none", "beijing-line-16", [0])
    assert set(r.measures) == set(debunch.MEASURES)
    assert tuple(debunch.simulate("none", "beijing-line-16", 0)) == debunch.VISITS_COLUMNS


def test_context_load_and_queue():
    seen = []

    def spy(ctx):
        seen.append((ctx.bus, ctx.visit, ctx.queue, ctx.boardings, ctx.alightings, ctx.load))
        assert ctx.as_dict()["load"] == ctx.load
        return (0.0, 0.0, 0.0)

    table = debunch.simulate(spy, SCENARIO, 2)
    visits = table["visit"].max() + 1
    for bus, visit, queue, board, alight, load in seen:
        k = bus * visits + visit
        assert table["boardings"][k] == board and table["alightings"][k] == alight
        assert table["load"][k] == load
        assert queue == board + table["left_behind"][k]
    assert any(q > b for _, _, q, b, _, _ in seen), "the crowded line should leave someone behind"
    # A Python controller doing nothing meets the same riders as the built-in `none`.
    none = debunch.simulate("none", SCENARIO, 2)
    assert np.array_equal(none["boardings"], table["boardings"])


def test_env_and_vecenv_run_in_passenger_mode():
    env = debunch.Env(SCENARIO)
    obs, info = env.reset(seed=3)
    done = False
    while not done:
        obs, reward, done, truncated, info = env.step(np.zeros(3))
    assert set(debunch.RIDER_MEASURES) <= set(info["measures"])
    assert 8000 < info["measures"]["passengers_boarded"] < 9100  # 0.75 riders/s x 11,400 s
    assert env.measures()["max_load"] <= 70
    vec = debunch.VecEnv(2, SCENARIO, threads=1)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (2, 3)
    ended = 0
    for _ in range(19 * 40):
        obs, rewards, terminated, truncated, info = vec.step(np.zeros((2, 3)))
        ended += int(terminated.sum())
    assert ended == 2  # both episodes of 760 decisions ended once
