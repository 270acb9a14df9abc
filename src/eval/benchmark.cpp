// The benchmark of controllers (benchmark.hpp).
#include "debunch/eval/benchmark.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <system_error>

#include "debunch/eval/bounds.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/common/parallel_for.hpp"
#include "debunch/scenario/scenario_random.hpp"
#include "debunch/model/schedule.hpp"

namespace debunch {

namespace {

constexpr size_t kCost = measure_index("total_cost");
constexpr size_t kRmsE = measure_index("rms_schedule_deviation");
constexpr size_t kRmsD = measure_index("rms_headway_deviation");
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double mean_of(const std::vector<Measures>& runs, size_t m, size_t count) {
  double s = 0.0;
  for (size_t i = 0; i < count; ++i) s += runs[i][m];
  return s / static_cast<double>(count);
}

BenchmarkCell cell_of(const BenchmarkLine& line, const std::string& controller, const std::vector<Measures>& runs,
                      double floor) {
  BenchmarkCell c;
  c.line = line.name;
  c.origin = line.origin;
  c.generated = line.generated;
  c.controller = controller;
  c.seeds = runs.size();
  std::vector<double> cost;
  cost.reserve(runs.size());
  for (const Measures& m : runs) cost.push_back(m[kCost]);
  c.total_cost = mean_interval(cost);
  c.rms_schedule_deviation = mean_of(runs, kRmsE, runs.size());
  c.rms_headway_deviation = mean_of(runs, kRmsD, runs.size());
  c.noise_floor = floor;
  c.cost_over_mpc = kNaN;
  return c;
}

// The clairvoyant plan of one (line, seed), replayed through the simulator: its measures.
Measures bound_measures(const Schedule& schedule, uint64_t seed, const SimulationOptions& base) {
  const Trace trace = DisturbanceModel(schedule).sample(seed);  // the draws evaluate() uses
  const ClairvoyantResult res = clairvoyant(schedule, trace, base);
  PlannedForces planned(res.plan, schedule.visits_per_bus() - 1);
  return measure(schedule, simulate(schedule, trace, planned, base));
}

// Every (line, seed) job of the bound, shared out over ranks (contiguous blocks) and the
// threads of each; [job] measures in job order on every rank.
std::vector<Measures> run_bounds(const std::vector<std::unique_ptr<Schedule>>& schedules,
                                 const std::vector<std::pair<size_t, uint64_t>>& jobs, const SimulationOptions& base,
                                 int threads) {
  const std::pair<size_t, size_t> block = parallel::share(jobs.size());
  const size_t begin = block.first;  // a plain variable: lambdas may not capture bindings (clang)
  std::vector<Measures> mine(block.second - begin);
  parallel_for(mine.size(), threads, [&](size_t i, int) {
    const auto& [line, seed] = jobs[begin + i];
    mine[i] = bound_measures(*schedules[line], seed, base);
  });
  if (parallel::size() == 1) return mine;
  std::vector<std::vector<Measures>> rows{mine};
  const auto all = parallel::all_gather(pack_measures(rows));
  std::vector<std::vector<Measures>> gathered;
  for (const auto& block : all) unpack_measures(block, 1, gathered);
  return gathered.empty() ? std::vector<Measures>{} : gathered[0];
}

std::string cost_text(double x) {
  if (!std::isfinite(x)) return "-";
  return std::fabs(x) >= 100 ? fmt::format("{:.0f}", x) : fmt::format("{:.1f}", x);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

bool is_classic(const std::string& name) {
  return name == "none" || name == "schedule" || name == "headway" || name == "backward" || name == "two-way";
}

}  // namespace

std::vector<uint64_t> held_out_seeds() {
  std::vector<uint64_t> seeds;
  seeds.reserve(kHeldOutLines);
  for (int i = 0; i < kHeldOutLines; ++i) seeds.push_back(kHeldOutFirstSeed + static_cast<uint64_t>(i));
  return seeds;
}

std::vector<uint64_t> parse_seed_list(const std::string& text, const std::string& what) {
  std::vector<uint64_t> out;
  if (text.empty() || text == "none") return out;
  auto number = [&](const std::string& item) {
    uint64_t v = 0;
    const auto r = std::from_chars(item.data(), item.data() + item.size(), v);
    if (item.empty() || r.ec != std::errc{} || r.ptr != item.data() + item.size())
      throw Error(what + " " + text + ": '" + item + "' is not a seed (a non-negative integer)");
    return v;
  };
  for (const std::string& item : split_list(text)) {
    const auto colon = item.find(':');
    if (colon == std::string::npos) {
      out.push_back(number(item));
      continue;
    }
    const uint64_t a = number(item.substr(0, colon)), b = number(item.substr(colon + 1));
    if (b < a || b - a >= 100000)
      throw Error(what + " " + text + ": range '" + item + "' must be A:B with A <= B, at most 100000 seeds");
    for (uint64_t v = a; v <= b; ++v) out.push_back(v);
  }
  return out;
}

BenchmarkLine generated_line(uint64_t seed) {
  BenchmarkLine l;
  l.scenario = random_scenario(seed);
  l.name = "random-" + std::to_string(seed);
  l.origin = "generated seed " + std::to_string(seed);
  l.generated = true;
  return l;
}

BenchmarkResult run_benchmark(const std::vector<BenchmarkLine>& lines, const std::vector<NamedController>& controllers,
                              const BenchmarkOptions& options) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  if (lines.empty()) throw Error("benchmark: no lines to run");
  if (controllers.empty()) throw Error("benchmark: no controllers to run");
  if (options.seeds.empty()) throw Error("benchmark: no seeds");
  if (options.bound_seeds < 0 || static_cast<size_t>(options.bound_seeds) > options.seeds.size())
    throw Error(fmt::format("benchmark: --bound-seeds must be in 0 ... {} (the number of seeds), got {}",
                            options.seeds.size(), options.bound_seeds));
  const int threads = parallel::default_threads(options.threads);

