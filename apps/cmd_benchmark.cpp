// `debunch benchmark`: every controller on many lines, one table
// (include/debunch/eval/benchmark.hpp).
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "debunch/eval/benchmark.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace fs = std::filesystem;

namespace debunch::cli {

namespace {

struct BenchmarkArgs {
  Common common;
  std::string lines;  // empty: every built-in scenario
  std::string generated = "1000001:1000020";  // the held-out lines (benchmark.hpp)
  std::string controllers;  // empty: the default list (default_controllers)
  int seeds = 100;
  int bound_seeds = 5;
  int threads = 0;
};

// none ... mpc, then drl when a model file is given for it, then drl-robust when this
// build has it (a learned controller with a shipped model).
std::string default_controllers(const ControllerOptions& o) {
  std::string list = "none,schedule,headway,backward,two-way,mpc";
  if (o.models.count("") > 0 || o.models.count("drl") > 0) list += ",drl";
  try {
    make_controller("drl-robust", o);  // a build without the shipped model refuses it
    list += ",drl-robust";
  } catch (const Error&) {
  }
  return list;
}

}  // namespace

void register_benchmark(CLI::App& app) {
  auto a = std::make_shared<BenchmarkArgs>();
  a->common.out = "out/benchmark";
  Common& c = a->common;
  CLI::App* cmd = app.add_subcommand(
      "benchmark",
      "Every controller on many lines over the same seeds, and the clairvoyant bound on a few: one "
      "table of total cost and RMS e, d over the noise floor; writes DIR/benchmark.csv and DIR/benchmark.md");
  std::string names;
  for (const auto& n : builtin_scenario_names()) names += (names.empty() ? "" : ", ") + n;
  cmd->add_option("--lines", a->lines,
                  "Comma-separated built-in scenario names or TOML files, or none (default: every built-in: " + names + ")");
  cmd->add_option("--generated", a->generated,
                  "Generator seeds of generated lines (debunch scenario random), A:B or a list; 'none' for none. "
                  "The default, 1000001:1000020, are the held-out lines: never used for training")
      ->capture_default_str();
  cmd->add_option("--controllers,-c", a->controllers,
                  "Comma-separated controllers (default: none,schedule,headway,backward,two-way,mpc, drl when "
                  "--model gives its file, drl-robust when built in); valid: " +
                      controller_list());
  cmd->add_option("--seeds,-S", a->seeds, "Seeds per line: SEED, SEED+1, ...")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--seed", c.seed, "First seed")->capture_default_str()->check(non_negative_seed());
  cmd->add_option("--bound-seeds", a->bound_seeds,
                  "The clairvoyant bound on the first N seeds of every line (0: no bound)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000000));
  cmd->add_option("--threads", a->threads,
                  "Worker threads per process (0: the hardware threads, shared among the MPI ranks of a machine)")
      ->capture_default_str();
  cmd->add_option("--out", c.out, "Output directory")->capture_default_str();
  cmd->add_option("--downstream,-k", c.downstream,
                  "Downstream buses k in the weighted headway deviation (Eq. 9-10); a drl model uses its own")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  add_controller_options(*cmd, c.controller);
  add_max_visits_option(*cmd, c.max_visits);

  cmd->callback([a] {
    const Common& c = a->common;
    const ControllerOptions options = controller_options(c);
    const std::vector<std::string> names =
        split(a->controllers.empty() ? default_controllers(options) : a->controllers);
    if (names.empty()) throw Error("--controllers: give at least one controller");
    check_model_files(names, options);
    std::vector<NamedController> controllers;
    for (const auto& name : names) controllers.push_back(make_controller(name, options));

    // Every line is read and validated before anything runs.
    std::vector<BenchmarkLine> lines;
    const std::vector<std::string> builtin = builtin_scenario_names();
    const std::vector<std::string> given =
        a->lines.empty() ? builtin : (a->lines == "none" ? std::vector<std::string>{} : split(a->lines));
    for (const auto& name : given) {
      BenchmarkLine line;
      line.scenario = debunch::load_scenario(name, ScenarioLimits{c.max_visits});
      line.name = line.scenario.name;
      line.origin = std::find(builtin.begin(), builtin.end(), name) != builtin.end() ? "built-in" : name;
      lines.push_back(std::move(line));
    }
    for (uint64_t seed : parse_seed_list(a->generated, "--generated")) lines.push_back(generated_line(seed));
    if (lines.empty()) throw Error("--lines none and --generated none: no line to run");

    BenchmarkOptions o;
    for (int s = 0; s < a->seeds; ++s) o.seeds.push_back(c.seed + static_cast<uint64_t>(s));
    o.bound_seeds = a->bound_seeds;
    o.base.downstream = c.downstream;
    o.threads = a->threads;
    o.progress = [](size_t line, size_t total, double seconds) {
      std::fprintf(stderr, "benchmark: %zu/%zu lines evaluated, %s\n", line + 1, total,
                   format_duration(seconds).c_str());
    };
    if (parallel::root()) {
      std::fprintf(stderr, "benchmark: %zu lines x %zu controllers x %d seeds, bound on %d seeds, %d process%s\n",
                   lines.size(), controllers.size(), a->seeds, a->bound_seeds, parallel::size(),
                   parallel::size() == 1 ? "" : "es");
    }
    const BenchmarkResult r = run_benchmark(lines, controllers, o);
    if (!parallel::root()) return;
    const std::string md = benchmark_markdown(r) + fmt::format("\nRun time: {} wall.\n", format_duration(r.seconds));
    const fs::path dir = c.out;
    write_file_atomic(dir / "benchmark.csv", benchmark_csv(r));
    write_file_atomic(dir / "benchmark.md", md);
    for (const BenchmarkLine& line : lines)  // the generated lines, to read or rerun one
      if (line.generated) write_file_atomic(dir / "lines" / (line.name + ".toml"), format_scenario(line.scenario));
    fmt::print("{}\nwrote {}/benchmark.csv and benchmark.md\n", md, dir.string());
  });
}

}  // namespace debunch::cli
