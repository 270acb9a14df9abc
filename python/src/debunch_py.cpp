// The Python module `debunch._core` (pybind11): the corridor simulator as a Gymnasium-style
// multi-agent environment (Env, VecEnv), scenarios, controllers and measures. The pure-Python
// layer in python/src/debunch/__init__.py adds the spaces, the result class and the docs.
//
// Rules kept here: every argument from Python is checked before it reaches the library
// (shapes, types, ranges, call order), so a mistake raises a Python exception and never
// aborts the interpreter; debunch::Error becomes debunch.Error (a ValueError); the GIL is
// released wherever C++ runs on its own (VecEnv.step, evaluate of built-in controllers).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "debunch/control/controllers.hpp"
#include "debunch/common/error.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/sim/simulation.hpp"
#include "debunch/sumo/network.hpp"
#ifdef DEBUNCH_HAVE_SUMO
#include <unistd.h>

#include <cstdlib>

#include "debunch/sumo/sumo_corridor.hpp"
#endif

namespace py = pybind11;
using namespace debunch;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string type_name(py::handle h) { return Py_TYPE(h.ptr())->tp_name; }

std::string short_repr(py::handle h) {
  try {
    std::string r = py::repr(h).cast<std::string>();
    if (r.size() > 80) r = r.substr(0, 77) + "...";
    return r;
  } catch (...) {
    return "<" + type_name(h) + ">";
  }
}

// ---------------------------------------------------------------------------------------
// Argument conversion

uint64_t to_seed(py::handle h, const std::string& what) {
  if (PyBool_Check(h.ptr()) || !PyIndex_Check(h.ptr()))
    throw py::type_error(what + " must be a non-negative integer, not " + type_name(h) + " (" +
                         short_repr(h) + ")");
  py::object idx = py::reinterpret_steal<py::object>(PyNumber_Index(h.ptr()));
  if (!idx) throw py::error_already_set();
  const unsigned long long v = PyLong_AsUnsignedLongLong(idx.ptr());
  if (v == static_cast<unsigned long long>(-1) && PyErr_Occurred()) {
    PyErr_Clear();
    throw py::value_error(what + " must be an integer in 0 ... 2**64 - 1, got " + short_repr(h));
  }
  return v;
}

int to_int(py::handle h, const std::string& what) {
  if (PyBool_Check(h.ptr()) || !PyIndex_Check(h.ptr()))
    throw py::type_error(what + " must be an integer, not " + type_name(h) + " (" + short_repr(h) + ")");
  py::object idx = py::reinterpret_steal<py::object>(PyNumber_Index(h.ptr()));
  if (!idx) throw py::error_already_set();
  const long long v = PyLong_AsLongLong(idx.ptr());
  if (v == -1 && PyErr_Occurred()) {
    PyErr_Clear();
    throw py::value_error(what + " is out of range: " + short_repr(h));
  }
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
    throw py::value_error(what + " is out of range: " + short_repr(h));
  return static_cast<int>(v);
}

bool is_pathlike(py::handle h) {
  return py::isinstance<py::str>(h) || py::hasattr(h, "__fspath__");
}

std::string fspath(py::handle h, const std::string& what) {
  py::object p = py::module_::import("os").attr("fspath")(h);
  if (!py::isinstance<py::str>(p))
    throw py::type_error(what + " must be a str path, not " + type_name(p));
  return p.cast<std::string>();
}

// The scenario a run uses: a validated schedule shared by every simulation of it.
struct ScenarioHandle {
  std::shared_ptr<const Schedule> schedule;
  const Scenario& scenario() const { return schedule->scenario(); }
};

std::shared_ptr<const Schedule> load_schedule(const std::string& name_or_path,
                                              const ScenarioLimits& limits = {}) {
  Scenario s = load_scenario(name_or_path, limits);  // parses and validates, or throws debunch::Error
  return std::make_shared<const Schedule>(std::move(s));
}

std::shared_ptr<const Schedule> to_schedule(py::handle h) {
  if (py::isinstance<ScenarioHandle>(h)) return h.cast<const ScenarioHandle&>().schedule;
  if (is_pathlike(h)) return load_schedule(fspath(h, "scenario"));
  throw py::type_error("scenario must be a built-in scenario name, a TOML file path or a "
                       "debunch.Scenario, not " + type_name(h) + " (" + short_repr(h) + ")");
}

const char* const kStrategyNames[3] = {"hold", "signal", "cruise"};

// The library's parse_strategies on either form, so Python and the command line accept
// and refuse the same lists ("hold,hold" is refused by both).
StrategyMask to_mask(py::handle h) {
  if (h.is_none()) return {};
  if (py::isinstance<py::str>(h)) return parse_strategies(h.cast<std::string>(), "strategies");
  if (!py::isinstance<py::iterable>(h)) {
    throw py::type_error("strategies must be a sequence of names from 'hold', 'signal', "
                         "'cruise' (or a comma-separated str), not " + type_name(h));
  }
  std::string list;
  for (py::handle item : h) {
    if (!py::isinstance<py::str>(item))
      throw py::type_error("strategies must be names (str), got " + type_name(item) + " (" +
                           short_repr(item) + ")");
    const std::string name = item.cast<std::string>();
    if (name.find(',') != std::string::npos)
      throw py::value_error("strategies: unknown strategy '" + name + "' (give one name per item)");
    list += (list.empty() ? "" : ",") + name;
  }
  return parse_strategies(list, "strategies");
}

py::tuple mask_tuple(const StrategyMask& m) {
  py::list l;
  if (m.hold) l.append("hold");
  if (m.signal) l.append("signal");
  if (m.cruise) l.append("cruise");
  return py::tuple(l);
}

// Three forces [hold, signal, cruise] in seconds from a sequence or a numpy array. As for
// any controller, the simulator makes a NaN force 0 and clips +-inf to the range's ends.
Forces to_forces(py::handle h, const char* what) {
  double v[3];
  if (py::isinstance<py::array>(h)) {
    auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(h);
    if (!a)
      throw py::type_error(std::string(what) + " must be 3 numbers [hold, signal, cruise] in "
                           "seconds; got an array of dtype " +
                           py::str(h.attr("dtype")).cast<std::string>());
    if (a.ndim() != 1 || a.size() != 3) {
      std::string shape = "(";
      for (py::ssize_t d = 0; d < a.ndim(); ++d)
        shape += std::to_string(a.shape(d)) + (a.ndim() == 1 ? "," : (d + 1 < a.ndim() ? ", " : ""));
      shape += ")";
      throw py::value_error(std::string(what) + " must have shape (3,) [hold, signal, cruise], "
                            "got shape " + shape);
    }
    const double* p = a.data();
    v[0] = p[0], v[1] = p[1], v[2] = p[2];
  } else {
    if (py::isinstance<py::str>(h) || py::isinstance<py::bytes>(h) || !PySequence_Check(h.ptr()))
      throw py::type_error(std::string(what) + " must be 3 numbers [hold, signal, cruise] in "
                           "seconds, not " + type_name(h) + " (" + short_repr(h) + ")");
    py::object seq = py::reinterpret_steal<py::object>(PySequence_Fast(h.ptr(), "not a sequence"));
    if (!seq) throw py::error_already_set();
    const Py_ssize_t n = PySequence_Fast_GET_SIZE(seq.ptr());
    if (n != 3)
      throw py::value_error(std::string(what) + " must be 3 numbers [hold, signal, cruise], got " +
                            std::to_string(n) + ": " + short_repr(h));
    PyObject** items = PySequence_Fast_ITEMS(seq.ptr());
    for (int k = 0; k < 3; ++k) {
      v[k] = PyFloat_AsDouble(items[k]);
      if (v[k] == -1.0 && PyErr_Occurred()) {
        PyErr_Clear();
        throw py::type_error(std::string(what) + "[" + std::to_string(k) + "] (" +
                             kStrategyNames[k] + ") must be a number, not " +
                             type_name(items[k]) + " (" + short_repr(items[k]) + ")");
      }
    }
  }
  return {v[0], v[1], v[2]};  // NaN becomes 0 in the simulator, +-inf clip to the ends
}

// The feasible range with switched-off forces at [0, 0].
SegmentRanges effective(const SegmentRanges& r, const StrategyMask& m) {
  SegmentRanges e = r;
  if (!m.hold) e.hold = {};
  if (!m.signal) e.signal = {};
  if (!m.cruise) e.cruise = {};
  return e;
}

