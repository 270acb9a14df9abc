"""figures/headway_frontier.py: the closed-form frontier of RMS e and d (README, "Why RMS e
and d cannot both be <= 1.15x the floor") against a second method, simulated causal
controllers of the deviations, and the script's check of a benchmark CSV."""
import importlib.util
import math
import subprocess
import sys

import numpy as np

from conftest import SOURCE_DIR

_SCRIPT = SOURCE_DIR / "figures" / "headway_frontier.py"
_spec = importlib.util.spec_from_file_location("headway_frontier", _SCRIPT)
frontier = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(frontier)


def simulate(gains, n=400_000, seed=3):
    """e_k = sum_m gains[m] e_{k-1-m} + eps_k with unit-std delays: RMS e, RMS d = e_k - e_{k-1}."""
    eps = np.random.default_rng(seed).standard_normal(n)
    e = np.zeros(n)
    for k in range(n):
        e[k] = eps[k] + sum(g * e[k - 1 - m] for m, g in enumerate(gains) if k - 1 - m >= 0)
    e = e[1000:]  # past the start-up
    return math.sqrt(np.mean(e**2)), math.sqrt(np.mean(np.diff(e) ** 2))


def test_closed_form_points():
    # alpha = 1/2: both 2/sqrt(3); alpha -> 0 (no correction): e = 1, d = sqrt(2).
    equal = 2 / math.sqrt(3)
    assert abs(frontier.frontier_d(equal) - equal) < 1e-12
    assert abs(frontier.frontier_d(1 + 1e-12) - math.sqrt(2)) < 1e-5
    assert frontier.frontier_d(1.0) == math.inf
    # e = 1.15 forces d above 1.15 (the target box is out of reach).
    assert frontier.frontier_d(1.15) > 1.156


def test_simulated_controllers_reach_it_or_stay_above():
    # p_k = alpha e_{k-1} lies on the frontier (second method: simulation).
    for alpha in (0.25, 0.5, 0.8):
        rms_e, rms_d = simulate([alpha])
        assert abs(rms_e - 1 / math.sqrt(1 - alpha**2)) < 0.01
        assert abs(rms_d - frontier.frontier_d(rms_e)) < 0.01
    # Other causal rules lie above it.
    for gains in ([0.5, 0.3], [0.9, -0.3], [-0.4]):
        rms_e, rms_d = simulate(gains)
        assert rms_d > frontier.frontier_d(rms_e) + 0.02, gains


def test_script_checks_a_benchmark_csv(tmp_path):
    csv = tmp_path / "benchmark.csv"
    header = ("line,origin,controller,seeds,total_cost,total_cost_ci_low,total_cost_ci_high,rms_schedule_deviation,"
              "rms_headway_deviation,noise_floor,rms_schedule_over_floor,rms_headway_over_floor,cost_over_mpc,note\n")
    csv.write_text(header
                   + "a,built-in,mpc,100,1,1,1,1,1,1,1.06,1.30,1,\n"
                   + "a,built-in,clairvoyant,5,1,1,1,1,1,1,0.2,0.2,0.2,\n"  # sees the delays: left out
                   + "b,built-in,odd,100,1,1,1,1,1,1,1.15,1.10,1,\n")
    out = subprocess.run([sys.executable, str(_SCRIPT), str(csv)], capture_output=True, text=True, check=True).stdout
    assert "2 rows; below the frontier: 1" in out
    assert "odd" in out.splitlines()[3]  # the closest row, below the frontier
