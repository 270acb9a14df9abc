// report.md of `reproduce` (model.md §8): the setup, the paper's claims beside our measurements
// (one table per experiment), the measures of model.md §7, the figures, and where we disagree.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <thread>

#include "debunch/experiments/experiments.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "experiments/experiments_internal.hpp"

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

std::string esc(const std::string& s) {  // for Markdown table cells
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

// Facts about a corridor that the explanations quote.
struct Corridor {
  double mean_delay = 0.0;        // mean over segments of E[w_j], s
  double mean_cruise_save = 0.0;  // mean over segments of c_save,j, s
  double unavoidable = 0.0;       // max over segments of w_max - E[w_j] (bounded delays), s
  double slack = 0.0;             // mean s_j
};

Corridor corridor(const Schedule& s) {
  Corridor c;
  const DisturbanceModel m(s);
  const int n = s.stations();
  for (int j = 0; j < n; ++j) {
    c.mean_delay += m.delay_mean(j) / n;
    c.mean_cruise_save += -s.ranges(j).cruise.lo / n;
    c.slack += s.scenario().stations[static_cast<size_t>(j)].slack / n;
    c.unavoidable = std::max(c.unavoidable, s.scenario().delay.max - m.delay_mean(j));
  }
  const auto d = s.scenario().delay.distribution;
  if (d != DelayDistribution::TruncatedNormal && d != DelayDistribution::Uniform) c.unavoidable = std::nan("");
  return c;
}

const Corridor& training_corridor() {
  static const Corridor c = corridor(Schedule(load_scenario(kTrainingScenario)));
  return c;
}

// Why we measure something else than the paper, where we know. `fails_e` / `fails_d`:
// which median peak misses the claim.
std::string why(const std::vector<ExperimentRun>& runs, const ExperimentRun& run, size_t c, bool fails_e,
                bool fails_d, bool quick) {
  const std::string& id = run.spec.id;
  const ControllerRun& cr = run.controllers[c];
  const std::string& name = cr.name;
  const bool learned = !cr.model.empty();
  const Corridor here = corridor(*run.schedule);
  const Corridor& train = training_corridor();
  if (learned && quick) {
    return "this is a --quick run: the models were trained for a few dozen episodes only, so a learned "
           "controller is not expected to reach the paper's figures; run without --quick.";
  }
  const Row r = row_of(run, c);
  std::string out;
  // A narrow miss of an upper bound: how often a single run (the paper's) would meet it.
  const Claim& claim = cr.claim;
  const bool upper = claim.kind == Claim::Kind::Below || claim.kind == Claim::Kind::UpTo;
  const bool narrow = upper && (!fails_e || r.peak_e.mean <= 1.1 * claim.schedule) &&
                      (!fails_d || r.peak_d.mean <= 1.1 * claim.headway);
  if (narrow) {
    out += fmt::format(
        "The miss is narrow: the median is within 10% of the bound and the claim holds on {} of {} seeds, so a "
        "single run like the paper's meets it {} of the time. ",
        r.holding, run.seeds.size(), r.holding * 3 >= static_cast<int>(run.seeds.size()) * 2 ? "most" : (r.holding * 3 >= static_cast<int>(run.seeds.size()) ? "a good part" : "a small part"));
  }
  if (learned && narrow && !std::isnan(here.unavoidable) &&
      std::min(claim.schedule, claim.headway) - here.unavoidable <= 15.0) {
    out += fmt::format(
        "The bound is close to what any causal controller can do: a decision cannot cancel the delay of "
        "the move after it, and over 19 x 40 arrivals the largest such delay alone lies up to w_max - E[w] = "
        "{:.1f} s above its mean, which leaves about {:.0f} s for everything else. ",
        here.unavoidable, std::min(claim.schedule, claim.headway) - here.unavoidable);
  }
  if (id == "4.2" && name == "headway" && fails_e && !fails_d) {
    return out + fmt::format(
        "Daganzo's rule u_b = s_j + g (H - h) regulates headways, not the timetable: with regular headways "
        "every bus holds about the full slack s_j = {:.0f} s, so the mean delay of a move ({:.1f} s, model.md §2.3) "
        "is never recovered and the whole fleet drifts late by about {:.0f} s a loop (less the {:.0f} s "
        "layover recovered at the terminal), while the headway deviation stays small. The paper's Fig. 6 "
        "shows both deviations below 120 s, so its headway rule or its delays differ; the paper does not "
        "give either.",
        here.slack, here.mean_delay, 20 * here.mean_delay, run.schedule->recovery());
  }
  if (id == "4.4" && (name == "holding-only" || name == "schedule" || name == "headway")) {
    double schedule_peak = std::nan("");
    for (size_t k = 0; k < run.controllers.size(); ++k)
      if (run.controllers[k].name == "schedule") schedule_peak = std::max(median_interval(run.column(k, 0)).mean, median_interval(run.column(k, 1)).mean);
    return out + fmt::format(
        "Under Table 4 the volume cost (30-100) shifts the mean delay of a move to {:.1f} s (model.md §2.3, "
        "kappa * rho_j; {:.1f} s on the Table 2 line), about the {:.0f} s slack, so nothing is left over "
        "for recovery. Holding can only add time: it keeps early buses back but cannot bring a late one "
        "forward, and a late bus gets later (longer headway, more boarding, longer dwell). Schedule-based "
        "holding does no better here (median peak {:.1f} s), so the gap to the paper is a property of "
        "holding on our Table 4 corridor rather than of the learned policy. The paper gives only the delay "
        "bounds; we suspect its delays do not grow with the volume as model.md §2.3 decides.",
        here.mean_delay, train.mean_delay, here.slack, schedule_peak);
  }
  if (id == "4.4" && name == "cruise-only") {
    return out + fmt::format(
        "The room to speed up, c_save,j = (r_j - l_j / v_max)(1 - rho_j) (model.md §2.5), averages {:.1f} s a "
        "move under Table 4 against {:.1f} s on the training line, so cruise control can hardly bring a "
        "late bus back against a mean delay of {:.1f} s a move; the single-strategy model was trained "
        "where it had the full range and does not see q_j. The paper reports bus 9's cruise force in "
        "-3.4 ... 1.0 s, a similar range, but smaller deviations: again its delays under Table 4 are "
        "probably smaller than ours.",
        here.mean_cruise_save, train.mean_cruise_save, here.mean_delay);
  }
  if (learned && (id == "4.3" || id == "4.4")) {
    return out + fmt::format(
        "Every model is trained on {} (volume cost 1, model.md §4) and its state [e, d-tilde, D] does not "
        "contain the volume cost, so it cannot adapt its forces to q_j. Here the mean delay of a move is "
        "{:.1f} s (training: {:.1f} s) and the room to speed up by cruising {:.1f} s (training: {:.1f} s), "
        "conditions it never saw; and since u = lo + (hi - lo)(tanh(x) + 1) / 2 maps the same policy "
        "output into the narrower range, a shrinking c_save also shifts the cruise action toward slowing "
        "down. The paper does not say whether it retrained for Tables 3 and 4.",
        kTrainingScenario, here.mean_delay, train.mean_delay, here.mean_cruise_save, train.mean_cruise_save);
  }
  if (learned) {
    return out.empty() ? std::string("the learned controller does not reach the paper's bound on our "
                                     "simulator; see the reward curves of Fig. 3 for how far training got.")
                       : out;
  }
  (void)runs;
  (void)fails_d;
  return out + "we have no explanation beyond the modelling decisions of model.md §2 (the paper does not give the "
               "mean delay, the cruise bounds or the terminal rule).";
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
          why(runs, run, c, fails_e, fails_d, quick)));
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
      "\nMean [95% confidence interval of the mean] over {} seeds (model.md §7). Noise floor of the RMS schedule "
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
      out += fmt::format("*{}* (Not drawn: see the note at the top.)\n\n", caption);
    }
  }
  return out;
}