template <class T>
py::array_t<T> to_array(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

py::array_t<double> readonly(py::array_t<double> a) {
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// ---------------------------------------------------------------------------------------
// The visits table (model.md §6) as columns

const char* const kFloatColumns[14] = {
    "scheduled_arrival", "arrival", "departure", "headway", "schedule_deviation",
    "headway_deviation", "weighted_headway_deviation", "dwell", "hold", "signal", "cruise",
    "delay", "demand_noise", "reward"};

// Passenger mode's columns (model.md §9).
const char* const kRiderColumns[4] = {"boardings", "alightings", "load", "left_behind"};

struct Table {
  std::vector<int64_t> seed, bus, visit, trip, station;
  std::vector<double> f[14];
  std::vector<int64_t> riders[4];  // passenger mode only
  bool passengers = false;

  void reserve(size_t n) {
    for (auto* v : {&seed, &bus, &visit, &trip, &station}) v->reserve(n);
    for (auto& v : f) v.reserve(n);
  }
  void append(const Schedule& s, const std::vector<VisitRecord>& records, int64_t seed_value) {
    const int n = s.stations(), visits = s.visits_per_bus(), buses = s.scenario().buses;
    passengers = s.scenario().passengers.has_value();
    for (int i = 0; i < buses; ++i) {
      for (int p = 0; p < visits; ++p) {
        const VisitRecord& r = records[static_cast<size_t>(i) * static_cast<size_t>(visits) +
                                       static_cast<size_t>(p)];
        seed.push_back(seed_value);
        bus.push_back(i);
        visit.push_back(p);
        trip.push_back(p / n);
        station.push_back(p % n);
        const bool m = r.has_move;
        const double x[14] = {r.scheduled_arrival, r.arrival, m ? r.departure : kNaN,
                              r.headway, r.schedule_deviation, r.headway_deviation,
                              r.weighted_headway_deviation, m ? r.dwell : kNaN,
                              m ? r.u.hold : kNaN, m ? r.u.signal : kNaN, m ? r.u.cruise : kNaN,
                              m ? r.delay : kNaN, m ? r.demand_noise : kNaN,
                              m ? r.reward : kNaN};
        for (int c = 0; c < 14; ++c) f[c].push_back(x[c]);
        if (passengers) {
          const int y[4] = {r.boardings, r.alightings, r.load, r.left_behind};
          for (int c = 0; c < 4; ++c) riders[c].push_back(y[c]);
        }
      }
    }
  }
  py::dict to_dict(bool with_seed) const {
    py::dict d;
    if (with_seed) {
      py::array_t<uint64_t> a(static_cast<py::ssize_t>(seed.size()));
      std::copy(seed.begin(), seed.end(), a.mutable_data());
      d["seed"] = a;
    }
    d["bus"] = to_array(bus);
    d["visit"] = to_array(visit);
    d["trip"] = to_array(trip);
    d["station"] = to_array(station);
    for (int c = 0; c < 14; ++c) d[kFloatColumns[c]] = to_array(f[c]);
    if (passengers)
      for (int c = 0; c < 4; ++c) d[kRiderColumns[c]] = to_array(riders[c]);
    return d;
  }
};

py::dict visits_dict(const Schedule& s, const std::vector<VisitRecord>& records) {
  Table t;
  t.reserve(records.size());
  t.append(s, records, 0);
  return t.to_dict(false);
}

// model.md §7's measures, and model.md §9's in passenger mode.
py::dict measures_dict(const Scenario& s, const Measures& m) {
  py::dict d;
  for (size_t k = 0; k < measure_count(s); ++k) d[py::str(std::string(measure_name(k)))] = m[k];
  return d;
}

// ---------------------------------------------------------------------------------------
// Python controllers

struct ContextView {
  DecisionContext c;
  std::shared_ptr<const Schedule> schedule;
  SegmentRanges ranges;  // effective: switched-off forces at [0, 0]
  const CorridorHistory* sim = nullptr;  // valid during the call only

  const CorridorHistory& live() const {
    if (!sim)
      throw py::value_error("this DecisionContext has expired: its history can only be read "
                            "during the controller call that received it");
    return *sim;
  }
};

const char* const kContextFields[] = {
    "bus", "visit", "station", "trip", "terminal", "timepoint", "time", "ready", "scheduled_arrival",
    "scheduled_departure", "schedule_deviation", "headway", "headway_deviation",
    "weighted_headway_deviation", "dwell", "hold_range", "signal_range", "cruise_range",
    "planned_headway", "slack", "queue", "boardings", "alightings", "load"};

class PyController final : public Controller {
 public:
  PyController(py::object fn, std::string name, std::shared_ptr<const Schedule> schedule,
               StrategyMask mask)
      : fn_(std::move(fn)), name_(std::move(name)), schedule_(std::move(schedule)), mask_(mask) {
    if (py::hasattr(fn_, "reset") && PyCallable_Check(fn_.attr("reset").ptr()))
      reset_ = fn_.attr("reset");
    if (!PyCallable_Check(fn_.ptr())) fn_ = fn_.attr("decide");
  }
  Forces decide(const DecisionContext& c) override {
    py::object obj = py::cast(ContextView{c, schedule_, effective(*c.ranges, mask_), c.history});
    ContextView& ctx = obj.cast<ContextView&>();
    struct Expire {  // whatever happens, the context forgets the simulation after the call
      ContextView& ctx;
      ~Expire() {
        ctx.sim = nullptr;
        ctx.c.history = nullptr;
      }
    } expire{ctx};
    py::object r = fn_(obj);
    return to_forces(r, "the controller's return value");
  }
  std::string name() const override { return name_; }
  void reset() override {
    if (reset_) reset_();
  }

 private:
  py::object fn_, reset_;
  std::string name_;
  std::shared_ptr<const Schedule> schedule_;
  StrategyMask mask_;
};

// A controller from Python: a built-in name, a model file, or a callable.
struct ControllerSpec {
  std::string name;
  std::optional<NamedController> builtin;  // a C++ controller (thread-safe factory)
  py::object callable;                     // else a Python one
};

ControllerSpec to_controller(py::handle h, const std::optional<std::string>& model,
                             double gain) {
  ControllerSpec spec;
  ControllerOptions options;
  options.headway_gain = gain;
  if (is_pathlike(h)) {
    const std::string s = fspath(h, "controller");
    const auto names = controller_names();
    if (std::find(names.begin(), names.end(), s) != names.end()) {
      if (model) {
        if (!is_learned(s))
          throw py::value_error("model= is for the learned controllers (drl, holding-only, "
                                "cruise-only, signal-only), not '" + s + "'");
        options.models[""] = *model;
      }
      spec.builtin = make_controller(s, options);
      spec.name = s;
      return spec;
    }
    std::error_code ec;
    if (!s.empty() && std::filesystem::is_regular_file(s, ec)) {
      if (model) throw py::value_error("give the model file either as controller or as model=, not both");
      options.models[""] = s;
      spec.builtin = make_controller("drl", options);
      spec.name = "drl";
      return spec;
    }
    std::string valid;
    for (const auto& n : names) valid += (valid.empty() ? "" : ", ") + n;
    throw Error("unknown controller '" + s + "': neither a built-in controller (" + valid +
                ") nor an existing model file");
  }
  if (PyCallable_Check(h.ptr()) || py::hasattr(h, "decide")) {
    spec.callable = py::reinterpret_borrow<py::object>(h);
    if (model) throw py::value_error("model= is for learned controllers, not Python callables");
    py::object n = py::getattr(h, "name", py::none());
    if (!py::isinstance<py::str>(n)) n = py::getattr(h, "__name__", py::none());
    spec.name = py::isinstance<py::str>(n) ? n.cast<std::string>() : type_name(h);
    return spec;
  }
  throw py::type_error("controller must be a built-in name (str), a model file path, or a "
                       "callable taking a DecisionContext and returning (hold, signal, cruise); "
                       "got " + type_name(h) + " (" + short_repr(h) + ")");
}

// ---------------------------------------------------------------------------------------
// Evaluation over seeds

struct RunResult {
  std::vector<Measures> measures;                   // per seed
  std::vector<std::vector<VisitRecord>> records;    // per seed, when kept
};

RunResult run_seeds(const ControllerSpec& spec, const std::shared_ptr<const Schedule>& schedule,
                    const std::vector<uint64_t>& seeds, SimulationOptions base, int threads,
                    bool keep, const Trace* fixed) {
  RunResult out;
  out.measures.resize(seeds.size());
  if (keep) out.records.resize(seeds.size());
  const Schedule& s = *schedule;
  const DisturbanceModel model(s);
  if (!spec.builtin) {  // a Python controller: this thread, with the GIL
    PyController ctl(spec.callable, spec.name, schedule, base.mask);
    Simulation sim(s, options_for(ctl, base));
    Trace trace;
    for (size_t k = 0; k < seeds.size(); ++k) {
      if (!fixed) model.sample(seeds[k], trace);
      run(sim, fixed ? *fixed : trace, ctl);
      out.measures[k] = measure(s, sim.records());
      if (keep) out.records[k] = sim.records();
    }
    return out;
  }
  // A C++ controller: the library's loop over seeds (evaluation.hpp), without the GIL.
  py::gil_scoped_release release;
  run_seeds(s, {*spec.builtin}, seeds, base, threads, fixed, [&](size_t, size_t k, const Simulation& sim) {
    out.measures[k] = measure(s, sim.records());
    if (keep) out.records[k] = sim.records();
  });
  return out;
}

std::vector<uint64_t> to_seeds(py::handle h) {
  std::vector<uint64_t> seeds;
  if (PyIndex_Check(h.ptr()) && !PyBool_Check(h.ptr())) {
    const int n = to_int(h, "seeds");
    if (n < 1) throw py::value_error("seeds: give a count >= 1 or a sequence of seeds, got " + short_repr(h));
    for (int k = 0; k < n; ++k) seeds.push_back(static_cast<uint64_t>(k));
    return seeds;
  }
  if (py::isinstance<py::str>(h) || !py::isinstance<py::iterable>(h))
    throw py::type_error("seeds must be a count (int) or an iterable of non-negative integers, "
                         "not " + type_name(h));
  for (py::handle item : h) seeds.push_back(to_seed(item, "every seed"));
  if (seeds.empty()) throw py::value_error("seeds: the sequence is empty");
  return seeds;
}

SimulationOptions base_options(int downstream, py::handle strategies) {
  if (downstream < 1)
    throw py::value_error("downstream (k of Eq. 7-10) must be at least 1, got " +
                          std::to_string(downstream));
  SimulationOptions o;
  o.downstream = downstream;
  o.mask = to_mask(strategies);
  return o;
}

py::dict evaluate_py(py::object controller, py::object scenario, py::object seeds_obj,
                     int downstream, py::object strategies, std::optional<std::string> model,
                     double gain, int threads, bool keep_visits) {
  const auto schedule = to_schedule(scenario);
  const SimulationOptions base = base_options(downstream, strategies);
  const std::vector<uint64_t> seeds = to_seeds(seeds_obj);
  const ControllerSpec spec = to_controller(controller, model, gain);
  RunResult r = run_seeds(spec, schedule, seeds, base, threads, keep_visits, nullptr);

  py::dict out;
  out["controller"] = spec.name;
  out["scenario"] = schedule->scenario().name;
  out["scenario_hash"] = scenario_hash(schedule->scenario());
  out["seeds"] = to_array(seeds);
  py::dict mean, low, high, per_seed;
  for (size_t m = 0; m < measure_count(schedule->scenario()); ++m) {
    std::vector<double> v;
    for (const Measures& x : r.measures) v.push_back(x[m]);
    const Interval ci = mean_interval(v);
    const py::str key(std::string(measure_name(m)));
    mean[key] = ci.mean;
    low[key] = ci.low;
    high[key] = ci.high;
    per_seed[key] = to_array(v);
  }
  out["measures"] = mean;
  out["ci_low"] = low;
  out["ci_high"] = high;
  out["per_seed"] = per_seed;
  out["noise_floor"] = noise_floor(*schedule);
  if (keep_visits) {
    Table t;
    t.reserve(seeds.size() * r.records.front().size());
    for (size_t k = 0; k < seeds.size(); ++k)
      t.append(*schedule, r.records[k], static_cast<int64_t>(seeds[k]));
    out["visits"] = t.to_dict(true);
  } else {
    out["visits"] = py::none();
  }
  return out;
}

py::dict simulate_py(py::object controller, py::object scenario, py::object seed_obj,
                     int downstream, py::object strategies, std::optional<std::string> model,
                     double gain, py::object trace_obj) {
  const auto schedule = to_schedule(scenario);
  const SimulationOptions base = base_options(downstream, strategies);
  const uint64_t seed = to_seed(seed_obj, "seed");
  std::optional<Trace> trace;
  if (!trace_obj.is_none()) trace = load_trace(fspath(trace_obj, "trace"), schedule->scenario());
  const ControllerSpec spec = to_controller(controller, model, gain);
  if (trace) trace->rider_seed = seed;  // model.md §9: the riders follow the seed
  RunResult r = run_seeds(spec, schedule, {seed}, base, 1, true, trace ? &*trace : nullptr);
  return visits_dict(*schedule, r.records[0]);
}

// ---------------------------------------------------------------------------------------
// The environment core: one corridor stepped decision by decision (no Python inside),
// held through the step interface (corridor.hpp) whichever world it is.

// Makes the corridor of an episode on `seed` (a world whose runs are fixed at construction,
// such as SUMO's seed); null for a corridor made once and reset for every episode.
using CorridorMaker = std::function<std::unique_ptr<Corridor>(uint64_t seed)>;

struct EnvCore {
  std::shared_ptr<const Schedule> schedule;
  DisturbanceModel model;
  std::shared_ptr<const Trace> fixed;  // a replayed trace, or null: draw from the seed
  Trace trace;
  CorridorMaker make;
  std::unique_ptr<Corridor> sim;
  const DecisionContext* ctx = nullptr;
  uint64_t seed = 0;
  bool started = false, done = false;
  long steps = 0;
  double reward = 0.0;
  int reward_visit = -1;
  int finals_now = 0;  // final arrivals landed at the last advance
  std::vector<double> final_rewards;

  // The abstract corridor of model.md §2 (Simulation).
  EnvCore(std::shared_ptr<const Schedule> s, SimulationOptions o, std::shared_ptr<const Trace> f)
      : schedule(std::move(s)), model(*schedule), fixed(std::move(f)),
        sim(std::make_unique<Simulation>(*schedule, o)),
        final_rewards(static_cast<size_t>(schedule->scenario().buses), kNaN) {}
  // Another world: `maker` makes each episode's corridor.
  EnvCore(std::shared_ptr<const Schedule> s, CorridorMaker maker, std::shared_ptr<const Trace> f)
      : schedule(std::move(s)), model(*schedule), fixed(std::move(f)), make(std::move(maker)),
        final_rewards(static_cast<size_t>(schedule->scenario().buses), kNaN) {}

  void reset(uint64_t sd) {
    seed = sd;
    if (!fixed) {
      model.sample(seed, trace);
    } else if (schedule->riders().enabled()) {  // model.md §9: a replay's riders follow the seed
      trace = *fixed;
      trace.rider_seed = seed;
    }
    if (make) {
      sim.reset();  // the last episode's world goes first (libsumo: one per process)
      started = false;
      sim = make(seed);
    }
    sim->reset(fixed && !schedule->riders().enabled() ? *fixed : trace);
    std::fill(final_rewards.begin(), final_rewards.end(), kNaN);
    steps = 0;
    started = true;
    advance();
  }
  void step(const Forces& u) {
    sim->act(u);
    ++steps;
    advance();
  }
  void advance() {
    ctx = sim->next();
    reward = 0.0;
    reward_visit = -1;
    finals_now = 0;
    for (const LandedMove& l : sim->landed()) {
      if (l.last) {
        final_rewards[static_cast<size_t>(l.bus)] = l.reward;
        ++finals_now;
      } else if (ctx && l.bus == ctx->bus) {
        reward = l.reward;  // the decider's previous move, landed at this arrival
        reward_visit = l.visit;
      }
    }
    done = ctx == nullptr;
  }
  void observation(double* o) const {
    if (ctx) {
      o[0] = ctx->schedule_deviation;
      o[1] = ctx->weighted_headway_deviation;
      o[2] = ctx->dwell;
    } else {
      o[0] = o[1] = o[2] = 0.0;
    }
  }
  double end_time() const {
    double t = 0.0;
    const auto visits = static_cast<size_t>(schedule->visits_per_bus());
    const std::vector<VisitRecord>& records = sim->records();
    for (size_t i = 0; i < static_cast<size_t>(schedule->scenario().buses); ++i)
      t = std::max(t, records[i * visits + visits - 1].arrival);
    return t;
  }
};

// Bounds of the action over all segments (per-segment ranges go into info).
void action_bounds(const Schedule& s, const StrategyMask& m, double lo[3], double hi[3]) {
  for (int k = 0; k < 3; ++k) lo[k] = hi[k] = 0.0;
  for (int j = 0; j < s.stations(); ++j) {
    const SegmentRanges r = effective(s.ranges(j), m);
    const Range* x[3] = {&r.hold, &r.signal, &r.cruise};
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], x[k]->lo);
      hi[k] = std::max(hi[k], x[k]->hi);
    }
  }
}

