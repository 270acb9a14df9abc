// `debunch reproduce --sumo` (docs/sumo.md): every controller on the same seeds
// in the abstract corridor (model.md §2) and in SUMO, as a section appended to report.md, with
// the files under OUT/sumo/NAME/{abstract,sumo}/ and a time-space figure per scenario.
#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/model/schedule.hpp"

namespace fs = std::filesystem;

namespace debunch::cli {

namespace {

// Every controller (model.md §3 and drl-robust); the classic ones are those the learned and
// model-predictive controllers are compared with.
const std::vector<std::string>& validation_controllers() {
  static const std::vector<std::string> names = {"none", "schedule", "headway", "backward",
                                                 "two-way", "mpc", "drl", "drl-robust"};
  return names;
}
bool is_classic(const std::string& name) {
  return name == "schedule" || name == "headway" || name == "backward" || name == "two-way";
}

struct Column {
  size_t measure;
  const char* heading;
  const char* format;
};
constexpr Column kColumns[] = {
    {measure_index("rms_schedule_deviation"), "RMS e (s)", "{:.1f}"},
    {measure_index("rms_headway_deviation"), "RMS d (s)", "{:.1f}"},
    {measure_index("headway_cv"), "headway CV", "{:.3f}"},
    {measure_index("excess_wait_time"), "excess wait (s)", "{:.1f}"},
    {measure_index("bunching_share"), "bunching share", "{:.3f}"},
    {measure_index("total_cost"), "total cost", "{:.0f}"},
};

double mean_of(const Evaluation& e, size_t controller, size_t m) {
  double sum = 0.0;
  for (const Measures& x : e.measures[controller]) sum += x[m];
  return sum / static_cast<double>(std::max<size_t>(1, e.measures[controller].size()));
}

// Controllers in order of mean total cost (ties by name order in the table).
std::vector<size_t> ranking(const Evaluation& e) {
  std::vector<size_t> order(e.controllers.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return mean_of(e, a, measure_index("total_cost")) < mean_of(e, b, measure_index("total_cost"));
  });
  return order;
}

std::string ranking_text(const Evaluation& e) {
  std::string s;
  for (size_t i : ranking(e)) s += (s.empty() ? "" : " < ") + e.controllers[i];
  return s;
}

size_t index_of(const Evaluation& e, const std::string& name) {
  return static_cast<size_t>(std::find(e.controllers.begin(), e.controllers.end(), name) - e.controllers.begin());
}

// "mpc ranks 2 of 8 (abstract: 1 of 8)" and whether it is below every classic controller.
std::string standing(const Evaluation& abstract, const Evaluation& sumo, const std::string& name) {
  const auto rank_of = [&](const Evaluation& e) {  // 1 + how many cost strictly less (ties share a rank)
    const double own = mean_of(e, index_of(e, name), measure_index("total_cost"));
    size_t below = 0;
    for (size_t c = 0; c < e.controllers.size(); ++c) below += mean_of(e, c, measure_index("total_cost")) < own;
    return below + 1;
  };
  const auto beats_classic = [&](const Evaluation& e) {
    const double own = mean_of(e, index_of(e, name), measure_index("total_cost"));
    for (size_t c = 0; c < e.controllers.size(); ++c)
      if (is_classic(e.controllers[c]) && mean_of(e, c, measure_index("total_cost")) <= own) return false;
    return true;
  };
  return fmt::format("`{}` ranks {} of {} in SUMO (abstract: {}; tied controllers share a rank); below every "
                     "classic controller: {} in SUMO, {} in the abstract world",
                     name, rank_of(sumo), sumo.controllers.size(), rank_of(abstract),
                     beats_classic(sumo) ? "yes" : "no", beats_classic(abstract) ? "yes" : "no");
}

std::string beats(const Evaluation& e, const std::string& name, const std::vector<std::string>& others) {
  const double own = mean_of(e, index_of(e, name), measure_index("total_cost"));
  std::string lost;
  for (const std::string& o : others)
    if (mean_of(e, index_of(e, o), measure_index("total_cost")) <= own) lost += (lost.empty() ? "" : ", ") + o;
  return lost.empty() ? "yes" : "no (not below " + lost + ")";
}

// A table cell; "-0.0" (a tiny negative mean) is printed as 0.
std::string cell(const char* format, double x) {
  std::string s = fmt::format(fmt::runtime(format), x);
  if (s.front() == '-' && s.find_first_not_of("-0.") == std::string::npos) s.erase(0, 1);
  return s;
}

std::string scenario_markdown(const SumoEvaluation& se, const Evaluation& abstract, const std::string& figure) {
  const Evaluation& sumo = se.evaluation;
  std::string md = fmt::format(
      "\n### {}\n\nCalibrated free bus speeds: mean uncontrolled run time within {:.2f}% of the abstract corridor's (r_j + E[w_j]) on the worst segment, "
      "{:.2f}% over the loop. Each cell: abstract / SUMO, mean over {} seeds.\n\n| controller |",
      se.scenario, 100 * se.calibration_max_error, 100 * se.calibration_mean_error, sumo.seeds.size());
  for (const Column& c : kColumns) md += fmt::format(" {} |", c.heading);
  md += " cross-street delay (s/car) |\n|---|";
  for (size_t i = 0; i <= std::size(kColumns); ++i) md += "---:|";
  md += "\n";
  for (size_t k = 0; k < sumo.controllers.size(); ++k) {
    md += "| " + sumo.controllers[k] + " |";
    for (const Column& c : kColumns)
      md += " " + cell(c.format, mean_of(abstract, k, c.measure)) + " / " +
            cell(c.format, mean_of(sumo, k, c.measure)) + " |";
    md += fmt::format(" {:.2f} |\n", se.cross_street_delay[k]);
  }
  md += "\nBy total cost, abstract: " + ranking_text(abstract) + ".\n\nBy total cost, SUMO: " + ranking_text(sumo) +
        ".\n\n";
  md += "- " + standing(abstract, sumo, "mpc") + ".\n";
  md += "- `drl` (M5, trained in the abstract world) below `schedule` and `headway` in SUMO: " +
        beats(sumo, "drl", {"schedule", "headway"}) + " (abstract: " + beats(abstract, "drl", {"schedule", "headway"}) +
        ").\n";
  md += "- " + standing(abstract, sumo, "drl-robust") + ".\n";
  if (!figure.empty()) md += "\n![" + se.scenario + ", mpc, both worlds](" + figure + ")\n";
  return md;
}

}  // namespace

