"""Env and VecEnv: Gymnasium conventions, rollout invariants, agreement with simulate()."""
import numpy as np
import pytest

import debunch
from conftest import assert_tables_identical

TRAIN = "beijing-line-16-train"


def rollout(env, policy, seed=None):
    obs, info = env.reset(seed=seed)
    steps = [(obs, 0.0, False, info)]
    done = False
    while not done:
        obs, reward, done, truncated, info = env.step(policy(obs, info))
        assert truncated is False
        steps.append((obs, reward, done, info))
    return steps


def test_spaces():
    env = debunch.Env("beijing-line-16")
    o, a = env.observation_space, env.action_space
    assert o.shape == (3,) and a.shape == (3,) and o.dtype == np.float64 == a.dtype
    assert o.low[2] == 0.0 and np.isinf(o.high).all()
    assert a.low[0] == 0.0 and a.high[0] == 20.0 and a.low[1] == -20.0 and a.high[1] == 20.0
    assert a.low[2] < 0 < a.high[2]
    assert a.contains(a.sample(np.random.default_rng(0)))
    masked = debunch.Env("beijing-line-16", strategies=["hold"]).action_space
    assert np.array_equal(masked.low, [0, 0, 0]) and np.array_equal(masked.high, [20, 0, 0])


@pytest.mark.parametrize("scenario", [TRAIN, "beijing-line-16"])
def test_rollout_invariants(scenario):
    env = debunch.Env(scenario, seed=5)
    s = env.scenario
    steps = rollout(env, lambda o, i: [0.0, 0.0, 0.0])
    n_steps = len(steps) - 1
    assert n_steps == s.buses * s.moves_per_bus == env.steps_per_episode == env.steps
    assert env.done
    decisions = [st[3] for st in steps[:-1]]
    # Every bus decides at visits 0 ... L*N-1 exactly once, in order, in event-time order.
    for b in range(s.buses):
        visits = [d["visit"] for d in decisions if d["bus"] == b]
        assert visits == list(range(s.moves_per_bus))
    times = [d["time"] for d in decisions]
    assert all(t0 <= t1 for t0, t1 in zip(times, times[1:]))
    for d in decisions:
        assert d["station"] == d["visit"] % s.stations and d["trip"] == d["visit"] // s.stations
        assert d["reward_visit"] == d["visit"] - 1
        assert np.array_equal(d["action_low"], s.action_low[d["station"]])
        assert np.array_equal(d["action_high"], s.action_high[d["station"]])
    # Step rewards are the deciding bus's previous move; final moves come in final_rewards.
    last = steps[-1]
    assert last[2] and np.array_equal(last[0], np.zeros(3)) and last[3]["bus"] == -1
    table = env.visits()
    reward = {(b, v): r for b, v, r in zip(table["bus"], table["visit"], table["reward"])}
    for (obs, r, done, info) in steps[1:-1]:
        expected = reward[(info["bus"], info["visit"] - 1)] if info["visit"] > 0 else 0.0
        assert r == expected
    final = last[3]["final_rewards"]
    assert final.shape == (s.buses,)
    assert np.array_equal(final, [reward[(b, s.moves_per_bus - 1)] for b in range(s.buses)])
    landed = [x for st in steps[1:] for x in st[3]["landed"]]
    assert sorted(landed) == [(b, s.moves_per_bus - 1, final[b]) for b in range(s.buses)]
    total = sum(st[1] for st in steps) + final.sum()
    assert total == pytest.approx(np.nansum(table["reward"]), rel=1e-12)
    assert last[3]["measures"] == env.measures()
    # Zero actions are the `none` controller; observations are the table's e, d~, dwell.
    assert_tables_identical(table, debunch.simulate("none", scenario, 5))
    for (obs, _, _, info) in steps[:-1]:
        row = info["bus"] * (s.moves_per_bus + 1) + info["visit"]
        assert np.array_equal(obs, [table["schedule_deviation"][row],
                                    table["weighted_headway_deviation"][row], table["dwell"][row]])