std::shared_ptr<const Trace> to_trace(py::handle h, const Schedule& s) {
  if (h.is_none()) return nullptr;
  return std::make_shared<const Trace>(load_trace(fspath(h, "trace"), s.scenario()));
}

// Seeds of episode e of sub-environment k of n: base + k + e n.
uint64_t episode_seed(uint64_t base, int k, int n, uint64_t e) {
  return base + static_cast<uint64_t>(k) + e * static_cast<uint64_t>(n);
}

// ---------------------------------------------------------------------------------------
// The SUMO backend of Env (docs/sumo.md)

const char* const kNoSumo =
    "backend='sumo': this debunch was built without SUMO. Install it (Debian 12: apt-get install sumo "
    "sumo-tools, as scripts/setup.sh does), then configure and build again: CMake finds it with "
    "find_package(SUMO CONFIG) and builds the Python module with the SUMO backend";

// What Env(backend="sumo") was given: the network directory (None: a temporary one), SUMO's
// step length and the calibration's rounds and runs per round (debunch sumo's defaults).
struct SumoArgs {
  std::optional<std::string> dir;
  double step = 1.0;
  int rounds = sumo::kCalibrationRounds;  // as debunch sumo
  int seeds = sumo::kCalibrationSeeds;
};

SumoArgs to_sumo_args(const std::string& backend, py::handle dir, py::handle step, py::handle rounds,
                      py::handle seeds) {
  if (backend != "abstract" && backend != "sumo")
    throw py::value_error("backend must be 'abstract' (the corridor of model.md §2, default) or 'sumo', not '" +
                          backend + "'");
  if (backend == "abstract") {
    const char* const names[4] = {"sumo_dir", "sumo_step", "calibration_rounds", "calibration_seeds"};
    const py::handle given[4] = {dir, step, rounds, seeds};
    for (int k = 0; k < 4; ++k)
      if (!given[k].is_none())
        throw py::value_error(std::string(names[k]) + "= is for backend='sumo' only");
    return {};
  }
  SumoArgs a;
  if (!dir.is_none()) a.dir = fspath(dir, "sumo_dir");
  if (!step.is_none()) {
    if (!py::isinstance<py::float_>(step) && !(PyIndex_Check(step.ptr()) && !PyBool_Check(step.ptr())))
      throw py::type_error("sumo_step must be a number of seconds, not " + type_name(step));
    a.step = step.cast<double>();
    if (!(a.step >= 0.05 && a.step <= 5.0))  // debunch sumo --step
      throw py::value_error("sumo_step must be in 0.05 ... 5 s, got " + short_repr(step));
  }
  if (!rounds.is_none()) {
    a.rounds = to_int(rounds, "calibration_rounds");
    if (a.rounds < 1 || a.rounds > 20) throw py::value_error("calibration_rounds must be in 1 ... 20");
  }
  if (!seeds.is_none()) {
    a.seeds = to_int(seeds, "calibration_seeds");
    if (a.seeds < 1 || a.seeds > 50) throw py::value_error("calibration_seeds must be in 1 ... 50");
  }
  return a;
}

