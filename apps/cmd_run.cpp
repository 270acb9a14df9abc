// `debunch simulate` and `debunch evaluate` (model.md §6).
#include <fmt/format.h>

#include <filesystem>
#include <memory>
#include <utility>

#include "commands.hpp"
#include "debunch/eval/bounds.hpp"
#include "debunch/control/controllers.hpp"
#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/common/parallel.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace fs = std::filesystem;

namespace debunch::cli {


void add_common(CLI::App* cmd, Common& c) {
  std::string names;
  for (const auto& n : builtin_scenario_names()) names += (names.empty() ? "" : ", ") + n;
  cmd->add_option("--scenario", c.scenario, "Built-in scenario name or TOML file (built in: " + names + ")")
      ->capture_default_str();
  cmd->add_option("--seed", c.seed, "Random seed (draws depend on seed, bus and visit only)")
      ->capture_default_str()
      ->check(debunch::cli::non_negative_seed());
  add_max_visits_option(*cmd, c.max_visits);
  cmd->add_option("--out", c.out, "Output directory")->capture_default_str();
  cmd->add_option("--downstream,-k", c.downstream,
                  "Downstream buses k in the weighted headway deviation (Eq. 9-10); a drl "
                  "model uses its own")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  add_controller_options(*cmd, c.controller);
}

Scenario load_scenario(const Common& c) { return debunch::load_scenario(c.scenario, ScenarioLimits{c.max_visits}); }

ControllerOptions controller_options(const Common& c) { return c.controller; }

std::string controller_list() {
  std::string names;
  for (const auto& n : controller_names()) names += (names.empty() ? "" : ", ") + n;
  return names + ", drl-robust (the shipped model, no --model)";
}

// The names of a --controllers list; empty items are skipped ("none,,headway").
std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  for (std::string& item : split_list(s))
    if (!item.empty()) out.push_back(std::move(item));
  return out;
}

void add_max_visits_option(CLI::App& cmd, long long& max_visits) {
  cmd.add_option("--max-visits", max_visits,
                 "Refuse scenarios with more visits per run, buses x (loops x stations + 1); a visit "
                 "takes about 150 bytes of memory (the limit stops bad files; raise it for big "
                 "lines)")
      ->capture_default_str()
      ->check(CLI::Range(1LL, kMaxVisitsAllowed));
}

void register_simulate(CLI::App& app) {
  auto c = std::make_shared<Common>();
  c->out = "out/simulate";
  auto controller = std::make_shared<std::string>("none");
  auto trace_file = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "simulate", "Simulate one run and write DIR/visits.csv and DIR/summary.json");
  add_common(cmd, *c);
  cmd->add_option("--controller,-c", *controller,
                  "Controller: " + controller_list())
      ->capture_default_str();
  cmd->add_option("--trace", *trace_file,
                  "Replay this disturbance trace (CSV bus,visit,delay,demand_noise) instead of "
                  "drawing from the seed");
  cmd->callback([c, controller, trace_file] {
    const Scenario scenario = load_scenario(*c);
    const Schedule schedule(scenario);
    check_model_files({*controller}, controller_options(*c));
    const NamedController named = make_controller(*controller, controller_options(*c));
    Trace trace = trace_file->empty() ? DisturbanceModel(schedule).sample(c->seed)
                                      : load_trace(*trace_file, scenario);
    trace.rider_seed = c->seed;  // model.md §9: the rider streams follow --seed, replayed or not
    auto ctl = named.make();
    SimulationOptions base;
    base.downstream = c->downstream;
    const SimulationOptions opts = options_for(*ctl, base);
    Simulation sim(schedule, opts);
    run(sim, trace, *ctl);
    const Measures m = measure(schedule, sim.records());
    RunInfo info{scenario.name, scenario_hash(scenario), named.name, c->seed, opts.downstream};
    info.passengers = scenario.passengers.has_value();
    if (!trace_file->empty() && scenario.delay.correlation != 0) {
      info.correlation_not_applied = scenario.delay.correlation;  // model.md §2.3: the trace's own delays
      fmt::print("note: the trace carries its own delays; [disturbance.delay].correlation = {} is not applied\n",
                 format_double(scenario.delay.correlation));
    }
    const fs::path dir = c->out;
    write_file_atomic(dir / "visits.csv", visits_csv(schedule, sim.records()));
    write_file_atomic(dir / "summary.json", summary_json(info, m));
    fmt::print("{} on {} (seed {}): max |e| {:.1f} s, max |d| {:.1f} s, RMS e {:.1f} s, "
               "RMS d {:.1f} s, total cost {:.1f}\nwrote {} and {}\n",
               named.name, scenario.name, c->seed, m[measure_index("max_abs_schedule_deviation")],
               m[measure_index("max_abs_headway_deviation")], m[measure_index("rms_schedule_deviation")],
               m[measure_index("rms_headway_deviation")], m[measure_index("total_cost")],
               (dir / "visits.csv").string(), (dir / "summary.json").string());
  });
}

