"""Env(backend="sumo"): the same step interface over a SUMO corridor.

The tiny ring (3 stops, 2 signals, 3 buses, 2 loops: about 11 simulated minutes) driven
through the Env with a controller's decisions must give exactly the visits that
`debunch sumo` writes for that controller and seed (the CLI is the second method: it
prepares its own network and calibration and runs the C++ controller). The SUMO tests
exist only in builds with SUMO, as the C++ ones (tests/sumo/); the argument checks and
the availability test run in every build.
"""
import json
import pathlib
import subprocess

import numpy as np
import pytest

import debunch
from conftest import SOURCE_DIR, assert_tables_identical, read_visits_csv

TINY = SOURCE_DIR / "scenarios" / "examples" / "sumo-tiny-ring.toml"


def headway_holding(scenario):
    """`headway` (Daganzo 2009, gain 0.5) from the Env's info: u_b = s_j + g (H - h), in
    the order of operations of the C++ HeadwayHolding, so the forces are the same bits."""
    slack, H = scenario.slack, scenario.headway

    def decide(obs, info):
        return [slack[info["station"]] + 0.5 * (H - info["headway"]), 0.0, 0.0]
    return decide


@pytest.fixture(scope="session")
def tiny_net(tmp_path_factory):
    """One network directory for the tests that do not check the preparation itself."""
    return tmp_path_factory.mktemp("tiny-net")


def drive(env, policy, seed=None):
    obs, info = env.reset(seed=seed)
    steps, done = 0, False
    while not done:
        obs, _, done, _, info = env.step(policy(obs, info))
        steps += 1
    assert steps == env.steps_per_episode
    return info


def test_backend_argument_checks():
    with pytest.raises(ValueError, match="backend must be 'abstract'.*or 'sumo', not 'vissim'"):
        debunch.Env(TINY, backend="vissim")
    with pytest.raises(ValueError, match="sumo_dir= is for backend='sumo' only"):
        debunch.Env(TINY, sumo_dir="net")
    with pytest.raises(ValueError, match="calibration_rounds= is for backend='sumo' only"):
        debunch.Env(TINY, calibration_rounds=2)
    with pytest.raises(ValueError, match=r"sumo_step must be in 0.05 ... 5 s"):
        debunch.Env(TINY, backend="sumo", sumo_step=0.0)
    with pytest.raises(TypeError, match="sumo_step must be a number"):
        debunch.Env(TINY, backend="sumo", sumo_step="1")
    with pytest.raises(ValueError, match="calibration_seeds must be in 1 ... 50"):
        debunch.Env(TINY, backend="sumo", calibration_seeds=0)
    with pytest.raises(ValueError, match="libsumo runs one simulation per process"):
        debunch.VecEnv(2, TINY, backend="sumo")
    with pytest.raises(ValueError, match="backend must be 'abstract'"):
        debunch.VecEnv(2, TINY, backend="Sumo")
    # The default is the abstract corridor, unchanged.
    env = debunch.Env(TINY)
    assert env.backend == "abstract" and env.sumo is None
    env.close()  # nothing to do on the abstract corridor: it stays usable
    drive(env, lambda o, i: [0.0, 0.0, 0.0])
    assert_tables_identical(env.visits(), debunch.simulate("none", TINY, 0))


def test_sumo_backend_is_there_or_says_how_to_install_it(cli, tmp_path, tiny_net):
    if debunch.HAVE_SUMO:
        env = debunch.Env(TINY, backend="sumo", sumo_dir=tiny_net)
        assert env.backend == "sumo" and "backend='sumo'" in repr(env)
        env.close()
        assert (tiny_net / "calibration.json").is_file()
    else:
        with pytest.raises(debunch.Error, match="built without SUMO.*apt-get install sumo sumo-tools"):
            debunch.Env(TINY, backend="sumo")
        proc = subprocess.run([str(cli), "sumo", "--scenario", str(TINY), "--out", str(tmp_path / "cli")],
                              capture_output=True, text=True)
        assert proc.returncode != 0 and "built without SUMO" in proc.stderr


