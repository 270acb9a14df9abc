"""debunch: the bus-bunching corridor simulator from Python.

The C++ simulator, scenarios, controllers and measures of the ``debunch`` command line,
with the conventions of Gymnasium, so that a new controller or RL algorithm can be
compared with the built-in ones on identical random draws (common random numbers: the
draws depend on ``(seed, bus, visit)`` only).

- :class:`Env` -- one simulation run as a multi-agent environment with asynchronous
  decisions (one bus decides at a time, in event order). Read its docstring for the
  exact reward convention. ``Env(..., backend="sumo")`` steps the same line in SUMO
  (:data:`HAVE_SUMO` says whether this build has it).
- :class:`VecEnv` -- ``n`` simulators stepped in C++ threads by one batched call.
- :func:`evaluate` -- a controller (built-in name, model file, or Python callable) over
  many seeds: the per-visit table and the model.md §7 measures (and model.md §9's rider measures in passenger mode).
- :func:`simulate` -- the per-visit table of one run (the ``debunch simulate`` visits.csv).
- :class:`Scenario`, :func:`scenarios`, :func:`controllers`, :data:`MEASURES`,
  :data:`VISITS_COLUMNS`, :func:`format_table`.

Bad arguments raise ``TypeError``/``ValueError``; every error of the library (a bad
scenario file, an unknown controller, a refused model file) is a :class:`Error`, a
subclass of ``ValueError``, with the library's message.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from ._core import DecisionContext, Error, Scenario

__all__ = [
    "Box", "DecisionContext", "Env", "Error", "EvaluationResult", "HAVE_SUMO", "MEASURES", "RIDER_COLUMNS",
    "RIDER_MEASURES", "Scenario",
    "VISITS_COLUMNS", "VecEnv", "as_structured", "controllers", "evaluate", "format_table",
    "load_scenario", "scenarios", "simulate",
]

__version__ = "0.1.0"

#: The model.md §7 measure names, in order (keys of every measures dict).
MEASURES: Tuple[str, ...] = tuple(_core.MEASURES)
#: Passenger mode (model.md §9): the rider measures, added to every measures dict of a
#: scenario with a ``[passengers]`` table (after the MEASURES).
RIDER_MEASURES: Tuple[str, ...] = tuple(_core.RIDER_MEASURES)
#: Passenger mode: the visits-table columns added after VISITS_COLUMNS.
RIDER_COLUMNS: Tuple[str, ...] = ("boardings", "alightings", "load", "left_behind")
#: The model.md §6 visits.csv columns, in order (keys of every visits table).
VISITS_COLUMNS: Tuple[str, ...] = tuple(_core.VISITS_HEADER.split(","))
#: The three control forces, in action order.
STRATEGIES: Tuple[str, ...] = ("hold", "signal", "cruise")
#: Whether this build has the SUMO backend (``Env(..., backend="sumo")``).
HAVE_SUMO: bool = bool(_core.HAVE_SUMO)

ScenarioLike = Union[str, "os.PathLike[str]", Scenario]
Controller = Union[str, "os.PathLike[str]", Callable[[DecisionContext], Sequence[float]]]


def scenarios() -> list:
    """Names of the built-in scenarios."""
    return _core.scenarios()


def controllers() -> list:
    """Names of the built-in controllers (model.md §3); the learned ones need a model file."""
    return _core.controllers()


def load_scenario(name_or_path: Union[str, "os.PathLike[str]"], max_visits: int = _core.MAX_VISITS) -> Scenario:
    """A built-in scenario by name, or a TOML scenario file (model.md §5), validated.

    ``max_visits`` is the largest run accepted, ``buses * (loops * stations + 1)`` visits
    (the CLI's ``--max-visits``; at most 10**8).
    """
    return Scenario(name_or_path, max_visits)


class Box:
    """A box in R^n, as ``gymnasium.spaces.Box``: ``low``, ``high``, ``shape``, ``dtype``.

    ``gymnasium.spaces.Box(b.low, b.high, b.shape, b.dtype)`` makes the Gymnasium one.
    """

    def __init__(self, low, high, shape=None, dtype=np.float64):
        self.dtype = np.dtype(dtype)
        low = np.asarray(low, dtype=self.dtype)
        high = np.asarray(high, dtype=self.dtype)
        if shape is None:
            shape = np.broadcast_shapes(low.shape, high.shape)
        self.shape = tuple(int(s) for s in shape)
        self.low = np.broadcast_to(low, self.shape).copy()
        self.high = np.broadcast_to(high, self.shape).copy()
        if np.any(self.low > self.high):
            raise ValueError("Box: low must not exceed high")

    def sample(self, rng: Optional[np.random.Generator] = None) -> np.ndarray:
        """A random point: uniform on bounded dimensions, as Gymnasium on the others."""
        rng = np.random.default_rng() if rng is None else rng
        lo, hi = self.low, self.high
        out = np.empty(self.shape, dtype=self.dtype)
        both = np.isfinite(lo) & np.isfinite(hi)
        below = np.isfinite(lo) & ~np.isfinite(hi)
        above = ~np.isfinite(lo) & np.isfinite(hi)
        neither = ~np.isfinite(lo) & ~np.isfinite(hi)
        out[both] = rng.uniform(lo[both], hi[both])
        out[below] = lo[below] + rng.exponential(size=int(below.sum()))
        out[above] = hi[above] - rng.exponential(size=int(above.sum()))
        out[neither] = rng.normal(size=int(neither.sum()))
        return out

    def contains(self, x) -> bool:
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all((x >= self.low) & (x <= self.high)))

    __contains__ = contains

    def __eq__(self, other) -> bool:
        return (isinstance(other, Box) and self.shape == other.shape and self.dtype == other.dtype
                and np.array_equal(self.low, other.low) and np.array_equal(self.high, other.high))

    def __repr__(self) -> str:
        return f"Box({self.low}, {self.high}, {self.shape}, {self.dtype})"


_OBS_LOW = np.array([-np.inf, -np.inf, 0.0])
_OBS_HIGH = np.array([np.inf, np.inf, np.inf])


class Env(_core.Env):
    """One run of a scenario as a multi-agent environment with asynchronous decisions.

    ``Env(scenario, seed=0, downstream=5, strategies=("hold", "signal", "cruise"), trace=None,
    *, backend="abstract", sumo_dir=None, sumo_step=None, calibration_rounds=None,
    calibration_seeds=None)``

    - ``scenario``: a built-in name (``debunch.scenarios()``), a TOML file, or a
      :class:`Scenario`.
    - ``seed``: the draws of the first episode; episode ``e`` after ``reset(seed=s)`` uses
      seed ``s + e`` (``info["seed"]`` at reset says which). ``trace``: a disturbance
      trace CSV (model.md §2.7) replayed in every episode instead of drawing from the seed.
    - ``downstream``: ``k`` of the weighted headway deviation (Eq. 7-10).
    - ``strategies``: the forces the agent may use; the others are forced to 0.
    - ``backend``: ``"abstract"`` (default) is the corridor of model.md §2. ``"sumo"`` steps the
      same line in the microscopic simulator SUMO through the same step interface, with
      every convention below unchanged (see "SUMO backend").

    **Agents and order.** The ``M`` buses are the agents and share one policy slot: at any
    time exactly one bus is deciding. Decisions come in event order (arrival time, ties by
    bus index), so consecutive steps usually belong to different buses. ``info["bus"]``,
    ``info["visit"]``, ``info["station"]``, ``info["time"]`` say whose decision the
    observation is for.

    **Observation** ``[e, d_tilde, dwell]`` (float64, seconds, not normalized): the
    deciding bus's schedule deviation (Eq. 5), weighted headway deviation (Eq. 9-10) and
    dwell time at this arrival, the state of the paper's Section 3.2.1.

    **Action** ``[hold, signal, cruise]`` in seconds (any numbers: the simulator clips each
    to the current segment's range and makes NaN 0; a switched-off strategy is 0).
    ``action_space`` is the union of the ranges over all segments; ``info["action_low"]``
    and ``info["action_high"]`` are the ranges of the current segment.

    **Reward.** ``step(action)`` applies ``action`` to the bus that the last observation
    belongs to (say bus ``i`` at visit ``p``), runs the simulation until some bus ``j``
    must decide (at its visit ``q``), and returns ``j``'s observation together with the
    reward of ``j``'s *previous* move ``q-1 -> q``, which landed with this arrival
    (``info["reward_visit"] == q - 1``). At a bus's first decision (visit 0) it has no
    previous move: the reward is ``0.0`` and ``info["reward_visit"] == -1``. So the reward
    of the action taken for ``(i, p)`` comes back at the step whose info is
    ``(bus i, visit p + 1)``. Each bus's final move (to visit ``L*N``) has no next
    decision: its reward appears in ``info["landed"]`` (tuples ``(bus, visit, reward)``)
    of the step during which it arrived, and in ``info["final_rewards"]`` (an array by
    bus) of the terminating step. Step rewards plus final rewards are every move's reward
    exactly once.

    **Episode.** It terminates when every bus has made its last arrival: then the
    observation is zeros, ``info["bus"] == -1``, ``info["final_rewards"]`` and
    ``info["measures"]`` (model.md §7) are given, and ``truncated`` is always False. An episode
    has exactly ``steps_per_episode == buses * moves_per_bus`` steps. ``visits()`` and
    ``measures()`` give the episode's model.md §6 table and model.md §7 measures once it is over.

    **info** at a decision: ``bus``, ``visit``, ``station``, ``trip``, ``time`` (arrival,
    s), ``headway`` (h, s), ``terminal_visit`` (a terminal visit followed by a move),
    ``reward_visit``, ``action_low``/``action_high`` (read-only arrays), ``landed``;
    ``seed`` after ``reset``; ``final_rewards`` and ``measures`` at termination.

    ``step()`` before ``reset()`` or after termination raises ``RuntimeError``; a malformed
    action raises ``TypeError``/``ValueError`` and leaves the environment as it was.

    **SUMO backend** (``backend="sumo"``, builds with SUMO only: :data:`HAVE_SUMO`). The
    network is generated and the free bus speeds calibrated as ``debunch sumo`` does, in
    ``sumo_dir`` (like its ``--net``; reused when it holds this scenario's already) or,
    with ``sumo_dir=None``, in a temporary directory removed by ``close()``.
    ``sumo_step`` (s, default 1), ``calibration_rounds`` (10) and ``calibration_seeds``
    (4) are ``debunch sumo``'s ``--step``, ``--calibration-rounds`` and
    ``--calibration-seeds``. Episode seed ``s`` is SUMO's ``--seed`` and the demand noise
    of draw ``s``, so an episode driven with a controller's decisions has exactly the
    visits of ``debunch sumo --controller C --seed s`` (with ``trace=``, the trace's demand
    noise; SUMO makes its own delays). At termination ``info["sumo"]``
    holds the cars' measures (``mean_cross_street_delay``, ``mean_along_delay``,
    ``cross_vehicles``, ``teleports``, ``simulated_seconds``); ``env.sumo`` says where the
    network is and what the calibration gave. libsumo runs one simulation per process: a
    second SUMO ``Env`` while one is open raises :class:`Error`; ``close()`` (or ``with
    Env(...) as env:``, or deleting it) frees the slot. Passenger mode does not run in
    SUMO. ``close()`` does nothing on the abstract backend.
    """

    def __enter__(self) -> "Env":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def observation_space(self) -> Box:
        """``[e, d_tilde, dwell]``: unbounded except dwell >= 0."""
        return Box(_OBS_LOW, _OBS_HIGH, (3,), np.float64)

    @property
    def action_space(self) -> Box:
        """``[hold, signal, cruise]`` (s), bounds over all segments."""
        low, high = self._bounds()
        return Box(low, high, (3,), np.float64)

    @property
    def n_agents(self) -> int:
        return self.buses

    def __repr__(self) -> str:
        world = "" if self.backend == "abstract" else f", backend={self.backend!r}"
        return (f"<debunch.Env {self.scenario.name!r}: {self.buses} buses x "
                f"{self.moves_per_bus} moves, k={self.downstream}, strategies={self.strategies}{world}>")


class VecEnv(_core.VecEnv):
    """``n`` independent :class:`Env` stepped together in C++ threads, arrays in and out.

    ``VecEnv(n, scenario, seed=0, downstream=5, strategies=(...), threads=0, trace=None,
    *, backend="abstract")``

    - ``reset(seed=None) -> (obs, info)``: ``obs`` has shape ``(n, 3)``.
    - ``step(actions) -> (obs, rewards, terminated, truncated, info)`` with ``actions`` of
      shape ``(n, 3)``; ``obs (n, 3)``, the others ``(n,)``. The GIL is released while the
      simulators run.
    - ``info`` is a dict of arrays with one row per environment: ``bus``, ``visit``,
      ``station``, ``trip``, ``time``, ``headway``, ``reward_visit``, ``seed``,
      ``action_low``/``action_high`` ``(n, 3)`` and ``final_rewards`` ``(n, buses)`` (NaN
      except in rows that terminated in this call).

    Each row follows exactly the reward convention of :class:`Env`. A sub-environment that
    terminates is reset in the same call (autoreset): its row has ``terminated=True``,
    reward 0, its ``final_rewards``, and the observation/info of the first decision of its
    next episode. Sub-environment ``k`` runs episode ``e`` on seed ``seed + k + e*n``, so
    no two episodes share draws. ``threads=0`` uses every hardware thread (at most ``n``);
    results do not depend on the thread count. ``backend="sumo"`` is refused (libsumo runs
    one simulation per process): run one ``Env(backend="sumo")`` per process instead.
    """

    @property
    def single_observation_space(self) -> Box:
        return Box(_OBS_LOW, _OBS_HIGH, (3,), np.float64)

    @property
    def single_action_space(self) -> Box:
        low, high = self._bounds()
        return Box(low, high, (3,), np.float64)

    @property
    def observation_space(self) -> Box:
        s = self.single_observation_space
        return Box(np.tile(s.low, (self.num_envs, 1)), np.tile(s.high, (self.num_envs, 1)),
                   (self.num_envs, 3), np.float64)

    @property
    def action_space(self) -> Box:
        s = self.single_action_space
        return Box(np.tile(s.low, (self.num_envs, 1)), np.tile(s.high, (self.num_envs, 1)),
                   (self.num_envs, 3), np.float64)

    def __len__(self) -> int:
        return self.num_envs

    def __repr__(self) -> str:
        return (f"<debunch.VecEnv {self.num_envs} x {self.scenario.name!r}, "
                f"{self.threads} thread(s)>")


class EvaluationResult:
    """What :func:`evaluate` returns.

    - ``controller``, ``scenario``, ``scenario_hash``; ``seeds`` (array).
    - ``measures``: model.md §7 measure (and model.md §9 rider measure in passenger mode) -> mean over seeds; ``ci_low``/``ci_high``: the 95%
      Student-t confidence interval of that mean (as ``debunch evaluate``);
      ``per_seed``: measure -> array of one value per seed, in ``seeds`` order.
    - ``visits``: the per-visit table of every run, a dict of numpy arrays with the model.md §6
      visits.csv columns plus a leading ``seed`` column (rows by seed, bus, visit; empty
      cells of a bus's last visit are NaN); None with ``visits=False``.
    - ``noise_floor``: the least RMS schedule deviation a causal controller can reach.
    """

    def __init__(self, d: Mapping[str, Any]):
        self.controller: str = d["controller"]
        self.scenario: str = d["scenario"]
        self.scenario_hash: str = d["scenario_hash"]
        self.seeds: np.ndarray = d["seeds"]
        self.measures: Dict[str, float] = dict(d["measures"])
        self.ci_low: Dict[str, float] = dict(d["ci_low"])
        self.ci_high: Dict[str, float] = dict(d["ci_high"])
        self.per_seed: Dict[str, np.ndarray] = dict(d["per_seed"])
        self.noise_floor: float = d["noise_floor"]
        self.visits: Optional[Dict[str, np.ndarray]] = d["visits"]

    def table(self) -> str:
        """This result as a Markdown table (see :func:`format_table`)."""
        return format_table([self])

    def __repr__(self) -> str:
        m = self.measures
        return (f"<EvaluationResult {self.controller!r} on {self.scenario!r}, "
                f"{len(self.seeds)} seeds: max|e| {m['max_abs_schedule_deviation']:.1f} s, "
                f"max|d| {m['max_abs_headway_deviation']:.1f} s, "
                f"mean reward {m['mean_reward']:.4f}>")


def _path_arg(path):
    return None if path is None else os.fspath(path)


def _seeds_arg(seeds):
    if isinstance(seeds, range) or isinstance(seeds, np.ndarray):
        return list(seeds)
    return seeds


def evaluate(controller: Controller, scenario: ScenarioLike = "beijing-line-16",
             seeds: Union[int, Iterable[int]] = 100, *, downstream: int = 5,
             strategies: Optional[Iterable[str]] = None, model: Optional[str] = None,
             headway_gain: float = 0.5, threads: int = 0, visits: bool = True
             ) -> EvaluationResult:
    """Runs ``controller`` on ``scenario`` for every seed and measures each run (model.md §7).

    ``controller`` is one of

    - a built-in name (``debunch.controllers()``); the learned ones (``drl``,
      ``holding-only``, ``cruise-only``, ``signal-only``) need ``model=FILE``;
    - the path of a model file (run as ``drl``);
    - a Python callable ``f(ctx) -> (hold, signal, cruise)`` taking a
      :class:`DecisionContext` (attributes such as ``ctx.headway``, ``ctx.slack``,
      ``ctx.planned_headway``, ``ctx.hold_range``; ``ctx["name"]`` and ``ctx.as_dict()``
      work too), or an object with such a ``__call__`` or ``decide(ctx)`` method; if it has
      a ``reset()`` method it is called before every run. Its forces are clipped like any
      controller's.

    ``seeds`` is a count ``S`` (seeds ``0 … S-1``, as ``debunch evaluate --seeds S``) or an
    iterable of seeds. Every controller sees the same draws for a seed, so two calls with
    the same seeds compare controllers on identical draws. ``downstream`` is ``k`` (a
    model's own ``k`` wins), ``strategies`` restricts the forces (default: all). Built-in
    and learned controllers run in ``threads`` C++ threads (0: all) without the GIL; a
    Python callable runs in the calling thread. ``visits=False`` skips the per-visit table.
    """
    return EvaluationResult(_core._evaluate(
        controller, scenario, _seeds_arg(seeds), downstream=downstream, strategies=strategies,
        model=_path_arg(model), headway_gain=headway_gain, threads=threads, visits=visits))


def simulate(controller: Controller, scenario: ScenarioLike = "beijing-line-16", seed: int = 0,
             *, downstream: int = 5, strategies: Optional[Iterable[str]] = None,
             model: Optional[str] = None, headway_gain: float = 0.5,
             trace: Optional[str] = None) -> Dict[str, np.ndarray]:
    """The per-visit table of one run: ``debunch simulate``'s visits.csv as a dict of arrays.

    Columns are :data:`VISITS_COLUMNS` (``bus``, ``visit``, ``trip``, ``station`` int64,
    the rest float64; the empty cells of each bus's last visit are NaN), rows sorted by bus
    then visit. ``trace`` replays a disturbance trace CSV instead of drawing from ``seed``.
    Arguments as :func:`evaluate`.
    """
    return _core._simulate(controller, scenario, seed, downstream=downstream,
                           strategies=strategies, model=_path_arg(model),
                           headway_gain=headway_gain, trace=trace)


def as_structured(table: Mapping[str, np.ndarray]) -> np.ndarray:
    """A visits table (dict of columns) as one numpy structured array."""
    names = list(table)
    return np.rec.fromarrays([np.asarray(table[n]) for n in names], names=names)


def _fmt(x: float, digits: int) -> str:
    if x == 0:
        return "0"
    return f"{x:.{digits}f}"


def format_table(results: Iterable[EvaluationResult], measures: Optional[Iterable[str]] = None
                 ) -> str:
    """A Markdown table, one row per measure and one column per result, as
    ``debunch evaluate`` prints it: ``mean [ci_low, ci_high]`` over seeds."""
    results = list(results)
    if not results:
        raise ValueError("format_table: give at least one EvaluationResult")
    for r in results:
        if not isinstance(r, EvaluationResult):
            raise TypeError(f"format_table takes EvaluationResult objects, not {type(r).__name__}")
    first = results[0]
    known = [n for n in MEASURES + RIDER_MEASURES if n in first.measures]
    names = list(known if measures is None else measures)
    for n in names:
        if n not in known:
            raise ValueError(f"unknown measure {n!r}; valid: {', '.join(known)}")
    lines = [f"Scenario `{first.scenario}`, {len(first.seeds)} seeds. "
             "Mean [95% confidence interval] over seeds.", "",
             "| measure | " + " | ".join(r.controller for r in results) + " |",
             "|---|" + "---|" * len(results)]
    for n in names:
        cells = []
        for r in results:
            mean, lo, hi = r.measures[n], r.ci_low[n], r.ci_high[n]
            digits = 1 if abs(mean) >= 100 else (2 if abs(mean) >= 1 else 4)
            if lo == hi:
                cells.append(_fmt(mean, digits))
            else:
                cells.append(f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]")
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
