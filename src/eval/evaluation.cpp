#include "debunch/eval/evaluation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <thread>

#include "debunch/common/io.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/common/parallel_for.hpp"

namespace debunch {

void run_seeds(const Schedule& schedule, const std::vector<NamedController>& controllers,
               const std::vector<uint64_t>& seeds, SimulationOptions base, int threads,
               const Trace* fixed, const RunCallback& each) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min<int>(threads, static_cast<int>(std::max<size_t>(1, seeds.size())));
  const DisturbanceModel model(schedule);
  // Per worker: its own controllers, simulators and trace, reused seed after seed.
  struct Own {
    std::vector<std::unique_ptr<Controller>> controllers;
    std::vector<Simulation> sims;
    Trace trace;
  };
  auto make_own = [&] {
    auto own = std::make_unique<Own>();
    for (const auto& c : controllers) {
      own->controllers.push_back(c.make());
      own->sims.emplace_back(schedule, options_for(*own->controllers.back(), base));
    }
    if (fixed != nullptr) own->trace = *fixed;
    return own;
  };
  std::vector<std::unique_ptr<Own>> owns(static_cast<size_t>(parallel_workers(seeds.size(), threads)));
  owns[0] = make_own();  // here, so that a controller that cannot be made fails even without seeds
  parallel_for(seeds.size(), threads, [&](size_t s, int w) {
    auto& own = owns[static_cast<size_t>(w)];
    if (!own) own = make_own();
    Trace& trace = own->trace;
    if (fixed == nullptr) {
      model.sample(seeds[s], trace);  // one draw per seed, shared by every controller
    } else {
      trace.rider_seed = seeds[s];  // a replayed trace: the riders still follow the seed (model.md §9)
    }
    for (size_t c = 0; c < own->controllers.size(); ++c) {
      run(own->sims[c], trace, *own->controllers[c]);
      each(c, s, own->sims[c]);
    }
  });
}

std::vector<std::vector<Measures>> evaluate_here(const Schedule& schedule,
                                                 const std::vector<NamedController>& controllers,
                                                 const std::vector<uint64_t>& seeds,
                                                 const SimulationOptions& base, int threads) {
  std::vector<std::vector<Measures>> measures(controllers.size(), std::vector<Measures>(seeds.size()));
  run_seeds(schedule, controllers, seeds, base, threads, nullptr,
            [&](size_t c, size_t s, const Simulation& sim) { measures[c][s] = measure(schedule, sim.records()); });
  return measures;
}

std::vector<double> pack_measures(const std::vector<std::vector<Measures>>& m) {
  std::vector<double> flat;
  for (const auto& row : m)
    for (const Measures& x : row) flat.insert(flat.end(), x.begin(), x.end());
  return flat;
}

void unpack_measures(const std::vector<double>& flat, size_t controllers,
                     std::vector<std::vector<Measures>>& out) {
  out.resize(controllers);
  if (controllers == 0) return;
  const size_t per_row = flat.size() / controllers / kMeasureSlots;
  auto it = flat.begin();
  for (size_t c = 0; c < controllers; ++c)
    for (size_t s = 0; s < per_row; ++s) {
      Measures x{};
      std::copy_n(it, x.size(), x.begin());
      it += static_cast<std::ptrdiff_t>(x.size());
      out[c].push_back(x);
    }
}

Evaluation evaluate(const Schedule& schedule, const std::vector<NamedController>& controllers,
                    const std::vector<uint64_t>& seeds, SimulationOptions base, int threads) {
  Evaluation ev;
  for (const auto& c : controllers) ev.controllers.push_back(c.name);
  ev.seeds = seeds;
  ev.noise_floor = noise_floor(schedule);
  ev.measure_count = measure_count(schedule.scenario());
  threads = parallel::default_threads(threads);
  if (parallel::size() == 1) {
    ev.measures = evaluate_here(schedule, controllers, seeds, base, threads);
    return ev;
  }
  // One contiguous block of seeds per rank; blocks gathered in rank order = seed order.
  const auto [begin, end] = parallel::share(seeds.size());
  const std::vector<uint64_t> mine(seeds.begin() + static_cast<std::ptrdiff_t>(begin),
                                   seeds.begin() + static_cast<std::ptrdiff_t>(end));
  const auto all = parallel::all_gather(pack_measures(evaluate_here(schedule, controllers, mine, base, threads)));
  for (const auto& block : all) unpack_measures(block, controllers.size(), ev.measures);
  return ev;
}

