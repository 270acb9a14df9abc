// `debunch reproduce` (model.md §8): the rules it is built on, its bad-input errors, and one
// `--quick` run through the CLI whose figures, tables and report must agree with its CSVs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "support/cli_support.hpp"
#include "debunch/common/error.hpp"
#include "debunch/experiments/experiments.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace fs = std::filesystem;

namespace debunch {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using testing::run_cli;
using testing::temp_dir;

// ---- The rules -------------------------------------------------------------------------

TEST(Experiments, RepresentativeSeedIsTheLowerMedianWithTiesToTheFirst) {
  EXPECT_EQ(representative_index({5.0, 1.0, 3.0}), 2u);       // median 3
  EXPECT_EQ(representative_index({4.0, 1.0, 3.0, 2.0}), 3u);  // lower median 2
  EXPECT_EQ(representative_index({2.0, 9.0, 2.0, 1.0, 7.0}), 0u);  // median 2: first of the tie
  EXPECT_EQ(representative_index({7.0}), 0u);
}

TEST(Experiments, QuantileInterpolatesLikeMedianInterval) {
  const std::vector<double> v{4.0, 1.0, 3.0, 2.0, 10.0};
  const Interval i = median_interval(v);
  EXPECT_DOUBLE_EQ(quantile(v, 0.5), i.mean);
  EXPECT_DOUBLE_EQ(quantile(v, 0.025), i.low);
  EXPECT_DOUBLE_EQ(quantile(v, 0.975), i.high);
  EXPECT_DOUBLE_EQ(quantile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(quantile(v, 1.0), 10.0);
}

TEST(Experiments, ClaimsAreReadAsSpec8WritesThem) {
  const auto experiments = reproduce_experiments();
  std::map<std::string, Claim> claims;
  for (const auto& e : experiments)
    for (const auto& c : e.entries)
      if (!c.claim.text.empty()) claims[e.id + " " + c.name] = c.claim;
  ASSERT_EQ(claims.size(), 9u);  // the nine rows of model.md §8's table
  EXPECT_TRUE(claims["4.2 none"].holds(250, 201));
  EXPECT_FALSE(claims["4.2 none"].holds(250, 150));
  EXPECT_TRUE(claims["4.2 drl"].holds(34.9, 20));
  EXPECT_FALSE(claims["4.2 drl"].holds(35.0, 20));
  EXPECT_TRUE(claims["4.4 holding-only"].holds(140, 140));
  EXPECT_TRUE(claims["4.4 cruise-only"].holds(89, 99));
  EXPECT_FALSE(claims["4.4 cruise-only"].holds(95, 99));
  EXPECT_TRUE(claims["4.4 signal-only"].holds(40, 60));
  EXPECT_FALSE(claims["4.4 signal-only"].holds(20, 50));
  EXPECT_TRUE(claims["4.4 drl"].holds(44, 44));
}

TEST(Experiments, ModelsAreM1ToM5AndTheThreeSingleStrategyOnes) {
  const auto models = reproduce_models();
  ASSERT_EQ(models.size(), 8u);
  for (int k = 1; k <= 5; ++k) {
    EXPECT_EQ(models[static_cast<size_t>(k - 1)].name, fmt::format("M{}", k));
    EXPECT_EQ(models[static_cast<size_t>(k - 1)].downstream, k);
  }
  EXPECT_EQ(models[5].name, "holding-only");
  EXPECT_TRUE(models[5].strategies.hold && !models[5].strategies.signal && !models[5].strategies.cruise);
  EXPECT_EQ(models[6].name, "cruise-only");
  EXPECT_TRUE(!models[6].strategies.hold && !models[6].strategies.signal && models[6].strategies.cruise);
  EXPECT_EQ(models[7].name, "signal-only");
  EXPECT_TRUE(!models[7].strategies.hold && models[7].strategies.signal && !models[7].strategies.cruise);
}

// An untrained but valid model file for `spec`, as `debunch train` would write one.
PolicyModel fake_model(int k, const StrategyMask& mask, const std::string& scenario) {
  const Scenario sc = load_scenario(scenario);
  PolicyModel m;
  m.policy = GaussianPolicy({8, 8}, {}, mask);
  Rng rng(7);
  m.policy.initialize(rng);
  m.critic = Mlp(kStateSize, {8, 8}, 1);
  m.critic.initialize_orthogonal(rng, 1.0, 1.0);
  m.downstream = k;
  m.scenario_name = sc.name;
  m.scenario_hash = scenario_hash(sc);
  m.episodes = 1;
  return m;
}

fs::path fake_models(const std::string& name) {
  const fs::path dir = temp_dir(name) / "models";
  for (const ModelSpec& s : reproduce_models()) {
    save_model(dir / s.name / "model.json", fake_model(s.downstream, s.strategies, kTrainingScenario));
  }
  return dir.parent_path();
}

TEST(Experiments, CheckModelNamesWhatWasExpected) {
  const std::string hash = scenario_hash(load_scenario(kTrainingScenario));
  const ModelSpec m3 = reproduce_models()[2];
  EXPECT_NO_THROW(check_model(fake_model(3, {}, kTrainingScenario), m3, hash, "m.json"));
  try {
    check_model(fake_model(2, {}, kTrainingScenario), m3, hash, "m.json");
    FAIL() << "a k = 2 model was accepted as M3";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("m.json"));
    EXPECT_THAT(e.what(), HasSubstr("M3"));
    EXPECT_THAT(e.what(), HasSubstr("it has k = 2"));
    EXPECT_THAT(e.what(), HasSubstr("Expected k = 3"));
  }
  try {
    check_model(fake_model(5, {true, false, false}, "beijing-line-16"), reproduce_models()[6], hash, "c.json");
    FAIL() << "a holding model on another scenario was accepted as cruise-only";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("strategies hold"));
    EXPECT_THAT(e.what(), HasSubstr("Expected k = 5, strategies cruise"));
    EXPECT_THAT(e.what(), HasSubstr("trained on scenario 'beijing-line-16'"));
    EXPECT_THAT(e.what(), HasSubstr(hash));
  }
}

