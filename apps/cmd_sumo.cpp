// `debunch sumo` and `debunch evaluate --backend sumo` (docs/sumo.md): the
// controllers in SUMO. Built without SUMO, the command says how to install it.
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <span>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/eval/evaluation.hpp"
#include "debunch/common/io.hpp"
#include "debunch/common/parallel_for.hpp"
#include "debunch/eval/output.hpp"
#ifdef DEBUNCH_HAVE_SUMO
#include "debunch/sumo/sumo_corridor.hpp"
#endif

namespace fs = std::filesystem;

namespace debunch::cli {

namespace {

#ifndef DEBUNCH_HAVE_SUMO
[[noreturn]] void no_sumo() {
  throw Error(
      "this debunch was built without SUMO. Install it (Debian 12: apt-get install sumo sumo-tools, as "
      "scripts/setup.sh does), then configure and build again: CMake finds it with find_package(SUMO CONFIG)");
}
#endif

#ifdef DEBUNCH_HAVE_SUMO
// "calibrated the free bus speeds in 3 rounds (worst segment 4.10%, 1.62%, 0.71%): ..."
void print_calibration(const sumo::Calibration& cal, const fs::path& file) {
  std::string rounds;
  for (double e : cal.round_max_error) rounds += (rounds.empty() ? "" : ", ") + fmt::format("{:.2f}%", 100 * e);
  fmt::print("calibrated the free bus speeds in {} rounds of {} uncontrolled runs (worst segment per round: {}): "
             "mean uncontrolled run time within {:.2f}% of the abstract corridor's r_j + E[w_j] per segment (at most; target {:.1f}%), {:.2f}% over "
             "the loop, sampling error {:.2f}%; wrote {}\n",
             cal.rounds, cal.seeds, rounds, 100 * cal.max_relative_error, 100 * sumo::kCalibrationTolerance,
             100 * cal.mean_relative_error, 100 * cal.sampling_error, file.string());
}

// One line on stderr per calibration round (at most --calibration-rounds lines).
sumo::CalibrationProgress calibration_progress(const std::string& scenario) {
  return [scenario](int round, int rounds, double worst) {
    fmt::print(stderr, "calibrating the free bus speeds of {}: round {} of at most {}, worst segment {:.2f}%\n",
               scenario, round, rounds, 100 * worst);
    std::fflush(stderr);
  };
}

// `self` with `args` as a child process, its output to `log`; waits and returns its exit
// code (-1: killed or not run). The child is killed when this thread ends (an interrupted
// parent leaves no run behind), unlike a shell's child started by system().
int run_child(const fs::path& self, const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> all = {self.string()};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = getpid();
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    sumo::end_with_parent(parent);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) std::_Exit(127);
    dup2(fd, 1);
    dup2(fd, 2);
    execv(argv[0], argv.data());
    std::_Exit(127);
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}
#endif

// Reads `field` of a run's summary.json as a number.
double summary_number(const nlohmann::json& j, const std::string& field, const fs::path& file) {
  if (!j.contains(field) || !j.at(field).is_number()) throw Error(file.string() + ": no number \"" + field + "\"");
  return j.at(field).get<double>();
}

}  // namespace

void add_sumo_options(CLI::App* cmd, SumoFlags& f) {
  cmd->add_option("--net", f.net, "Directory of the SUMO network (default OUT/sumo); generated and calibrated "
                                  "when it does not hold this scenario's");
  cmd->add_option("--step", f.step, "SUMO step length, s")->capture_default_str()->check(CLI::Range(0.05, 5.0));
  cmd->add_option("--calibration-rounds", f.rounds, "Calibration rounds of the free bus speeds (at most)")
      ->capture_default_str()
      ->check(CLI::Range(1, 20));
  cmd->add_option("--calibration-seeds", f.seeds, "Uncontrolled runs per calibration round")
      ->capture_default_str()
      ->check(CLI::Range(1, 50));
  cmd->add_option("--time-to-teleport", f.time_to_teleport,
                  "SUMO's --time-to-teleport, s (< 0: never, the default): a bus teleported past its stop ends "
                  "the run (exit 3)")
      ->capture_default_str();
}