  BenchmarkResult r;
  for (const auto& c : controllers) r.controllers.push_back(c.name);
  const bool bounded = options.bound_seeds > 0;
  if (bounded) r.controllers.emplace_back("clairvoyant");
  r.seeds = options.seeds.size();
  r.bound_seeds = options.bound_seeds;
  const auto mpc_at = std::find_if(controllers.begin(), controllers.end(),
                                   [](const NamedController& c) { return c.name == "mpc"; });
  const bool has_mpc = mpc_at != controllers.end();
  const auto mpc = static_cast<size_t>(mpc_at - controllers.begin());

  std::vector<std::unique_ptr<Schedule>> schedules;
  std::vector<std::vector<Measures>> mpc_runs(lines.size());  // for the bound's ratio
  std::vector<std::pair<size_t, uint64_t>> jobs;
  for (size_t l = 0; l < lines.size(); ++l) {
    schedules.push_back(std::make_unique<Schedule>(lines[l].scenario));
    const Schedule& schedule = *schedules.back();
    const Evaluation ev = evaluate(schedule, controllers, options.seeds, options.base, threads);
    for (size_t c = 0; c < controllers.size(); ++c) {
      BenchmarkCell cell = cell_of(lines[l], controllers[c].name, ev.measures[c], ev.noise_floor);
      if (has_mpc) cell.cost_over_mpc = cell.total_cost.mean / mean_of(ev.measures[mpc], kCost, ev.seeds.size());
      r.cells.push_back(std::move(cell));
    }
    if (has_mpc) mpc_runs[l] = ev.measures[mpc];
    if (bounded) {
      // Placeholder cell, filled below once every bound job has run.
      BenchmarkCell cell;
      cell.line = lines[l].name;
      cell.origin = lines[l].origin;
      cell.generated = lines[l].generated;
      cell.controller = "clairvoyant";
      cell.noise_floor = ev.noise_floor;
      cell.total_cost = {kNaN, kNaN, kNaN};
      cell.rms_schedule_deviation = cell.rms_headway_deviation = cell.cost_over_mpc = kNaN;
      if (lines[l].scenario.passengers) {
        cell.note = "not defined in passenger mode";
      } else {
        for (int s = 0; s < options.bound_seeds; ++s) jobs.emplace_back(l, options.seeds[static_cast<size_t>(s)]);
      }
      r.cells.push_back(std::move(cell));
    }
    if (options.progress && parallel::root())
      options.progress(l, lines.size(), std::chrono::duration<double>(Clock::now() - start).count());
  }

