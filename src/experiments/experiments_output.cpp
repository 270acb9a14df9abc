// `reproduce` (model.md §8): the models (trained or reused), the experiments, the CSV files the
// figures are drawn from, the figures (figures/plot.py) and the report, with timings.
#include <fmt/format.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <ctime>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <sstream>

#include "debunch/common/error.hpp"
#include "debunch/experiments/experiments.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/common/io.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/common/parallel_for.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/learn/trainer.hpp"
#include "experiments/experiments_internal.hpp"

namespace fs = std::filesystem;

namespace debunch {

std::string reproduce_python(const ReproduceOptions& o) {
  if (!o.python.empty()) return o.python;
  return fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// User + system CPU seconds of this process and its waited-for children.
double cpu_now() {
  double total = 0.0;
  for (int who : {RUSAGE_SELF, RUSAGE_CHILDREN}) {
    rusage u{};
    if (getrusage(who, &u) != 0) return -1.0;
    total += static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
             1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
  }
  return total;
}

// CPU seconds of the calling thread.
double thread_cpu_now() {
  timespec t{};
  if (clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t) != 0) return -1.0;
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// A phase's wall and CPU time.
struct Stopwatch {
  Clock::time_point wall = Clock::now();
  double cpu = cpu_now();
  PhaseTime done(const std::string& phase) const { return {phase, since(wall), cpu_now() - cpu}; }
};

// A progress sink safe to call from several threads.
class Reporter {
 public:
  explicit Reporter(const ReproduceCallback& cb) : cb_(cb) {}
  void operator()(const ReproduceProgress& p) const {
    if (!cb_) return;
    std::lock_guard lock(mutex_);
    cb_(p);
  }

 private:
  const ReproduceCallback& cb_;
  mutable std::mutex mutex_;
};

std::string rewards_csv(const std::vector<EpisodeReward>& rewards) {
  std::string out = "episode,mean_reward,min_reward,max_reward\n";
  for (const EpisodeReward& r : rewards) {
    out += fmt::format("{},{},{},{}\n", r.episode, format_double(r.mean_reward), format_double(r.min_reward),
                       format_double(r.max_reward));
  }
  return out;
}

// rewards.csv as the trainer writes it; a malformed file is an error naming its line.
std::vector<EpisodeReward> parse_rewards(const std::string& text, const std::string& source) {
  std::vector<EpisodeReward> out;
  std::istringstream in(text);
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (number == 1 || line.empty()) continue;
    EpisodeReward r;
    double* fields[] = {&r.mean_reward, &r.min_reward, &r.max_reward};
    size_t comma = line.find(',');
    bool ok = comma != std::string::npos;
    if (ok) ok = std::from_chars(line.data(), line.data() + comma, r.episode).ec == std::errc{};
    for (double* f : fields) {
      if (!ok) break;
      const size_t start = comma + 1;
      comma = line.find(',', start);
      const size_t end = comma == std::string::npos ? line.size() : comma;
      char* stop = nullptr;
      const std::string cell = line.substr(start, end - start);
      *f = std::strtod(cell.c_str(), &stop);
      ok = !cell.empty() && stop == cell.c_str() + cell.size();
      if (f != fields[2] && comma == std::string::npos) ok = false;
    }
    if (!ok) throw Error(fmt::format("{}:{}: expected episode,mean_reward,min_reward,max_reward", source, number));
    out.push_back(r);
  }
  return out;
}

// The directory holding M1 ... under `dir`: dir/models when it is a previous --out.
fs::path models_root(const fs::path& dir) {
  if (fs::is_directory(dir / "models")) return dir / "models";
  return dir;
}

std::vector<detail::ModelRun> reuse_models(const fs::path& dir, const std::string& training_hash) {
  if (!fs::is_directory(dir)) throw Error("--models " + dir.string() + ": no such directory");
  const fs::path root = models_root(dir);
  std::vector<detail::ModelRun> out;
  std::vector<std::string> problems;
  for (const ModelSpec& spec : reproduce_models()) {
    const fs::path file = root / spec.name / "model.json";
    if (!fs::exists(file)) {
      problems.push_back(fmt::format(
          "missing {}: expected model {} (k = {}, strategies {}, trained on {} (hash {})); train it with "
          "`debunch train --scenario {} --downstream {} --strategies {} --out {}`",
          file.string(), spec.name, spec.downstream, format_strategies(spec.strategies), kTrainingScenario,
          training_hash, kTrainingScenario, spec.downstream, format_strategies(spec.strategies),
          (root / spec.name).string()));
      continue;
    }
    try {
      detail::ModelRun run;
      run.spec = spec;
      run.model = load_model(file);
      check_model(run.model, spec, training_hash, file.string());
      run.source = file;
      const fs::path rewards = root / spec.name / "rewards.csv";
      if (fs::exists(rewards)) run.rewards = parse_rewards(read_file(rewards), rewards.string());
      out.push_back(std::move(run));
    } catch (const Error& e) {
      problems.emplace_back(e.what());
    }
  }
  if (!problems.empty()) {
    std::string msg = fmt::format("--models {}: {} of {} models cannot be used:", dir.string(), problems.size(),
                                  reproduce_models().size());
    for (const auto& p : problems) msg += "\n  " + p;
    msg += "\n(or leave out --models to train every model)";
    throw Error(msg);
  }
  return out;
}

// Trains every model, `concurrent` at a time, each with `per` worker threads. A model is
// the same bit for bit whatever the thread counts (trainer.hpp), so this only sets speed.
std::vector<detail::ModelRun> train_models(const Scenario& scenario, int64_t episodes, int workers, uint64_t seed,
                                           const fs::path& out, const Reporter& report) {
  const std::vector<ModelSpec> specs = reproduce_models();
  // Under MPI the ranks share each model's episodes (trainer.hpp), one model at a time:
  // the ranks' collectives must come in the same order.
  const int concurrent =
      parallel::size() > 1 ? 1 : std::max(1, std::min<int>(workers, static_cast<int>(specs.size())));
  const int per = std::max(1, workers / concurrent);
  std::vector<detail::ModelRun> runs(specs.size());
  const int64_t total = episodes * static_cast<int64_t>(specs.size());
  std::atomic<int64_t> done{0};
  std::atomic<int> finished{0};
  std::atomic<int> quarter{0};
  const auto start = Clock::now();
  report({"models", fmt::format("training {} models ({} episodes each, {} at a time) on {}", specs.size(), episodes,
                                concurrent, kTrainingScenario),
          0.0, -1.0, true});
  parallel_for(specs.size(), concurrent, [&](size_t i, int) {
    const ModelSpec& spec = specs[i];
    TrainOptions o;
    o.scenario_source = kTrainingScenario;
    o.downstream = spec.downstream;
    o.episodes = episodes;
    o.workers = per;
    o.strategies = spec.strategies;
    o.seed = seed;
    const auto t0 = Clock::now();
    const double c0 = thread_cpu_now();
    Trainer trainer(scenario, o);
    int64_t seen = 0;
    trainer.train([&](const TrainProgress& p) {
      const int64_t now = done += p.episode - seen;
      seen = p.episode;
      const double f = static_cast<double>(now) / static_cast<double>(total);
      const double elapsed = since(start);
      const bool milestone = static_cast<int>(f * 4.0) > quarter.load() && f < 1.0;
      if (milestone) quarter = static_cast<int>(f * 4.0);
      report({"models",
              fmt::format("training: {} of {} models done; {} at episode {}/{}, mean reward {:.3f}",
                          finished.load(), specs.size(), spec.name, p.episode, p.episodes, p.mean_reward),
              f, f > 0 ? elapsed / f * (1.0 - f) : -1.0, milestone});
    });
    detail::ModelRun& run = runs[i];
    run.spec = spec;
    run.model = trainer.model();
    run.rewards = trainer.rewards();
    run.trained = true;
    run.seconds = since(t0);
    run.cpu_seconds = per == 1 ? thread_cpu_now() - c0 : -1.0;
    trainer.write_outputs(out / "models" / spec.name);
    ++finished;
  });
  report({"models", fmt::format("trained {} models in {:.1f} s", specs.size(), since(start)), 1.0, 0.0, true});
  return runs;
}

// ---- CSV files -------------------------------------------------------------------------

std::string g(double x) { return format_double(x); }

void write_experiment_files(const detail::ExperimentRun& run, const fs::path& dir) {
  Evaluation ev;
  ev.seeds = run.seeds;
  ev.noise_floor = run.noise_floor;
  ev.measure_count = measure_count(run.schedule->scenario());
  for (const auto& c : run.controllers) {
    ev.controllers.push_back(c.name);
    ev.measures.push_back(c.measures);
  }
  write_file_atomic(dir / "evaluation.csv", evaluation_csv(ev));
  write_file_atomic(dir / "evaluation_seeds.csv", evaluation_seeds_csv(ev));
  write_file_atomic(dir / "evaluation.md", evaluation_markdown(ev, run.spec.scenario));

  const Schedule& schedule = *run.schedule;
  const int visits = schedule.visits_per_bus();
  const int buses = schedule.scenario().buses;
  std::string dev = "controller,visit,deviation,p05,p50,p95,peak_p50,peak_p95\n";
  for (const auto& c : run.controllers) {
    write_file_atomic(dir / ("visits_" + c.name + ".csv"), visits_csv(schedule, c.representative));
    for (int p = 0; p < visits; ++p) {
      for (int which = 0; which < 2; ++which) {
        const auto& series = which == 0 ? c.schedule_deviation : c.headway_deviation;
        std::vector<double> all, peaks;
        for (const auto& seed : series) {
          double peak = 0.0;
          for (int i = 0; i < buses; ++i) {
            const double x = seed[static_cast<size_t>(i) * static_cast<size_t>(visits) + static_cast<size_t>(p)];
            all.push_back(x);
            peak = std::max(peak, std::fabs(x));
          }
          peaks.push_back(peak);
        }
        dev += fmt::format("{},{},{},{},{},{},{},{}\n", c.name, p, which == 0 ? "schedule" : "headway",
                           g(quantile(all, 0.05)), g(quantile(all, 0.5)), g(quantile(all, 0.95)),
                           g(quantile(peaks, 0.5)), g(quantile(peaks, 0.95)));
      }
    }
  }
  write_file_atomic(dir / "deviation_by_visit.csv", dev);

  std::string sched = "bus,visit,scheduled_arrival,scheduled_departure\n";
  for (int i = 0; i < buses; ++i)
    for (int p = 0; p < visits; ++p)
      sched += fmt::format("{},{},{},{}\n", i, p, g(schedule.arrival(i, p)),
                           p + 1 < visits ? g(schedule.departure(i, p)) : std::string());
  write_file_atomic(dir / "schedule.csv", sched);

  if (!run.spec.forces || kForcesBus >= buses) return;
  std::string f = "controller,bus,visit,station,volume_cost,force,lo,hi,representative,p05,p50,p95\n";
  const int n = schedule.stations();
  for (const auto& c : run.controllers) {
    for (int p = 0; p + 1 < visits; ++p) {
      const int j = p % n;
      const SegmentRanges& r = schedule.ranges(j);
      const Forces& rep = c.representative[static_cast<size_t>(kForcesBus) * static_cast<size_t>(visits) + static_cast<size_t>(p)].u;
      for (int which = 0; which < 3; ++which) {
        auto pick = [which](const Forces& u) { return which == 0 ? u.hold : (which == 1 ? u.signal : u.cruise); };
        const Range& range = which == 0 ? r.hold : (which == 1 ? r.signal : r.cruise);
        std::vector<double> over;
        for (const auto& seed : c.bus_forces) over.push_back(pick(seed[static_cast<size_t>(p)]));
        f += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", c.name, kForcesBus, p, j,
                         g(schedule.scenario().stations[static_cast<size_t>(j)].volume_cost),
                         which == 0 ? "hold" : (which == 1 ? "signal" : "cruise"), g(range.lo), g(range.hi),
                         g(pick(rep)), g(quantile(over, 0.05)), g(quantile(over, 0.5)), g(quantile(over, 0.95)));
      }
    }
  }
  write_file_atomic(dir / "forces_bus9.csv", f);
}

