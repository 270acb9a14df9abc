// report.md of `reproduce` (SPEC 8): the setup, the paper's claims beside our measurements
// (one table per experiment), the measures of SPEC 7, the figures, and where we disagree.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "debunch/experiments.hpp"
#include "debunch/evaluation.hpp"
#include "debunch/scenario_io.hpp"
#include "experiments_internal.hpp"

namespace debunch::detail {

namespace {

struct MeasureLabel {
  const char* label;
  const char* unit;
};
// Labels and units of kMeasureNames, in its order.
const MeasureLabel kLabels[] = {
    {"peak schedule deviation (max abs e)", "s"},
    {"peak headway deviation (max abs d)", "s"},
    {"RMS schedule deviation", "s"},
    {"RMS headway deviation", "s"},
    {"headway coefficient of variation", "-"},
    {"excess wait time", "s"},
    {"bunching share (h < 0.25 H)", "share"},
    {"long-gap share (h > 2 H)", "share"},
    {"mean holding u_b", "s"},
    {"mean abs signal adjustment u_k", "s"},
    {"mean abs cruise adjustment u_c", "s"},
    {"mean reward per move", "-"},
    {"total cost (sum of c)", "-"},
    {"mean trip time (one loop)", "s"},
};

std::string esc(std::string s) {  // for Markdown table cells
  std::string out;
  for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

std::string seconds(double s) {
  if (s < 60) return fmt::format("{:.1f} s", s);
  return fmt::format("{:.1f} s ({}m{:02d}s)", s, static_cast<int>(s) / 60, static_cast<int>(s) % 60);
}

struct Row {
  Interval peak_e, peak_d, rms_e, rms_d;
  double rep_e = 0, rep_d = 0;
  int holding = 0;
  bool holds_median = false;
};

Row row_of(const ExperimentRun& run, size_t c) {
  Row r;
  r.peak_e = median_interval(run.column(c, 0));
  r.peak_d = median_interval(run.column(c, 1));
  r.rms_e = median_interval(run.column(c, 2));
  r.rms_d = median_interval(run.column(c, 3));
  const Measures& m = run.controllers[c].measures[run.representative];
  r.rep_e = m[0];
  r.rep_d = m[1];
  const Claim& claim = run.controllers[c].claim;
  if (!claim.text.empty()) {
    for (const Measures& x : run.controllers[c].measures) r.holding += claim.holds(x[0], x[1]);
    r.holds_median = claim.holds(r.peak_e.mean, r.peak_d.mean);
  }
  return r;
}

std::string verdict(const ExperimentRun& run, size_t c, const Row& r) {
  if (run.controllers[c].claim.text.empty()) return "-";
  return fmt::format("{} ({}/{} seeds)", r.holds_median ? "yes" : "**no**", r.holding, run.seeds.size());
}

std::string display_name(const std::string& c) {
  static const std::map<std::string, std::string> names = {
      {"none", "no control"},       {"schedule", "schedule-based holding"}, {"headway", "headway-based holding"},
      {"drl", "proposed (drl, M5)"}, {"holding-only", "holding only"},        {"cruise-only", "cruise only"},
      {"signal-only", "signal only"}};
  const auto it = names.find(c);
  return it == names.end() ? c : it->second;
}

// Why we measure something else than the paper, where we know. Keyed by experiment and
// controller; `fails_e` / `fails_d`: which peak misses the claim.
std::string why(const ExperimentRun& run, size_t c, bool fails_e, bool fails_d, bool quick) {
  const std::string& id = run.spec.id;
  const std::string& name = run.controllers[c].name;
  const bool learned = !run.controllers[c].model.empty();
  if (learned && quick) {
    return "this is a --quick run: the models were trained for a few dozen episodes only, so a learned "
           "controller is not expected to reach the paper's figures; run without --quick.";
  }
  if (id == "4.2" && name == "headway" && fails_e && !fails_d) {
    return "Daganzo's rule u_b = s_j + g (H - h) regulates headways, not the timetable. When the whole fleet "
           "runs late together, every h is close to H and every bus holds about the full slack s_j, so the "
           "mean delay of a move (about 5 s with SPEC 2.3's truncated normal) is never recovered and the "
           "schedule deviation drifts by roughly 5 s a visit (about 200 s over 40 visits), while the headway "
           "deviation stays small. The paper's figure 6 must come from a variant that also tracks the "
           "schedule (or from different delays); the paper does not say which.";
  }
  if (id == "4.2" && name == "none" && !fails_e && fails_d) {
    return "the headway deviation without control stays below the bound on this draw.";
  }
  if (name == "holding-only" || name == "schedule" || name == "headway") {
    if (id == "4.4") {
      return "under Table 4 the volume cost q_j (60-100) shifts the mean delay by kappa * rho_j (6-10 s a "
             "move, SPEC 2.3), more than the 10 s slack plus what a non-negative hold can absorb: holding "
             "can only wait, never catch up, so a late bus stays late.";
    }
  }
  if (learned && (id == "4.3" || id == "4.4")) {
    return "every model is trained on beijing-line-16-train (volume cost 1; SPEC 4), and the policy's state "
           "[e, d-tilde, D] does not contain the volume cost. Under Tables 3 and 4 the delays are larger "
           "(mean shifted by kappa * rho_j) and the cruise range shrinks (c_save * (1 - rho_j)); the policy "
           "was never trained on that. The squashing u = lo + (hi - lo)(tanh(x) + 1) / 2 also moves the "
           "action with the range: the same policy output means a slower cruise when c_save shrinks. The "
           "paper does not say whether it retrained for Tables 3 and 4.";
  }
  if (learned) {
    return "the learned controller does not reach the paper's bound on our simulator; the trainer's preset "
           "and its 2000 episodes are the first suspects (see the reward curves of Fig. 3).";
  }
  return "we have no explanation beyond the modelling decisions of SPEC 2 (the paper does not give the mean "
         "delay, the cruise bounds or the terminal rule).";
}

}  // namespace

const std::vector<FigureSpec>& figure_specs() {
  static const std::vector<FigureSpec> specs = {
      {"fig03_rewards", "k",
       "Fig. 3. Mean reward per move, per training episode of M1 ... M5 on beijing-line-16-train (thin: "
       "each episode; thick: moving average over 50 episodes)."},
      {"fig04_none", "4.2",
       "Fig. 4. No control, beijing-line-16, seed {seed}: (a) trajectories (scheduled dashed, actual solid; "
       "red circles: headway below 0.25 H; red crosses: trajectories cross), (b) schedule deviation and "
       "(c) headway deviation by visit (thin lines: the 19 buses on seed {seed}; black line and band: "
       "median and 5-95% over all buses and {seeds} seeds)."},
      {"fig05_schedule", "4.2", "Fig. 5. Schedule-based holding, as Fig. 4."},
      {"fig06_headway", "4.2", "Fig. 6. Headway-based holding, as Fig. 4."},
      {"fig07_drl", "4.2", "Fig. 7. The proposed controller (drl, M5), as Fig. 4."},
      {"fig08_volume_cost", "4.3",
       "Fig. 8. Volume cost per station: Table 3 (Section 4.3) and, for comparison, Table 4 (Section 4.4)."},
      {"fig09_forces_bus9", "4.3",
       "Fig. 9. The three control forces of bus 9 by visit, proposed controller under Table 3, seed {seed} "
       "(line), with the 5-95% band over {seeds} seeds, the feasible range (dotted) and the volume cost "
       "(grey bars, right axis)."},
      {"fig10_deviations_table3", "4.3",
       "Fig. 10. Schedule (a) and headway (b) deviation by visit under Table 3, proposed controller (seed "
       "{seed} and the spread over {seeds} seeds)."},
      {"fig11_holding_only", "4.4",
       "Fig. 11. Holding only under Table 4: schedule (a) and headway (b) deviation by visit, and (c) bus 9's "
       "holding by visit (seed {seed}; band: 5-95% over {seeds} seeds)."},
      {"fig12_cruise_only", "4.4", "Fig. 12. Cruise speed only under Table 4, as Fig. 11."},
      {"fig13_signal_only", "4.4", "Fig. 13. Signal priority only under Table 4, as Fig. 11."},
      {"fig14_proposed_table4", "4.4",
       "Fig. 14. The proposed controller under Table 4, as Fig. 11, with bus 9's three forces."},
      {"summary_peaks", "summary",
       "Peak deviations over all seeds, per experiment and controller (boxes: quartiles; whiskers: 2.5-97.5%; "
       "red bars: the paper's claimed bound)."},
  };
  return specs;
}

std::string headline_table(const std::vector<ExperimentRun>& runs) {
  std::string out =
      "| experiment | controller | paper's peak deviation | peak \\|e\\| (s) | peak \\|d\\| (s) | RMS e (s) | "
      "RMS d (s) | claim holds (median; seeds) |\n|---|---|---|---|---|---|---|---|\n";
  for (const auto& run : runs) {
    for (size_t c = 0; c < run.controllers.size(); ++c) {
      if (run.controllers[c].claim.text.empty()) continue;
      const Row r = row_of(run, c);
      out += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} |\n", run.spec.id, run.controllers[c].name,
                         esc(run.controllers[c].claim.text), format_median_interval(r.peak_e),
                         format_median_interval(r.peak_d), format_median_interval(r.rms_e),
                         format_median_interval(r.rms_d), verdict(run, c, r));
    }
  }
  return out;
}