  if (!jobs.empty()) {
    const std::vector<Measures> bound = run_bounds(schedules, jobs, options.base, threads);
    const size_t per_line = r.controllers.size();
    for (size_t j = 0; j < jobs.size(); j += static_cast<size_t>(options.bound_seeds)) {
      const size_t l = jobs[j].first;
      const std::vector<Measures> runs(bound.begin() + static_cast<std::ptrdiff_t>(j),
                                       bound.begin() + static_cast<std::ptrdiff_t>(j) + options.bound_seeds);
      BenchmarkCell& cell = r.cells[l * per_line + per_line - 1];
      BenchmarkCell filled = cell_of(lines[l], "clairvoyant", runs, cell.noise_floor);
      if (has_mpc)
        filled.cost_over_mpc =
            filled.total_cost.mean / mean_of(mpc_runs[l], kCost, static_cast<size_t>(options.bound_seeds));
      cell = std::move(filled);
    }
  }
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

std::string benchmark_csv(const BenchmarkResult& r) {
  std::string out =
      "line,origin,controller,seeds,total_cost,total_cost_ci_low,total_cost_ci_high,rms_schedule_deviation,"
      "rms_headway_deviation,noise_floor,rms_schedule_over_floor,rms_headway_over_floor,cost_over_mpc,note\n";
  for (const BenchmarkCell& c : r.cells) {
    auto num = [](double x) { return std::isfinite(x) ? format_double(x) : std::string(); };
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", c.line, c.origin, c.controller, c.seeds,
                       num(c.total_cost.mean), num(c.total_cost.low), num(c.total_cost.high),
                       num(c.rms_schedule_deviation), num(c.rms_headway_deviation), num(c.noise_floor),
                       num(c.rms_schedule_deviation / c.noise_floor), num(c.rms_headway_deviation / c.noise_floor),
                       num(c.cost_over_mpc), c.note);
  }
  return out;
}

std::string benchmark_markdown(const BenchmarkResult& r) {
  const size_t k = r.controllers.size();
  std::string out = fmt::format(
      "Each cell: total cost Σc (mean over {} seeds) · RMS e / noise floor · RMS d / noise floor; every "
      "controller on the same draws per seed{}.\n\n| line |",
      r.seeds,
      r.bound_seeds > 0 ? fmt::format(" (`clairvoyant`: the bound on the first {} of them)", r.bound_seeds) : "");
  for (const auto& c : r.controllers) out += fmt::format(" {} |", c);
  out += "\n|---|";
  for (size_t c = 0; c < k; ++c) out += "---|";
  out += "\n";
  for (size_t at = 0; at < r.cells.size(); at += k) {
    out += fmt::format("| {} |", r.cells[at].line);
    for (size_t c = 0; c < k; ++c) {
      const BenchmarkCell& x = r.cells[at + c];
      if (!std::isfinite(x.total_cost.mean)) {
        out += " - |";
        continue;
      }
      out += fmt::format(" {} · {:.2f} · {:.2f} |", cost_text(x.total_cost.mean),
                         x.rms_schedule_deviation / x.noise_floor, x.rms_headway_deviation / x.noise_floor);
    }
    out += "\n";
  }

  // Cost / mpc per controller: over the generated lines, and over every line.
  const bool has_mpc = std::find(r.controllers.begin(), r.controllers.end(), "mpc") != r.controllers.end();
  if (!has_mpc) return out;
  out += "\nCost / `mpc` cost on the same seeds, per line: median and worst; \"below best classic\" counts the "
         "lines where the controller's cost is below that of every classic controller run (none, schedule, "
         "headway, backward, two-way).\n\n| controller | generated lines: median | worst | below best classic | "
         "all lines: median | worst | below best classic |\n|---|---|---|---|---|---|---|\n";
  for (size_t c = 0; c < k; ++c) {
    std::string row = fmt::format("| {} |", r.controllers[c]);
    for (const bool generated_only : {true, false}) {
      std::vector<double> ratios;
      int below = 0, lines = 0;
      for (size_t at = 0; at < r.cells.size(); at += k) {
        const BenchmarkCell& x = r.cells[at + c];
        if ((generated_only && !x.generated) || !std::isfinite(x.cost_over_mpc)) continue;
        ratios.push_back(x.cost_over_mpc);
        double best_classic = std::numeric_limits<double>::infinity();
        for (size_t o = 0; o < k; ++o)
          if (is_classic(r.cells[at + o].controller))
            best_classic = std::min(best_classic, r.cells[at + o].total_cost.mean);
        ++lines;
        if (x.total_cost.mean < best_classic) ++below;
      }
      if (ratios.empty()) {
        row += " - | - | - |";
        continue;
      }
      // The bound ran on fewer seeds than the others: no count against them.
      const std::string count = r.controllers[c] == "clairvoyant" ? "-" : fmt::format("{}/{}", below, lines);
      row += fmt::format(" {:.2f} | {:.2f} | {} |", median(ratios), *std::max_element(ratios.begin(), ratios.end()),
                         count);
    }
    out += row + "\n";
  }
  return out;
}

}  // namespace debunch
