"""figures/headway_frontier.py: the frontier of RMS e and d on a finite chain of arrivals that
starts at the dummy bus (docs/frontier.md), checked by second methods: a quadratic program over
every causal linear rule, and Monte-Carlo simulations of the recursion from its first arrival
(no start-up dropped), with the "half the leader's deviation" rule among them.

Needs numpy only, not the compiled module; without the module built, run it as
    /usr/bin/python3 -m pytest --noconftest python/tests/test_headway_frontier.py -q
"""
import importlib.util
import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

SOURCE_DIR = pathlib.Path(__file__).resolve().parents[2]
_SCRIPT = SOURCE_DIR / "figures" / "headway_frontier.py"
_spec = importlib.util.spec_from_file_location("headway_frontier", _SCRIPT)
frontier = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(frontier)

STATIONARY = 2 / math.sqrt(3)  # the old claim: no causal controller below this on both


def qp_optimum(n, lam, blind_steps=()):
    """Second method: the best causal *linear* rule by a quadratic program, no Riccati.

    Every causal linear rule writes e = L eps with L unit lower triangular (e_k = eps_k +
    sum_{j<k} L_kj eps_j); a blind step k forbids L_{k,k-1}. With d = Dd e (d_1 = e_1: the dummy),
    mean e^2 + lam mean d^2 = sum_j l_j' Q l_j / n, Q = I + lam Dd'Dd, column by column.
    Returns (the least weighted cost, mean e^2, mean d^2) of the minimizer."""
    Dd = np.eye(n) - np.eye(n, k=-1)
    Q = np.eye(n) + lam * Dd.T @ Dd
    L = np.zeros((n, n))
    for j in range(n):
        free = [i for i in range(j + 1, n) if not (i == j + 1 and (i + 1) in blind_steps)]
        L[j, j] = 1.0
        if free:
            L[free, j] = -np.linalg.solve(Q[np.ix_(free, free)], Q[free, j])
    E, D = np.sum(L**2) / n, np.sum((Dd @ L) ** 2) / n
    return E + lam * D, E, D


def simulate(rule, n, chains, seed, blind=0.0, noise="normal"):
    """Monte-Carlo of the recursion from the dummy (e_0 = 0), every arrival kept.

    rule(k, known, e_hist) -> p_k, vectorized over chains: `known` is the leader's deviation as
    far as the controller knows it (the leader's planned part at a blind step). Unit-variance
    noise. Returns the arrays e, d of shape (chains, n)."""
    rng = np.random.default_rng(seed)
    if noise == "normal":
        eps = rng.standard_normal((chains, n))
    else:  # the model's skewed truncated normal (std 10 on [-5, 30]), centred and scaled to std 1
        x = rng.normal(0.0, 10.0, size=(chains * n * 3,))
        x = x[(x >= -5) & (x <= 30)][: chains * n].reshape(chains, n)
        eps = (x - x.mean()) / x.std()
    e = np.zeros((chains, n + 1))  # column 0: the dummy bus, on schedule
    planned = np.zeros((chains, n + 1))
    blind_mask = rng.random((chains, n + 1)) < blind
    blind_mask[:, :2] = False  # the first arrival's leader is the dummy
    for k in range(1, n + 1):
        known = np.where(blind_mask[:, k], planned[:, k - 1], e[:, k - 1])
        planned[:, k] = rule(k, known, e[:, :k])
        e[:, k] = planned[:, k] + eps[:, k - 1]
    return e[:, 1:], np.diff(e, axis=1)


def pooled_rms(x):
    return math.sqrt(float(np.mean(x**2)))


def half_leader(k, known, hist):
    """Aim at the schedule plus half the leader's observed deviation."""
    return 0.5 * known


# --- the closed forms against the quadratic program -----------------------------------------

@pytest.mark.parametrize("n", [1, 2, 5, 24, 38])
@pytest.mark.parametrize("alpha", [0.2, 0.5, 0.8])
def test_weighted_bound_and_frontier_point_equal_the_qp(n, alpha):
    lam = frontier.lam_of(alpha)
    J, E, D = qp_optimum(n, lam)
    assert frontier.weighted_bound(alpha, n) == pytest.approx(J, rel=1e-10)
    Ef, Df = frontier.optimal_point(alpha, n)
    assert Ef == pytest.approx(E, rel=1e-8) and Df == pytest.approx(D, rel=1e-8)


@pytest.mark.parametrize("alpha", [0.3, 0.55])
def test_blind_steps_by_the_qp(alpha):
    n, blind = 24, {2, 5, 9, 10, 17, 24}  # steps whose decision came before the leader's arrival
    pattern = [1.0 if k in blind else 0.0 for k in range(1, n + 1)]
    J, E, D = qp_optimum(n, frontier.lam_of(alpha), blind)
    assert frontier.weighted_bound(alpha, n, pattern) == pytest.approx(J, rel=1e-10)
    Ef, Df = frontier.optimal_point(alpha, n, pattern)
    assert Ef == pytest.approx(E, rel=1e-8) and Df == pytest.approx(D, rel=1e-8)
    # Missing information only costs: the bound rises.
    assert J > qp_optimum(n, frontier.lam_of(alpha))[0]