std::vector<std::string> disagreements(const std::vector<ExperimentRun>& runs, bool quick) {
  std::vector<std::string> out;
  for (const auto& run : runs) {
    for (size_t c = 0; c < run.controllers.size(); ++c) {
      const Claim& claim = run.controllers[c].claim;
      if (claim.text.empty()) continue;
      const Row r = row_of(run, c);
      if (r.holds_median) continue;
      const bool fails_e = !claim.holds_one(r.peak_e.mean, claim.schedule);
      const bool fails_d = !claim.holds_one(r.peak_d.mean, claim.headway);
      out.push_back(fmt::format(
          "**{} {}** (paper: {}): our median peak |e| is {:.1f} s and peak |d| {:.1f} s over {} seeds (the "
          "claim holds on {} of them){}. Why: {}",
          run.spec.id, display_name(run.controllers[c].name), claim.text, r.peak_e.mean, r.peak_d.mean,
          run.seeds.size(), r.holding,
          fails_e && !fails_d ? "; only the schedule deviation misses it"
                              : (!fails_e && fails_d ? "; only the headway deviation misses it" : ""),
          why(run, c, fails_e, fails_d, quick)));
    }
  }
  return out;
}

namespace {

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) s.replace(at, from.size(), to);
  return s;
}

const ExperimentRun* find_run(const std::vector<ExperimentRun>& runs, const std::string& id) {
  for (const auto& r : runs)
    if (r.spec.id == id) return &r;
  return nullptr;
}

