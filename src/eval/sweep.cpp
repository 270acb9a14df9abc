// Sensitivity sweeps (sweep.hpp): the grid, its validation, the evaluation of every point
// over seeds (spread over threads and MPI ranks), durable per-point results and the
// sweep's CSV files.
#include "debunch/eval/sweep.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <system_error>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/model/schedule.hpp"

namespace debunch {

namespace fs = std::filesystem;

namespace {

std::vector<std::string_view> split_on(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  size_t start = 0;
  for (size_t at = s.find(sep); at != std::string_view::npos; at = s.find(sep, start)) {
    out.push_back(s.substr(start, at - start));
    start = at + 1;
  }
  out.push_back(s.substr(start));
  return out;
}

bool parse_number(std::string_view text, double& out) {
  if (!text.empty() && text[0] == '+') text.remove_prefix(1);
  const auto r = std::from_chars(text.data(), text.data() + text.size(), out);
  return r.ec == std::errc{} && r.ptr == text.data() + text.size() && std::isfinite(out);
}

bool is_integer(std::string_view text) {
  if (!text.empty() && (text[0] == '+' || text[0] == '-')) text.remove_prefix(1);
  return !text.empty() && std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// start:stop:step, inclusive stop within rounding (sweep.hpp).
void expand_range(std::string_view arg, std::string_view item, std::vector<std::string>& out) {
  const auto parts = split_on(item, ':');
  auto bad = [&](const std::string& why) {
    return Error(fmt::format("--set {}: range \"{}\": {}", arg, item, why));
  };
  if (parts.size() != 3) throw bad("a range is start:stop:step");
  double start = 0, stop = 0, step = 0;
  if (!parse_number(parts[0], start) || !parse_number(parts[1], stop) || !parse_number(parts[2], step))
    throw bad("start, stop and step must be finite numbers");
  if (step == 0) throw bad("step must not be 0");
  const double steps = (stop - start) / step;
  if (steps < -1e-9) throw bad("step goes away from stop");
  if (steps + 1 > static_cast<double>(kMaxSweepValues))
    throw bad(fmt::format("more than {} values", kMaxSweepValues));
  const auto count = static_cast<size_t>(std::floor(steps + 1e-9)) + 1;
  const bool integers = is_integer(parts[0]) && is_integer(parts[2]);
  for (size_t i = 0; i < count; ++i) {
    double v = start + static_cast<double>(i) * step;
    if (std::fabs(v - stop) <= 1e-9 * std::fabs(step)) v = stop;
    if (integers) {
      out.push_back(fmt::format("{}", static_cast<long long>(std::llround(v))));
    } else {
      v = std::strtod(fmt::format("{:.12g}", v).c_str(), nullptr);  // 0.30000000000000004 -> 0.3
      out.push_back(format_double(v));
    }
  }
}

std::string fingerprint(const SweepPlan& plan, size_t p, const std::vector<NamedController>& controllers,
                        const SweepOptions& o) {
  std::string names;
  for (const auto& c : controllers) names += (names.empty() ? "" : ",") + c.name;
  return fmt::format("{}; scenario {}; controllers {}; {} seeds {}..{}; downstream {}; {}", point_label(plan, p),
                     scenario_hash(plan.scenarios[p]), names, o.seeds.size(),
                     o.seeds.empty() ? 0 : o.seeds.front(), o.seeds.empty() ? 0 : o.seeds.back(),
                     o.base.downstream, o.settings);
}

constexpr std::string_view kPointHeader = "# debunch sweep point: ";

fs::path point_file(const fs::path& out, size_t p) { return out / "points" / fmt::format("{:06d}.csv", p); }

// Reads a finished point back: the measures of evaluation_seeds.csv, in its row order.
// false when there is no file; throws for a file of another sweep or a damaged one.
bool read_point(const fs::path& file, const std::string& expect, const Evaluation& shape, std::vector<double>& out) {
  std::error_code ec;
  if (!fs::exists(file, ec)) return false;
  const std::string text = read_file(file);
  const auto lines = split_on(text, '\n');
  auto fail = [&](size_t line, const std::string& why) {
    return Error(fmt::format("{}:{}: {}; run the sweep without --resume to start afresh", file.string(), line, why));
  };
  if (lines.empty() || lines[0] != std::string(kPointHeader) + expect)
    throw fail(1, "this point was computed by another sweep (other scenario, values, controllers, seeds or "
                  "settings): expected \"" + expect + "\"");
  size_t line = 2;  // line 2 is the CSV header
  for (size_t c = 0; c < shape.controllers.size(); ++c)
    for (uint64_t seed : shape.seeds)
      for (size_t m = 0; m < kMeasureSlots; ++m) {
        if (m >= shape.measure_count) {  // not reported (rider measures in the paper's mode)
          out.push_back(0.0);
          continue;
        }
        const std::string_view name = measure_name(m);
        ++line;
        const auto f = line - 1 < lines.size() ? split_on(lines[line - 1], ',') : std::vector<std::string_view>{};
        double v = 0;
        if (f.size() != 4 || f[0] != shape.controllers[c] || f[1] != std::to_string(seed) || f[2] != name)
          throw fail(line, fmt::format("expected a row {},{},{},VALUE", shape.controllers[c], seed, name));
        const std::string value(f[3]);
        char* end = nullptr;
        v = std::strtod(value.c_str(), &end);  // reads nan and inf as written by format_double
        if (value.empty() || end != value.c_str() + value.size()) throw fail(line, "not a number: " + value);
        out.push_back(v);
      }
  return true;
}

// Prefixes every row of a CSV body (header dropped) with the point's values.
void append_rows(std::string& out, const std::vector<std::string>& values, const std::string& csv) {
  std::string prefix;
  for (const auto& v : values) prefix += v + ",";
  size_t start = csv.find('\n') + 1;
  while (start < csv.size()) {
    const size_t nl = csv.find('\n', start);
    out += prefix;
    out.append(csv, start, nl - start + 1);
    start = nl + 1;
  }
}

std::string keys_header(const SweepResult& r) {
  std::string h;
  for (const auto& k : r.keys) h += k + ",";
  return h;
}

}  // namespace

SweepAxis parse_sweep_axis(std::string_view arg) {
  const size_t eq = arg.find('=');
  if (eq == std::string_view::npos)
    throw Error(fmt::format("--set {}: expected KEY=VALUE,VALUE,... (e.g. stations.volume_cost=1,10,100)", arg));
  SweepAxis axis;
  axis.key = std::string(arg.substr(0, eq));
  for (std::string_view part : split_on(axis.key, '.')) {
    const bool ok = !part.empty() && std::all_of(part.begin(), part.end(), [](char c) {
      return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
    });
    if (!ok)
      throw Error(fmt::format("--set {}: the key \"{}\" must be dotted names of letters, digits, _ or - "
                              "(e.g. disturbance.delay.std)",
                              arg, axis.key));
  }
  for (std::string_view item : split_on(arg.substr(eq + 1), ',')) {
    if (item.empty()) throw Error(fmt::format("--set {}: empty value (two commas, or a comma at an end)", arg));
    if (item.find(':') != std::string_view::npos) expand_range(arg, item, axis.values);
    else axis.values.emplace_back(item);
    if (axis.values.size() > kMaxSweepValues)
      throw Error(fmt::format("--set {}: more than {} values", arg, kMaxSweepValues));
  }
  return axis;
}

SweepPlan plan_sweep(const std::string& scenario, const std::vector<SweepAxis>& axes, const ScenarioLimits& limits) {
  SweepPlan plan;
  plan.axes = axes;
  size_t total = 1;
  for (size_t a = 0; a < axes.size(); ++a) {
    for (size_t b = 0; b < a; ++b)
      if (axes[b].key == axes[a].key) throw Error("--set " + axes[a].key + ": the key is given twice");
    if (axes[a].values.empty()) throw Error("--set " + axes[a].key + ": no values");
    total *= axes[a].values.size();
    if (total > kMaxSweepPoints)
      throw Error(fmt::format("the grid has more than {} points; sweep fewer values", kMaxSweepPoints));
  }
  // Odometer order: the last axis varies fastest.
  std::vector<size_t> at(axes.size(), 0);
  for (size_t p = 0; p < total; ++p) {
    std::vector<std::string> values;
    std::vector<KeyEdit> edits;
    for (size_t a = 0; a < axes.size(); ++a) {
      values.push_back(axes[a].values[at[a]]);
      edits.push_back({axes[a].key, values.back()});
    }
    plan.points.push_back(values);
    try {
      plan.scenarios.push_back(load_scenario(scenario, limits, edits));
    } catch (const Error& e) {
      throw Error("sweep point " + point_label(plan, p) + ": " + e.what());
    }
    for (size_t a = axes.size(); a-- > 0;) {
      if (++at[a] < axes[a].values.size()) break;
      at[a] = 0;
    }
  }
  return plan;
}

std::string point_label(const SweepPlan& plan, size_t p) {
  std::string label;
  for (size_t a = 0; a < plan.axes.size(); ++a)
    label += (a ? ", " : "") + plan.axes[a].key + "=" + plan.points[p][a];
  return label;
}

SweepResult run_sweep(const SweepPlan& plan, const std::vector<NamedController>& controllers,
                      const SweepOptions& o) {
  using Clock = std::chrono::steady_clock;
  const auto started = Clock::now();
  const size_t points = plan.points.size(), seeds = o.seeds.size(), nc = controllers.size();
  const size_t per_seed = nc * kMeasureSlots;
  SweepResult r;
  for (const auto& a : plan.axes) r.keys.push_back(a.key);
  r.points = plan.points;
  r.evaluations.resize(points);
  std::vector<std::string> prints(points);
  for (size_t p = 0; p < points; ++p) {
    Evaluation& ev = r.evaluations[p];
    for (const auto& c : controllers) ev.controllers.push_back(c.name);
    ev.seeds = o.seeds;
    ev.noise_floor = noise_floor(Schedule(plan.scenarios[p]));
    ev.measure_count = measure_count(plan.scenarios[p]);
    prints[p] = fingerprint(plan, p, controllers, o);
  }

  // Finished points: rank 0 reads them (or clears them when not resuming) and sends them
  // to every rank as [point index, its measures...] records.
  std::vector<double> finished;
  if (parallel::root() && !o.out.empty()) {
    if (!o.resume) {
      std::error_code ec;
      fs::remove_all(o.out / "points", ec);
    } else {
      for (size_t p = 0; p < points; ++p) {
        std::vector<double> values;
        if (!read_point(point_file(o.out, p), prints[p], r.evaluations[p], values)) continue;
        finished.push_back(static_cast<double>(p));
        finished.insert(finished.end(), values.begin(), values.end());
      }
    }
  }
  finished = parallel::all_gather(finished)[0];
  std::vector<bool> done(points, false);
  for (size_t at = 0; at < finished.size(); at += 1 + seeds * per_seed) {
    const auto p = static_cast<size_t>(finished[at]);
    const std::vector<double> block(finished.begin() + static_cast<std::ptrdiff_t>(at + 1),
                                    finished.begin() + static_cast<std::ptrdiff_t>(at + 1 + seeds * per_seed));
    unpack_measures(block, nc, r.evaluations[p].measures);
    done[p] = true;
    ++r.resumed;
  }
  std::vector<size_t> todo;
  for (size_t p = 0; p < points; ++p)
    if (!done[p]) todo.push_back(p);

  // Rounds of a few points; their (point, seed) pairs, point-major, are cut into one
  // contiguous share per rank. Enough pairs per round that every rank has work.
  const int ranks = parallel::size();
  const int threads = parallel::default_threads(o.threads);
  const size_t round_points = std::max<size_t>(1, (4 * static_cast<size_t>(ranks) + seeds - 1) / std::max<size_t>(1, seeds));
  const size_t per_round_min = ranks == 1 ? 1 : round_points;
  SweepProgress progress{r.resumed, points, r.resumed, 0.0, -1.0};
  if (o.progress && parallel::root()) o.progress(progress);
  for (size_t first = 0; first < todo.size(); first += per_round_min) {
    const size_t count = std::min(per_round_min, todo.size() - first);
    const size_t pairs = count * seeds;
    // This rank's pairs, grouped by point.
    auto work = [&](int rank_id, const auto& each) {
      const auto [begin, end] = parallel::share(pairs, rank_id, ranks);
      for (size_t i = begin; i < end;) {
        const size_t k = i / seeds, s0 = i % seeds, s1 = std::min(seeds, s0 + (end - i));
        each(todo[first + k], s0, s1);
        i += s1 - s0;
      }
    };
    std::vector<double> mine;
    work(parallel::rank(), [&](size_t p, size_t s0, size_t s1) {
      const Schedule schedule(plan.scenarios[p]);
      const std::vector<uint64_t> part(o.seeds.begin() + static_cast<std::ptrdiff_t>(s0),
                                       o.seeds.begin() + static_cast<std::ptrdiff_t>(s1));
      const auto m = pack_measures(evaluate_here(schedule, controllers, part, o.base, threads));
      mine.insert(mine.end(), m.begin(), m.end());
    });
    const auto all = parallel::all_gather(mine);
    for (size_t k = 0; k < count; ++k)
      r.evaluations[todo[first + k]].measures.assign(nc, std::vector<Measures>(seeds));
    for (int q = 0; q < ranks; ++q) {
      size_t at = 0;
      work(q, [&](size_t p, size_t s0, size_t s1) {
        for (size_t c = 0; c < nc; ++c)
          for (size_t s = s0; s < s1; ++s, at += kMeasureSlots)
            std::copy_n(all[static_cast<size_t>(q)].begin() + static_cast<std::ptrdiff_t>(at), kMeasureSlots,
                        r.evaluations[p].measures[c][s].begin());
      });
    }
    if (parallel::root() && !o.out.empty()) {
      for (size_t k = 0; k < count; ++k) {
        const size_t p = todo[first + k];
        write_file_atomic(point_file(o.out, p),
                          std::string(kPointHeader) + prints[p] + "\n" + evaluation_seeds_csv(r.evaluations[p]));
      }
    }
    progress.done += count;
    progress.elapsed_seconds = std::chrono::duration<double>(Clock::now() - started).count();
    const double per_point = progress.elapsed_seconds / static_cast<double>(first + count);
    progress.eta_seconds = per_point * static_cast<double>(todo.size() - first - count);
    if (o.progress && parallel::root()) o.progress(progress);
  }
  return r;
}

std::string sweep_csv(const SweepResult& r) {
  std::string out = keys_header(r) + "controller,measure,mean,ci_low,ci_high\n";
  for (size_t p = 0; p < r.points.size(); ++p) append_rows(out, r.points[p], evaluation_csv(r.evaluations[p]));
  return out;
}

std::string sweep_seeds_csv(const SweepResult& r) {
  std::string out = keys_header(r) + "controller,seed,measure,value\n";
  for (size_t p = 0; p < r.points.size(); ++p)
    append_rows(out, r.points[p], evaluation_seeds_csv(r.evaluations[p]));
  return out;
}

}  // namespace debunch