def test_env_with_headway_policy_matches_builtin():
    env = debunch.Env("beijing-line-16", seed=2)
    s = env.scenario
    slack, H = s.slack, s.headway

    def policy(obs, info):
        return np.array([slack[info["station"]] + 0.5 * (H - info["headway"]), 0.0, 0.0])

    rollout(env, policy)
    assert_tables_identical(env.visits(), debunch.simulate("headway", s, 2))


def test_actions_are_clipped_and_masked():
    env = debunch.Env(TRAIN, strategies="hold,cruise")
    rollout(env, lambda o, i: (1e9, -1e9, -np.inf))
    t = env.visits()
    moves = ~np.isnan(t["hold"])
    assert np.all(t["hold"][moves] == 20.0) and np.all(t["signal"][moves] == 0.0)
    assert np.array_equal(t["cruise"][moves], env.scenario.action_low[t["station"][moves], 2])
    assert env.strategies == ("hold", "cruise")


def test_reset_seeds_and_determinism():
    env = debunch.Env(TRAIN, seed=7)
    _, info = env.reset()
    assert info["seed"] == 7 and env.seed == 7
    a = rollout(env, lambda o, i: [3.0, -2.0, 1.0], seed=None)  # the next episode: 8
    assert a[0][3]["seed"] == 8
    b = rollout(env, lambda o, i: [3.0, -2.0, 1.0], seed=8)
    assert [x[1] for x in a] == [x[1] for x in b]
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(a, b))
    _, info = env.reset()
    assert info["seed"] == 9
    _, info = env.reset(seed=0)
    assert info["seed"] == 0
    with pytest.raises(TypeError):
        env.reset(options=3)


def test_step_order_errors():
    env = debunch.Env(TRAIN)
    with pytest.raises(RuntimeError, match="before Env.reset"):
        env.step([0, 0, 0])
    with pytest.raises(RuntimeError, match="once the episode has ended"):
        env.visits()
    rollout(env, lambda o, i: [0, 0, 0])
    with pytest.raises(RuntimeError, match="after the episode ended"):
        env.step([0, 0, 0])
    env.reset()
    with pytest.raises(RuntimeError):
        env.measures()


@pytest.mark.parametrize("action,exc,msg", [
    ([0, 0], ValueError, "got 2"),
    (np.zeros(4), ValueError, r"shape \(4,\)"),
    (np.zeros((1, 3)), ValueError, r"shape \(1, 3\)"),
    ("abc", TypeError, "3 numbers"),
    (None, TypeError, "3 numbers"),
    ([0, None, 0], TypeError, "signal"),
    (np.array(["a", "b", "c"]), TypeError, "dtype"),
])
def test_bad_actions_raise(action, exc, msg):
    env = debunch.Env(TRAIN)
    env.reset()
    with pytest.raises(exc, match=msg):
        env.step(action)
    env.step([0, 0, 0])  # the env is still usable after a refused action


def test_vecenv_matches_envs_and_autoresets():
    n = 3
    vec = debunch.VecEnv(n, TRAIN, seed=20, threads=2)
    envs = [debunch.Env(TRAIN, seed=20 + k) for k in range(n)]
    assert vec.num_envs == n and len(vec) == n
    assert vec.observation_space.shape == (n, 3) and vec.single_action_space.shape == (3,)
    obs, info = vec.reset()
    assert obs.shape == (n, 3)
    singles = [e.reset() for e in envs]
    assert np.array_equal(obs, np.stack([o for o, _ in singles]))
    assert list(info["seed"]) == [20, 21, 22]
    rng = np.random.default_rng(1)
    steps = vec.steps_per_episode
    for t in range(steps + 2):  # one full episode, then into the next one
        actions = rng.uniform(-10, 25, size=(n, 3))
        obs, rew, term, trunc, info = vec.step(actions)
        assert obs.shape == (n, 3) and rew.shape == (n,) and term.dtype == bool
        assert not trunc.any()
        for k, e in enumerate(envs):
            o, r, d, _, i = e.step(actions[k])
            assert r == rew[k] and d == term[k]
            if d:  # autoreset: the row shows the next episode, seed + k + n
                assert t == steps - 1
                assert np.array_equal(info["final_rewards"][k], i["final_rewards"])
                o, i = e.reset(seed=20 + k + n)
                assert info["seed"][k] == 20 + k + n
            else:
                assert np.isnan(info["final_rewards"][k]).all()
            assert np.array_equal(obs[k], o)
            for key in ("bus", "visit", "station", "trip", "time", "headway", "reward_visit"):
                assert info[key][k] == i[key], key
            assert np.array_equal(info["action_low"][k], i["action_low"])
            assert np.array_equal(info["action_high"][k], i["action_high"])


