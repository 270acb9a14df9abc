"""Python callables as controllers: exact agreement with the built-ins, and the context."""
import numpy as np
import pytest

import debunch
from conftest import assert_tables_identical


def python_headway(ctx):
    # Daganzo (2009), as the built-in `headway`: u_b = s_j + g (H - h), g = 0.5.
    return (ctx.slack + 0.5 * (ctx.planned_headway - ctx.headway), 0.0, 0.0)


def python_schedule(ctx):
    return [ctx["scheduled_departure"] - ctx["ready"], 0, 0]


@pytest.mark.parametrize("scenario", ["beijing-line-16", "beijing-line-16-train"])
def test_python_headway_matches_builtin(scenario):
    for seed in (0, 1):
        assert_tables_identical(debunch.simulate(python_headway, scenario, seed),
                                debunch.simulate("headway", scenario, seed))
    py = debunch.evaluate(python_headway, scenario, 5)
    cpp = debunch.evaluate("headway", scenario, 5)
    assert py.controller == "python_headway" and cpp.controller == "headway"
    for name in debunch.MEASURES:
        assert np.array_equal(py.per_seed[name], cpp.per_seed[name]), name
        assert py.measures[name] == cpp.measures[name], name
    assert_tables_identical(py.visits, cpp.visits, ("seed",) + debunch.VISITS_COLUMNS)


def test_python_schedule_matches_builtin_with_numpy_return():
    def numpy_schedule(ctx):
        return np.array(python_schedule(ctx), dtype=np.float64)
    assert_tables_identical(debunch.simulate(python_schedule, seed=2),
                            debunch.simulate("schedule", seed=2))
    assert_tables_identical(debunch.simulate(numpy_schedule, seed=2),
                            debunch.simulate("schedule", seed=2))


def test_headway_gain_is_passed():
    def gain(g):
        return lambda c: (c.slack + g * (c.planned_headway - c.headway), 0, 0)
    assert_tables_identical(debunch.simulate(gain(0.8), seed=1),
                            debunch.simulate("headway", seed=1, headway_gain=0.8))


def test_context_contents_and_history():
    scenario = debunch.Scenario("beijing-line-16-train")
    seen = []

    def spy(ctx):
        d = ctx.as_dict()
        assert d["bus"] == ctx.bus and ctx["headway"] == ctx.headway
        assert ctx.station == ctx.visit % scenario.stations
        assert ctx.trip == ctx.visit // scenario.stations
        assert ctx.headway_deviation == ctx.headway - ctx.planned_headway
        assert ctx.hold_range == (0.0, 20.0)
        lo, hi = ctx.cruise_range
        assert lo <= 0.0 <= hi
        assert np.array_equal(ctx.observation,
                              [ctx.schedule_deviation, ctx.weighted_headway_deviation, ctx.dwell])
        arrivals = ctx.arrivals()
        assert arrivals[-1] == ctx.time and np.all(np.diff(arrivals) >= 0)
        assert ctx.last_visit(ctx.bus) == ctx.visit
        assert ctx.arrival(ctx.bus, ctx.visit) == ctx.time
        with pytest.raises(ValueError, match="not arrived"):
            ctx.arrival(ctx.bus, ctx.visit + 1)
        with pytest.raises(IndexError):
            ctx.last_visit(scenario.buses)
        with pytest.raises(KeyError):
            ctx["nope"]
        seen.append(ctx)
        return (0.0, 0.0, 0.0)

    debunch.simulate(spy, scenario, 0)
    assert len(seen) == scenario.buses * scenario.moves_per_bus
    # Kept beyond its call, a context still holds its values but no longer the history.
    assert seen[-1].bus in range(scenario.buses)
    with pytest.raises(ValueError, match="expired"):
        seen[-1].arrivals()


def test_strategies_mask_python_controller():
    r = debunch.simulate(lambda c: (100.0, -100.0, 100.0), "beijing-line-16-train", 0,
                         strategies=("signal",))
    moves = ~np.isnan(r["hold"])
    assert np.all(r["hold"][moves] == 0) and np.all(r["cruise"][moves] == 0)
    assert np.all(r["signal"][moves] == -20.0)  # clipped to -g_max n_j


def test_callable_object_with_reset_and_decide():
    class Holder:
        name = "holder"

        def __init__(self):
            self.resets = 0
            self.calls = 0

        def reset(self):
            self.resets += 1

        def decide(self, ctx):
            self.calls += 1
            return (5.0, 0.0, 0.0)

    h = Holder()
    r = debunch.evaluate(h, "beijing-line-16-train", 3)
    assert r.controller == "holder"
    assert h.resets == 3 and h.calls == 3 * 6 * 20
    assert r.measures["mean_hold"] == 5.0


def test_controller_exception_propagates():
    class Boom(RuntimeError):
        pass

    def bad(ctx):
        if ctx.visit == 3:
            raise Boom("controller failed at visit 3")
        return (0, 0, 0)

    with pytest.raises(Boom, match="visit 3"):
        debunch.evaluate(bad, "beijing-line-16-train", 2)


@pytest.mark.parametrize("ret,exc,msg", [
    (None, TypeError, "3 numbers"),
    ((1.0, 2.0), ValueError, "got 2"),
    ("abc", TypeError, "3 numbers"),
    ((1.0, "x", 0.0), TypeError, "signal"),
    (np.zeros((3, 1)), ValueError, "shape"),
    (5.0, TypeError, "3 numbers"),
])
def test_bad_controller_returns_raise(ret, exc, msg):
    with pytest.raises(exc, match=msg):
        debunch.simulate(lambda c: ret, "beijing-line-16-train", 0)


def test_nan_force_becomes_zero_as_in_library():
    r = debunch.simulate(lambda c: (float("nan"), 0, float("inf")), "beijing-line-16-train", 0)
    moves = ~np.isnan(r["departure"])
    assert np.all(r["hold"][moves] == 0)
    cruise_hi = debunch.Scenario("beijing-line-16-train").action_high[:, 2]
    assert np.array_equal(r["cruise"][moves], cruise_hi[r["station"][moves]])
