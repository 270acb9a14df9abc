// Shared between experiments.cpp (models, runs, CSV files, figures) and
// experiments_report.cpp (report.md). Not part of the public API.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "debunch/experiments/experiments.hpp"
#include "debunch/sim/simulation.hpp"
#include "debunch/eval/sweep.hpp"
#include "debunch/learn/trainer.hpp"

namespace debunch::detail {

struct ModelRun {
  ModelSpec spec;
  PolicyModel model;
  std::vector<EpisodeReward> rewards;  // empty when reused without a rewards.csv
  bool trained = false;
  double seconds = 0.0;                // training time (trained models)
  double cpu_seconds = -1.0;           // CPU time of the training thread (-1: unknown)
  std::filesystem::path source;        // the model file read (reused models)
};

struct ControllerRun {
  std::string name;
  std::string model;                   // "" for a classic controller
  Claim claim;
  std::vector<Measures> measures;      // per seed
  // Per seed, per (bus, visit) bus-major: schedule and headway deviation.
  std::vector<std::vector<double>> schedule_deviation, headway_deviation;
  // Per seed, per visit < L*N: bus kForcesBus's clipped forces.
  std::vector<std::vector<Forces>> bus_forces;
  std::vector<VisitRecord> representative;  // the records of the representative seed
};

struct ExperimentRun {
  ExperimentSpec spec;
  std::shared_ptr<const Schedule> schedule;
  std::string scenario_hash;
  std::vector<uint64_t> seeds;
  std::vector<ControllerRun> controllers;
  size_t proposed = 0;        // index of the controller using M5
  size_t representative = 0;  // index into seeds
  double noise_floor = 0.0;
  double seconds = 0.0;

  // Peak deviation max(max|e|, max|d|) of controller c on seed s.
  double peak(size_t c, size_t s) const;
  std::vector<double> column(size_t c, size_t measure) const;
};

struct ReportInput {
  const ReproduceOptions* options = nullptr;
  int seeds = 0;
  int64_t episodes = 0;
  int workers = 0;
  const std::vector<ModelRun>* models = nullptr;
  const std::vector<ExperimentRun>* experiments = nullptr;
  std::string training_hash;
  const std::vector<PhaseTime>* timings = nullptr;
  bool figures_drawn = false;
  std::string figures_message;
  std::vector<std::string> figure_files;  // PNGs present, relative to the output directory
  const std::vector<ExperimentRun>* passengers = nullptr;  // model.md §9, beyond the paper
};

// Runs one experiment (experiments.cpp): every controller on every seed's draws, seeds
// over `threads` threads (results do not depend on the count); `tick` after each seed.
ExperimentRun run_experiment(const ExperimentSpec& spec, const std::vector<ModelRun>& models,
                             const std::vector<uint64_t>& seeds, int threads,
                             const std::function<void()>& tick);

// The report and its parts (experiments_report.cpp).
std::string headline_table(const std::vector<ExperimentRun>& runs);
std::vector<std::string> disagreements(const std::vector<ExperimentRun>& runs, bool quick);
std::string report_markdown(const ReportInput& input);
std::string passenger_section(const ReportInput& input);

// The sensitivity analyses beyond the paper's single runs (experiments_sensitivity.cpp):
// one 1-D sweep per factor on the Table 2 scenario, every controller on the same seeds.
struct SensitivityRun {
  std::string id;     // directory under sensitivity/: volume_cost, speed_max, signals
  std::string title;  // "Volume cost", ...
  std::string claim;  // what the paper says about this factor
  SweepResult result;
  double seconds = 0.0;
};
// `tick(label, fraction done)` after each sweep.
std::vector<SensitivityRun> run_sensitivity(const std::vector<ModelRun>& models, const std::vector<uint64_t>& seeds,
                                            bool quick, int threads,
                                            const std::function<void(const std::string&, double)>& tick);
// sensitivity/<id>/sweep.csv and sweep_seeds.csv.
void write_sensitivity_files(const std::vector<SensitivityRun>& runs, const std::filesystem::path& out);
// The sensitivity/<id>/sweep.png figures via figures/sweep.py ("" when drawn, else why not).
std::string draw_sensitivity_figures(const std::vector<SensitivityRun>& runs, const std::string& python,
                                     const std::filesystem::path& sweep_script, const std::filesystem::path& out);
// The report's section "Beyond the paper: sensitivity analyses".
std::string sensitivity_markdown(const std::vector<SensitivityRun>& runs, bool figures);

// The figures plot.py draws: file stem (under figures/) and caption, in report order.
struct FigureSpec {
  std::string stem;
  std::string section;  // "3", "4.2", "4.3", "4.4", "summary"
  std::string caption;
};
const std::vector<FigureSpec>& figure_specs();

}  // namespace debunch::detail