std::string claims_table(const ExperimentRun& run) {
  const uint64_t seed = run.seeds[run.representative];
  std::string out = fmt::format(
      "| controller | model | paper's peak deviation | seed {}: peak \\|e\\| / \\|d\\| (s) | peak \\|e\\| (s) | "
      "peak \\|d\\| (s) | RMS e (s) | RMS d (s) | claim holds (median; seeds) |\n"
      "|---|---|---|---|---|---|---|---|---|\n",
      seed);
  for (size_t c = 0; c < run.controllers.size(); ++c) {
    const auto& cr = run.controllers[c];
    const Row r = row_of(run, c);
    out += fmt::format("| {} | {} | {} | {:.1f} / {:.1f} | {} | {} | {} | {} | {} |\n", cr.name,
                       cr.model.empty() ? "-" : cr.model, cr.claim.text.empty() ? "-" : esc(cr.claim.text), r.rep_e,
                       r.rep_d, format_median_interval(r.peak_e), format_median_interval(r.peak_d),
                       format_median_interval(r.rms_e), format_median_interval(r.rms_d), verdict(run, c, r));
  }
  out += "\nPeaks and RMS: median [2.5%, 97.5%] over the seeds; a peak is the largest |e| or |d| over every "
         "bus and visit p >= 1 of a run.\n";
  return out;
}

