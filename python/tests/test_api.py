"""The pure-Python layer (spaces, results, tables) and the shipped scripts."""
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import debunch

PYTHON_DIR = pathlib.Path(__file__).resolve().parents[1]


def test_box():
    b = debunch.Box([0, -1], [1, np.inf])
    assert b.shape == (2,) and b.dtype == np.float64
    rng = np.random.default_rng(0)
    assert all(b.contains(b.sample(rng)) for _ in range(20))
    assert [0.5, 3.0] in b and not b.contains([2.0, 0.0]) and not b.contains([0.5])
    assert b == debunch.Box(np.array([0.0, -1.0]), np.array([1.0, np.inf]))
    with pytest.raises(ValueError):
        debunch.Box([1.0], [0.0])


def test_evaluation_result_and_table():
    r = debunch.evaluate("headway", "beijing-line-16-train", range(3, 7))
    assert list(r.seeds) == [3, 4, 5, 6] and r.scenario == "beijing-line-16-train"
    assert set(r.measures) == set(debunch.MEASURES) == set(r.per_seed)
    for m in debunch.MEASURES:
        assert r.ci_low[m] <= r.measures[m] <= r.ci_high[m]
        assert r.measures[m] == pytest.approx(np.mean(r.per_seed[m]), rel=1e-12, abs=1e-12)
    assert r.noise_floor > 0
    assert tuple(r.visits) == ("seed",) + debunch.VISITS_COLUMNS
    assert len(r.visits["seed"]) == 4 * 6 * 21
    table = debunch.format_table([r, debunch.evaluate("none", "beijing-line-16-train", range(3, 7))])
    assert "| measure | headway | none |" in table and table.count("\n") == 4 + len(debunch.MEASURES)
    assert "max_abs_schedule_deviation" in r.table() and "headway" in repr(r)
    with pytest.raises(ValueError, match="unknown measure"):
        debunch.format_table([r], measures=["nope"])
    with pytest.raises(TypeError):
        debunch.format_table([{}])
    rec = debunch.as_structured(r.visits)
    assert rec.shape == (4 * 6 * 21,) and rec.dtype.names[0] == "seed"
    assert np.array_equal(rec["arrival"], r.visits["arrival"])


def test_seed_forms_agree():
    a = debunch.evaluate("schedule", "beijing-line-16-train", 3, visits=False)
    b = debunch.evaluate("schedule", "beijing-line-16-train", np.arange(3), visits=False)
    c = debunch.evaluate("schedule", "beijing-line-16-train", [0, 1, 2], threads=2, visits=False)
    for m in debunch.MEASURES:
        assert np.array_equal(a.per_seed[m], b.per_seed[m])
        assert np.array_equal(a.per_seed[m], c.per_seed[m])


def _run(script, *args):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    proc = subprocess.run([sys.executable, str(PYTHON_DIR / script), *args], capture_output=True,
                          text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_example_script_runs():
    out = _run("examples/custom_controller.py", "3")
    assert "| measure | headway | multi_strategy |" in out


def test_benchmark_script_runs():
    out = _run("bench_env.py", "--scenario", "beijing-line-16-train", "--seconds", "0.02")
    assert "VecEnv(16).step" in out and "steps/s" in out