std::string reproduce_sumo(const ReproduceSumoOptions& o) {
  require_sumo();
  std::string md =
      "\n## Beyond the paper: the controllers in SUMO\n\n"
      "Every controller on the same seeds in the abstract corridor (model.md §2) and in SUMO (car following, fixed-time "
      "signals with cross traffic; docs/sumo.md), the demand draws in common. `drl` is this run's M5, trained in "
      "the abstract world; `drl-robust` is the shipped model. Files: `sumo/NAME/abstract/`, `sumo/NAME/sumo/` "
      "(each SUMO run under `runs/`).\n";
  for (const std::string& sc : o.scenarios) {
    Common c;
    c.scenario = sc;
    c.controller.add_model("drl=" + o.model.string());
    const Scenario scenario = load_scenario(c);
    const Schedule schedule(scenario);
    const fs::path dir = o.out / "sumo" / scenario.name;
    if (o.log)
      o.log(fmt::format("SUMO: {} controllers x {} seeds on {} in both worlds", validation_controllers().size(),
                        o.seeds.size(), scenario.name));
    // The abstract world, as `evaluate` does.
    const ControllerOptions options = controller_options(c);
    check_model_files(validation_controllers(), options);
    std::vector<NamedController> controllers;
    for (const std::string& n : validation_controllers()) controllers.push_back(make_controller(n, options));
    SimulationOptions base;
    base.downstream = c.downstream;
    const Evaluation abstract = evaluate(schedule, controllers, o.seeds, base, o.workers);
    write_file_atomic(dir / "abstract" / "evaluation.csv", evaluation_csv(abstract));
    write_file_atomic(dir / "abstract" / "evaluation_seeds.csv", evaluation_seeds_csv(abstract));
    write_file_atomic(dir / "abstract" / "evaluation.md", evaluation_markdown(abstract, scenario.name));
    // SUMO: one process per run.
    c.out = (dir / "sumo").string();
    const SumoEvaluation sumo = run_sumo_evaluation(c, validation_controllers(), o.seeds, o.workers, SumoFlags{});
    // mpc on the first seed in both worlds, side by side.
    std::string figure;
    const uint64_t seed = o.seeds.front();
    {
      const NamedController& mpc = controllers[index_of(abstract, "mpc")];
      auto ctl = mpc.make();
      const auto records = simulate(schedule, DisturbanceModel(schedule).sample(seed), *ctl, base);
      write_file_atomic(dir / "abstract" / fmt::format("visits-mpc-seed-{}.csv", seed), visits_csv(schedule, records));
    }
    if (!o.compare_script.empty()) {
      const std::string rel = "figures/sumo_" + scenario.name + "_mpc.png";
      fs::create_directories(o.out / "figures");
      const std::string cmd =
          shell_quote(o.python) + " " + shell_quote(o.compare_script.string()) + " " +
          shell_quote((dir / "abstract" / fmt::format("visits-mpc-seed-{}.csv", seed)).string()) + " " +
          shell_quote((dir / "sumo" / "runs" / "mpc" / fmt::format("seed-{}", seed) / "visits.csv").string()) + " " +
          shell_quote((o.out / rel).string()) + " --title " +
          shell_quote(fmt::format("{}, mpc, seed {}", scenario.name, seed)) + " > " +
          shell_quote((dir / "figure.log").string()) + " 2>&1";
      if (run_command(cmd) == 0) figure = rel;
      else if (o.log) o.log("SUMO: the time-space figure was not drawn; see " + (dir / "figure.log").string());
    }
    md += scenario_markdown(sumo, abstract, figure);
  }
  return md;
}

}  // namespace debunch::cli