void register_sumo(CLI::App& app) {
  auto c = std::make_shared<Common>();
  c->out = "out/sumo";
  auto controller = std::make_shared<std::string>("none");
  auto flags = std::make_shared<SumoFlags>();
  CLI::App* cmd = app.add_subcommand(
      "sumo",
      "Run one controller in SUMO (microscopic traffic, real signal phases, cross traffic) and write "
      "DIR/visits.csv and DIR/summary.json like simulate; the network goes to DIR/sumo/ (docs/sumo.md)");
  add_common(cmd, *c);
  cmd->add_option("--controller,-c", *controller, "Controller: " + controller_list())->capture_default_str();
  add_sumo_options(cmd, *flags);
  cmd->callback([c, controller, flags] {
#ifndef DEBUNCH_HAVE_SUMO
    (void)c, (void)controller, (void)flags;
    no_sumo();
#else
    const Scenario scenario = load_scenario(*c);
    const Schedule schedule(scenario);
    check_model_files({*controller}, controller_options(*c));
    const NamedController named = make_controller(*controller, controller_options(*c));
    const fs::path dir = c->out;
    const fs::path net_dir = flags->net.empty() ? dir / "sumo" : fs::path(flags->net);
    const sumo::Prepared prep = sumo::prepare(schedule, net_dir, flags->step, flags->rounds, flags->seeds,
                                              static_cast<int>(std::max(1U, std::thread::hardware_concurrency())),
                                              calibration_progress(scenario.name));
    if (prep.calibrated) print_calibration(prep.calibration, net_dir / "calibration.json");
    Trace trace = DisturbanceModel(schedule).sample(c->seed);  // the demand noise of the seed
    auto ctl = named.make();
    SimulationOptions base;
    base.downstream = c->downstream;
    const SimulationOptions opts = options_for(*ctl, base);
    sumo::SumoRunOptions run;
    run.seed = c->seed;
    run.step = flags->step;
    run.speed = prep.calibration.speed;
    run.work = dir;
    run.time_to_teleport = flags->time_to_teleport;
    sumo::SumoCorridor corridor(schedule, prep.network, prep.files, opts, run);
    corridor.reset(trace);
    try {
      drive(corridor, *ctl);
    } catch (const RunFailed& e) {  // SUMO missed a stop, or jammed: the visits made so far, then exit 3
      const std::span<const int> made = corridor.last_visits();
      write_file_atomic(dir / "visits.csv",
                        visits_csv(schedule, corridor.records(), std::vector<int>(made.begin(), made.end())));
      throw RunFailed(std::string(e.what()) + "; wrote the visits made so far to " + (dir / "visits.csv").string());
    }
    const sumo::SumoMeasures sm = corridor.finish();
    const Measures m = measure(schedule, corridor.records());
    RunInfo info{scenario.name, scenario_hash(scenario), named.name, c->seed, opts.downstream};
    info.passengers = scenario.passengers.has_value();  // model.md §9's measures, as simulate writes them
    auto summary = nlohmann::ordered_json::parse(summary_json(info, m));
    summary["backend"] = "sumo";
    summary["sumo_step"] = flags->step;
    summary["mean_cross_street_delay"] = sm.mean_cross_street_delay;
    summary["mean_along_delay"] = sm.mean_along_delay;
    summary["cross_vehicles"] = sm.cross_vehicles;
    summary["teleports"] = sm.teleports;
    summary["simulated_seconds"] = sm.simulated_seconds;
    write_file_atomic(dir / "visits.csv", visits_csv(schedule, corridor.records()));
    write_file_atomic(dir / "summary.json", summary.dump(2) + "\n");
    fmt::print("{} on {} in SUMO (seed {}): max |e| {:.1f} s, max |d| {:.1f} s, RMS e {:.1f} s, RMS d {:.1f} s, "
               "total cost {:.1f}, cross-street delay {:.1f} s per car\nwrote {} and {}\n",
               named.name, scenario.name, c->seed, m[measure_index("max_abs_schedule_deviation")],
               m[measure_index("max_abs_headway_deviation")], m[measure_index("rms_schedule_deviation")],
               m[measure_index("rms_headway_deviation")], m[measure_index("total_cost")], sm.mean_cross_street_delay,
               (dir / "visits.csv").string(), (dir / "summary.json").string());
#endif
  });
}

bool have_sumo() {
#ifdef DEBUNCH_HAVE_SUMO
  return true;
#else
  return false;
#endif
}

void require_sumo() {
#ifndef DEBUNCH_HAVE_SUMO
  no_sumo();
#endif
}

