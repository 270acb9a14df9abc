// `debunch reproduce` (model.md §8): the paper's Section 4, its figures and report.md.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <system_error>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/experiments/experiments.hpp"
#include "debunch/common/io.hpp"

namespace fs = std::filesystem;

namespace {

struct Flags {
  debunch::ReproduceOptions options;
  std::string out = "out/reproduce";
  std::string models;
  std::string plot_script;
  bool no_figures = false;
  bool sumo = false;  // the controllers in SUMO too
  int sumo_seeds = 0;  // 0: 10 (quick: 2)
  std::string sumo_scenarios;
};

// The scenarios of `reproduce --sumo`: the small ring of scenarios/examples and beijing-line-16.
std::string default_sumo_scenarios() {
  const fs::path ring = debunch::cli::find_source_file("scenarios/examples/sumo-small-ring.toml");
  return (ring.empty() ? std::string() : ring.string() + ",") + "beijing-line-16";
}

// figures/plot.py: --plot-script, else where find_figure_script looks.
fs::path find_plot_script(const std::string& given) { return debunch::cli::find_figure_script(given, "plot.py"); }

std::string duration(double s) { return debunch::cli::format_duration(s); }

// A single redrawn line on a terminal; milestones only (a few plain lines) otherwise.
class ProgressDisplay {
 public:
  ProgressDisplay() : tty_(isatty(fileno(stderr)) != 0) {}
  void operator()(const debunch::ReproduceProgress& p) {
    using Clock = std::chrono::steady_clock;
    if (!tty_) {
      if (p.milestone) std::fprintf(stderr, "reproduce: %s\n", p.message.c_str());
      return;
    }
    const auto now = Clock::now();
    if (!p.milestone && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    std::string line = fmt::format("[{} {:3.0f}%] {}", p.phase, 100.0 * p.fraction, p.message);
    if (p.eta_seconds >= 0 && p.fraction < 1.0) line += ", eta " + duration(p.eta_seconds);
    if (line.size() > 118) line = line.substr(0, 117) + "~";
    std::fprintf(stderr, "\r\033[K%s", line.c_str());
    if (p.milestone && p.fraction >= 1.0) std::fprintf(stderr, "\n");
    std::fflush(stderr);
    open_ = !(p.milestone && p.fraction >= 1.0);
  }
  void finish() {
    if (tty_ && open_) std::fprintf(stderr, "\n");
    open_ = false;
  }

 private:
  bool tty_;
  bool open_ = false;
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace

void register_reproduce(CLI::App& app) {
  auto f = std::make_shared<Flags>();
  CLI::App* cmd = app.add_subcommand(
      "reproduce",
      "Reproduce the paper's Section 4 (model.md §8): train M1 ... M5 and the three single-strategy models on "
      "beijing-line-16-train (or reuse --models), run Sections 4.2, 4.3 and 4.4 over many seeds with every "
      "controller on the same draws, write the CSV files, draw Fig. 3-14 (PNG and SVG, matplotlib) and "
      "write DIR/report.md. Without matplotlib the CSVs and the report are still written and the exit "
      "status is 0, with a warning saying how to install it.");
  cmd->add_option("--out", f->out, "Output directory")->capture_default_str();
  cmd->add_option("--models", f->models,
                  "Reuse the models of a previous run: its --out directory, or a directory holding M1 ... M5, "
                  "holding-only, cruise-only and signal-only, each with a model.json (and rewards.csv)");
  cmd->add_option("--seeds,-S", f->options.seeds, "Number of evaluation seeds (default 100; --quick: 5)")
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--seed", f->options.first_seed, "First evaluation seed: seeds SEED ... SEED+S-1")
      ->capture_default_str()
      ->check(debunch::cli::non_negative_seed());
  cmd->add_flag("--quick", f->options.quick,
                "A fast check of the whole pipeline: 60 training episodes per model and 5 seeds (each "
                "can be overridden)");
  cmd->add_option("--workers,-W", f->options.workers,
                  "Threads for training and evaluation (0: all hardware threads); results do not depend on it")
      ->capture_default_str()
      ->check(CLI::Range(0, 1024));
  cmd->add_option("--episodes", f->options.episodes, "Training episodes per model (default 2000; --quick: 60)")
      ->check(CLI::Range(int64_t{1}, int64_t{100000000}));
  cmd->add_option("--train-seed", f->options.train_seed, "Seed of every training run")
      ->capture_default_str()
      ->check(debunch::cli::non_negative_seed());
  cmd->add_flag("--no-figures", f->no_figures, "Write the CSV files and the report, but draw no figures");
  cmd->add_option("--python", f->options.python,
                  "Python interpreter with matplotlib (default /usr/bin/python3, else python3)");
  cmd->add_option("--plot-script", f->plot_script, "The plotting script (default: figures/plot.py of the sources)");
  cmd->add_flag("--sumo", f->sumo,
                "Also run every controller in SUMO and in the abstract corridor on the same seeds (docs/sumo.md) "
                "and add the comparison to the report; about 45 minutes on 2 cores with the defaults "
                "(beijing-line-16: about 30 s per SUMO run)");
  cmd->add_option("--sumo-seeds", f->sumo_seeds,
                  "Seeds per controller in each world with --sumo (default 10; --quick: 2)")
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--sumo-scenarios", f->sumo_scenarios,
                  "Scenarios of --sumo, comma-separated names or files (default: scenarios/examples/"
                  "sumo-small-ring.toml,beijing-line-16)");
  cmd->callback([f] {
    // --sumo: say now, not after the training, when this build cannot, or a scenario is bad.
    std::vector<std::string> sumo_scenarios;
    if (f->sumo) {
      debunch::cli::require_sumo();
      sumo_scenarios = debunch::cli::split(f->sumo_scenarios.empty() ? default_sumo_scenarios() : f->sumo_scenarios);
      for (const std::string& sc : sumo_scenarios) {
        debunch::cli::Common c;
        c.scenario = sc;
        (void)debunch::cli::load_scenario(c);
      }
    } else if (f->sumo_seeds > 0 || !f->sumo_scenarios.empty()) {
      throw debunch::Error("--sumo-seeds and --sumo-scenarios need --sumo");
    }
    debunch::ReproduceOptions o = f->options;
    o.out = f->out;
    o.models = f->models;
    o.figures = !f->no_figures;
    if (o.figures) o.plot_script = find_plot_script(f->plot_script);
    {
      // The flags as given, for the report.
      std::string flags;
      if (f->out != "out/reproduce") flags += " --out " + f->out;
      if (!f->models.empty()) flags += " --models " + f->models;
      if (o.quick) flags += " --quick";
      if (o.seeds > 0) flags += fmt::format(" --seeds {}", o.seeds);
      if (o.first_seed != 0) flags += fmt::format(" --seed {}", o.first_seed);
      if (o.episodes > 0) flags += fmt::format(" --episodes {}", o.episodes);
      if (o.workers > 0) flags += fmt::format(" --workers {}", o.workers);
      if (o.train_seed != 1) flags += fmt::format(" --train-seed {}", o.train_seed);
      if (f->no_figures) flags += " --no-figures";
      if (f->sumo) flags += " --sumo";
      if (f->sumo_seeds > 0) flags += fmt::format(" --sumo-seeds {}", f->sumo_seeds);
      if (!f->sumo_scenarios.empty()) flags += " --sumo-scenarios " + f->sumo_scenarios;
      o.command_line = "debunch reproduce" + flags;
    }
    ProgressDisplay display;
    debunch::ReproduceResult r;
    try {
      r = debunch::reproduce(o, [&display](const debunch::ReproduceProgress& p) { display(p); });
    } catch (...) {
      display.finish();
      throw;
    }
    display.finish();
    if (f->sumo) {
      const auto start = std::chrono::steady_clock::now();
      debunch::cli::ReproduceSumoOptions so;
      so.out = o.out;
      so.model = o.out / "models" / "M5" / "model.json";
      so.scenarios = sumo_scenarios;
      const int n = f->sumo_seeds > 0 ? f->sumo_seeds : (o.quick ? 2 : 10);
      for (int s = 0; s < n; ++s) so.seeds.push_back(o.first_seed + static_cast<uint64_t>(s));
      so.workers = o.workers;
      so.python = debunch::reproduce_python(o);
      if (o.figures) so.compare_script = debunch::cli::find_figure_script("", "sumo_compare.py");
      so.log = [](const std::string& line) { std::fprintf(stderr, "reproduce: %s\n", line.c_str()); };
      const std::string section = debunch::cli::reproduce_sumo(so);
      debunch::write_file_atomic(r.report, debunch::read_file(r.report) + section);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      r.timings.push_back({"sumo", seconds, -1.0});
    }
    fmt::print("{}\n", r.headline);
    if (!r.disagreements.empty()) {
      fmt::print("{} claim(s) of the paper not reproduced; report.md says which and why.\n", r.disagreements.size());
    }
    std::string times;
    for (const auto& p : r.timings)
      if (p.phase.empty() || p.phase[0] != ' ') times += fmt::format("{}{} {:.1f} s", times.empty() ? "" : ", ", p.phase, p.seconds);
    fmt::print("time: {}\n", times);
    fmt::print("wrote {}{}\n", r.report.string(), r.figures_drawn ? " and its figures in " + (o.out / "figures").string() : "");
    std::fflush(stdout);
    if (!r.figures_drawn && o.figures) std::fprintf(stderr, "debunch: warning: %s\n", r.figures_message.c_str());
  });
}

namespace debunch::cli {

// figures/FILE: the given path, else where find_source_file looks.
fs::path find_figure_script(const std::string& given, const char* file) {
  if (!given.empty()) return given;
  return find_source_file(fs::path("figures") / file);
}

// RELATIVE (e.g. figures/plot.py) where `cmake --install` puts it beside the executable
// (PREFIX/bin/debunch -> PREFIX/share/debunch/RELATIVE), else beside the sources this was
// built from, else beside the executable (../RELATIVE, or ../share/debunch/NAME), else
// under the current directory.
fs::path find_source_file(const fs::path& relative) {
  std::vector<fs::path> candidates;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path().parent_path() / "share" / "debunch" / relative);
  const fs::path source = fs::path(__FILE__).parent_path().parent_path();
  if (source.is_absolute()) candidates.push_back(source / relative);
  if (!ec) {
    candidates.push_back(exe.parent_path().parent_path() / relative);
    candidates.push_back(exe.parent_path().parent_path() / "share" / "debunch" / relative.filename());
  }
  candidates.push_back(relative);
  for (const auto& c : candidates)
    if (fs::exists(c, ec)) return c;
  return {};
}

}  // namespace debunch::cli