#ifdef DEBUNCH_HAVE_SUMO
std::atomic<bool> g_sumo_env{false};  // libsumo runs one simulation per process

// A SUMO Env's world: this process's SUMO slot, and the network and calibration prepared as
// `debunch sumo` prepares them (sumo::prepare) in the given directory or a temporary one,
// removed with the world. Trip info goes to a directory of this process's own.
struct SumoWorld {
  std::filesystem::path dir, work;
  bool temporary = false;
  double step = 1.0;
  sumo::Prepared prep;
  sumo::SumoMeasures last;  // of the last finished episode
  bool have_last = false;

  SumoWorld(const Schedule& schedule, const SimulationOptions& options, const SumoArgs& a) : step(a.step) {
    if (g_sumo_env.exchange(true))
      throw Error("backend='sumo': another SUMO Env is open in this process, and libsumo runs one simulation "
                  "per process; close() it (or delete it) first, or run each SUMO Env in its own process");
    try {
      // What SUMO cannot run (segments too short for their signals) is refused before the
      // network is generated and calibrated.
      const sumo::Network plan = sumo::plan_network(schedule.scenario());
      const sumo::SumoCorridor probe(schedule, plan, sumo::network_files("."), options, {});
      if (a.dir) {
        dir = *a.dir;
      } else {
        std::string pattern = (std::filesystem::temp_directory_path() / "debunch-sumo-XXXXXX").string();
        if (mkdtemp(pattern.data()) == nullptr) throw Error("backend='sumo': cannot make a temporary directory");
        dir = pattern;
        temporary = true;
      }
      work = dir / ("env-" + std::to_string(getpid()));
      prep = sumo::prepare(schedule, dir, a.step, a.rounds, a.seeds);
    } catch (...) {
      release();
      throw;
    }
  }
  ~SumoWorld() { release(); }
  SumoWorld(const SumoWorld&) = delete;
  SumoWorld& operator=(const SumoWorld&) = delete;

  CorridorMaker maker(const Schedule& schedule, const SimulationOptions& options) const {
    return [this, &schedule, options](uint64_t seed) -> std::unique_ptr<Corridor> {
      sumo::SumoRunOptions run;  // as debunch sumo: SUMO's seed is the run's
      run.seed = seed;
      run.step = step;
      run.speed = prep.calibration.speed;
      run.work = work;
      return std::make_unique<sumo::SumoCorridor>(schedule, prep.network, prep.files, options, run);
    };
  }

 private:
  void release() {
    std::error_code ec;
    if (temporary) std::filesystem::remove_all(dir, ec);
    else if (!work.empty()) std::filesystem::remove_all(work, ec);
    g_sumo_env = false;
  }
};
#else
struct SumoWorld {};
#endif

// ---------------------------------------------------------------------------------------
// Env: one corridor, stepped from Python

class PyEnv {
 public:
  PyEnv(py::object scenario, py::object seed, int downstream, py::object strategies,
        py::object trace, const std::string& backend, py::object sumo_dir, py::object sumo_step,
        py::object calibration_rounds, py::object calibration_seeds) {
    schedule_ = to_schedule(scenario);
    options_ = base_options(downstream, strategies);
    base_seed_ = to_seed(seed, "seed");
    const SumoArgs sumo = to_sumo_args(backend, sumo_dir, sumo_step, calibration_rounds, calibration_seeds);
    auto fixed = to_trace(trace, *schedule_);
    if (backend == "sumo") {
#ifdef DEBUNCH_HAVE_SUMO
      {
        py::gil_scoped_release release;  // netconvert and the calibration runs take seconds
        world_ = std::make_unique<SumoWorld>(*schedule_, options_, sumo);
      }
      core_ = std::make_unique<EnvCore>(schedule_, world_->maker(*schedule_, options_), std::move(fixed));
#else
      (void)sumo;
      throw Error(kNoSumo);
#endif
    } else {
      core_ = std::make_unique<EnvCore>(schedule_, options_, std::move(fixed));
    }
    const int n = schedule_->stations();
    for (int j = 0; j < n; ++j) {
      const SegmentRanges r = effective(schedule_->ranges(j), options_.mask);
      py::array_t<double> lo(3), hi(3);
      double* l = lo.mutable_data();
      double* h = hi.mutable_data();
      l[0] = r.hold.lo, l[1] = r.signal.lo, l[2] = r.cruise.lo;
      h[0] = r.hold.hi, h[1] = r.signal.hi, h[2] = r.cruise.hi;
      low_.push_back(readonly(lo));
      high_.push_back(readonly(hi));
    }
    py::array_t<double> zeros(3);
    std::fill(zeros.mutable_data(), zeros.mutable_data() + 3, 0.0);
    zeros_ = readonly(zeros);
  }

  py::tuple reset(py::object seed, py::object options) {
    require_open("reset()");
    if (!options.is_none() && !py::isinstance<py::dict>(options))
      throw py::type_error("options must be None or a dict, not " + type_name(options));
    if (!seed.is_none()) {
      base_seed_ = to_seed(seed, "seed");
      episode_ = 0;
    } else if (core_->started) {
      ++episode_;
    }
    if (world_) {
      py::gil_scoped_release release;
      core_->reset(episode_seed(base_seed_, 0, 1, episode_));
      finish_sumo();
    } else {
      core_->reset(episode_seed(base_seed_, 0, 1, episode_));
    }
    py::dict info = info_dict();
    info["seed"] = core_->seed;
    return py::make_tuple(obs(), info);
  }

  py::tuple step(py::handle action) {
    require_open("step()");
    if (!core_->started) throw std::runtime_error("Env.step() called before Env.reset()");
    if (core_->done)
      throw std::runtime_error("Env.step() called after the episode ended (terminated); call "
                               "Env.reset() first");
    const Forces u = to_forces(action, "action");
    if (world_) {
      py::gil_scoped_release release;
      core_->step(u);
      finish_sumo();
    } else {
      core_->step(u);
    }
    py::dict info = info_dict();
    return py::make_tuple(obs(), core_->reward, core_->done, false, info);
  }

  // Ends a SUMO Env's simulation and frees the process's SUMO slot (and a temporary
  // network directory); nothing to do for the abstract corridor.
  void close() {
    if (!world_) return;
    core_->sim.reset();
    core_->started = false;
    world_.reset();
    closed_ = true;
  }