std::string strategies_text(const StrategyMask& m) { return format_strategies(m); }

double pick(const Forces& u, int which) { return which == 0 ? u.hold : (which == 1 ? u.signal : u.cruise); }
const char* force_name(int which) { return which == 0 ? "holding u_b" : (which == 1 ? "signal u_k" : "cruise u_c"); }

size_t controller_index(const ExperimentRun& run, const std::string& name) {
  for (size_t c = 0; c < run.controllers.size(); ++c)
    if (run.controllers[c].name == name) return c;
  return run.controllers.size();
}

// Median over seeds of bus 9's force at each move.
std::vector<double> median_force(const ControllerRun& cr, int which) {
  std::vector<double> out;
  if (cr.bus_forces.empty() || cr.bus_forces[0].empty()) return out;
  for (size_t p = 0; p < cr.bus_forces[0].size(); ++p) {
    std::vector<double> v;
    for (const auto& seed : cr.bus_forces) v.push_back(pick(seed[p], which));
    out.push_back(quantile(v, 0.5));
  }
  return out;
}

double correlation(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = std::min(x.size(), y.size());
  if (n < 2) return std::nan("");
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) mx += x[i] / n, my += y[i] / n;
  double sxy = 0, sxx = 0, syy = 0;
  for (size_t i = 0; i < n; ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : std::nan("");
}

