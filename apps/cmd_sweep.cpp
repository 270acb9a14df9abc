// `debunch sweep`: a sensitivity sweep over dotted scenario keys (include/debunch/eval/sweep.hpp).
#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <system_error>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/eval/sweep.hpp"

namespace fs = std::filesystem;

namespace debunch::cli {

std::string format_duration(double s) {
  if (s < 0) return "?";
  const int t = static_cast<int>(s + 0.5);
  return t >= 60 ? fmt::format("{}m{:02d}s", t / 60, t % 60) : fmt::format("{}s", t);
}

namespace {

// A bar redrawn in place on a terminal (at most 10 times a second); into a log file or
// pipe, one plain line at most every 10 seconds and one at the end.
class SweepDisplay {
 public:
  SweepDisplay() : tty_(isatty(fileno(stderr)) != 0) {}
  void operator()(const SweepProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    const bool last = p.done == p.total;
    if (!last && now - shown_ < std::chrono::milliseconds(tty_ ? 100 : 10000)) return;
    shown_ = now;
    const double f = p.total ? static_cast<double>(p.done) / static_cast<double>(p.total) : 1.0;
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(f * kWidth);
    std::string line = fmt::format("sweep [{}{}] {:3.0f}% {}/{} points", std::string(filled, '#'),
                                   std::string(kWidth - filled, '.'), 100 * f, p.done, p.total);
    if (p.resumed) line += fmt::format(" ({} resumed)", p.resumed);
    line += last ? fmt::format(", {} elapsed", format_duration(p.elapsed_seconds))
                 : fmt::format(", {} left", format_duration(p.eta_seconds));
    if (tty_) std::fprintf(stderr, "\r\033[K%s%s", line.c_str(), last ? "\n" : "");
    else std::fprintf(stderr, "%s\n", line.c_str());
    std::fflush(stderr);
  }

 private:
  bool tty_;
  std::chrono::steady_clock::time_point shown_{};
};

}  // namespace

void register_sweep(CLI::App& app) {
  auto c = std::make_shared<Common>();
  c->out = "out/sweep";
  auto sets = std::make_shared<std::vector<std::string>>();
  auto list = std::make_shared<std::string>("none,schedule,headway");
  auto seeds = std::make_shared<int>(100);
  auto threads = std::make_shared<int>(0);
  auto resume = std::make_shared<bool>(false);
  auto no_figures = std::make_shared<bool>(false);
  auto python = std::make_shared<std::string>();
  auto measure = std::make_shared<std::string>("rms_headway_deviation");
  CLI::App* cmd = app.add_subcommand(
      "sweep",
      "Sensitivity sweep: evaluate controllers over seeds at every point of a grid of scenario "
      "values; write DIR/sweep.csv, DIR/sweep_seeds.csv and figures (DIR/points/ keeps finished "
      "points for --resume)");
  add_common(cmd, *c);
  cmd->add_option("--set", *sets,
                  "KEY=V1,V2,... or KEY=start:stop:step (inclusive), a dotted scenario key, e.g. "
                  "stations.volume_cost=1,10,100 or disturbance.delay.std=5:20:5; repeat for a grid "
                  "(the first --set varies slowest); a scalar for a [stations] key applies to every "
                  "station")
      ->required();
  cmd->add_option("--controllers,-c", *list, "Comma-separated controllers: " + controller_list())
      ->capture_default_str();
  cmd->add_option("--seeds,-S", *seeds, "Seeds per point: SEED, SEED+1, ...")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--threads", *threads, "Worker threads per process (0: the hardware threads, shared among "
                                         "the MPI ranks of a machine)")
      ->capture_default_str();
  cmd->add_flag("--resume", *resume,
                "Continue the sweep in --out: keep its finished points (the command must be the same); "
                "starts afresh when none is finished");
  cmd->add_option("--measure", *measure, "Measure the figures show (model.md §7 names)")->capture_default_str();
  cmd->add_flag("--no-figures", *no_figures, "Write the CSV files only");
  cmd->add_option("--python", *python, "Python with matplotlib for the figures (default /usr/bin/python3)");
  cmd->callback([=] {
    std::vector<SweepAxis> axes;
    for (const auto& s : *sets) axes.push_back(parse_sweep_axis(s));
    if (std::find(kMeasureNames.begin(), kMeasureNames.end(), *measure) == kMeasureNames.end())
      throw Error("--measure " + *measure + ": not a measure (model.md §7), e.g. rms_headway_deviation");
    const SweepPlan plan = plan_sweep(c->scenario, axes, ScenarioLimits{c->max_visits});
    const ControllerOptions options = controller_options(*c);
    std::vector<NamedController> controllers;
    for (const auto& name : split(*list)) controllers.push_back(make_controller(name, options));
    if (controllers.empty()) throw Error("--controllers: give at least one controller");

    SweepOptions o;
    for (int s = 0; s < *seeds; ++s) o.seeds.push_back(c->seed + static_cast<uint64_t>(s));
    o.base.downstream = c->downstream;
    o.threads = *threads;
    o.out = c->out;
    o.resume = *resume;
    o.settings = fmt::format("gains {} {} {}; horizon {}; models {}", c->controller.headway_gain,
                             c->controller.backward_gain, c->controller.two_way_gain, c->controller.mpc_horizon,
                             fmt::join(c->controller.model_args, " "));
    auto display = std::make_shared<SweepDisplay>();
    o.progress = [display](const SweepProgress& p) { (*display)(p); };
    fmt::print("sweep of {}: {} points x {} controllers x {} seeds on {} process{}\n", c->scenario,
               plan.points.size(), controllers.size(), o.seeds.size(), parallel::size(),
               parallel::size() == 1 ? "" : "es");
    std::fflush(stdout);
    const SweepResult r = run_sweep(plan, controllers, o);
    if (!parallel::root()) return;
    const fs::path dir = c->out;
    write_file_atomic(dir / "sweep.csv", sweep_csv(r));
    write_file_atomic(dir / "sweep_seeds.csv", sweep_seeds_csv(r));
    fmt::print("wrote {}/sweep.csv and sweep_seeds.csv{}\n", dir.string(),
               r.resumed ? fmt::format(" ({} of {} points resumed)", r.resumed, plan.points.size()) : "");
    if (*no_figures) return;
    if (axes.size() > 2) {
      fmt::print("no figure for a sweep over {} keys (figures show 1 or 2)\n", axes.size());
      return;
    }
    const fs::path script = find_figure_script("", "sweep.py");
    std::string py = *python;
    if (py.empty()) py = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
    if (script.empty()) {
      fmt::print("figures/sweep.py not found: no figures\n");
      return;
    }
    std::fflush(stdout);
    const int status = run_command(shell_quote(py) + " " + shell_quote(script.string()) + " --measure " +
                                   shell_quote(*measure) + " " + shell_quote(dir.string()));
    if (status != 0)
      throw Error(fmt::format("{} failed (exit status {}); sweep.csv and sweep_seeds.csv were written", script.string(),
                              status));
  });
}

}  // namespace debunch::cli