  py::object sumo() const {
#ifdef DEBUNCH_HAVE_SUMO
    if (!world_) return py::none();
    py::dict d;
    d["dir"] = world_->dir.string();
    d["temporary"] = world_->temporary;
    d["step"] = world_->step;
    d["generated"] = world_->prep.generated;
    d["calibrated"] = world_->prep.calibrated;
    const sumo::Calibration& c = world_->prep.calibration;
    d["calibration"] = py::dict(py::arg("rounds") = c.rounds, py::arg("speed") = to_array(c.speed),
                                py::arg("run_time") = to_array(c.run_time),
                                py::arg("max_relative_error") = c.max_relative_error,
                                py::arg("mean_relative_error") = c.mean_relative_error);
    return d;
#else
    return py::none();
#endif
  }
  std::string backend() const { return world_ || closed_ ? "sumo" : "abstract"; }
  bool closed() const { return closed_; }

  py::dict visits() const {
    require_done("visits()");
    return visits_dict(*schedule_, core_->sim->records());
  }
  py::dict measures() const {
    require_done("measures()");
    return measures_dict(schedule_->scenario(), measure(*schedule_, core_->sim->records()));
  }
  py::tuple bounds() const {
    double lo[3], hi[3];
    action_bounds(*schedule_, options_.mask, lo, hi);
    return py::make_tuple(py::make_tuple(lo[0], lo[1], lo[2]), py::make_tuple(hi[0], hi[1], hi[2]));
  }

  ScenarioHandle scenario() const { return {schedule_}; }
  int buses() const { return schedule_->scenario().buses; }
  int moves() const { return schedule_->visits_per_bus() - 1; }
  long steps_per_episode() const { return static_cast<long>(buses()) * moves(); }
  long steps() const { return core_->steps; }
  bool done() const { return core_->done; }
  bool started() const { return core_->started; }
  py::object seed() const { return core_->started ? py::cast(core_->seed) : py::none(); }
  int downstream() const { return options_.downstream; }
  py::tuple strategies() const { return mask_tuple(options_.mask); }

 private:
  void require_open(const char* what) const {
    if (closed_) throw std::runtime_error(std::string("Env.") + what + ": this SUMO Env is closed");
  }
  // At the end of a SUMO episode: closes SUMO and reads the cars' trip info (sumo_corridor.hpp).
  void finish_sumo() {
#ifdef DEBUNCH_HAVE_SUMO
    if (!core_->done) return;
    world_->last = static_cast<sumo::SumoCorridor&>(*core_->sim).finish();
    world_->have_last = true;
#endif
  }
  void require_done(const char* what) const {
    require_open(what);
    if (!core_->started || !core_->done)
      throw std::runtime_error(std::string("Env.") + what + " is available once the episode has "
                               "ended (step() returned terminated=True)");
  }
  py::array_t<double> obs() const {
    py::array_t<double> o(3);
    core_->observation(o.mutable_data());
    return o;
  }
  py::dict info_dict() const {
    py::dict d;
    const EnvCore& c = *core_;
    const Keys& k = keys_;
    auto set = [&d](const py::str& key, py::object value) {
      PyDict_SetItem(d.ptr(), key.ptr(), value.ptr());  // cannot fail for a str key
    };
    if (c.ctx) {
      const DecisionContext& x = *c.ctx;
      set(k.bus, py::int_(x.bus));
      set(k.visit, py::int_(x.visit));
      set(k.station, py::int_(x.station));
      set(k.trip, py::int_(x.trip));
      set(k.time, py::float_(x.time));
      set(k.terminal_visit, py::bool_(x.terminal));
      set(k.headway, py::float_(x.headway));
      set(k.reward_visit, py::int_(c.reward_visit));
      set(k.action_low, low_[static_cast<size_t>(x.station)]);
      set(k.action_high, high_[static_cast<size_t>(x.station)]);
    } else {
      set(k.bus, py::int_(-1));
      set(k.visit, py::int_(-1));
      set(k.station, py::int_(-1));
      set(k.trip, py::int_(-1));
      set(k.time, py::float_(c.end_time()));
      set(k.terminal_visit, py::bool_(false));
      set(k.headway, py::float_(kNaN));
      set(k.reward_visit, py::int_(-1));
      set(k.action_low, zeros_);
      set(k.action_high, zeros_);
    }
    if (c.finals_now == 0) {
      set(k.landed, py::tuple());
    } else {
      py::list l;
      for (const LandedMove& m : c.sim->landed())
        if (m.last) l.append(py::make_tuple(m.bus, m.visit, m.reward));
      set(k.landed, py::tuple(l));
    }
    if (c.done) {
      d["final_rewards"] = to_array(c.final_rewards);
      d["measures"] = measures_dict(schedule_->scenario(), measure(*schedule_, c.sim->records()));
#ifdef DEBUNCH_HAVE_SUMO
      if (world_ && world_->have_last) {  // debunch sumo's summary.json fields
        const sumo::SumoMeasures& m = world_->last;
        d["sumo"] = py::dict(py::arg("mean_cross_street_delay") = m.mean_cross_street_delay,
                             py::arg("mean_along_delay") = m.mean_along_delay,
                             py::arg("cross_vehicles") = m.cross_vehicles, py::arg("teleports") = m.teleports,
                             py::arg("simulated_seconds") = m.simulated_seconds);
      }
#endif
    }
    return d;
  }

  // The info keys, made once (a dict insert with a ready str skips its creation).
  struct Keys {
    py::str bus{"bus"}, visit{"visit"}, station{"station"}, trip{"trip"}, time{"time"},
        terminal_visit{"terminal_visit"}, headway{"headway"}, reward_visit{"reward_visit"},
        action_low{"action_low"}, action_high{"action_high"}, landed{"landed"};
  } keys_;

  std::shared_ptr<const Schedule> schedule_;
  SimulationOptions options_;
  uint64_t base_seed_ = 0, episode_ = 0;
  std::unique_ptr<SumoWorld> world_;  // SUMO only; outlives core_'s corridor
  bool closed_ = false;
  std::unique_ptr<EnvCore> core_;
  std::vector<py::array_t<double>> low_, high_;
  py::array_t<double> zeros_;
};

// ---------------------------------------------------------------------------------------
// A small persistent thread pool for the batched step: the caller takes part, and items are
// handed out dynamically, so the caller never waits for a worker that has not woken up
// (it does the work itself) but only for items a worker is running. Workers spin for a
// short while after a job (a learner calls step() again within microseconds), then sleep.

class Pool {
 public:
  explicit Pool(int threads) : threads_(std::max(1, threads)) {
    for (int t = 1; t < threads_; ++t) workers_.emplace_back([this] { loop(); });
  }
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_.store(true);
      generation_.fetch_add(1);
    }
    cv_.notify_all();
    for (auto& w : workers_) w.join();
  }
  int threads() const { return threads_; }

  // Calls fn(k) for every k in [0, n) exactly once; rethrows the first exception.
  void run(int n, const std::function<void(int)>& fn) {
    if (threads_ == 1 || n <= 1) {
      for (int k = 0; k < n; ++k) fn(k);
      return;
    }
    const uint64_t g = ++jobs_;  // only this thread starts jobs
    fn_.store(&fn, std::memory_order_relaxed);
    chunk_.store(std::max(1, n / (4 * threads_)), std::memory_order_relaxed);
    error_ = nullptr;
    done_.store(0, std::memory_order_relaxed);
    job_.store((g << 32) | static_cast<uint32_t>(n), std::memory_order_release);
    ticket_.store(g << 32, std::memory_order_release);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      generation_.store(g, std::memory_order_release);
    }
    if (sleepers_.load() > 0) cv_.notify_all();
    work();
    while (done_.load(std::memory_order_acquire) < n) std::this_thread::yield();
    if (error_) std::rethrow_exception(error_);
  }

 private:
  // Takes chunks of the current job until none is left. The ticket holds the job number in
  // its high half, so a late worker can never take (or skip) items of a newer job.
  void work() {
    for (;;) {
      const uint64_t job = job_.load(std::memory_order_acquire);
      const uint64_t g = job >> 32;
      const uint32_t n = static_cast<uint32_t>(job);
      const uint32_t c = static_cast<uint32_t>(chunk_.load(std::memory_order_relaxed));
      uint64_t t = ticket_.load(std::memory_order_acquire);
      uint32_t begin = 0;
      for (;;) {
        if ((t >> 32) != g) return;
        begin = static_cast<uint32_t>(t);
        if (begin >= n) return;
        if (ticket_.compare_exchange_weak(t, t + c, std::memory_order_acq_rel,
                                          std::memory_order_acquire))
          break;
      }
      const uint32_t end = std::min(n, begin + c);
      const std::function<void(int)>& fn = *fn_.load(std::memory_order_relaxed);
      for (uint32_t k = begin; k < end; ++k) {
        try {
          fn(static_cast<int>(k));
        } catch (...) {
          std::lock_guard<std::mutex> lock(error_mutex_);
          if (!error_) error_ = std::current_exception();
        }
      }
      done_.fetch_add(static_cast<int>(end - begin), std::memory_order_acq_rel);
    }
  }
  void loop() {
    uint64_t seen = 0;
    for (;;) {
      uint64_t g = generation_.load(std::memory_order_acquire);
      if (g == seen) {  // spin up to ~0.2 ms, then sleep
        const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(200);
        for (int spin = 0; g == seen; ++spin) {
          std::this_thread::yield();
          g = generation_.load(std::memory_order_acquire);
          if ((spin & 63) == 63 && std::chrono::steady_clock::now() > until) break;
        }
      }
      if (g == seen) {
        std::unique_lock<std::mutex> lock(mutex_);
        ++sleepers_;
        cv_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen; });
        --sleepers_;
        g = generation_.load(std::memory_order_acquire);
      }
      seen = g;
      if (stop_.load()) return;
      work();
    }
  }

  int threads_;
  std::vector<std::thread> workers_;
  std::mutex mutex_, error_mutex_;
  std::condition_variable cv_;
  uint64_t jobs_ = 0;
  std::atomic<uint64_t> generation_{0}, job_{0}, ticket_{0};
  std::atomic<int> done_{0}, chunk_{1}, sleepers_{0};
  std::atomic<bool> stop_{false};
  std::atomic<const std::function<void(int)>*> fn_{nullptr};
  std::exception_ptr error_;
};