// Section 4.3's description of Fig. 9 against bus 9's forces (median over seeds).
std::string table3_force_patterns(const ExperimentRun& run) {
  const size_t c = controller_index(run, "drl");
  if (c == run.controllers.size() || run.controllers[c].bus_forces.empty()) return "";
  const Schedule& s = *run.schedule;
  const int n = s.stations();
  struct Pattern {
    int which;
    const char* paper;
    int sign;  // expected sign of the correlation with q_j
  };
  const Pattern patterns[] = {
      {0, "larger where the volume cost is low, 0 where it is high", -1},
      {1, "opposite to the volume cost: above 5 s where it is low, about 0 (min -2 s) at its peak", -1},
      {2, "mostly negative (speed up, down to -8 s) where the cost is low, slowing down where it is high", +1},
  };
  std::string out =
      "| force | paper (Section 4.3, bus 9) | our median over seeds: min ... max (s) | correlation with q_j | "
      "agrees |\n|---|---|---|---|---|\n";
  for (const Pattern& pt : patterns) {
    const std::vector<double> f = median_force(run.controllers[c], pt.which);
    std::vector<double> q;
    for (size_t p = 0; p < f.size(); ++p) q.push_back(s.scenario().stations[p % static_cast<size_t>(n)].volume_cost);
    const double r = correlation(f, q);
    const auto [lo, hi] = std::minmax_element(f.begin(), f.end());
    out += fmt::format("| {} | {} | {:.1f} ... {:.1f} | {} | {} |\n", force_name(pt.which), pt.paper, *lo, *hi,
                       std::isnan(r) ? std::string("-") : fmt::format("{:+.2f}", r),
                       std::isnan(r) ? "-" : (r * pt.sign > 0.3 ? "yes" : "**no**"));
  }
  out += "\nCorrelation (Pearson) over the 40 moves between bus 9's median force and the segment's volume cost; "
         "\"agrees\" when it has the paper's sign and a magnitude above 0.3.\n";
  return out;
}

// Section 4.4's ranges of bus 9's forces against ours.
std::string table4_force_ranges(const ExperimentRun& run) {
  struct Quoted {
    const char* controller;
    int which;
    const char* paper;
  };
  const Quoted quoted[] = {{"holding-only", 0, "1.4 ... 6.5"},
                           {"cruise-only", 2, "-3.4 ... 1.0"},
                           {"signal-only", 1, "-2.8 ... 6.9"},
                           {"drl", 0, "-3 ... 6 (all forces, all four cases)"},
                           {"drl", 1, ""},
                           {"drl", 2, ""}};
  std::string out = fmt::format(
      "| controller | force | paper's range for bus 9 (s) | ours, seed {}: min ... max (s) | ours, all seeds: "
      "5% ... 95% (s) |\n|---|---|---|---|---|\n",
      run.seeds[run.representative]);
  for (const Quoted& q : quoted) {
    const size_t c = controller_index(run, q.controller);
    if (c == run.controllers.size()) continue;
    const ControllerRun& cr = run.controllers[c];
    if (cr.bus_forces.empty() || cr.bus_forces[0].empty()) continue;
    std::vector<double> rep, all;
    const int visits = run.schedule->visits_per_bus();
    for (int p = 0; p + 1 < visits; ++p) rep.push_back(pick(cr.representative[static_cast<size_t>(kForcesBus) * static_cast<size_t>(visits) + static_cast<size_t>(p)].u, q.which));
    for (const auto& seed : cr.bus_forces)
      for (const Forces& u : seed) all.push_back(pick(u, q.which));
    const auto [lo, hi] = std::minmax_element(rep.begin(), rep.end());
    out += fmt::format("| {} | {} | {} | {:.1f} ... {:.1f} | {:.1f} ... {:.1f} |\n", q.controller, force_name(q.which),
                       *q.paper ? q.paper : "\"", *lo, *hi, quantile(all, 0.05), quantile(all, 0.95));
  }
  return out;
}

}  // namespace