std::string claim_kind(Claim::Kind k) {
  switch (k) {
    case Claim::Kind::Above: return "above";
    case Claim::Kind::Below: return "below";
    case Claim::Kind::UpTo: return "up_to";
    case Claim::Kind::About: return "about";
  }
  return "";
}

void write_summary_files(const std::vector<detail::ExperimentRun>& runs, const fs::path& out) {
  std::string ex =
      "experiment,title,scenario,scenario_hash,seeds,first_seed,representative_seed,proposed,"
      "representative_peak\n";
  std::string claims =
      "experiment,controller,model,claim,kind,schedule_bound,headway_bound,median_peak_schedule,"
      "median_peak_headway,representative_peak_schedule,representative_peak_headway,holds_median,"
      "holds_representative,seeds_holding\n";
  for (const auto& run : runs) {
    const size_t rep = run.representative;
    ex += fmt::format("{},\"{}\",{},{},{},{},{},{},{}\n", run.spec.id, run.spec.title, run.spec.scenario,
                      run.scenario_hash, run.seeds.size(), run.seeds.front(), run.seeds[rep],
                      run.controllers[run.proposed].name, g(run.peak(run.proposed, rep)));
    for (size_t c = 0; c < run.controllers.size(); ++c) {
      const auto& cr = run.controllers[c];
      if (cr.claim.text.empty()) continue;
      const double me = median_interval(run.column(c, 0)).mean;
      const double md = median_interval(run.column(c, 1)).mean;
      const Measures& rm = cr.measures[rep];
      int holding = 0;
      for (const Measures& m : cr.measures) holding += cr.claim.holds(m[0], m[1]);
      claims += fmt::format("{},{},{},\"{}\",{},{},{},{},{},{},{},{},{},{}\n", run.spec.id, cr.name, cr.model,
                            cr.claim.text, claim_kind(cr.claim.kind), g(cr.claim.schedule), g(cr.claim.headway),
                            g(me), g(md), g(rm[0]), g(rm[1]), cr.claim.holds(me, md) ? 1 : 0,
                            cr.claim.holds(rm[0], rm[1]) ? 1 : 0, holding);
    }
  }
  write_file_atomic(out / "experiments.csv", ex);
  write_file_atomic(out / "claims.csv", claims);

  std::string vc = "station,table2,table3,table4\n";
  const Scenario t2 = load_scenario("beijing-line-16");
  const Scenario t3 = load_scenario("beijing-line-16-volume");
  const Scenario t4 = load_scenario("beijing-line-16-high-volume");
  for (int j = 0; j < t2.station_count(); ++j) {
    const auto q = [j](const Scenario& s) { return g(s.stations[static_cast<size_t>(j)].volume_cost); };
    vc += fmt::format("{},{},{},{}\n", j + 1, q(t2), q(t3), q(t4));
  }
  write_file_atomic(out / "volume_cost.csv", vc);
}