std::string measures_table(const ExperimentRun& run) {
  std::string out = "| measure | name | unit |";
  for (const auto& c : run.controllers) out += fmt::format(" {} |", c.name);
  out += "\n|---|---|---|";
  for (size_t c = 0; c < run.controllers.size(); ++c) out += "---|";
  out += "\n";
  for (size_t m = 0; m < kMeasureNames.size(); ++m) {
    out += fmt::format("| {} | `{}` | {} |", esc(kLabels[m].label), kMeasureNames[m], kLabels[m].unit);
    for (size_t c = 0; c < run.controllers.size(); ++c) out += fmt::format(" {} |", format_mean_ci(mean_interval(run.column(c, m))));
    out += "\n";
  }
  out += fmt::format(
      "\nMean [95% confidence interval of the mean] over {} seeds (SPEC 7). Noise floor of the RMS schedule "
      "deviation (RMS std of a move's delay): {:.2f} s.\n",
      run.seeds.size(), run.noise_floor);
  return out;
}

std::string figures_of(const ReportInput& in, const std::string& section, const ExperimentRun* run) {
  std::string out;
  for (const auto& f : figure_specs()) {
    if (f.section != section) continue;
    const std::string file = "figures/" + f.stem + ".png";
    std::string caption = f.caption;
    if (run) {
      caption = replace_all(caption, "{seed}", std::to_string(run->seeds[run->representative]));
      caption = replace_all(caption, "{seeds}", std::to_string(run->seeds.size()));
    }
    const bool present = std::find(in.figure_files.begin(), in.figure_files.end(), file) != in.figure_files.end();
    if (present) {
      out += fmt::format("![{}]({})\n\n*{}* ([SVG](figures/{}.svg))\n\n", f.stem, file, caption, f.stem);
    } else {
      out += fmt::format("*{}* — figure not drawn ({}).\n\n", caption,
                         in.figures_message.empty() ? "see the log" : in.figures_message);
    }
  }
  return out;
}

std::string strategies_text(const StrategyMask& m) { return format_strategies(m); }

}  // namespace