// Observations beyond model.md §8's bounds: the paper's rankings and narrative against ours.
static std::vector<std::string> observations(const std::vector<ExperimentRun>& runs) {
  std::vector<std::string> out;
  auto peak = [](const ExperimentRun& run, size_t c) {
    return std::max(median_interval(run.column(c, 0)).mean, median_interval(run.column(c, 1)).mean);
  };
  auto mean_of = [](const ExperimentRun& run, size_t c, size_t m) { return mean_interval(run.column(c, m)).mean; };
  if (const ExperimentRun* run = find_run(runs, "4.4")) {
    const size_t d = controller_index(*run, "drl");
    for (const char* single : {"holding-only", "cruise-only", "signal-only"}) {
      const size_t c = controller_index(*run, single);
      if (c == run->controllers.size() || d == run->controllers.size() || peak(*run, c) > peak(*run, d)) continue;
      const size_t cost = 12;  // total_cost
      out.push_back(fmt::format(
          "**4.4 ranking**: the paper finds the proposed controller better than every single force under "
          "Table 4; on our corridor {} has the smaller median peak deviation ({:.1f} s against {:.1f} s for "
          "drl). With volume costs of 30-100, signal priority (+-20 s whatever the volume) is the force left "
          "with room to bring a late bus forward, and our models, trained at volume cost 1, do not weigh its "
          "price alpha_k q_j u_k^2. By the paper's own objective, the total cost sum of c (which charges that "
          "price), drl {} ({:.0f} against {:.0f}).",
          single, peak(*run, c), peak(*run, d),
          mean_of(*run, d, cost) < mean_of(*run, c, cost) ? "is the better of the two" : "is not better either",
          mean_of(*run, d, cost), mean_of(*run, c, cost)));
    }
  }
  if (const ExperimentRun* run = find_run(runs, "4.3")) {
    const size_t c = controller_index(*run, "drl");
    if (c < run->controllers.size() && !run->controllers[c].bus_forces.empty() &&
        !run->controllers[c].bus_forces[0].empty()) {
      const int n = run->schedule->stations();
      std::vector<std::string> against;
      for (int which : {0, 1, 2}) {
        const std::vector<double> f = median_force(run->controllers[c], which);
        std::vector<double> q;
        for (size_t p = 0; p < f.size(); ++p)
          q.push_back(run->schedule->scenario().stations[p % static_cast<size_t>(n)].volume_cost);
        const double r = correlation(f, q);
        const int sign = which == 2 ? 1 : -1;
        if (!std::isnan(r) && r * sign <= 0.3) against.push_back(fmt::format("{} (correlation {:+.2f})", force_name(which), r));
      }
      if (!against.empty()) {
        std::string list;
        for (size_t i = 0; i < against.size(); ++i) list += (i == 0 ? "" : ", ") + against[i];
        out.push_back(fmt::format(
            "**4.3 force patterns**: the paper describes bus 9's forces following the volume cost (holding "
            "and signal priority falling where it is high, cruise slowing down); ours do not for {}. The "
            "policy's state [e, d-tilde, D] has no volume cost in it, so it can only follow q_j through "
            "the deviations it causes and through the feasible ranges (the cruise range shrinks with rho_j, "
            "which is why the cruise force does follow it).",
            list));
      }
    }
  }
  if (const ExperimentRun* run = find_run(runs, "4.2")) {
    const size_t c = controller_index(*run, "schedule");
    if (c < run->controllers.size() && peak(*run, c) < 0.5 * 130) {
      out.push_back(fmt::format(
          "**4.2 schedule-based holding** stays far inside the paper's bound ({:.1f} s against < 130 s, which "
          "the paper describes as only a moderate reduction): with model.md §2.3's delays (mean {:.1f} s a move) "
          "the {:.0f} s slack absorbs the mean delay and holding removes most of the spread. The paper's "
          "delays must be larger or more skewed than ours; it gives only their bounds.",
          peak(*run, c), corridor(*run->schedule).mean_delay, corridor(*run->schedule).slack));
    }
  }
  return out;
}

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
      "- **Simulator**: the corridor of model.md §2 (looped, signalized; truncated-normal delays on [-5, 30] s "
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
      if (it == used.end()) used.emplace_back(r.spec.scenario, label);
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
         "controllers, and every measure of model.md §7.\n\n";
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
    out += fmt::format("### Measures (model.md §7)\n\n{}\n", measures_table(*run));
    if (std::string(sec.id) == "4.3") {
      out += fmt::format("### Control forces of bus 9\n\n{}\n", table3_force_patterns(*run));
    }
    if (std::string(sec.id) == "4.4") {
      out += fmt::format("### Control forces of bus 9\n\n{}\n", table4_force_ranges(*run));
    }
    out += fmt::format("### Figures\n\n{}", figures_of(in, sec.id, run));
  }
  if (const ExperimentRun* run = find_run(runs, "k")) {
    out += "## Training and the number of downstream buses k (M1 ... M5 on `beijing-line-16`)\n\n"
           "The paper trains M1 ... M5 and uses M5 (k = 5) everywhere; here each model drives the Table 2 "
           "line, to show what k changes.\n\n";
    double lo = 1e300, hi = -1e300;
    for (size_t c = 0; c < run->controllers.size(); ++c) {
      const double p = std::max(median_interval(run->column(c, 0)).mean, median_interval(run->column(c, 1)).mean);
      lo = std::min(lo, p);
      hi = std::max(hi, p);
    }
    out += fmt::format("{}\nThe median peak deviation max(max |e|, max |d|) ranges over {:.1f} ... {:.1f} s "
                       "from M1 to M5.\n\n{}",
                       claims_table(*run), lo, hi, figures_of(in, "k", run));
  }

  // ---- Disagreements
  out += "## Where we disagree with the paper, and why\n\n";
  const auto dis = disagreements(runs, o.quick);
  if (dis.empty()) out += "Every claim of model.md §8 holds on the median over the seeds.\n\n";
  for (const auto& d : dis) out += fmt::format("- {}\n", d);
  const auto obs = observations(runs);
  if (!obs.empty()) {
    out += "\nBeyond the bounds of model.md §8's table:\n\n";
    for (const auto& o2 : obs) out += fmt::format("- {}\n", o2);
  }
  out += "\nAlso note: the paper reports single runs; a bound that holds on one draw can fail on others. The "
         "\"seeds\" count in the tables says how often each claim holds on our draws.\n\n";

  // ---- Time
  out += "## Time\n\n| phase | wall (s) | CPU (s) |\n|---|---|---|\n";
  for (const auto& p : *in.timings) {
    const bool sub = !p.phase.empty() && p.phase[0] == ' ';
    std::string name = p.phase;
    name.erase(0, name.find_first_not_of(' '));
    out += fmt::format("| {}{} | {:.1f} | {} |\n", sub ? "&nbsp;&nbsp;" : "", name, p.seconds,
                       p.cpu_seconds >= 0 ? fmt::format("{:.1f}", p.cpu_seconds) : std::string("-"));
  }
  out += fmt::format(
      "\nWith {} worker threads on {} hardware threads. CPU is user + system time of this process and "
      "its children (plot.py); per model, the CPU time of its training thread. Wall time well above "
      "CPU / threads means the machine was busy with other work. `total` is the time until this report "
      "was written (timing.csv has the final figures).\n\n",
      in.workers, std::max(1u, std::thread::hardware_concurrency()));

  out += "## Files\n\n"
         "- `exp-<id>/evaluation.csv`, `evaluation_seeds.csv`, `evaluation.md`: the measures of model.md §7 per "
         "controller (mean, 95% CI) and per seed.\n"
         "- `exp-<id>/visits_<controller>.csv`: the representative seed's run (visits.csv format, model.md §6).\n"
         "- `exp-<id>/deviation_by_visit.csv`: per visit, quantiles over all buses and seeds of e and d, and of "
         "the per-seed peak over buses.\n"
         "- `exp-4.3/forces_bus9.csv`, `exp-4.4/forces_bus9.csv`: bus 9's forces by visit (representative seed "
         "and quantiles over seeds, with the feasible range).\n"
         "- `rewards_<model>.csv`, `models/<model>/`: the reward logs and model files; `volume_cost.csv`, "
         "`experiments.csv`, `claims.csv`, `timing.csv`.\n";
  if (in.passengers && !in.passengers->empty()) out += passenger_section(in);
  return out;
}