void register_evaluate(CLI::App& app) {
  auto c = std::make_shared<Common>();
  c->out = "out/evaluate";
  auto list = std::make_shared<std::string>("none,schedule,headway");
  auto seeds = std::make_shared<int>(100);
  auto threads = std::make_shared<int>(0);
  auto backend = std::make_shared<std::string>("abstract");
  auto sumo_flags = std::make_shared<SumoFlags>();
  CLI::App* cmd = app.add_subcommand(
      "evaluate",
      "Evaluate controllers over many seeds on the same draws; print the table and write "
      "DIR/evaluation.csv, DIR/evaluation_seeds.csv and DIR/evaluation.md");
  add_common(cmd, *c);
  cmd->add_option("--controllers,-c", *list, "Comma-separated controllers: " + controller_list())
      ->capture_default_str();
  cmd->add_option("--seeds,-S", *seeds, "Number of seeds: SEED, SEED+1, ...")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--threads", *threads, "Worker threads (0: all hardware threads); with --backend sumo, "
                                         "SUMO processes at a time")
      ->capture_default_str();
  cmd->add_option("--backend", *backend,
                  "abstract: the corridor of model.md §2; sumo: every run in SUMO, as separate processes "
                  "(docs/sumo.md; network in OUT/sumo)")
      ->capture_default_str()
      ->check(CLI::IsMember({"abstract", "sumo"}));
  add_sumo_options(cmd, *sumo_flags);
  cmd->callback([c, list, seeds, threads, backend, sumo_flags] {
    const Scenario scenario = load_scenario(*c);
    const Schedule schedule(scenario);
    const ControllerOptions options = controller_options(*c);
    std::vector<NamedController> controllers;
    check_model_files(split(*list), options);
    for (const auto& name : split(*list)) controllers.push_back(make_controller(name, options));
    if (controllers.empty()) throw Error("--controllers: give at least one controller");
    std::vector<uint64_t> seed_list;
    for (int s = 0; s < *seeds; ++s) seed_list.push_back(c->seed + static_cast<uint64_t>(s));
    if (*backend == "sumo") {
      evaluate_sumo(*c, split(*list), seed_list, *threads, *sumo_flags);
      return;
    }
    SimulationOptions base;
    base.downstream = c->downstream;
    const Evaluation ev = evaluate(schedule, controllers, seed_list, base, *threads);
    const std::string md = evaluation_markdown(ev, scenario.name);
    const fs::path dir = c->out;
    if (!parallel::root()) return;  // under MPI, rank 0 writes
    write_file_atomic(dir / "evaluation.csv", evaluation_csv(ev));
    write_file_atomic(dir / "evaluation_seeds.csv", evaluation_seeds_csv(ev));
    write_file_atomic(dir / "evaluation.md", md);
    fmt::print("{}\nwrote {}/evaluation.csv, evaluation_seeds.csv, evaluation.md\n", md,
               dir.string());
  });
}

void register_bound(CLI::App& app) {
  auto c = std::make_shared<Common>();
  c->out = "out/bound";
  auto list = std::make_shared<std::string>("none,schedule,headway,mpc");
  CLI::App* cmd = app.add_subcommand(
      "bound",
      "The clairvoyant bound for one seed: the least total cost any controller could reach "
      "knowing every delay in advance, beside causal controllers on the same draws; writes "
      "DIR/bound.csv");
  add_common(cmd, *c);
  cmd->add_option("--controllers,-c", *list, "Causal controllers to compare: " + controller_list())
      ->capture_default_str();
  cmd->callback([c, list] {
    const Scenario scenario = load_scenario(*c);
    const Schedule schedule(scenario);
    const ControllerOptions options = controller_options(*c);
    check_model_files(split(*list), options);
    const Trace trace = DisturbanceModel(schedule).sample(c->seed);
    SimulationOptions base;
    base.downstream = c->downstream;
    std::vector<NamedController> controllers;
    for (const auto& name : split(*list)) controllers.push_back(make_controller(name, options));
    const std::vector<BoundRow> rows = bound_table(schedule, trace, controllers, base);
    fmt::print("{}, seed {}, k = {}: total cost (model.md §2.6)\n", scenario.name, c->seed,
               c->downstream);
    for (const BoundRow& r : rows) {
      fmt::print("  {:<14} {:>12.1f}{}\n", r.controller, r.total_cost,
                 &r == &rows.back() ? "  (knows every delay; bus order fixed)" : "");
    }
    write_file_atomic(fs::path(c->out) / "bound.csv", bound_csv(rows));
  });
}

}  // namespace debunch::cli