// ---- Figures ---------------------------------------------------------------------------

std::string tail(const std::string& text, size_t lines) {
  if (text.empty()) return text;  // an empty log (substr(1) would throw)
  size_t pos = text.size();
  for (size_t n = 0; n <= lines && pos > 0; ++n) {
    const size_t nl = text.rfind('\n', pos - 1);
    if (nl == std::string::npos) return text;
    pos = nl;
  }
  return text.substr(pos + 1);
}

// Draws the figures; returns "" when every one was drawn, else why not. Throws Error
// when plot.py itself fails.
std::string draw_figures(const ReproduceOptions& o, const fs::path& out) {
  const std::string python = reproduce_python(o);
  if (o.plot_script.empty() || !fs::exists(o.plot_script)) {
    return fmt::format("the plotting script figures/plot.py was not found{}; pass --plot-script FILE",
                       o.plot_script.empty() ? "" : " at " + o.plot_script.string());
  }
  if (run_command(shell_quote(python) + " -c 'import matplotlib, numpy' >/dev/null 2>&1") != 0) {
    return fmt::format(
        "matplotlib (with numpy) is not available to {}; install it with `apt-get install python3-matplotlib` "
        "(Debian/Ubuntu), or choose a python that has it with --python; then draw the figures with `{} {} {}`",
        python, python, o.plot_script.string(), out.string());
  }
  fs::create_directories(out / "figures");
  const fs::path log = out / "figures" / "plot.log";
  const int status = run_command(shell_quote(python) + " " + shell_quote(o.plot_script.string()) +
                                 fmt::format(" --jobs {} ", std::max(1, o.workers)) + shell_quote(out.string()) +
                                 " >" + shell_quote(log.string()) + " 2>&1");
  if (status != 0) {
    std::string text;
    try {
      text = read_file(log);
    } catch (const Error&) {
    }
    throw Error(fmt::format("{} failed (exit status {}); the CSV files and report.md were written. Its last "
                            "lines ({}):\n{}",
                            o.plot_script.string(), status, log.string(), tail(text, 12)));
  }
  std::vector<std::string> missing;
  for (const auto& f : detail::figure_specs())
    for (const char* ext : {".png", ".svg"})
      if (!fs::exists(out / "figures" / (f.stem + ext))) missing.push_back(f.stem + ext);
  if (missing.empty()) return "";
  std::string m = "plot.py did not draw:";
  for (const auto& x : missing) m += " " + x;
  return m;
}