// ---------------------------------------------------------------------------------------
// VecEnv: n simulators stepped in C++ threads with one batched call

class PyVecEnv {
 public:
  PyVecEnv(int n, py::object scenario, py::object seed, int downstream, py::object strategies,
           int threads, py::object trace, const std::string& backend) {
    if (backend == "sumo")
      throw py::value_error("VecEnv(backend='sumo') is not possible: VecEnv steps its environments in one "
                            "process, and libsumo runs one simulation per process; use one "
                            "Env(backend='sumo') per process instead (e.g. multiprocessing)");
    if (backend != "abstract")
      throw py::value_error("backend must be 'abstract' (the corridor of model.md §2, default) or 'sumo', not '" +
                            backend + "'");
    if (n < 1) throw py::value_error("VecEnv needs n >= 1 environments, got " + std::to_string(n));
    schedule_ = to_schedule(scenario);
    options_ = base_options(downstream, strategies);
    base_seed_ = to_seed(seed, "seed");
    auto fixed = to_trace(trace, *schedule_);
    if (threads < 0) throw py::value_error("threads must be >= 0 (0: automatic)");
    if (threads == 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    threads = std::min(threads, n);
    for (int k = 0; k < n; ++k) envs_.push_back(std::make_unique<EnvCore>(schedule_, options_, fixed));
    episode_.assign(static_cast<size_t>(n), 0);
    pool_ = std::make_unique<Pool>(threads);
    const int stations = schedule_->stations();
    low_.resize(static_cast<size_t>(stations) * 3);
    high_.resize(low_.size());
    for (int j = 0; j < stations; ++j) {
      const SegmentRanges r = effective(schedule_->ranges(j), options_.mask);
      const Range* x[3] = {&r.hold, &r.signal, &r.cruise};
      for (int k = 0; k < 3; ++k) {
        low_[static_cast<size_t>(j) * 3 + static_cast<size_t>(k)] = x[k]->lo;
        high_[static_cast<size_t>(j) * 3 + static_cast<size_t>(k)] = x[k]->hi;
      }
    }
  }

  py::tuple reset(py::object seed, py::object options) {
    if (!options.is_none() && !py::isinstance<py::dict>(options))
      throw py::type_error("options must be None or a dict, not " + type_name(options));
    const std::optional<uint64_t> new_seed =
        seed.is_none() ? std::nullopt : std::optional<uint64_t>(to_seed(seed, "seed"));
    Out out(n(), buses());
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);  // one call at a time per VecEnv
      if (new_seed) {
        base_seed_ = *new_seed;
        std::fill(episode_.begin(), episode_.end(), 0);
      } else if (started_) {
        for (auto& e : episode_) ++e;
      }
      started_ = true;
      pool_->run(n(), [&](int k) {
        EnvCore& c = *envs_[static_cast<size_t>(k)];
        c.reset(episode_seed(base_seed_, k, n(), episode_[static_cast<size_t>(k)]));
        write(out, k, c);
      });
    }
    return py::make_tuple(out.obs, out.info());
  }

  py::tuple step(py::handle actions) {
    if (!started_) throw std::runtime_error("VecEnv.step() called before VecEnv.reset()");
    auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(actions);
    if (!a)
      throw py::type_error("actions must be a float array of shape (" + std::to_string(n()) +
                           ", 3), not " + type_name(actions));
    if (a.ndim() != 2 || a.shape(0) != n() || a.shape(1) != 3) {
      std::string shape = "(";
      for (py::ssize_t d = 0; d < a.ndim(); ++d) shape += (d ? ", " : "") + std::to_string(a.shape(d));
      shape += a.ndim() == 1 ? ",)" : ")";
      throw py::value_error("actions must have shape (" + std::to_string(n()) +
                            ", 3) [hold, signal, cruise] per environment, got " + shape);
    }
    const double* u = a.data();
    Out out(n(), buses());
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);  // one call at a time per VecEnv
      pool_->run(n(), [&](int k) {
        EnvCore& c = *envs_[static_cast<size_t>(k)];
        const double* x = u + 3 * k;
        c.step({x[0], x[1], x[2]});
        out.reward[k] = c.reward;
        out.terminated[k] = c.done;
        if (c.done) {  // autoreset in the same call: the row shows the next episode's start
          std::copy(c.final_rewards.begin(), c.final_rewards.end(), out.fin + static_cast<size_t>(k) * c.final_rewards.size());
          ++episode_[static_cast<size_t>(k)];
          c.reset(episode_seed(base_seed_, k, n(), episode_[static_cast<size_t>(k)]));
        }
        write(out, k, c);
      });
    }
    py::array_t<bool> truncated(n());
    std::fill(truncated.mutable_data(), truncated.mutable_data() + n(), false);
    return py::make_tuple(out.obs, out.reward_arr, out.terminated_arr, truncated, out.info());
  }

  int n() const { return static_cast<int>(envs_.size()); }
  int buses() const { return schedule_->scenario().buses; }
  int moves() const { return schedule_->visits_per_bus() - 1; }
  long steps_per_episode() const { return static_cast<long>(buses()) * moves(); }
  int threads() const { return pool_->threads(); }
  ScenarioHandle scenario() const { return {schedule_}; }
  int downstream() const { return options_.downstream; }
  py::tuple strategies() const { return mask_tuple(options_.mask); }
  py::tuple bounds() const {
    double lo[3], hi[3];
    action_bounds(*schedule_, options_.mask, lo, hi);
    return py::make_tuple(py::make_tuple(lo[0], lo[1], lo[2]), py::make_tuple(hi[0], hi[1], hi[2]));
  }

 private:
  // Output arrays, allocated with the GIL and filled by the workers without it.
  struct Out {
    py::array_t<double> obs, reward_arr, time, headway, low, high, final_arr;
    py::array_t<bool> terminated_arr;
    py::array_t<int64_t> bus, visit, station, trip, reward_visit;
    py::array_t<uint64_t> seed;
    double *o, *reward, *t, *h, *lo, *hi, *fin;
    bool* terminated;
    int64_t *b, *v, *s, *tr, *rv;
    uint64_t* sd;
    Out(int n, int m)
        : obs({n, 3}), reward_arr(n), time(n), headway(n), low({n, 3}), high({n, 3}),
          final_arr({n, m}), terminated_arr(n), bus(n), visit(n), station(n), trip(n),
          reward_visit(n), seed(n) {
      o = obs.mutable_data();
      reward = reward_arr.mutable_data();
      t = time.mutable_data();
      h = headway.mutable_data();
      lo = low.mutable_data();
      hi = high.mutable_data();
      fin = final_arr.mutable_data();
      terminated = terminated_arr.mutable_data();
      b = bus.mutable_data();
      v = visit.mutable_data();
      s = station.mutable_data();
      tr = trip.mutable_data();
      rv = reward_visit.mutable_data();
      sd = seed.mutable_data();
      std::fill(reward, reward + n, 0.0);
      std::fill(terminated, terminated + n, false);
      std::fill(fin, fin + static_cast<size_t>(n) * static_cast<size_t>(m), kNaN);
    }
    py::dict info() const {
      py::dict d;
      d["bus"] = bus;
      d["visit"] = visit;
      d["station"] = station;
      d["trip"] = trip;
      d["time"] = time;
      d["headway"] = headway;
      d["reward_visit"] = reward_visit;
      d["action_low"] = low;
      d["action_high"] = high;
      d["seed"] = seed;
      d["final_rewards"] = final_arr;
      return d;
    }
  };

  void write(Out& out, int k, const EnvCore& c) const {
    c.observation(out.o + 3 * k);
    out.sd[k] = c.seed;
    out.rv[k] = c.reward_visit;
    if (c.ctx) {
      const DecisionContext& x = *c.ctx;
      out.b[k] = x.bus;
      out.v[k] = x.visit;
      out.s[k] = x.station;
      out.tr[k] = x.trip;
      out.t[k] = x.time;
      out.h[k] = x.headway;
      for (int f = 0; f < 3; ++f) {
        out.lo[3 * k + f] = low_[static_cast<size_t>(x.station) * 3 + static_cast<size_t>(f)];
        out.hi[3 * k + f] = high_[static_cast<size_t>(x.station) * 3 + static_cast<size_t>(f)];
      }
    } else {  // cannot happen after an autoreset; kept for completeness
      out.b[k] = out.v[k] = out.s[k] = out.tr[k] = -1;
      out.t[k] = out.h[k] = kNaN;
      for (int f = 0; f < 3; ++f) out.lo[3 * k + f] = out.hi[3 * k + f] = 0.0;
    }
  }

  std::shared_ptr<const Schedule> schedule_;
  SimulationOptions options_;
  uint64_t base_seed_ = 0;
  std::vector<uint64_t> episode_;
  std::vector<std::unique_ptr<EnvCore>> envs_;
  std::unique_ptr<Pool> pool_;
  std::vector<double> low_, high_;
  std::atomic<bool> started_{false};
  std::mutex mutex_;
};