// ---- Bad input through the CLI ----------------------------------------------------------

TEST(ReproduceCli, AWrongKModelIsNamedWithWhatWasExpected) {
  const fs::path dir = fake_models("repro-wrong-k");
  save_model(dir / "models" / "M3" / "model.json", fake_model(2, {}, kTrainingScenario));
  const auto r = run_cli("reproduce --models " + dir.string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr((dir / "models" / "M3" / "model.json").string()));
  EXPECT_THAT(r.output, HasSubstr("it has k = 2"));
  EXPECT_THAT(r.output, HasSubstr("Expected k = 3, strategies hold,signal,cruise, trained on beijing-line-16-train"));
  EXPECT_FALSE(fs::exists(dir / "out" / "report.md"));  // refused before anything ran
}

TEST(ReproduceCli, MissingAndIncompatibleModelsAreAllListed) {
  const fs::path dir = fake_models("repro-missing");
  fs::remove(dir / "models" / "signal-only" / "model.json");
  save_model(dir / "models" / "M1" / "model.json", fake_model(1, {}, "beijing-line-16"));
  save_model(dir / "models" / "cruise-only" / "model.json", fake_model(5, {true, true, true}, kTrainingScenario));
  const auto r = run_cli("reproduce --models " + (dir / "models").string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("3 of 8 models cannot be used"));
  EXPECT_THAT(r.output, HasSubstr("missing " + (dir / "models" / "signal-only" / "model.json").string()));
  EXPECT_THAT(r.output, HasSubstr("expected model signal-only (k = 5, strategies signal"));
  EXPECT_THAT(r.output, HasSubstr("trained on scenario 'beijing-line-16'"));
  EXPECT_THAT(r.output, HasSubstr("it was trained with strategies hold,signal,cruise"));
  EXPECT_THAT(r.output, HasSubstr("--downstream 5 --strategies cruise"));
}

TEST(ReproduceCli, NoModelsDirectoryIsAnError) {
  const auto r = run_cli("reproduce --models /nonexistent/debunch-models --out " +
                         (temp_dir("repro-nodir") / "out").string());
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_THAT(r.output, HasSubstr("/nonexistent/debunch-models: no such directory"));
}