// A private temporary directory, removed with the object (`make` false: none).
struct ScratchDir {
  fs::path path;
  explicit ScratchDir(bool make) {
    if (!make) return;
    std::string templ = (fs::temp_directory_path() / "debunch-rank-XXXXXX").string();
    if (::mkdtemp(templ.data()) == nullptr) throw Error("cannot create a temporary directory in " + fs::temp_directory_path().string());
    path = templ;
  }
  ~ScratchDir() {
    std::error_code ec;
    if (!path.empty()) fs::remove_all(path, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
};

}  // namespace

ReproduceResult reproduce(const ReproduceOptions& options, const ReproduceCallback& progress) {
  const Stopwatch start;
  const Reporter report(progress);
  ReproduceOptions o = options;
  if (o.seeds < 0) throw Error("--seeds must be at least 1");
  if (o.episodes < 0) throw Error("--episodes must be at least 1");
  if (o.workers < 0) throw Error("--workers must not be negative");
  if (o.seeds == 0) o.seeds = o.quick ? 5 : 100;
  if (o.episodes == 0) o.episodes = o.quick ? 60 : 2000;
  if (o.workers == 0) o.workers = parallel::default_threads(0);
  // Under MPI every rank does the same steps (the training and the sensitivity sweeps are
  // shared out, parallel.hpp); rank 0 writes --out, the others a scratch directory.
  const ScratchDir scratch(!parallel::root());
  if (!parallel::root()) {
    o.out = scratch.path;
    o.figures = false;
  }

  ReproduceResult result;
  const Scenario training = load_scenario(kTrainingScenario);
  const std::string training_hash = scenario_hash(training);

  // Models: reused ones are checked before anything long starts.
  Stopwatch t;
  std::vector<detail::ModelRun> models;
  if (!o.models.empty()) {
    report({"models", "checking the models in " + o.models.string(), 0.0, -1.0, true});
    models = reuse_models(o.models, training_hash);
    for (const auto& m : models) {
      const fs::path dir = o.out / "models" / m.spec.name;
      if (fs::exists(dir / "model.json") && fs::equivalent(dir / "model.json", m.source)) continue;
      write_file_atomic(dir / "model.json", read_file(m.source));
      if (!m.rewards.empty()) write_file_atomic(dir / "rewards.csv", rewards_csv(m.rewards));
    }
    report({"models", fmt::format("reusing {} models from {}", models.size(), o.models.string()), 1.0, 0.0, true});
  } else {
    models = train_models(training, o.episodes, o.workers, o.train_seed, o.out, report);
  }
  result.timings.push_back(t.done("models"));
  for (const auto& m : models)
    if (m.trained) result.timings.push_back({"  train " + m.spec.name, m.seconds, m.cpu_seconds});
  for (const auto& m : models)
    if (!m.rewards.empty()) write_file_atomic(o.out / ("rewards_" + m.spec.name + ".csv"), rewards_csv(m.rewards));

  // Experiments, every controller on the same draws.
  std::vector<uint64_t> seeds;
  seeds.reserve(static_cast<size_t>(std::max(o.seeds, 0)));
  for (int s = 0; s < o.seeds; ++s) seeds.push_back(o.first_seed + static_cast<uint64_t>(s));
  const std::vector<ExperimentSpec> specs = reproduce_experiments();
  std::vector<detail::ExperimentRun> runs;
  t = Stopwatch();
  std::atomic<int64_t> done{0};
  const int64_t total = static_cast<int64_t>(seeds.size() * specs.size());
  report({"evaluate", fmt::format("running {} experiments on {} seeds each", specs.size(), seeds.size()), 0.0,
          -1.0, true});
  for (const ExperimentSpec& spec : specs) {
    const auto te = Clock::now();
    const std::string label = spec.id == "k" ? std::string("k (M1 ... M5)") : "Section " + spec.id;
    runs.push_back(detail::run_experiment(spec, models, seeds, o.workers, [&] {
      const double f = static_cast<double>(++done) / static_cast<double>(total);
      const double el = since(t.wall);
      report({"evaluate", fmt::format("evaluating {} ({}): {} controllers", label, spec.scenario, spec.entries.size()),
              f, el / f * (1.0 - f), false});
    }));
    runs.back().seconds = since(te);
    report({"evaluate", fmt::format("{} done in {:.1f} s", label, runs.back().seconds),
            static_cast<double>(done) / static_cast<double>(total), -1.0, true});
  }
  result.timings.push_back(t.done("evaluate"));
  for (const auto& r : runs) result.timings.push_back({"  experiment " + r.spec.id, r.seconds, -1.0});

  // Beyond the paper: the sensitivity sweeps (experiments_sensitivity.cpp).
  t = Stopwatch();
  report({"sensitivity", "sweeping volume cost, desired speed and signals", 0.0, -1.0, true});
  const std::vector<detail::SensitivityRun> sensitivity =
      detail::run_sensitivity(models, seeds, o.quick, o.workers, [&](const std::string& label, double f) {
        report({"sensitivity", label + " swept", f, -1.0, f >= 1.0});
      });
  result.timings.push_back(t.done("sensitivity"));

  t = Stopwatch();
  for (const auto& r : runs) write_experiment_files(r, o.out / r.spec.dir());
  write_summary_files(runs, o.out);
  detail::write_sensitivity_files(sensitivity, o.out);
  result.timings.push_back(t.done("write CSV files"));

  // Beyond the paper (model.md §9): every controller on the passenger scenarios, with files of
  // their own under passengers/ (the paper's files above are unchanged by it).
  t = Stopwatch();
  std::vector<detail::ExperimentRun> riders;
  report({"passengers", "running the passenger scenarios (model.md §9, beyond the paper)", 0.0, -1.0, true});
  for (const ExperimentSpec& spec : passenger_experiments()) {
    riders.push_back(detail::run_experiment(spec, models, seeds, o.workers, {}));
    const detail::ExperimentRun& r = riders.back();
    const fs::path dir = o.out / "passengers" / spec.id;
    write_experiment_files(r, dir);
    const uint64_t seed = r.seeds[r.representative];
    std::string waits = "controller,wait\n";
    for (const auto& c : r.controllers)
      for (double w : rider_waits(*r.schedule, seed, c.representative)) waits += c.name + "," + g(w) + "\n";
    write_file_atomic(dir / "waits.csv", waits);
  }
  result.timings.push_back(t.done("passengers"));

  // Figures: stale ones of an earlier run in the same directory go first.
  t = Stopwatch();
  for (const auto& f : detail::figure_specs())
    for (const char* ext : {".png", ".svg"}) fs::remove(o.out / "figures" / (f.stem + ext));
  for (const char* f : {"passengers_load", "passengers_waits"})
    for (const char* ext : {".png", ".svg"}) fs::remove(o.out / "figures" / (std::string(f) + ext));
  bool sensitivity_figures = false;
  if (o.figures) {
    report({"figures", "drawing the figures (figures/plot.py)", 0.0, -1.0, true});
    std::string failure;
    try {
      result.figures_message = draw_figures(o, o.out);
      sensitivity_figures = result.figures_message.empty() &&
                            detail::draw_sensitivity_figures(sensitivity, reproduce_python(o), o.plot_script.parent_path() / "sweep.py",
                                                             o.out)
                                .empty();
    } catch (const Error& e) {
      failure = e.what();
      result.figures_message = "plot.py failed";
    }
    result.figures_drawn = result.figures_message.empty();
    result.timings.push_back(t.done("figures"));
    if (!failure.empty()) {
      // Still write the report (without figures) before failing.
      detail::ReportInput in{&o, o.seeds, o.episodes, o.workers, &models, &runs, training_hash, &result.timings,
                             false, result.figures_message, {}, &riders};
      write_file_atomic(o.out / "report.md",
                        detail::report_markdown(in) + detail::sensitivity_markdown(sensitivity, false));
      throw Error(failure);
    }
    report({"figures", result.figures_drawn ? "figures drawn" : "figures not drawn", 1.0, 0.0, true});
  } else {
    result.figures_message = "--no-figures was given";
  }

  // The report.
  t = Stopwatch();
  result.headline = detail::headline_table(runs);
  result.disagreements = detail::disagreements(runs, o.quick);
  std::vector<std::string> present;
  for (const auto& f : detail::figure_specs())
    if (fs::exists(o.out / "figures" / (f.stem + ".png"))) present.push_back("figures/" + f.stem + ".png");
  result.timings.push_back(start.done("total"));
  for (const char* f : {"passengers_load", "passengers_waits"})
    if (fs::exists(o.out / "figures" / (std::string(f) + ".png"))) present.push_back(std::string("figures/") + f + ".png");
  detail::ReportInput in{&o, o.seeds, o.episodes, o.workers, &models, &runs, training_hash, &result.timings,
                         result.figures_drawn, result.figures_message, present, &riders};
  result.report = o.out / "report.md";
  write_file_atomic(result.report,
                    detail::report_markdown(in) + detail::sensitivity_markdown(sensitivity, sensitivity_figures));
  result.timings.pop_back();
  result.timings.push_back(t.done("report"));
  result.timings.push_back(start.done("total"));
  std::string timing = "phase,seconds,cpu_seconds\n";
  for (const auto& p : result.timings) {
    std::string name = p.phase;
    name.erase(0, name.find_first_not_of(' '));
    timing += fmt::format("{},{:.3f},{}\n", name, p.seconds, p.cpu_seconds >= 0 ? fmt::format("{:.3f}", p.cpu_seconds) : "");
  }
  write_file_atomic(o.out / "timing.csv", timing);
  return result;
}

}  // namespace debunch