// ---------------------------------------------------------------------------------------
// Scenario helpers for Python

py::array_t<double> station_column(const Scenario& s, double Station::*field) {
  std::vector<double> v;
  for (const Station& st : s.stations) v.push_back(st.*field);
  return to_array(v);
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "debunch._core: the C++ corridor simulator (use the `debunch` package).";

  static py::exception<Error> error(m, "Error", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    } catch (const std::logic_error& e) {  // misuse of the step API that slipped through
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });

  m.def("scenarios", &builtin_scenario_names, "Names of the built-in scenarios, sorted.");
  m.def("controllers", &controller_names, "Names of the built-in controllers (model.md §3).");
  m.attr("MEASURES") = [] {
    py::list l;
    for (auto n : kMeasureNames) l.append(std::string(n));
    return py::tuple(l);
  }();
  m.attr("RIDER_MEASURES") = [] {  // model.md §9: added to the measures in passenger mode
    py::list l;
    for (auto n : kRiderMeasureNames) l.append(std::string(n));
    return py::tuple(l);
  }();
  m.attr("VISITS_HEADER") = std::string(kVisitsHeader);
  m.attr("MAX_VISITS") = kMaxVisits;  // default visit limit of a run (ScenarioLimits)
#ifdef DEBUNCH_HAVE_SUMO
  m.attr("HAVE_SUMO") = true;  // Env(backend="sumo") works
#else
  m.attr("HAVE_SUMO") = false;