TEST(ReproduceCli, WithoutMatplotlibTheCsvsAndReportAreStillWritten) {
  const fs::path dir = fake_models("repro-nompl");
  const fs::path out = dir / "out";
  // /bin/false stands in for a python that cannot import matplotlib.
  const auto r = run_cli("reproduce --models " + dir.string() + " --seeds 2 --python /bin/false --out " + out.string());
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("warning: matplotlib"));
  EXPECT_THAT(r.output, HasSubstr("apt-get install python3-matplotlib"));
  for (const char* f : {"report.md", "claims.csv", "experiments.csv", "volume_cost.csv", "timing.csv",
                        "exp-4.2/evaluation_seeds.csv", "exp-4.2/visits_drl.csv", "exp-4.4/forces_bus9.csv"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  const std::string report = read_file(out / "report.md");
  EXPECT_THAT(report, HasSubstr("Figures not drawn"));
  EXPECT_THAT(report, Not(HasSubstr("![")));
  // Reused models are copied, so the output can itself be reused with --models.
  EXPECT_TRUE(fs::exists(out / "models" / "M4" / "model.json"));
}

// ---- One --quick run: every figure, every table, consistent with the CSVs ----------------

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, sep)) out.push_back(cell);
  if (!line.empty() && line.back() == sep) out.push_back("");
  return out;
}

std::string trim(std::string s) {
  s.erase(0, s.find_first_not_of(' '));
  s.erase(s.find_last_not_of(' ') + 1);
  return s;
}

std::vector<std::string> csv_lines(const fs::path& p) {
  std::vector<std::string> lines;
  std::istringstream in(read_file(p));
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

// controller -> measure -> seed -> value, from evaluation_seeds.csv.
using Seeds = std::map<std::string, std::map<std::string, std::map<uint64_t, double>>>;
Seeds read_seeds(const fs::path& p) {
  Seeds s;
  const auto lines = csv_lines(p);
  EXPECT_EQ(lines.at(0), "controller,seed,measure,value");
  for (size_t i = 1; i < lines.size(); ++i) {
    const auto c = split(lines[i], ',');
    s[c.at(0)][c.at(2)][std::stoull(c.at(1))] = std::stod(c.at(3));
  }
  return s;
}

std::vector<double> values(const std::map<uint64_t, double>& m) {
  std::vector<double> v;
  for (const auto& [seed, x] : m) v.push_back(x);
  return v;
}

// The lines of report.md's section that starts with `heading`, up to the next "## ".
std::vector<std::string> section(const std::string& report, const std::string& heading) {
  std::vector<std::string> out;
  std::istringstream in(report);
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) inside = line.rfind(heading, 0) == 0;
    if (inside) out.push_back(line);
  }
  return out;
}

// The table row whose first cell is `first` (cells trimmed, without the outer pipes).
std::vector<std::string> row(const std::vector<std::string>& lines, const std::string& first, size_t skip = 0) {
  for (const auto& l : lines) {
    if (l.rfind("| ", 0) != 0) continue;
    auto cells = split(l.substr(2, l.size() - 3), '|');
    for (auto& c : cells) c = trim(c);
    if (!cells.empty() && cells[0] == first) {
      if (skip == 0) return cells;
      --skip;
    }
  }
  return {};
}

std::string med(const std::vector<double>& v) {
  const Interval i = median_interval(v);
  return fmt::format("{:.1f} [{:.1f}, {:.1f}]", i.mean, i.low, i.high);
}

std::string mean_ci(const std::vector<double>& v) {
  const Interval i = mean_interval(v);
  const int d = std::fabs(i.mean) >= 100 ? 1 : (std::fabs(i.mean) >= 1 ? 2 : 4);
  return fmt::format("{:.{}f} [{:.{}f}, {:.{}f}]", i.mean, d, i.low, d, i.high, d);
}

bool have_matplotlib() {
  const char* py = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  return std::system((std::string(py) + " -c 'import matplotlib, numpy' >/dev/null 2>&1").c_str()) == 0;
}