// Beyond the paper: the rider measures of model.md §9 for every controller on the passenger
// scenarios, after everything about the paper (whose sections stay as they are).
std::string passenger_section(const ReportInput& in) {
  std::string out =
      "\n## Beyond the paper: passengers (model.md §9)\n\n"
      "> **Not in the paper.** The paper's dwell `beta~ h` stands for riders without modelling them; "
      "its conclusion names bus capacity and boarding and alighting as the next step. Here riders arrive "
      "one by one (Poisson, `lambda_j = beta_j / b`, `b = 2 s`), ride to a destination drawn from the "
      "alighting shares, board first come first served under the bus's capacity, and set the dwell "
      "(parallel doors: `max(b B, b_a A)`). Every controller meets the same riders on a seed. `drl` is the "
      "paper's M5, trained in the paper's mode and run here unchanged.\n\n";
  constexpr size_t R = kMeasureNames.size();
  const struct {
    size_t m;
    const char* label;
  } cols[] = {{0, "peak \\|e\\| (s)"},     {1, "peak \\|d\\| (s)"},   {R + 1, "mean wait (s)"},
              {R + 2, "excess wait (s)"}, {R + 3, "mean ride (s)"},  {R + 4, "mean journey (s)"},
              {R + 5, "max load"},        {R + 6, "mean load"},      {R + 7, "crowded share"},
              {R + 8, "denied boardings"}, {R + 9, "denied share"}, {R + 10, "unserved"}};
  for (const ExperimentRun& run : *in.passengers) {
    out += fmt::format("### {} (`{}`)\n\n{} seeds; peaks: median over seeds; the rest: mean over seeds "
                       "(`passengers/{}/evaluation.csv` has the 95% intervals).\n\n| controller |",
                       run.spec.title, run.spec.scenario, run.seeds.size(), run.spec.id);
    for (const auto& c : cols) out += fmt::format(" {} |", c.label);
    out += "\n|---|";
    for (size_t k = 0; k < std::size(cols); ++k) out += "---|";
    out += "\n";
    for (size_t c = 0; c < run.controllers.size(); ++c) {
      out += fmt::format("| {} |", run.controllers[c].name);
      for (const auto& col : cols) {
        const std::vector<double> v = run.column(c, col.m);
        const double x = col.m < 2 ? quantile(v, 0.5) : mean_interval(v).mean;
        out += fmt::format(" {} |", std::fabs(x) >= 100 ? fmt::format("{:.0f}", x)
                                                       : fmt::format("{:.{}f}", x, std::fabs(x) >= 1 ? 1 : 3));
      }
      out += "\n";
    }
    out += "\n";
  }
  out += "Measures (model.md §9): wait = boarding bus's arrival - rider's arrival; excess wait = mean wait - H/2; "
         "ride and journey over riders who alighted; load = riders aboard as a bus leaves (mean over moves); "
         "crowded share = moves leaving above 80% of capacity; denied boardings = riders left behind, counted "
         "at each bus that left them; denied share = riders left behind at least once / riders boarded; "
         "unserved = riders who arrived before a stop's last departure and never boarded.\n\n";
  for (const char* f : {"passengers_load", "passengers_waits"}) {
    const std::string png = std::string("figures/") + f + ".png";
    if (std::find(in.figure_files.begin(), in.figure_files.end(), png) != in.figure_files.end())
      out += fmt::format("![{}]({})\n\n", f, png);
  }
  out += "Files: `passengers/<id>/evaluation.csv`, `evaluation_seeds.csv`, `evaluation.md` (every measure, "
         "the rider measures included), `visits_<controller>.csv` (the representative seed, with the rider "
         "columns), `waits.csv` (every boarded rider's wait on that seed, by controller).\n";
  return out;
}

}  // namespace debunch::detail
