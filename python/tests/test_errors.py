"""Bad arguments raise Python exceptions with clear messages; nothing crashes."""
import pathlib

import pytest

import debunch


def test_error_is_a_value_error():
    assert issubclass(debunch.Error, ValueError)


def test_unknown_scenario():
    with pytest.raises(debunch.Error, match="no built-in scenario and no file named.*beijing-line-16"):
        debunch.Env("no-such-scenario")
    with pytest.raises(ValueError):
        debunch.Scenario("no-such-scenario")


def test_bad_scenario_file_names_file_and_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[service]\nbuses = 3\nheadway = 300.0\nbogus = 1\n'
                 '[stations]\nrun_time = [250.0, 250.0]\ndemand_rate = [0.05, 0.05]\n')
    with pytest.raises(debunch.Error) as e:
        debunch.simulate("none", p)
    assert "bad.toml" in str(e.value) and "bogus" in str(e.value)


def test_scenario_file_path_and_object(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text('name = "small"\n[service]\nbuses = 4\nheadway = 300.0\nloops = 1\n'
                 '[stations]\nrun_time = [250.0, 250.0, 250.0]\ndemand_rate = 0.05\n')
    s = debunch.load_scenario(p)  # a pathlib.Path works
    assert s.name == "small" and s.buses == 4 and s.stations == 3
    a = debunch.simulate("headway", s, 1)
    b = debunch.simulate("headway", str(p), 1)
    assert (a["arrival"] == b["arrival"]).all()
    assert len(a["bus"]) == 4 * (3 + 1)


@pytest.mark.parametrize("scenario", [3, None, b"beijing-line-16", ["beijing-line-16"]])
def test_scenario_wrong_type(scenario):
    with pytest.raises(TypeError, match="scenario must be"):
        debunch.simulate("none", scenario)


def test_unknown_controller_lists_valid_names():
    with pytest.raises(debunch.Error, match="unknown controller 'nope'.*headway"):
        debunch.evaluate("nope", "beijing-line-16-train", 1)
    with pytest.raises(TypeError, match="controller must be"):
        debunch.evaluate(42, "beijing-line-16-train", 1)


def test_learned_controllers_need_a_valid_model(tmp_path):
    with pytest.raises(debunch.Error):
        debunch.evaluate("drl", "beijing-line-16-train", 1)  # no model given
    bad = tmp_path / "model.json"
    bad.write_text("{ not a model")
    with pytest.raises(debunch.Error):
        debunch.evaluate(str(bad), "beijing-line-16-train", 1)
    with pytest.raises(debunch.Error):
        debunch.evaluate("drl", "beijing-line-16-train", 1, model=bad)
    with pytest.raises(ValueError, match="model= is for"):
        debunch.evaluate("headway", "beijing-line-16-train", 1, model=str(bad))


@pytest.mark.parametrize("seeds,exc,msg", [
    (0, ValueError, "count >= 1"),
    ([], ValueError, "empty"),
    ([1, -2], ValueError, "0 ... 2\\*\\*64"),
    ([1.5], TypeError, "non-negative integer"),
    ("12", TypeError, "seeds must be"),
    (2.0, TypeError, "seeds must be"),
])
def test_bad_seeds(seeds, exc, msg):
    with pytest.raises(exc, match=msg):
        debunch.evaluate("none", "beijing-line-16-train", seeds)


def test_bad_seed_downstream_strategies():
    with pytest.raises(ValueError, match="seed"):
        debunch.Env("beijing-line-16-train", seed=-1)
    with pytest.raises(TypeError, match="seed"):
        debunch.simulate("none", "beijing-line-16-train", seed="x")
    with pytest.raises(ValueError, match="downstream"):
        debunch.simulate("none", "beijing-line-16-train", downstream=0)
    with pytest.raises(ValueError, match="downstream"):
        debunch.Env("beijing-line-16-train", downstream=0)
    with pytest.raises(ValueError, match="unknown strategy 'speed'.*hold, signal, cruise"):
        debunch.Env("beijing-line-16-train", strategies=("hold", "speed"))
    with pytest.raises(TypeError, match="strategies"):
        debunch.Env("beijing-line-16-train", strategies=3)
    with pytest.raises(TypeError):
        debunch.Env("beijing-line-16-train", downstream="5")


def test_bad_trace(tmp_path):
    p = tmp_path / "trace.csv"
    p.write_text("bus,visit,delay,demand_noise\n0,0,1.0,0.0\n")
    with pytest.raises(debunch.Error, match="trace.csv"):
        debunch.simulate("none", "beijing-line-16-train", trace=str(p))
    with pytest.raises(debunch.Error):
        debunch.Env("beijing-line-16-train", trace=tmp_path / "missing.csv")


def test_scenario_accessors_check_indices():
    s = debunch.Scenario("beijing-line-16")
    assert s.recovery == 41.0 and s.cycle_time == 5659.0
    assert s.scheduled_arrival(0, 0) == 0.0 and s.scheduled_arrival(1, 0) == 300.0
    with pytest.raises(IndexError):
        s.scheduled_arrival(19, 0)
    with pytest.raises(IndexError):
        s.scheduled_departure(0, 40)
    assert "beijing-line-16" in debunch.scenarios()
    assert {"none", "schedule", "headway", "drl"} <= set(debunch.controllers())


def test_diverging_run_raises_instead_of_infinity(tmp_path):
    # Dwell 0.95..1.85 x headway at 40 stops of one loop: the clock passes 10^12 s.
    p = tmp_path / "runaway.toml"
    p.write_text('name = "runaway"\n[service]\nbuses = 2\nheadway = 100.0\nloops = 1\n'
                 '[stations]\nrun_time = [' + ", ".join(["50.0"] * 40) + ']\ndemand_rate = 0.95\n'
                 'slack = 0.0\n[disturbance.demand]\ndistribution = "uniform"\nmin = 0.5\nmax = 0.9\n')
    with pytest.raises(debunch.Error, match="runaway.toml: the run diverged"):
        debunch.simulate("none", p)
    env = debunch.Env(p)
    env.reset(seed=0)
    with pytest.raises(debunch.Error, match="the run diverged"):
        for _ in range(env.steps_per_episode):
            env.step([0.0, 0.0, 0.0])


def test_max_visits(tmp_path):
    # 2 buses x (1 loop x 3 stations + 1) = 8 visits.
    p = tmp_path / "tiny.toml"
    p.write_text('[service]\nbuses = 2\nheadway = 100.0\nloops = 1\n'
                 '[stations]\nrun_time = [50.0, 60.0, 70.0]\ndemand_rate = 0.1\n')
    with pytest.raises(debunch.Error, match="8 visits per run; the limit is 7"):
        debunch.load_scenario(p, max_visits=7)
    s = debunch.load_scenario(p, max_visits=8)
    assert len(debunch.simulate("none", s)["bus"]) == 8
    with pytest.raises(debunch.Error, match="visit limit"):
        debunch.Scenario(p, 0)


def test_strategies_are_parsed_like_the_command_line():
    # One parser (the library's): a force listed twice or an empty item is refused here
    # as `debunch train --strategies` refuses it.
    with pytest.raises(ValueError, match="strategy 'hold' is listed twice"):
        debunch.Env("beijing-line-16-train", strategies="hold,hold")
    with pytest.raises(ValueError, match="strategy 'hold' is listed twice"):
        debunch.Env("beijing-line-16-train", strategies=("hold", "hold"))
    with pytest.raises(ValueError, match="unknown strategy ''"):
        debunch.Env("beijing-line-16-train", strategies="hold,")
    assert debunch.Env("beijing-line-16-train", strategies=" hold , cruise").strategies == ("hold", "cruise")