// Seeds and controllers as separate `debunch sumo` processes (libsumo runs one simulation
// per process), `threads` at a time, on one network prepared here first.
SumoEvaluation run_sumo_evaluation(const Common& c, const std::vector<std::string>& names,
                                   const std::vector<uint64_t>& seeds, int threads, const SumoFlags& flags) {
#ifndef DEBUNCH_HAVE_SUMO
  (void)c, (void)names, (void)seeds, (void)threads, (void)flags;
  no_sumo();
#else
  const Scenario scenario = load_scenario(c);
  const Schedule schedule(scenario);
  const fs::path dir = c.out;
  const fs::path net_dir = flags.net.empty() ? dir / "sumo" : fs::path(flags.net);
  const int hardware = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  const sumo::Prepared prep =
      sumo::prepare(schedule, net_dir, flags.step, flags.rounds, flags.seeds, threads > 0 ? threads : hardware,
                    calibration_progress(scenario.name));
  if (prep.calibrated) print_calibration(prep.calibration, net_dir / "calibration.json");
  const fs::path self = fs::read_symlink("/proc/self/exe");
  struct Job {
    size_t controller, seed;
    fs::path out;
  };
  std::vector<Job> jobs;
  for (size_t k = 0; k < names.size(); ++k)
    for (size_t s = 0; s < seeds.size(); ++s)
      jobs.push_back({k, s, dir / "runs" / names[k] / ("seed-" + std::to_string(seeds[s]))});
  auto arguments = [&](const Job& job) {
    std::vector<std::string> a = {"sumo", "--scenario", c.scenario, "--controller", names[job.controller],
                                  "--seed", std::to_string(seeds[job.seed]), "--out", job.out.string(),
                                  "--net", net_dir.string(), "--step", format_double(flags.step),
                                  "--downstream", std::to_string(c.downstream),
                                  "--gain", format_double(c.controller.headway_gain),
                                  "--backward-gain", format_double(c.controller.backward_gain),
                                  "--two-way-gain", format_double(c.controller.two_way_gain),
                                  "--horizon", std::to_string(c.controller.mpc_horizon),
                                  "--max-visits", std::to_string(c.max_visits),
                                  "--time-to-teleport", format_double(flags.time_to_teleport)};
    if (is_learned(names[job.controller]))  // a model given to any other controller is refused
      for (const std::string& m : c.controller.model_args) a.insert(a.end(), {"--model", m});
    return a;
  };
  const int workers = std::max(1, std::min<int>(threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency()),
                                                static_cast<int>(jobs.size())));
  std::mutex failed_mutex;
  std::string failed;
  int failed_rc = 0;
  parallel_for(jobs.size(), workers, [&](size_t k, int) {
    fs::create_directories(jobs[k].out.parent_path());
    const int rc = run_child(self, arguments(jobs[k]), jobs[k].out.string() + ".log");
    if (rc != 0) {
      const std::lock_guard<std::mutex> lock(failed_mutex);
      if (failed.empty()) failed = jobs[k].out.string() + ".log", failed_rc = rc;
    }
  });
  if (!failed.empty()) {
    // Exit 3 of a run (a missed stop, a jam: RunFailed) is this command's too, with its message.
    std::string last;
    {
      std::istringstream in(read_file(failed));
      for (std::string line; std::getline(in, line);)
        if (line.rfind("debunch: ", 0) == 0) last = line.substr(9);
    }
    if (failed_rc == 3) throw RunFailed((last.empty() ? "a SUMO run failed" : last) + " (see " + failed + ")");
    throw Error("a SUMO run failed (exit " + std::to_string(failed_rc) + "); see " + failed);
  }
  SumoEvaluation out;
  out.calibration_max_error = prep.calibration.max_relative_error;
  out.calibration_mean_error = prep.calibration.mean_relative_error;
  out.runs = jobs.size();
  out.workers = workers;
  out.cross_street_delay.assign(names.size(), 0.0);
  Evaluation& ev = out.evaluation;
  ev.controllers = names;
  ev.seeds = seeds;
  ev.measures.assign(names.size(), std::vector<Measures>(seeds.size()));
  ev.noise_floor = noise_floor(schedule);
  ev.measure_count = measure_count(scenario);  // model.md §7's, and model.md §9's in passenger mode
  std::string extra = "controller,seed,mean_cross_street_delay,mean_along_delay,teleports\n";
  for (const Job& job : jobs) {
    const fs::path file = job.out / "summary.json";
    const auto j = nlohmann::json::parse(read_file(file));
    Measures& m = ev.measures[job.controller][job.seed];
    for (size_t i = 0; i < ev.measure_count; ++i) m[i] = summary_number(j, std::string(measure_name(i)), file);
    extra += csv_field(names[job.controller]) + "," + std::to_string(seeds[job.seed]) + "," +
             format_double(summary_number(j, "mean_cross_street_delay", file)) + "," +
             format_double(summary_number(j, "mean_along_delay", file)) + "," +
             format_double(summary_number(j, "teleports", file)) + "\n";
    out.cross_street_delay[job.controller] +=
        summary_number(j, "mean_cross_street_delay", file) / static_cast<double>(seeds.size());
  }
  out.scenario = scenario.name;
  out.markdown = evaluation_markdown(ev, scenario.name + " (SUMO)");
  const std::string& md = out.markdown;
  write_file_atomic(dir / "evaluation.csv", evaluation_csv(ev));
  write_file_atomic(dir / "evaluation_seeds.csv", evaluation_seeds_csv(ev));
  write_file_atomic(dir / "evaluation.md", md);
  write_file_atomic(dir / "sumo_seeds.csv", extra);
  return out;
#endif
}

void evaluate_sumo(const Common& c, const std::vector<std::string>& names, const std::vector<uint64_t>& seeds,
                   int threads, const SumoFlags& flags) {
  const SumoEvaluation r = run_sumo_evaluation(c, names, seeds, threads, flags);
  fmt::print("{}\nwrote {}/evaluation.csv, evaluation_seeds.csv, evaluation.md, sumo_seeds.csv ({} SUMO runs, {} "
             "at a time)\n",
             r.markdown, c.out, r.runs, r.workers);
}

}  // namespace debunch::cli