if debunch.HAVE_SUMO:

    def cli_run(run_cli, out, controller, seed, net=None):
        args = ["sumo", "--scenario", TINY, "--controller", controller, "--seed", seed, "--out", out]
        if net is not None:
            args += ["--net", net]
        run_cli(*args)
        return read_visits_csv(out / "visits.csv"), json.loads((out / "summary.json").read_text())

    def test_sumo_env_gives_the_visits_of_debunch_sumo(run_cli, tmp_path):
        # The CLI prepares its own network and calibration in OUT/sumo; the Env in a
        # temporary directory of its own.
        cli_visits, summary = cli_run(run_cli, tmp_path / "cli", "headway", 3)
        with debunch.Env(TINY, seed=3, strategies=("hold",), backend="sumo") as env:
            where = pathlib.Path(env.sumo["dir"])
            assert env.sumo["temporary"] and env.sumo["generated"] and env.sumo["calibrated"]
            assert where.is_dir() and (where / "calibration.json").is_file()
            cli_cal = json.loads((tmp_path / "cli" / "sumo" / "calibration.json").read_text())
            assert np.array_equal(env.sumo["calibration"]["speed"], cli_cal["speed"])
            info = drive(env, headway_holding(env.scenario))
            visits = env.visits()
            assert_tables_identical(visits, cli_visits)
            # Holding happened (the comparison is not of uncontrolled runs only).
            assert np.nanmax(visits["hold"]) > 0.0
            for name in debunch.MEASURES:
                assert info["measures"][name] == summary[name], name
            for name in ("mean_cross_street_delay", "mean_along_delay", "cross_vehicles", "teleports",
                         "simulated_seconds"):
                assert info["sumo"][name] == summary[name], name
            assert info["sumo"]["cross_vehicles"] > 0
        assert env.closed and not where.exists()  # the temporary network went with the Env
        with pytest.raises(RuntimeError, match="closed"):
            env.reset()

    def test_sumo_env_in_passenger_mode_gives_the_visits_of_debunch_sumo(run_cli, tmp_path):
        # The tiny ring with riders (model.md §9) instead of its demand rule; the CLI prepares the
        # network (one calibration round of one run, enough here), the Env reuses it.
        text = TINY.read_text()
        line = next(l for l in text.splitlines() if l.startswith("demand_rate"))
        riders = tmp_path / "tiny-riders.toml"
        riders.write_text(text.replace(line + "\n", "") + "\n[passengers]\narrival_rate = [0.05, 0.06, 0.03]\n"
                          "alight_share = [1.0, 0.5, 0.5]\nboard_time = 2.0\nalight_time = 1.5\n"
                          "dead_time = 2.0\ncapacity = 5\n")
        net, out = tmp_path / "net", tmp_path / "cli"
        run_cli("sumo", "--scenario", riders, "--controller", "headway", "--seed", 3, "--out", out, "--net", net,
                "--calibration-rounds", 1, "--calibration-seeds", 1)
        cli_visits = read_visits_csv(out / "visits.csv")
        summary = json.loads((out / "summary.json").read_text())
        with debunch.Env(riders, seed=3, strategies=("hold",), backend="sumo", sumo_dir=net) as env:
            assert not env.sumo["calibrated"]
            info = drive(env, headway_holding(env.scenario))
            visits = env.visits()
        assert_tables_identical(visits, cli_visits)
        assert visits["boardings"].sum() > 0 and visits["left_behind"].sum() > 0
        for name in debunch.MEASURES + debunch.RIDER_MEASURES:
            assert info["measures"][name] == summary[name], name

    def test_sumo_env_episodes_follow_the_seed_and_the_slot_is_one_per_process(run_cli, tmp_path, tiny_net):
        net = tiny_net
        env = debunch.Env(TINY, seed=5, backend="sumo", sumo_dir=net)
        assert env.sumo["dir"] == str(net) and not env.sumo["temporary"]
        with pytest.raises(debunch.Error, match="another SUMO Env is open in this process"):
            debunch.Env(TINY, backend="sumo")
        # Episode 0 on seed 5 with `none`, episode 1 on seed 6 (reset without a seed, as the
        # abstract Env): each is `debunch sumo` on that seed, on the same network.
        first = drive(env, lambda o, i: [0.0, 0.0, 0.0])
        expected, _ = cli_run(run_cli, tmp_path / "seed5", "none", 5, net)
        assert_tables_identical(env.visits(), expected)
        second = drive(env, headway_holding(env.scenario))
        assert env.seed == 6
        expected, _ = cli_run(run_cli, tmp_path / "seed6", "headway", 6, net)
        assert first["measures"] != second["measures"]
        # `headway` restricts the CLI's run to holding; the Env here allows every force, but
        # the decisions hold only, so the visits are the same.
        assert_tables_identical(env.visits(), expected)
        env.close()
        assert net.is_dir() and (net / "calibration.json").is_file()  # the user's directory stays
        assert not any(p.name.startswith("env-") for p in net.iterdir())
        # Closed, the slot is free: a new Env reuses the prepared network.
        again = debunch.Env(TINY, backend="sumo", sumo_dir=net)
        assert not again.sumo["generated"] and not again.sumo["calibrated"]
        del again
        # A scenario SUMO cannot run (a 110 m segment cut in two by its signal: edges under
        # 60 m; its speed bounds follow its length) is refused before any network is made,
        # and frees the slot.
        short = tmp_path / "short.toml"
        text = TINY.read_text()
        for old, new in [("length      = [300.0, 300.0, 300.0]", "length      = [110.0, 300.0, 300.0]"),
                         ("speed_min   = 4.5", "speed_min   = [1.5, 4.5, 4.5]"),
                         ("speed_max   = 5.5", "speed_max   = [2.5, 5.5, 5.5]")]:
            assert old in text
            text = text.replace(old, new)
        short.write_text(text)
        with pytest.raises(debunch.Error, match="SUMO needs at least"):
            debunch.Env(short, backend="sumo", sumo_dir=tmp_path / "short")
        assert not (tmp_path / "short").exists()
        debunch.Env(TINY, backend="sumo", sumo_dir=net).close()