std::string report_markdown(const ReportInput& in) {
  const ReproduceOptions& o = *in.options;
  const auto& runs = *in.experiments;
  std::string out;
  out += "# Reproducing Nie et al., Section 4: the paper's claims beside our measurements\n\n";
  if (!o.command_line.empty()) out += fmt::format("Generated by `{}`.\n\n", o.command_line);
  if (o.quick) {
    out += "> **Quick run** (`--quick`): few training episodes and few seeds. It checks that the pipeline "
           "works; the learned controllers are barely trained and the intervals are wide. Run without "
           "`--quick` for the numbers to compare with the paper.\n\n";
  }
  if (!in.figures_drawn) {
    out += fmt::format("> **Figures not drawn**: {}. Every CSV file was written.\n\n", in.figures_message);
  }

  // ---- Setup
  out += "## Setup\n\n";
  out += fmt::format(
      "- **Simulator**: the corridor of SPEC 2 (looped, signalized; truncated-normal delays on [-5, 30] s "
      "with mean shifted by the volume cost, uniform demand noise on [-0.02, 0.02]).\n"
      "- **Seeds**: {} seeds, {} ... {}. Every controller of an experiment runs on the same draws for a seed "
      "(common random numbers), so differences between controllers are not noise in the draws.\n",
      in.seeds, o.first_seed, o.first_seed + static_cast<uint64_t>(in.seeds) - 1);
  out += "- **Scenarios**:\n\n| scenario | used in | buses | loops | H (s) | volume cost | hash |\n|---|---|---|---|---|---|---|\n";
  {
    std::vector<std::pair<std::string, std::string>> used = {{kTrainingScenario, "training"}};
    for (const auto& r : runs) {
      auto it = std::find_if(used.begin(), used.end(), [&](const auto& u) { return u.first == r.spec.scenario; });
      const std::string label = r.spec.id == "k" ? "k" : r.spec.id;
      if (it == used.end()) used.push_back({r.spec.scenario, label});
      else it->second += ", " + label;
    }
    for (const auto& [name, where] : used) {
      const Scenario s = load_scenario(name);
      double lo = 1e300, hi = -1e300;
      for (const auto& st : s.stations) {
        lo = std::min(lo, st.volume_cost);
        hi = std::max(hi, st.volume_cost);
      }
      out += fmt::format("| `{}` | {} | {} | {} | {:g} | {} | `{}` |\n", name, where, s.buses, s.loops, s.headway,
                         lo == hi ? fmt::format("{:g}", lo) : fmt::format("{:g} ... {:g}", lo, hi),
                         scenario_hash(s));
    }
  }
  out += "\n- **Models** (DPPO, the trainer's `default` preset, 2 x 64 tanh networks, trained on `";
  out += kTrainingScenario;
  out += "`; the experiments use M5 and the three single-strategy models):\n\n"
         "| model | k | strategies | episodes | source | training time | mean reward, last 100 episodes |\n"
         "|---|---|---|---|---|---|---|\n";
  for (const auto& m : *in.models) {
    double last = std::nan("");
    if (!m.rewards.empty()) {
      const size_t n = std::min<size_t>(100, m.rewards.size());
      double sum = 0;
      for (size_t i = m.rewards.size() - n; i < m.rewards.size(); ++i) sum += m.rewards[i].mean_reward;
      last = sum / static_cast<double>(n);
    }
    out += fmt::format("| {} | {} | {} | {} | {} | {} | {} |\n", m.spec.name, m.model.downstream,
                       strategies_text(m.model.policy.strategies()), m.model.episodes,
                       m.trained ? std::string("trained now") : fmt::format("`{}`", m.source.string()),
                       m.trained ? seconds(m.seconds) : std::string("-"),
                       std::isnan(last) ? std::string("- (no rewards.csv)") : fmt::format("{:.4f}", last));
  }
  if (!o.models.empty()) {
    out += "\n(Reused with --models: the episodes are those recorded in each model file; --episodes has no "
           "effect.)\n";
  }
  out += "\n- **Representative seed**: the paper shows single runs. For the trajectory and force figures we "
         "show, in every experiment, the seed whose peak deviation max(max |e|, max |d|) under the proposed "
         "controller (drl, M5) is the median over the seeds (the lower median for an even count; ties: the "
         "smaller seed), and every controller of the experiment on that same seed.\n"
         "- **Reading the claims**: a peak is the largest |e| (schedule deviation) or |d| (headway deviation) "
         "over the 19 buses and visits 1 ... 40 of a run. A claim holds when both peaks satisfy it (\"about "
         "50 s\": within 30%). We test it on the median over the seeds and count the seeds on which it "
         "holds.\n"
         "- **Bus 9** is the paper's numbering from 1: bus index 8 in `visits.csv`.\n\n";

  // ---- Headline
  out += fmt::format("## Headline\n\n{}", headline_table(runs)) +
         "\nMedian [2.5%, 97.5%] over the seeds. Per experiment below: the representative seed, the context "
         "controllers, and every measure of SPEC 7.\n\n";
  out += figures_of(in, "summary", nullptr);

  // ---- Experiments
  struct Section {
    const char* id;
    const char* heading;
    const char* text;
  };
  const Section sections[] = {
      {"4.2", "## 4.2 General performance comparison (`beijing-line-16`, Table 2)",
       "No control, schedule-based holding, headway-based holding (Daganzo 2009, g = 0.5) and the proposed "
       "multi-strategy controller (M5)."},
      {"4.3", "## 4.3 Different traffic volumes (`beijing-line-16-volume`, Table 3)",
       "The proposed controller under the volume costs of Table 3; the classic controllers are shown for "
       "context (the paper makes no claim for them here)."},
      {"4.4", "## 4.4 Single control forces under high volumes (`beijing-line-16-high-volume`, Table 4)",
       "Each single-strategy model (k = 5, one force switched on), and the proposed controller; the classic "
       "controllers for context."},
  };
  for (const Section& sec : sections) {
    const ExperimentRun* run = find_run(runs, sec.id);
    if (!run) continue;
    out += fmt::format("{}\n\n{}\n\n", sec.heading, sec.text);
    out += fmt::format("Representative seed: **{}** (peak deviation of drl: {:.1f} s).\n\n",
                       run->seeds[run->representative], run->peak(run->proposed, run->representative));
    out += fmt::format("### Claims and measurements\n\n{}\n", claims_table(*run));
    out += fmt::format("### Measures (SPEC 7)\n\n{}\n", measures_table(*run));
    out += fmt::format("### Figures\n\n{}", figures_of(in, sec.id, run));
  }
  if (const ExperimentRun* run = find_run(runs, "k")) {
    out += "## Training and the number of downstream buses k (M1 ... M5 on `beijing-line-16`)\n\n"
           "The paper trains M1 ... M5 and uses M5 (k = 5) everywhere; here each model drives the Table 2 "
           "line, to show what k changes.\n\n";
    out += fmt::format("{}\n{}", claims_table(*run), figures_of(in, "k", run));
  }

  // ---- Disagreements
  out += "## Where we disagree with the paper, and why\n\n";
  const auto dis = disagreements(runs, o.quick);
  if (dis.empty()) out += "Every claim of SPEC 8 holds on the median over the seeds.\n\n";
  for (const auto& d : dis) out += fmt::format("- {}\n", d);
  out += "\nAlso note: the paper reports single runs; a bound that holds on one draw can fail on others. The "
         "\"seeds\" count in the tables says how often each claim holds on our draws.\n\n";

  // ---- Time
  out += "## Time\n\n| phase | seconds |\n|---|---|\n";
  for (const auto& p : *in.timings) {
    const bool sub = !p.phase.empty() && p.phase[0] == ' ';
    std::string name = p.phase;
    name.erase(0, name.find_first_not_of(' '));
    out += fmt::format("| {}{} | {:.1f} |\n", sub ? "&nbsp;&nbsp;" : "", name, p.seconds);
  }
  out += fmt::format("\nWith {} worker threads; `total` is the time until this report was written (timing.csv "
                     "has the final figures).\n\n",
                     in.workers);

  out += "## Files\n\n"
         "- `exp-<id>/evaluation.csv`, `evaluation_seeds.csv`, `evaluation.md`: the measures of SPEC 7 per "
         "controller (mean, 95% CI) and per seed.\n"
         "- `exp-<id>/visits_<controller>.csv`: the representative seed's run (visits.csv format, SPEC 6).\n"
         "- `exp-<id>/deviation_by_visit.csv`: per visit, quantiles over all buses and seeds of e and d, and of "
         "the per-seed peak over buses.\n"
         "- `exp-4.3/forces_bus9.csv`, `exp-4.4/forces_bus9.csv`: bus 9's forces by visit (representative seed "
         "and quantiles over seeds, with the feasible range).\n"
         "- `rewards_<model>.csv`, `models/<model>/`: the reward logs and model files; `volume_cost.csv`, "
         "`experiments.csv`, `claims.csv`, `timing.csv`.\n";
  return out;
}

}  // namespace debunch::detail