TEST(ReproduceCli, QuickRunProducesEveryFigureAndTableConsistentWithItsCsvs) {
  const fs::path out = temp_dir("repro-quick") / "out";
  // (Its duration is measured by the command itself, in timing.csv, not asserted here.)
  const auto r = run_cli("reproduce --quick --workers 2 --out " + out.string());
  ASSERT_EQ(r.status, 0) << r.output;
  // No flooding: progress is a few plain lines when not on a terminal.
  EXPECT_LT(std::count(r.output.begin(), r.output.end(), '\n'), 40) << r.output;
  const std::string report = read_file(out / "report.md");

  // Figures: every row of model.md §8's table (Fig. 3-14), PNG and SVG, non-empty, embedded.
  const std::vector<std::string> stems = {
      "fig03_rewards",      "fig04_none",         "fig05_schedule",          "fig06_headway",
      "fig07_drl",          "fig08_volume_cost",  "fig09_forces_bus9",       "fig10_deviations_table3",
      "fig11_holding_only", "fig12_cruise_only",  "fig13_signal_only",       "fig14_proposed_table4",
      "summary_peaks"};
  ASSERT_TRUE(have_matplotlib()) << "python3-matplotlib is required (scripts/setup.sh installs it)";
  {
    for (const auto& s : stems) {
      const fs::path png = out / "figures" / (s + ".png"), svg = out / "figures" / (s + ".svg");
      ASSERT_TRUE(fs::exists(png)) << png;
      ASSERT_TRUE(fs::exists(svg)) << svg;
      EXPECT_GT(fs::file_size(png), 10000u) << png;
      EXPECT_EQ(read_file(png).substr(1, 3), "PNG") << png;
      EXPECT_THAT(read_file(svg), HasSubstr("<svg")) << svg;
      EXPECT_THAT(report, HasSubstr("](figures/" + s + ".png)")) << s;
    }
  }

  // Models and reward logs.
  for (const ModelSpec& m : reproduce_models()) {
    EXPECT_TRUE(fs::exists(out / "models" / m.name / "model.json")) << m.name;
    const auto rewards = csv_lines(out / ("rewards_" + m.name + ".csv"));
    EXPECT_EQ(rewards.at(0), "episode,mean_reward,min_reward,max_reward");
    EXPECT_EQ(rewards.size(), 61u) << m.name;  // 60 episodes in --quick
  }

  // Experiments: the report's tables equal what evaluation_seeds.csv gives.
  const auto experiments = csv_lines(out / "experiments.csv");
  std::map<std::string, std::vector<std::string>> exp_rows;
  for (size_t i = 1; i < experiments.size(); ++i) {
    const auto c = split(experiments[i], ',');  // the quoted title may hold commas: index from the end
    exp_rows[c.at(0)] = c;
  }
  const std::map<std::string, std::string> headings = {
      {"4.2", "## 4.2 "}, {"4.3", "## 4.3 "}, {"4.4", "## 4.4 "}, {"k", "## Training and the number"}};
  const std::vector<std::string> headline = section(report, "## Headline");
  int headline_rows = 0;
  for (const ExperimentSpec& spec : reproduce_experiments()) {
    int in_headline = 0;
    SCOPED_TRACE(spec.id);
    const fs::path dir = out / spec.dir();
    const Seeds seeds = read_seeds(dir / "evaluation_seeds.csv");
    ASSERT_EQ(seeds.size(), spec.entries.size());
    const auto lines = section(report, headings.at(spec.id));
    ASSERT_FALSE(lines.empty());

    // The representative seed by the documented rule, from the CSV.
    const std::string proposed = spec.id == "k" ? "M5" : "drl";
    std::vector<uint64_t> seed_list;
    std::vector<double> peaks;
    for (const auto& [seed, e] : seeds.at(proposed).at("max_abs_schedule_deviation")) {
      seed_list.push_back(seed);
      peaks.push_back(std::max(e, seeds.at(proposed).at("max_abs_headway_deviation").at(seed)));
    }
    EXPECT_EQ(seed_list.size(), 5u);  // --quick: 5 seeds
    const uint64_t rep = seed_list[representative_index(peaks)];
    EXPECT_EQ(exp_rows.at(spec.id).at(exp_rows.at(spec.id).size() - 3), std::to_string(rep));
    if (spec.id != "k") {
      EXPECT_THAT(report, HasSubstr(fmt::format("Representative seed: **{}**", rep)));
    }

    const auto eval = csv_lines(dir / "evaluation.csv");
    EXPECT_EQ(eval.size(), 1 + spec.entries.size() * kMeasureNames.size());
    for (const auto& entry : spec.entries) {
      SCOPED_TRACE(entry.name);
      const auto& m = seeds.at(entry.name);
      const auto cells = row(lines, entry.name);
      ASSERT_EQ(cells.size(), 9u) << "claims row of " << entry.name;
      EXPECT_EQ(cells[3], fmt::format("{:.1f} / {:.1f}", m.at("max_abs_schedule_deviation").at(rep),
                                      m.at("max_abs_headway_deviation").at(rep)));
      EXPECT_EQ(cells[4], med(values(m.at("max_abs_schedule_deviation"))));
      EXPECT_EQ(cells[5], med(values(m.at("max_abs_headway_deviation"))));
      EXPECT_EQ(cells[6], med(values(m.at("rms_schedule_deviation"))));
      EXPECT_EQ(cells[7], med(values(m.at("rms_headway_deviation"))));
      if (!entry.claim.text.empty()) {
        int holding = 0;
        for (const auto& [seed, e] : m.at("max_abs_schedule_deviation"))
          holding += entry.claim.holds(e, m.at("max_abs_headway_deviation").at(seed));
        EXPECT_THAT(cells[8], HasSubstr(fmt::format("({}/5 seeds)", holding)));
        // The headline repeats the row.
        const auto h = row(headline, spec.id, static_cast<size_t>(in_headline++));
        ASSERT_EQ(h.size(), 8u);
        EXPECT_EQ(h[1], entry.name);
        EXPECT_EQ(h[3], cells[4]);
        EXPECT_EQ(h[4], cells[5]);
        ++headline_rows;
      }
      // The representative run's visits.csv agrees with the seed's measures.
      const auto visits = csv_lines(dir / ("visits_" + entry.name + ".csv"));
      EXPECT_EQ(visits.at(0), kVisitsHeader);
      double max_e = 0;
      for (size_t i = 1; i < visits.size(); ++i) {
        const auto c = split(visits[i], ',');
        if (std::stoi(c.at(1)) >= 1) max_e = std::max(max_e, std::fabs(std::stod(c.at(8))));
      }
      EXPECT_DOUBLE_EQ(max_e, m.at("max_abs_schedule_deviation").at(rep));
    }
    // model.md §7 measures: mean [95% CI], from the same CSV.
    if (spec.id != "k") {
      for (const auto& name : kMeasureNames) {
        std::vector<std::string> cells;
        for (const auto& l : lines)
          if (l.find("| `" + std::string(name) + "` |") != std::string::npos) {
            cells = split(l.substr(2, l.size() - 3), '|');
            for (auto& c : cells) c = trim(c);
          }
        ASSERT_EQ(cells.size(), 3 + spec.entries.size()) << name;
        for (size_t c = 0; c < spec.entries.size(); ++c) {
          EXPECT_EQ(cells[3 + c], mean_ci(values(seeds.at(spec.entries[c].name).at(std::string(name)))))
              << name << " " << spec.entries[c].name;
        }
      }
    }
    const auto dev = csv_lines(dir / "deviation_by_visit.csv");
    EXPECT_EQ(dev.at(0), "controller,visit,deviation,p05,p50,p95,peak_p50,peak_p95");
    EXPECT_EQ(dev.size(), 1 + spec.entries.size() * 41 * 2);
    if (spec.forces) {
      const auto f = csv_lines(dir / "forces_bus9.csv");
      EXPECT_EQ(f.size(), 1 + spec.entries.size() * 40 * 3);
    }
  }
  EXPECT_EQ(headline_rows, 9);

  // The disagreements section exists and names every claim that failed.
  EXPECT_THAT(report, HasSubstr("## Where we disagree with the paper, and why"));
  const auto claims = csv_lines(out / "claims.csv");
  ASSERT_EQ(claims.size(), 10u);
  for (size_t i = 1; i < claims.size(); ++i) {
    const auto c = split(claims[i], ',');
    // the quoted claim may hold commas: holds_median is the third field from the end
    if (c.at(c.size() - 3) == "0") {
      EXPECT_THAT(report, HasSubstr("**" + c[0] + " ")) << claims[i];
    }
  }
  const auto timing = csv_lines(out / "timing.csv");
  EXPECT_EQ(timing.at(0), "phase,seconds,cpu_seconds");
  EXPECT_EQ(split(timing.back(), ',').at(0), "total");
  EXPECT_EQ(csv_lines(out / "volume_cost.csv").size(), 21u);
}

}  // namespace
}  // namespace debunch
