// The paper's experiments (model.md §8): what is run, the models it needs, the runs over seeds.
// Output files, figures and the orchestration are in experiments_output.cpp; report.md in
// experiments_report.cpp.
#include "debunch/experiments/experiments.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <tuple>

#include "debunch/control/controllers.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/parallel_for.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "experiments/experiments_internal.hpp"

namespace debunch {

std::vector<ModelSpec> reproduce_models() {
  std::vector<ModelSpec> out;
  for (int k = 1; k <= 5; ++k) out.push_back({fmt::format("M{}", k), k, {true, true, true}, "drl"});
  out.push_back({"holding-only", 5, {true, false, false}, "holding-only"});
  out.push_back({"cruise-only", 5, {false, false, true}, "cruise-only"});
  out.push_back({"signal-only", 5, {false, true, false}, "signal-only"});
  return out;
}

void check_model(const PolicyModel& model, const ModelSpec& spec, const std::string& training_hash,
                 const std::string& source) {
  const StrategyMask& m = model.policy.strategies();
  const StrategyMask& want = spec.strategies;
  std::vector<std::string> wrong;
  if (model.downstream != spec.downstream) {
    wrong.push_back(fmt::format("it has k = {} (downstream buses)", model.downstream));
  }
  if (m.hold != want.hold || m.signal != want.signal || m.cruise != want.cruise) {
    wrong.push_back("it was trained with strategies " + format_strategies(m));
  }
  if (model.scenario_hash != training_hash) {
    wrong.push_back(fmt::format("it was trained on scenario '{}' (hash {})", model.scenario_name,
                                model.scenario_hash));
  }
  if (wrong.empty()) return;
  std::string found;
  for (size_t i = 0; i < wrong.size(); ++i) found += (i == 0 ? "" : "; ") + wrong[i];
  throw Error(fmt::format(
      "{}: not the model {} that reproduce needs: {}. Expected k = {}, strategies {}, trained on "
      "{} (hash {}); train it with `debunch train --scenario {} --downstream {} --strategies {} "
      "--out DIR/{}`",
      source, spec.name, found, spec.downstream, format_strategies(want), kTrainingScenario,
      training_hash, kTrainingScenario, spec.downstream, format_strategies(want), spec.name));
}

bool Claim::holds_one(double peak, double bound) const {
  switch (kind) {
    case Kind::Above: return peak > bound;
    case Kind::Below: return peak < bound;
    case Kind::UpTo: return peak <= bound;
    case Kind::About: return std::fabs(peak - bound) <= 0.3 * bound;
  }
  return false;
}

std::vector<ExperimentSpec> reproduce_experiments() {
  using K = Claim::Kind;
  const Claim none{};
  auto claim = [](K kind, double e, double d, std::string text) { return Claim{kind, e, d, std::move(text)}; };
  std::vector<ExperimentSpec> out;
  out.push_back({"4.2",
                 "General performance comparison (Table 2)",
                 "beijing-line-16",
                 {{"none", "", claim(K::Above, 200, 200, "> 200 s")},
                  {"schedule", "", claim(K::Below, 130, 130, "< 130 s")},
                  {"headway", "", claim(K::Below, 120, 120, "< 120 s")},
                  {"drl", "M5", claim(K::Below, 35, 35, "< 35 s")}},
                 false});
  out.push_back({"4.3",
                 "Different traffic volumes (Table 3)",
                 "beijing-line-16-volume",
                 {{"none", "", none},
                  {"schedule", "", none},
                  {"headway", "", none},
                  {"drl", "M5", claim(K::Below, 35, 35, "< 35 s")}},
                 true});
  out.push_back({"4.4",
                 "Single control forces, high volumes (Table 4)",
                 "beijing-line-16-high-volume",
                 {{"none", "", none},
                  {"schedule", "", none},
                  {"headway", "", none},
                  {"holding-only", "holding-only", claim(K::UpTo, 140, 140, "up to 140 s")},
                  {"cruise-only", "cruise-only", claim(K::Below, 90, 100, "< 90 s (schedule), < 100 s (headway)")},
                  {"signal-only", "signal-only", claim(K::About, 50, 50, "about 50 s")},
                  {"drl", "M5", claim(K::Below, 45, 45, "< 45 s")}},
                 true});
  ExperimentSpec k{"k", "Downstream buses k: M1 ... M5 (Table 2)", "beijing-line-16", {}, false};
  for (int i = 1; i <= 5; ++i) k.entries.push_back({fmt::format("M{}", i), fmt::format("M{}", i), none});
  out.push_back(std::move(k));
  return out;
}

std::vector<ExperimentSpec> passenger_experiments() {
  std::vector<ExperimentSpec> out;
  for (const auto& [id, title, scenario] :
       {std::tuple{"passengers", "Riders, unlimited capacity (Table 2 demand as Poisson riders)",
                   "beijing-line-16-passengers"},
        std::tuple{"crowded", "Riders, capacity 70 (full buses leave riders behind)", "beijing-line-16-crowded"}}) {
    ExperimentSpec e{id, title, scenario, {}, false};
    for (const char* c : {"none", "schedule", "headway", "backward", "two-way", "mpc"}) e.entries.push_back({c, "", {}});
    e.entries.push_back({"drl", "M5", {}});
    out.push_back(std::move(e));
  }
  return out;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

size_t representative_index(const std::vector<double>& peaks) {
  if (peaks.empty()) return 0;
  std::vector<size_t> order(peaks.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return peaks[a] < peaks[b]; });
  const double median = peaks[order[(peaks.size() - 1) / 2]];
  for (size_t i = 0; i < peaks.size(); ++i)  // ties: the smallest index
    if (peaks[i] == median) return i;
  return order[(peaks.size() - 1) / 2];
}

std::string format_median_interval(const Interval& i) {
  return fmt::format("{:.1f} [{:.1f}, {:.1f}]", i.mean, i.low, i.high);
}

std::string format_mean_ci(const Interval& i) {
  const int digits = std::fabs(i.mean) >= 100 ? 1 : (std::fabs(i.mean) >= 1 ? 2 : 4);
  return fmt::format("{:.{}f} [{:.{}f}, {:.{}f}]", i.mean, digits, i.low, digits, i.high, digits);
}

namespace detail {

double ExperimentRun::peak(size_t c, size_t s) const {
  const Measures& m = controllers[c].measures[s];
  return std::max(m[0], m[1]);
}

std::vector<double> ExperimentRun::column(size_t c, size_t measure) const {
  std::vector<double> v;
  for (const Measures& m : controllers[c].measures) v.push_back(m[measure]);
  return v;
}

// Runs one experiment: every controller on every seed's draws (common random numbers),
// seeds spread over `threads` threads; results land in slots by seed, so they do not
// depend on the thread count. `tick` is called after each seed.
ExperimentRun run_experiment(const ExperimentSpec& spec, const std::vector<ModelRun>& models,
                             const std::vector<uint64_t>& seeds, int threads,
                             const std::function<void()>& tick) {
  ExperimentRun run;
  run.spec = spec;
  const Scenario scenario = load_scenario(spec.scenario);
  run.scenario_hash = scenario_hash(scenario);
  run.schedule = std::make_shared<const Schedule>(scenario);
  const Schedule& schedule = *run.schedule;
  run.seeds = seeds;
  run.noise_floor = noise_floor(schedule);

  std::vector<NamedController> factories;
  for (const auto& e : spec.entries) {
    ControllerRun c;
    c.name = e.name;
    c.model = e.model;
    c.claim = e.claim;
    c.measures.resize(seeds.size());
    c.schedule_deviation.resize(seeds.size());
    c.headway_deviation.resize(seeds.size());
    c.bus_forces.resize(seeds.size());
    run.controllers.push_back(std::move(c));
    if (e.model.empty()) {
      factories.push_back(make_controller(e.name, {}));
      continue;
    }
    const auto it = std::find_if(models.begin(), models.end(), [&](const ModelRun& m) { return m.spec.name == e.model; });
    if (it == models.end()) throw std::logic_error("reproduce: no model " + e.model);
    if (e.model == "M5") run.proposed = run.controllers.size() - 1;
    const auto loaded = std::make_shared<const PolicyController>(it->model, it->spec.controller);
    factories.push_back({e.name, [loaded] { return std::make_unique<PolicyController>(*loaded); }});
  }

  const int buses = scenario.buses;
  const int visits = schedule.visits_per_bus();
  const DisturbanceModel draws(schedule);
  // Per worker: its own controllers and simulators, reused seed after seed.
  struct Own {
    std::vector<std::unique_ptr<Controller>> controllers;
    std::vector<Simulation> sims;
    Trace trace;
  };
  auto make_own = [&] {
    auto own = std::make_unique<Own>();
    for (const auto& f : factories) {
      own->controllers.push_back(f.make());
      own->sims.emplace_back(schedule, options_for(*own->controllers.back()));
    }
    return own;
  };
  std::vector<std::unique_ptr<Own>> owns(static_cast<size_t>(parallel_workers(seeds.size(), threads)));
  owns[0] = make_own();  // here, so that a controller that cannot be made fails even without seeds
  parallel_for(seeds.size(), threads, [&](size_t s, int w) {
    auto& own = owns[static_cast<size_t>(w)];
    if (!own) own = make_own();
    Trace& trace = own->trace;
    draws.sample(seeds[s], trace);  // one draw per seed, shared by every controller
    for (size_t c = 0; c < own->controllers.size(); ++c) {
      debunch::run(own->sims[c], trace, *own->controllers[c]);
      const std::vector<VisitRecord>& rec = own->sims[c].records();
      ControllerRun& out = run.controllers[c];
      out.measures[s] = measure(schedule, rec);
      auto& e = out.schedule_deviation[s];
      auto& d = out.headway_deviation[s];
      e.resize(rec.size());
      d.resize(rec.size());
      for (size_t i = 0; i < rec.size(); ++i) {
        e[i] = rec[i].schedule_deviation;
        d[i] = rec[i].headway_deviation;
      }
      if (spec.forces && kForcesBus < buses) {
        auto& f = out.bus_forces[s];
        f.resize(static_cast<size_t>(visits - 1));
        for (int p = 0; p + 1 < visits; ++p)
          f[static_cast<size_t>(p)] = rec[static_cast<size_t>(kForcesBus) * static_cast<size_t>(visits) + static_cast<size_t>(p)].u;
      }
    }
    if (tick) tick();
  });

  std::vector<double> peaks;
  for (size_t s = 0; s < seeds.size(); ++s) peaks.push_back(run.peak(run.proposed, s));
  run.representative = representative_index(peaks);
  const Trace trace = draws.sample(seeds[run.representative]);
  for (size_t c = 0; c < factories.size(); ++c) {
    auto ctl = factories[c].make();
    run.controllers[c].representative = simulate(schedule, trace, *ctl);
  }
  return run;
}

}  // namespace detail
}  // namespace debunch