def test_gain_and_riccati_closed_forms_against_the_recursion():
    for alpha in (0.1, 0.5, 0.9):
        lam, n = frontier.lam_of(alpha), 30
        a = [0.0] * (n + 2)
        for k in range(n, 0, -1):
            a[k] = lam * (1 + a[k + 1]) / (1 + lam + a[k + 1])
        assert np.allclose(frontier.riccati(alpha, n)[1:], a[1:], rtol=1e-12, atol=1e-14)
        g = [lam / (1 + lam + a[k + 1]) for k in range(1, n + 1)]
        assert np.allclose(frontier.optimal_gains(alpha, n)[1:], g, rtol=1e-12)


def test_constant_rule_closed_form_against_exact_moments():
    for alpha in (0.0, 0.3, 0.5, 0.9):
        for n in (1, 3, 24, 38):
            assert np.allclose(frontier.constant_rule(alpha, n), frontier.rule_moments([0.0] + [alpha] * n),
                               rtol=1e-12)


def test_stationary_limit():
    # n = inf is the old curve: (RMS d)^2 = 2 / (1 + alpha) at (RMS e)^2 = 1 / (1 - alpha^2).
    for alpha in (0.25, 0.5, 0.8):
        e = 1 / math.sqrt(1 - alpha**2)
        assert frontier.frontier_d(e, math.inf) == pytest.approx(math.sqrt(2 / (1 + alpha)), rel=1e-9)
    assert frontier.equal_point(math.inf)[0] == pytest.approx(STATIONARY, rel=1e-9)
    # Long chains approach it from below, monotonically.
    eq = [frontier.equal_point(n)[0] for n in (1, 2, 8, 24, 38, 200, 5000)]
    assert eq[0] == pytest.approx(1.0) and all(x < y for x, y in zip(eq, eq[1:])) and eq[-1] < STATIONARY
    assert STATIONARY - eq[-1] < 1e-3
    assert frontier.frontier_d(0.999, 24) == math.inf
    assert frontier.frontier_d(1.0, 24) == pytest.approx(math.sqrt(2 - 1 / 24))  # p = 0: d = eps_k - eps_{k-1}


# --- Monte-Carlo of the recursion, start-up included -----------------------------------------

def test_half_leader_rule_simulated_beats_the_stationary_claim_and_respects_the_finite_frontier():
    # 20 stops, 8 buses, 3 loops: 20 chains of 24 arrivals per seed; 5,000 seeds.
    n, seeds, stations = 24, 5_000, 20
    e, d = simulate(half_leader, n, seeds * stations, seed=1)
    rms_e, rms_d = pooled_rms(e), pooled_rms(d)
    exact_e, exact_d = (math.sqrt(x) for x in frontier.constant_rule(0.5, n))
    # Second method: the closed form (both 1.1467), within the simulation's error (~0.1 %).
    assert rms_e == pytest.approx(exact_e, rel=3e-3) and rms_d == pytest.approx(exact_d, rel=3e-3)
    assert exact_e == pytest.approx(1.14665, abs=1e-5) and exact_d == pytest.approx(1.14665, abs=1e-5)
    # The old statement fails: both below 2/sqrt(3), in the closed form and in the simulation.
    assert exact_e < STATIONARY - 0.008 and exact_d < STATIONARY - 0.008
    assert rms_e < STATIONARY - 0.004 and rms_d < STATIONARY - 0.004
    assert rms_d < frontier.frontier_d(rms_e, math.inf)
    # ... but the finite-chain frontier holds: on or above it (0.09 % above, exactly).
    assert exact_d >= frontier.frontier_d(exact_e, n)
    assert exact_d / frontier.frontier_d(exact_e, n) == pytest.approx(1.0009, abs=2e-4)
    assert rms_d >= frontier.frontier_d(rms_e, n) * (1 - 3e-3)
    # Dropping the start-up, as the old test did, hides it: the tail sits at the stationary values.
    assert pooled_rms(e[:, 12:]) == pytest.approx(STATIONARY, rel=4e-3)


def test_other_causal_rules_lie_above_the_finite_frontier():
    n, chains = 24, 20_000
    rules = {
        "two lags": lambda k, known, h: 0.5 * known + (0.3 * h[:, -2] if h.shape[1] >= 2 else 0.0),
        "nonlinear": lambda k, known, h: 0.8 * np.tanh(known),
        "growing gain": lambda k, known, h: min(0.9, 0.05 * k) * known,
        "over-correct": lambda k, known, h: -0.4 * known,
    }
    for name, rule in rules.items():
        for noise in ("normal", "truncated"):
            e, d = simulate(rule, n, chains, seed=2, noise=noise)
            rms_e, rms_d = pooled_rms(e), pooled_rms(d)
            assert rms_d > frontier.frontier_d(rms_e, n) * 1.005, (name, noise, rms_e, rms_d)
    # The optimal time-varying rule reaches the frontier (simulation against the closed form).
    g = frontier.optimal_gains(0.5, n)
    e, d = simulate(lambda k, known, h: g[k] * known, n, 60_000, seed=3)
    E, D = frontier.optimal_point(0.5, n)
    assert pooled_rms(e) == pytest.approx(math.sqrt(E), rel=3e-3)
    assert pooled_rms(d) == pytest.approx(math.sqrt(D), rel=3e-3)


