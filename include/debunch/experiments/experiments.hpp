// Reproducing the paper (model.md §8): `debunch reproduce` trains (or reuses) the models,
// runs Sections 4.2, 4.3 and 4.4 on many seeds with every controller on the same draws,
// writes the CSV files the figures are drawn from, draws the figures (figures/plot.py,
// matplotlib) and writes report.md with the paper's claims beside our measurements.
//
// Output directory layout (docs/reproduce.md describes every file):
//   report.md, timing.csv, experiments.csv, volume_cost.csv, rewards_<model>.csv
//   models/<model>/{model.json, rewards.csv, checkpoint.json}
//   exp-<id>/{evaluation.csv, evaluation_seeds.csv, evaluation.md, deviation_by_visit.csv,
//             visits_<controller>.csv, forces_bus9.csv}
//   figures/fig03_rewards.{png,svg} ... fig14_proposed_table4.{png,svg}, summary_peaks.*
//
// The representative seed of an experiment (the single run its trajectory and force
// figures show, as the paper shows single runs) is chosen by one rule: the seed whose
// peak deviation max(max|e|, max|d|) under the experiment's proposed controller (`drl`)
// is the median over the seeds (the lower median for an even count; ties: the smaller
// seed). Every controller of the experiment is shown on that same seed.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "debunch/eval/measures.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/model/schedule.hpp"

namespace debunch {

// The scenario every model is trained on (model.md §4).
inline constexpr const char* kTrainingScenario = "beijing-line-16-train";
// The paper's "bus 9" (buses numbered from 1 in the paper) is bus index 8 here.
inline constexpr int kForcesBus = 8;

// One model that reproduce trains or reuses.
struct ModelSpec {
  std::string name;        // directory under models/: M1 ... M5, holding-only, cruise-only, signal-only
  int downstream = 5;      // k
  StrategyMask strategies;
  std::string controller;  // "drl" or the single-strategy controller's name
};
// M1 ... M5 (k = 1 ... 5, every strategy), then the three single-strategy models (k = 5).
std::vector<ModelSpec> reproduce_models();

// Refuses a model that is not the one `spec` describes (wrong k, wrong strategies, or a
// scenario hash other than `training_hash`), with a debunch::Error that names `source`,
// what was expected and what was found.
void check_model(const PolicyModel& model, const ModelSpec& spec, const std::string& training_hash,
                 const std::string& source);

// A claim of the paper about the peak deviations of one controller (model.md §8's table),
// as bounds on the peak |e| (schedule) and peak |d| (headway) of a run.
struct Claim {
  enum class Kind { Above, Below, UpTo, About };
  Kind kind = Kind::Below;
  double schedule = 0.0;  // bound on max |e|, s
  double headway = 0.0;   // bound on max |d|, s
  std::string text;       // as model.md §8 writes it
  // Above: both > bound; Below: both < bound; UpTo: both <= bound; About: both within
  // +-30% of the value (our reading of "about").
  bool holds(double peak_schedule, double peak_headway) const {
    return holds_one(peak_schedule, schedule) && holds_one(peak_headway, headway);
  }
  bool holds_one(double peak, double bound) const;
};

// One experiment of Section 4: a scenario and the controllers run on it.
struct ExperimentSpec {
  std::string id;        // "4.2", "4.3", "4.4", "k" (our addition: M1 ... M5 on Table 2)
  std::string title;
  std::string scenario;  // built-in name
  // Controllers as named in the output files, the model each uses ("" for a classic
  // one), and the paper's claim (empty text: the paper makes none).
  struct Entry {
    std::string name;
    std::string model;
    Claim claim;
  };
  std::vector<Entry> entries;
  bool forces = false;   // write bus 9's forces (Fig. 9, 11-14)
  std::string dir() const { return "exp-" + id; }
};
std::vector<ExperimentSpec> reproduce_experiments();
// Beyond the paper (model.md §9): every controller, M5 included, on the two passenger
// scenarios; written to passengers/<id>/ and a report section of its own.
std::vector<ExperimentSpec> passenger_experiments();

// Linear interpolation between order statistics (as median_interval); q in [0, 1].
double quantile(std::vector<double> values, double q);
// The representative-seed rule above: the index of the lower median of `peaks`, ties to
// the smallest index.
size_t representative_index(const std::vector<double>& peaks);

// Table cells, shared by report.md and its test: "median [2.5%, 97.5%]" and
// "mean [95% CI low, high]" (one decimal at >= 100, two at >= 1, else four).
std::string format_median_interval(const Interval& i);
std::string format_mean_ci(const Interval& i);

struct ReproduceOptions {
  std::filesystem::path out = "out/reproduce";
  std::filesystem::path models;  // reuse: a previous --out directory or its models/ (empty: train)
  int seeds = 0;                 // 0: 100 (quick: 5)
  uint64_t first_seed = 0;       // evaluation seeds first_seed ... first_seed + seeds - 1
  bool quick = false;
  int64_t episodes = 0;          // per trained model; 0: 2000 (quick: 60)
  int workers = 0;               // threads; 0: hardware threads
  uint64_t train_seed = 1;
  bool figures = true;           // false: write CSVs and report only
  std::string python;            // interpreter; empty: /usr/bin/python3, else python3
  std::filesystem::path plot_script;  // figures/plot.py (must be given to draw figures)
  std::string command_line;      // recorded in the report
};

// What reproduce is doing, for a progress display.
struct ReproduceProgress {
  std::string phase;     // "models", "evaluate", "figures", "report"
  std::string message;   // one line
  double fraction = 0.0; // of the phase, in [0, 1]
  double eta_seconds = -1.0;
  bool milestone = false;  // a phase started or ended, or a quarter passed: log-worthy
};
using ReproduceCallback = std::function<void(const ReproduceProgress&)>;

struct PhaseTime {
  std::string phase;         // sub-phases start with two spaces
  double seconds = 0.0;      // wall time
  double cpu_seconds = -1.0; // user + system of this process and its children (-1: unknown)
};

struct ReproduceResult {
  std::vector<PhaseTime> timings;  // the phases, then "total"
  std::string headline;            // the headline table (Markdown)
  bool figures_drawn = false;
  std::string figures_message;     // why they were not drawn (empty when drawn)
  std::vector<std::string> disagreements;  // one line per claim we do not reproduce
  std::filesystem::path report;
};

// Runs everything; throws debunch::Error for bad input (models, options) before any
// long work, and when plot.py fails (after the CSVs and report.md are written).
// A missing matplotlib is not an error: figures_drawn is false and figures_message says
// how to install it.
ReproduceResult reproduce(const ReproduceOptions& options, const ReproduceCallback& progress = {});

// The interpreter reproduce draws figures with: options.python, else /usr/bin/python3, else python3.
std::string reproduce_python(const ReproduceOptions& options);

}  // namespace debunch