#endif

  py::class_<ScenarioHandle>(m, "Scenario",
                             "A validated scenario (model.md §5) and its timetable (model.md §2.2).")
      .def(py::init([](py::object name_or_path, long long max_visits) {
             if (!is_pathlike(name_or_path))
               throw py::type_error("Scenario() takes a built-in scenario name or a TOML file "
                                    "path, not " + type_name(name_or_path));
             return ScenarioHandle{load_schedule(fspath(name_or_path, "scenario"), ScenarioLimits{max_visits})};
           }),
           py::arg("name_or_path"), py::arg("max_visits") = kMaxVisits,
           "max_visits: refuse runs of more visits, buses x (loops x stations + 1) (at most 1e8).")
      .def_property_readonly("name", [](const ScenarioHandle& h) { return h.scenario().name; })
      .def_property_readonly("description", [](const ScenarioHandle& h) { return h.scenario().description; })
      .def_property_readonly("hash", [](const ScenarioHandle& h) { return scenario_hash(h.scenario()); })
      .def_property_readonly("buses", [](const ScenarioHandle& h) { return h.scenario().buses; })
      .def_property_readonly("headway", [](const ScenarioHandle& h) { return h.scenario().headway; },
                             "Planned headway H (s).")
      .def_property_readonly("loops", [](const ScenarioHandle& h) { return h.scenario().loops; })
      .def_property_readonly("stations", [](const ScenarioHandle& h) { return h.scenario().station_count(); })
      .def_property_readonly("visits_per_bus", [](const ScenarioHandle& h) { return h.schedule->visits_per_bus(); },
                             "L*N + 1 (visit 0 is the dispatch).")
      .def_property_readonly("moves_per_bus", [](const ScenarioHandle& h) { return h.schedule->visits_per_bus() - 1; },
                             "L*N: decisions per bus and episode.")
      .def_property_readonly("cycle_time", [](const ScenarioHandle& h) { return h.schedule->cycle_time(); })
      .def_property_readonly("recovery", [](const ScenarioHandle& h) { return h.schedule->recovery(); },
                             "Terminal recovery R (s).")
      .def_property_readonly("terminal", [](const ScenarioHandle& h) {
        return std::string(h.scenario().terminal == TerminalRule::Schedule ? "schedule" : "layover");
      })
      .def_property_readonly("run_time", [](const ScenarioHandle& h) { return station_column(h.scenario(), &Station::run_time); })
      .def_property_readonly("demand_rate", [](const ScenarioHandle& h) { return station_column(h.scenario(), &Station::demand_rate); })
      .def_property_readonly("slack", [](const ScenarioHandle& h) { return station_column(h.scenario(), &Station::slack); })
      .def_property_readonly("volume_cost", [](const ScenarioHandle& h) { return station_column(h.scenario(), &Station::volume_cost); })
      .def_property_readonly("length", [](const ScenarioHandle& h) { return station_column(h.scenario(), &Station::length); })
      .def_property_readonly("signals", [](const ScenarioHandle& h) {
        std::vector<int64_t> v;
        for (const Station& st : h.scenario().stations) v.push_back(st.signals);
        return to_array(v);
      })
      .def_property_readonly("action_low", [](const ScenarioHandle& h) {
        const int n = h.schedule->stations();
        py::array_t<double> a({n, 3});
        double* p = a.mutable_data();
        for (int j = 0; j < n; ++j) {
          const SegmentRanges& r = h.schedule->ranges(j);
          p[3 * j] = r.hold.lo, p[3 * j + 1] = r.signal.lo, p[3 * j + 2] = r.cruise.lo;
        }
        return a;
      }, "Lower bounds of [hold, signal, cruise] per station/segment, shape (N, 3).")
      .def_property_readonly("action_high", [](const ScenarioHandle& h) {
        const int n = h.schedule->stations();
        py::array_t<double> a({n, 3});
        double* p = a.mutable_data();
        for (int j = 0; j < n; ++j) {
          const SegmentRanges& r = h.schedule->ranges(j);
          p[3 * j] = r.hold.hi, p[3 * j + 1] = r.signal.hi, p[3 * j + 2] = r.cruise.hi;
        }
        return a;
      }, "Upper bounds of [hold, signal, cruise] per station/segment, shape (N, 3).")
      .def("scheduled_arrival", [](const ScenarioHandle& h, int bus, int visit) {
        if (bus < 0 || bus >= h.scenario().buses || visit < 0 || visit >= h.schedule->visits_per_bus())
          throw py::index_error("bus must be in 0 ... " + std::to_string(h.scenario().buses - 1) +
                                " and visit in 0 ... " + std::to_string(h.schedule->visits_per_bus() - 1));
        return h.schedule->arrival(bus, visit);
      }, py::arg("bus"), py::arg("visit"))
      .def("scheduled_departure", [](const ScenarioHandle& h, int bus, int visit) {
        if (bus < 0 || bus >= h.scenario().buses || visit < 0 || visit >= h.schedule->visits_per_bus() - 1)
          throw py::index_error("bus must be in 0 ... " + std::to_string(h.scenario().buses - 1) +
                                " and visit in 0 ... " + std::to_string(h.schedule->visits_per_bus() - 2));
        return h.schedule->departure(bus, visit);
      }, py::arg("bus"), py::arg("visit"))
      .def("__repr__", [](const ScenarioHandle& h) {
        const Scenario& s = h.scenario();
        return "<debunch.Scenario '" + s.name + "': " + std::to_string(s.buses) + " buses, " +
               std::to_string(s.station_count()) + " stations, " + std::to_string(s.loops) +
               " loop(s), headway " + std::to_string(static_cast<int>(s.headway)) + " s>";
      });

  py::class_<ContextView>(m, "DecisionContext",
                        "What a controller sees at a decision (model.md §3). Valid during the call; "
                        "ctx['name'] works like ctx.name.")
      .def_property_readonly("bus", [](const ContextView& c) { return c.c.bus; })
      .def_property_readonly("visit", [](const ContextView& c) { return c.c.visit; })
      .def_property_readonly("station", [](const ContextView& c) { return c.c.station; })
      .def_property_readonly("trip", [](const ContextView& c) { return c.c.trip; })
      .def_property_readonly("terminal", [](const ContextView& c) { return c.c.terminal; },
                             "A terminal visit followed by a move.")
      .def_property_readonly("timepoint", [](const ContextView& c) { return c.c.timepoint; },
                             "A timepoint (station j != 0): the bus does not leave before its scheduled departure.")
      .def_property_readonly("time", [](const ContextView& c) { return c.c.time; }, "Arrival time a_p (s).")
      .def_property_readonly("ready", [](const ContextView& c) { return c.c.ready; },
                             "Ready time y_p = a + D (+ R at a layover terminal).")
      .def_property_readonly("scheduled_arrival", [](const ContextView& c) { return c.c.scheduled_arrival; })
      .def_property_readonly("scheduled_departure", [](const ContextView& c) { return c.c.scheduled_departure; })
      .def_property_readonly("schedule_deviation", [](const ContextView& c) { return c.c.schedule_deviation; }, "e (Eq. 5).")
      .def_property_readonly("headway", [](const ContextView& c) { return c.c.headway; }, "h, the actual headway (s).")
      .def_property_readonly("headway_deviation", [](const ContextView& c) { return c.c.headway_deviation; }, "d = h - H (Eq. 6).")
      .def_property_readonly("weighted_headway_deviation", [](const ContextView& c) { return c.c.weighted_headway_deviation; },
                             "d-tilde for the run's k (Eq. 9-10).")
      .def_property_readonly("dwell", [](const ContextView& c) { return c.c.dwell; }, "D (s).")
      .def_property_readonly("hold_range", [](const ContextView& c) { return py::make_tuple(c.ranges.hold.lo, c.ranges.hold.hi); })
      .def_property_readonly("signal_range", [](const ContextView& c) { return py::make_tuple(c.ranges.signal.lo, c.ranges.signal.hi); })
      .def_property_readonly("cruise_range", [](const ContextView& c) { return py::make_tuple(c.ranges.cruise.lo, c.ranges.cruise.hi); })
      .def_property_readonly("planned_headway", [](const ContextView& c) { return c.schedule->scenario().headway; }, "H (s).")
      .def_property_readonly("slack", [](const ContextView& c) {
        return c.schedule->scenario().stations[static_cast<size_t>(c.c.station)].slack;
      }, "s_j of the station served (s).")
      .def_property_readonly("queue", [](const ContextView& c) { return c.c.queue; },
                             "Passenger mode: riders waiting when the bus arrived (0 otherwise).")
      .def_property_readonly("boardings", [](const ContextView& c) { return c.c.boardings; },
                             "Passenger mode: riders who boarded here (0 otherwise).")
      .def_property_readonly("alightings", [](const ContextView& c) { return c.c.alightings; },
                             "Passenger mode: riders who got off here (0 otherwise).")
      .def_property_readonly("load", [](const ContextView& c) { return c.c.load; },
                             "Passenger mode: riders aboard as the bus leaves (0 otherwise).")
      .def_property_readonly("observation", [](const ContextView& c) {
        py::array_t<double> o(3);
        double* p = o.mutable_data();
        p[0] = c.c.schedule_deviation, p[1] = c.c.weighted_headway_deviation, p[2] = c.c.dwell;
        return o;
      }, "[e, d_tilde, dwell], as Env's observation.")
      .def_property_readonly("scenario", [](const ContextView& c) { return ScenarioHandle{c.schedule}; })
      .def("arrivals", [](const ContextView& c) {
        return to_array(c.live().arrivals_at(c.c.visit));
      }, "Arrival times at this station so far, oldest first, this arrival last (the terminal "
         "keeps first departures and returns apart, model.md §2.4).")
      .def("last_visit", [](const ContextView& c, int bus) {
        const CorridorHistory& s = c.live();
        if (bus < 0 || bus >= c.schedule->scenario().buses)
          throw py::index_error("bus must be in 0 ... " + std::to_string(c.schedule->scenario().buses - 1));
        return s.last_visit(bus);
      }, py::arg("bus"), "The last visit `bus` has arrived at (-1 before its first arrival).")
      .def("arrival", [](const ContextView& c, int bus, int visit) {
        const CorridorHistory& s = c.live();
        if (bus < 0 || bus >= c.schedule->scenario().buses)
          throw py::index_error("bus must be in 0 ... " + std::to_string(c.schedule->scenario().buses - 1));
        if (visit < 0 || visit > s.last_visit(bus))
          throw py::value_error("bus " + std::to_string(bus) + " has not arrived at visit " +
                                std::to_string(visit) + " yet (its last visit so far is " +
                                std::to_string(s.last_visit(bus)) + "); controllers see only the past");
        return s.arrival(bus, visit);
      }, py::arg("bus"), py::arg("visit"), "Arrival time of `bus` at `visit`, if it happened already.")
      .def("as_dict", [](py::object self) {
        py::dict d;
        for (const char* f : kContextFields) d[f] = self.attr(f);
        return d;
      })
      .def("__getitem__", [](py::object self, const std::string& key) {
        for (const char* f : kContextFields)
          if (key == f) return py::object(self.attr(f));
        throw py::key_error(key);
      })
      .def("__repr__", [](const ContextView& c) {
        return "<debunch.DecisionContext bus " + std::to_string(c.c.bus) + " visit " +
               std::to_string(c.c.visit) + " station " + std::to_string(c.c.station) +
               " t=" + std::to_string(c.c.time) + ">";
      });

  m.def("_evaluate", &evaluate_py, py::arg("controller"), py::arg("scenario"), py::arg("seeds"),
        py::arg("downstream") = 5, py::arg("strategies") = py::none(), py::arg("model") = py::none(),
        py::arg("headway_gain") = 0.5, py::arg("threads") = 0, py::arg("visits") = true);
  m.def("_simulate", &simulate_py, py::arg("controller"), py::arg("scenario"), py::arg("seed") = 0,
        py::arg("downstream") = 5, py::arg("strategies") = py::none(), py::arg("model") = py::none(),
        py::arg("headway_gain") = 0.5, py::arg("trace") = py::none());

  const auto all = py::make_tuple("hold", "signal", "cruise");
  py::class_<PyEnv>(m, "Env", py::dynamic_attr())
      .def(py::init<py::object, py::object, int, py::object, py::object, const std::string&, py::object,
                    py::object, py::object, py::object>(),
           py::arg("scenario"), py::arg("seed") = 0, py::arg("downstream") = 5, py::arg("strategies") = all,
           py::arg("trace") = py::none(), py::kw_only(), py::arg("backend") = "abstract",
           py::arg("sumo_dir") = py::none(), py::arg("sumo_step") = py::none(),
           py::arg("calibration_rounds") = py::none(), py::arg("calibration_seeds") = py::none())
      .def("reset", &PyEnv::reset, py::arg("seed") = py::none(), py::arg("options") = py::none())
      .def("step", &PyEnv::step, py::arg("action"))
      .def("close", &PyEnv::close)
      .def_property_readonly("backend", &PyEnv::backend)
      .def_property_readonly("closed", &PyEnv::closed)
      .def_property_readonly("sumo", &PyEnv::sumo)
      .def("visits", &PyEnv::visits)
      .def("measures", &PyEnv::measures)
      .def("_bounds", &PyEnv::bounds)
      .def_property_readonly("scenario", &PyEnv::scenario)
      .def_property_readonly("buses", &PyEnv::buses)
      .def_property_readonly("moves_per_bus", &PyEnv::moves)
      .def_property_readonly("steps_per_episode", &PyEnv::steps_per_episode)
      .def_property_readonly("steps", &PyEnv::steps)
      .def_property_readonly("done", &PyEnv::done)
      .def_property_readonly("started", &PyEnv::started)
      .def_property_readonly("seed", &PyEnv::seed)
      .def_property_readonly("downstream", &PyEnv::downstream)
      .def_property_readonly("strategies", &PyEnv::strategies);

  py::class_<PyVecEnv>(m, "VecEnv", py::dynamic_attr())
      .def(py::init<int, py::object, py::object, int, py::object, int, py::object, const std::string&>(),
           py::arg("n"), py::arg("scenario"), py::arg("seed") = 0, py::arg("downstream") = 5,
           py::arg("strategies") = all, py::arg("threads") = 0, py::arg("trace") = py::none(), py::kw_only(),
           py::arg("backend") = "abstract")
      .def("reset", &PyVecEnv::reset, py::arg("seed") = py::none(), py::arg("options") = py::none())
      .def("step", &PyVecEnv::step, py::arg("actions"))
      .def("_bounds", &PyVecEnv::bounds)
      .def_property_readonly("num_envs", &PyVecEnv::n)
      .def_property_readonly("threads", &PyVecEnv::threads)
      .def_property_readonly("scenario", &PyVecEnv::scenario)
      .def_property_readonly("buses", &PyVecEnv::buses)
      .def_property_readonly("moves_per_bus", &PyVecEnv::moves)
      .def_property_readonly("steps_per_episode", &PyVecEnv::steps_per_episode)
      .def_property_readonly("downstream", &PyVecEnv::downstream)
      .def_property_readonly("strategies", &PyVecEnv::strategies);
}