def test_blind_fraction_simulated():
    # Decisions taken before the leader reached the stop (14.5 % on beijing-line-16): random steps.
    n, f = 38, 0.145
    g = frontier.optimal_gains(0.55, n)
    e, d = simulate(lambda k, known, h: g[k] * known, n, 60_000, seed=4, blind=f)
    E, D = frontier.optimal_point(0.55, n, f)
    assert pooled_rms(e) == pytest.approx(math.sqrt(E), rel=3e-3)
    assert pooled_rms(d) == pytest.approx(math.sqrt(D), rel=3e-3)
    # The half-leader rule, blind on the same steps, stays above that frontier.
    e, d = simulate(half_leader, n, 60_000, seed=5, blind=f)
    assert pooled_rms(d) >= frontier.frontier_d(pooled_rms(e), n, f) * (1 - 3e-3)
    # With it the 1.15 target is out of reach again; without it, it is not (chain of 38).
    assert frontier.frontier_d(1.15, n, f) > 1.17
    assert frontier.frontier_d(1.15, n) < 1.15


def test_mean_of_per_seed_rms_falls_below_the_floor():
    # No control (p = 0): e = eps, so the pooled RMS e is the floor exactly. A seed of a 2-bus,
    # 8-stop, 1-loop line has 16 arrivals; the mean over seeds of per-seed RMS is
    # E[chi_16] / 4 = sqrt(2/16) Gamma(8.5) / Gamma(8) = 0.9845 (Jensen), below the floor.
    e, _ = simulate(lambda k, known, h: 0.0 * known, 2, 8 * 100_000, seed=6)
    per_seed = np.sqrt(np.mean(e.reshape(100_000, 16) ** 2, axis=1))
    exact = math.sqrt(2 / 16) * math.exp(math.lgamma(8.5) - math.lgamma(8))
    assert exact == pytest.approx(0.9845, abs=1e-4)
    assert float(np.mean(per_seed)) == pytest.approx(exact, abs=2e-3)
    assert float(np.mean(per_seed)) < 0.99
    assert math.sqrt(float(np.mean(per_seed**2))) == pytest.approx(1.0, abs=3e-3)  # pooled: the floor


# --- the script's check of a benchmark CSV ----------------------------------------------------

def test_script_checks_a_benchmark_csv(tmp_path):
    csv = tmp_path / "benchmark.csv"
    header = ("line,origin,controller,seeds,total_cost,total_cost_ci_low,total_cost_ci_high,rms_schedule_deviation,"
              "rms_headway_deviation,noise_floor,rms_schedule_over_floor,rms_headway_over_floor,cost_over_mpc,note\n")
    half = math.sqrt(frontier.constant_rule(0.5, 24)[0])
    csv.write_text(header
                   + "beijing-line-16,built-in,mpc,100,1,1,1,1,1,1,1.06,1.30,1,\n"  # chain 38 from scenarios/
                   + "a,built-in,clairvoyant,5,1,1,1,1,1,1,0.2,0.2,0.2,\n"  # sees the delays: left out
                   + "b,built-in,odd,100,1,1,1,1,1,1,1.15,1.10,1,\n"
                   + f"c,built-in,half,100,1,1,1,1,1,1,{half + 1e-4},{half + 1e-4},1,\n"
                   + "mystery,built-in,mpc,100,1,1,1,1,1,1,1.5,1.5,1,\n")
    run = lambda *a: subprocess.run([sys.executable, str(_SCRIPT), str(csv), *a], capture_output=True, text=True,
                                    check=True).stdout
    out = run("--chain", "b=24", "--chain", "c=24")
    assert "skipped lines of unknown chain length (give --lines DIR or --chain): mystery" in out
    assert "3 rows; below the frontier: 1" in out  # the half rule is above the chain's frontier
    lines = out.splitlines()
    closest = lines.index(next(x for x in lines if x.startswith("closest rows")))
    assert "odd" in lines[closest + 1] and "half" in lines[closest + 2]
    assert "chain 24: 1.1460" in out and "chain 38: 1.1492" in out
    # Against the stationary curve (a very long chain) the half rule would count as below.
    out = run("--chain", "b=2000", "--chain", "c=2000", "--chain", "9")
    assert "4 rows; below the frontier: 2" in out
    # A blind fraction raises every frontier.
    out = run("--chain", "24", "--blind", "0.145")
    assert "chain 24: 1.1679" in out and "chain 38: 1.1716" in out