def test_vecenv_thread_count_does_not_matter():
    results = []
    for threads in (1, 2, 4):
        vec = debunch.VecEnv(5, TRAIN, seed=3, threads=threads)
        vec.reset()
        rng = np.random.default_rng(0)
        out = []
        for _ in range(150):
            o, r, *_ = vec.step(rng.normal(0, 10, size=(5, 3)))
            out.append((o, r))
        results.append(out)
    for other in results[1:]:
        for (o1, r1), (o2, r2) in zip(results[0], other):
            assert np.array_equal(o1, o2) and np.array_equal(r1, r2)


def test_vecenv_errors():
    with pytest.raises(ValueError, match="n >= 1"):
        debunch.VecEnv(0, TRAIN)
    with pytest.raises(ValueError, match="threads"):
        debunch.VecEnv(2, TRAIN, threads=-1)
    vec = debunch.VecEnv(2, TRAIN)
    with pytest.raises(RuntimeError, match="before VecEnv.reset"):
        vec.step(np.zeros((2, 3)))
    vec.reset()
    with pytest.raises(ValueError, match=r"shape \(2, 3\).*got \(3, 3\)"):
        vec.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"got \(6,\)"):
        vec.step(np.zeros(6))
    with pytest.raises(TypeError):
        vec.step("nope")
    vec.step([[0, 0, 0], [1, 2, 3]])  # lists work too


def test_per_bus_trajectory_bookkeeping_from_readme():
    env = debunch.Env(TRAIN, seed=4)
    store = []
    rng = np.random.default_rng(2)
    policy = lambda obs: rng.uniform(-5, 20, size=3)  # noqa: E731
    pending = {}
    obs, info = env.reset()
    done = False
    while not done:
        bus, action = info["bus"], policy(obs)
        next_obs, reward, done, _, next_info = env.step(action)
        pending[bus] = (obs, action, info["visit"])
        if not done and next_info["reward_visit"] >= 0:
            o, a, visit = pending.pop(next_info["bus"])
            assert visit == next_info["reward_visit"]
            store.append((next_info["bus"], visit, a, reward, False))
        for b, visit, r in next_info["landed"]:
            o, a, v = pending.pop(b)
            assert v == visit
            store.append((b, visit, a, r, True))
        obs, info = next_obs, next_info
    assert not pending
    s = env.scenario
    assert len(store) == s.buses * s.moves_per_bus
    t = env.visits()
    row = {(b, v): k for k, (b, v) in enumerate(zip(t["bus"], t["visit"]))}
    for b, visit, a, r, last in store:
        k = row[(b, visit)]
        assert t["reward"][k] == r
        assert last == (visit == s.moves_per_bus - 1)
        assert t["hold"][k] == np.clip(a[0], 0, 20)


def test_vecenv_from_two_python_threads():
    import threading
    vec = debunch.VecEnv(4, TRAIN, threads=2)
    vec.reset()
    errors = []

    def work():
        try:
            for _ in range(300):
                vec.step(np.zeros((4, 3)))
        except Exception as e:  # pragma: no cover
            errors.append(e)
    ts = [threading.Thread(target=work) for _ in range(2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert not errors
