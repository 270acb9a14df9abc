// The paper's sensitivity analyses (abstract: "traffic volume, desired speed, and traffic
// signal conditions"), which its Section 4 shows only as single runs: one sweep per factor
// on the Table 2 scenario, every controller on the same seeds (sweep.hpp), their CSV
// files, figures and report section.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>

#include "debunch/control/controllers.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "experiments/experiments_internal.hpp"

namespace debunch::detail {

namespace fs = std::filesystem;

namespace {

constexpr const char* kSensitivityScenario = "beijing-line-16";

struct Factor {
  const char* id;
  const char* title;
  const char* set;        // --set of the full run
  const char* set_quick;  // --set of --quick
  const char* claim;
};

const std::vector<Factor>& factors() {
  static const std::vector<Factor> f = {
      {"volume_cost", "Volume cost at every station", "stations.volume_cost=1,10:100:10",
       "stations.volume_cost=1,50,100",
       "Section 4.3: under varying volume costs (Table 3) the deviations stay \"maintainable within 35s\"; "
       "abstract: superior performance under traffic volume"},
      {"speed_max", "Desired (fastest cruise) speed", "stations.speed_max=4,4.14,4.25:6:0.25",
       "stations.speed_max=4,4.14,5",
       "abstract: superior performance under desired speed (no experiment in Section 4 varies it)"},
      {"signals", "Signalized intersections per segment", "stations.signals=0:3:1", "stations.signals=0,3",
       "abstract: superior performance under traffic signal conditions (Section 4 uses one signal per "
       "segment)"},
  };
  return f;
}

// Every controller of model.md §3; the learned ones use reproduce's models (drl: M5).
std::vector<NamedController> all_controllers(const std::vector<ModelRun>& models) {
  std::vector<NamedController> out;
  for (const std::string& name : controller_names()) {
    if (!is_learned(name)) {
      out.push_back(make_controller(name, {}));
      continue;
    }
    const std::string model = name == "drl" ? "M5" : name;
    const auto it = std::find_if(models.begin(), models.end(), [&](const ModelRun& m) { return m.spec.name == model; });
    if (it == models.end()) throw std::logic_error("reproduce: no model " + model);
    const auto loaded = std::make_shared<const PolicyController>(it->model, name);
    out.push_back({name, [loaded] { return std::make_unique<PolicyController>(*loaded); }});
  }
  return out;
}

// Mean over seeds of a measure of one controller at one point.
double mean_of(const Evaluation& e, size_t c, const std::function<double(const Measures&)>& f) {
  double sum = 0.0;
  for (const Measures& m : e.measures[c]) sum += f(m);
  return e.measures[c].empty() ? 0.0 : sum / static_cast<double>(e.measures[c].size());
}

}  // namespace

std::vector<SensitivityRun> run_sensitivity(const std::vector<ModelRun>& models, const std::vector<uint64_t>& seeds,
                                            bool quick, int threads,
                                            const std::function<void(const std::string&, double)>& tick) {
  const std::vector<NamedController> controllers = all_controllers(models);
  std::vector<SensitivityRun> runs;
  for (const Factor& f : factors()) {
    const auto t0 = std::chrono::steady_clock::now();
    const SweepPlan plan = plan_sweep(kSensitivityScenario, {parse_sweep_axis(quick ? f.set_quick : f.set)});
    SweepOptions o;
    o.seeds = seeds;
    o.threads = threads;  // no point files: reproduce is rerun whole
    SensitivityRun run{f.id, f.title, f.claim, run_sweep(plan, controllers, o), 0.0};
    run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    runs.push_back(std::move(run));
    if (tick) tick(f.title, static_cast<double>(runs.size()) / static_cast<double>(factors().size()));
  }
  return runs;
}

void write_sensitivity_files(const std::vector<SensitivityRun>& runs, const fs::path& out) {
  for (const auto& r : runs) {
    write_file_atomic(out / "sensitivity" / r.id / "sweep.csv", sweep_csv(r.result));
    write_file_atomic(out / "sensitivity" / r.id / "sweep_seeds.csv", sweep_seeds_csv(r.result));
  }
}

std::string draw_sensitivity_figures(const std::vector<SensitivityRun>& runs, const std::string& python,
                                     const fs::path& sweep_script, const fs::path& out) {
  if (sweep_script.empty() || !fs::exists(sweep_script)) return "figures/sweep.py was not found";
  for (const auto& r : runs) {
    const fs::path dir = out / "sensitivity" / r.id;
    const std::string title = fmt::format("{} on {}: mean and 95% band over {} seeds", r.title, kSensitivityScenario,
                                          r.result.evaluations.empty() ? 0 : r.result.evaluations[0].seeds.size());
    const int status = run_command(shell_quote(python) + " " + shell_quote(sweep_script.string()) +
                                   " --measure max_abs_headway_deviation --title " + shell_quote(title) + " " +
                                   shell_quote(dir.string()) + " >" + shell_quote((dir / "sweep.log").string()) +
                                   " 2>&1");
    if (status != 0) return fmt::format("{} failed for {} (see {})", sweep_script.string(), r.id, (dir / "sweep.log").string());
  }
  return "";
}

std::string sensitivity_markdown(const std::vector<SensitivityRun>& runs, bool figures) {
  if (runs.empty()) return "";
  const size_t seeds = runs[0].result.evaluations.empty() ? 0 : runs[0].result.evaluations[0].seeds.size();
  std::string md = fmt::format(
      "\n## Beyond the paper: sensitivity analyses\n\n"
      "The abstract promises \"superior performance when subjected to sensitivity analysis, specifically "
      "considering factors such as traffic volume, desired speed, and traffic signal conditions\"; Section 4 "
      "shows single runs at fixed settings. Here each factor is swept on `{}` (Table 2), one factor at a time "
      "and the same value at every station, with every controller (`drl` is M5; the single-strategy ones are "
      "the Section 4.4 models) on the same {} seeds. The models were trained with one signal per segment, "
      "volume cost 1 and the default speeds, so the sweeps also test how they carry over. The same sweep by "
      "hand, for instance: `debunch sweep --scenario {} --set stations.signals=0:3:1 --controllers "
      "none,schedule,headway` (learned controllers with `--model`). Files: "
      "`sensitivity/<factor>/sweep.csv` (mean and 95% CI per value, controller and model.md §7 measure) and "
      "`sweep_seeds.csv`.\n\n"
      "Cells: mean over seeds of the peak headway deviation max |d| (s); the lowest in each row in bold. "
      "\"drl best\" counts the values at which `drl` has the lowest mean RMS headway deviation.\n",
      kSensitivityScenario, seeds, kSensitivityScenario);
  for (const auto& r : runs) {
    const SweepResult& s = r.result;
    const auto& names = s.evaluations[0].controllers;
    const size_t drl = static_cast<size_t>(std::find(names.begin(), names.end(), "drl") - names.begin());
    md += fmt::format("\n### {} (`{}`)\n\nThe paper: {}.\n\n| {} |", r.title, s.keys[0], r.claim, s.keys[0]);
    for (const auto& n : names) md += fmt::format(" {} |", n);
    md += "\n|---|";
    for (size_t c = 0; c < names.size(); ++c) md += "---|";
    md += "\n";
    size_t drl_best = 0, drl_below_35 = 0;
    for (size_t p = 0; p < s.points.size(); ++p) {
      const Evaluation& e = s.evaluations[p];
      std::vector<double> peak, rms;
      for (size_t c = 0; c < names.size(); ++c) {
        peak.push_back(mean_of(e, c, [](const Measures& m) { return m[1]; }));
        rms.push_back(mean_of(e, c, [](const Measures& m) { return m[3]; }));
      }
      const size_t best = static_cast<size_t>(std::min_element(peak.begin(), peak.end()) - peak.begin());
      if (drl < names.size()) {
        drl_best += static_cast<size_t>(std::min_element(rms.begin(), rms.end()) - rms.begin()) == drl;
        drl_below_35 += mean_of(e, drl, [](const Measures& m) { return std::max(m[0], m[1]); }) < 35.0;
      }
      md += fmt::format("| {} |", s.points[p][0]);
      for (size_t c = 0; c < names.size(); ++c)
        md += c == best ? fmt::format(" **{:.1f}** |", peak[c]) : fmt::format(" {:.1f} |", peak[c]);
      md += "\n";
    }
    md += fmt::format(
        "\nOurs: `drl` best (lowest mean RMS headway deviation) at {} of {} values; its mean peak deviation "
        "max(|e|, |d|) is below 35 s at {} of {} values. ({:.1f} s.)\n",
        drl_best, s.points.size(), drl_below_35, s.points.size(), r.seconds);
    if (figures) md += fmt::format("\n![{}](sensitivity/{}/sweep.png)\n", r.title, r.id);
  }
  return md;
}

}  // namespace debunch::detail