double noise_floor(const Schedule& schedule) {
  const DisturbanceModel model(schedule);
  const int n = schedule.stations();
  double ss = 0.0;
  for (int j = 0; j < n; ++j) ss += model.delay_std(j) * model.delay_std(j);
  return std::sqrt(ss / n);  // every segment is run equally often
}

namespace {
std::vector<double> column(const Evaluation& e, size_t c, size_t m) {
  std::vector<double> v;
  for (const Measures& x : e.measures[c]) v.push_back(x[m]);
  return v;
}
}  // namespace

std::string evaluation_csv(const Evaluation& e) {
  std::string out = "controller,measure,mean,ci_low,ci_high\n";
  for (size_t c = 0; c < e.controllers.size(); ++c) {
    for (size_t m = 0; m < e.measure_count; ++m) {
      const Interval ci = mean_interval(column(e, c, m));
      out += fmt::format("{},{},{},{},{}\n", e.controllers[c], measure_name(m),
                         format_double(ci.mean), format_double(ci.low), format_double(ci.high));
    }
  }
  return out;
}

std::string evaluation_seeds_csv(const Evaluation& e) {
  std::string out = "controller,seed,measure,value\n";
  for (size_t c = 0; c < e.controllers.size(); ++c)
    for (size_t s = 0; s < e.seeds.size(); ++s)
      for (size_t m = 0; m < e.measure_count; ++m)
        out += fmt::format("{},{},{},{}\n", e.controllers[c], e.seeds[s], measure_name(m),
                           format_double(e.measures[c][s][m]));
  return out;
}

std::string evaluation_markdown(const Evaluation& e, const std::string& scenario_name) {
  std::string out = fmt::format(
      "Scenario `{}`, {} seeds ({}..{}), every controller on the same draws. "
      "Mean [95% confidence interval] over seeds.\n\n| measure |",
      scenario_name, e.seeds.size(), e.seeds.empty() ? 0 : e.seeds.front(),
      e.seeds.empty() ? 0 : e.seeds.back());
  for (const auto& c : e.controllers) out += fmt::format(" {} |", c);
  out += "\n|---|";
  for (size_t c = 0; c < e.controllers.size(); ++c) out += "---|";
  out += "\n";
  auto row = [&](const std::string& label, auto value) {
    out += fmt::format("| {} |", label);
    for (size_t c = 0; c < e.controllers.size(); ++c) out += fmt::format(" {} |", value(c));
    out += "\n";
  };
  for (size_t m = 0; m < e.measure_count; ++m) {
    row(std::string(measure_name(m)), [&](size_t c) {
      const Interval ci = mean_interval(column(e, c, m));
      const int digits = std::fabs(ci.mean) >= 100 ? 1 : (std::fabs(ci.mean) >= 1 ? 2 : 4);
      return fmt::format("{:.{}f} [{:.{}f}, {:.{}f}]", ci.mean, digits, ci.low, digits,
                         ci.high, digits);
    });
  }
  // Distance from the limit: RMS deviations over the noise floor.
  for (size_t m : {size_t{2}, size_t{3}}) {
    row(std::string(kMeasureNames[m]) + " / noise floor", [&](size_t c) {
      const double x = mean_interval(column(e, c, m)).mean;
      return e.noise_floor > 0 ? fmt::format("{:.2f}", x / e.noise_floor) : std::string("-");
    });
  }
  out += fmt::format("\nNoise floor (RMS std of the delay on a move): {:.2f} s.\n", e.noise_floor);
  return out;
}

}  // namespace debunch
