// `debunch import-gtfs` (model.md §10), `debunch import-avl` and `debunch plot-line`.
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.hpp"
#include "debunch/common/error.hpp"
#include "debunch/gtfs/avl.hpp"
#include "debunch/gtfs/import.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace debunch::cli {

namespace {

struct GtfsArgs {
  std::string feed, route, direction, date, from, to, out, boardings, speed_band = "0.97,1.035", name,
      timepoints = "joints";
  bool list = false;
  double demand_rate = 0.01, volume_cost = 1.0, signals_per_km = 1.0, radius = 150.0, joint_time = 0.0, alight_share = 0.2;
  int signals = -1;
};

void run_import(const GtfsArgs& a) {
  if (a.list) {
    std::fputs(gtfs::list_routes(a.feed).c_str(), stdout);
    return;
  }
  for (const auto& [flag, v] : {std::pair{"--route", &a.route}, {"--date", &a.date}, {"--from", &a.from},
                                {"--to", &a.to}, {"--out", &a.out}})
    if (v->empty()) throw Error(std::string("import-gtfs: ") + flag + " is required (or --list)");
  gtfs::ImportOptions o;
  o.route = a.route;
  o.direction = a.direction;
  o.date = gtfs::parse_date(a.date, "--date");
  o.from = gtfs::parse_clock(a.from, "--from");
  o.to = gtfs::parse_clock(a.to, "--to");
  if (a.joint_time > 0) o.joint_time = a.joint_time;
  o.demand_rate = a.demand_rate;
  o.boardings_file = a.boardings;
  o.alight_share = a.alight_share;
  o.volume_cost = a.volume_cost;
  if (a.signals >= 0) o.signals = a.signals;
  o.signals_per_km = a.signals_per_km;
  const size_t comma = a.speed_band.find(',');
  try {
    if (comma == std::string::npos) throw std::invalid_argument("");
    o.speed_min_ratio = std::stod(a.speed_band.substr(0, comma));
    o.speed_max_ratio = std::stod(a.speed_band.substr(comma + 1));
  } catch (const std::exception&) {
    throw Error("--speed-band: expected MIN,MAX ratios such as 0.97,1.035, got \"" + a.speed_band + "\"");
  }
  o.same_place_radius = a.radius;
  o.timepoints = gtfs::parse_timepoint_mode(a.timepoints, "--timepoints");
  o.name = a.name;
  const gtfs::ImportResult r = gtfs::import_route(a.feed, o);
  write_file_atomic(a.out, r.toml);
  std::fputs(r.summary.c_str(), stdout);
  std::printf("wrote %s\n", a.out.c_str());
}

struct PlotArgs {
  std::string scenario, out, visits, python, script;
};

// Runs figures/plot_line.py with the stations as JSON on its standard input; the figure is
// drawn to a temporary file beside `out` and renamed, so a failure leaves nothing.
void run_plot(const PlotArgs& a) {
  namespace fs = std::filesystem;
  const Scenario s = debunch::load_scenario(a.scenario);
  if (s.labels.lat.empty())
    throw Error(s.source + ": [stations].lat and lon are missing; plot-line draws stops by their coordinates");
  const fs::path out(a.out);
  const std::string ext = out.extension().string();
  if (ext != ".png" && ext != ".svg") throw Error("--out must end in .png or .svg, got \"" + a.out + "\"");
  const fs::path script = find_figure_script(a.script, "plot_line.py");
  if (script.empty()) throw Error("figures/plot_line.py not found; pass --plot-script FILE");
  if (!a.visits.empty() && !fs::exists(a.visits)) throw Error(a.visits + ": no such file");
  fs::path tmp = out;
  tmp.replace_extension(".tmp" + std::to_string(::getpid()) + ext);
  nlohmann::json j;
  j["name"] = s.name;
  j["description"] = s.description;
  j["visits"] = a.visits;
  j["out"] = tmp.string();
  for (int k = 0; k < s.station_count(); ++k) {
    const size_t i = static_cast<size_t>(k);
    j["stations"].push_back({{"id", s.labels.id.empty() ? std::to_string(k) : s.labels.id[i]},
                             {"name", s.labels.name.empty() ? "" : s.labels.name[i]},
                             {"lat", s.labels.lat[i]},
                             {"lon", s.labels.lon[i]},
                             {"length", s.stations[i].length}});
  }
  std::string python = a.python;
  if (python.empty()) python = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  if (!out.parent_path().empty()) fs::create_directories(out.parent_path());
  const auto quote = [](const std::string& x) {
    std::string q = "'";
    for (char c : x) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  };
  FILE* pipe = ::popen((quote(python) + " " + quote(script.string())).c_str(), "w");
  if (!pipe) throw Error("cannot run " + python);
  const std::string text = j.dump();
  std::fwrite(text.data(), 1, text.size(), pipe);
  const int status = ::pclose(pipe);
  std::error_code ec;
  if (status != 0 || !fs::exists(tmp, ec)) {
    fs::remove(tmp, ec);
    throw Error(script.string() + " failed (exit status " + std::to_string(status) + ")");
  }
  fs::rename(tmp, out, ec);
  if (ec) throw Error(a.out + ": cannot write: " + ec.message());
  std::printf("wrote %s\n", a.out.c_str());
}

struct AvlArgs {
  std::string log, scenario, out;
  bool fill_missing = false;
};

}  // namespace

void register_gtfs(CLI::App& app) {
  auto a = std::make_shared<GtfsArgs>();
  CLI::App* cmd = app.add_subcommand(
      "import-gtfs", "Turn one route of a GTFS feed (.zip or folder) into a scenario file (model.md §10)");
  cmd->add_option("feed", a->feed, "GTFS feed: a .zip file or a folder of .txt files")->required();
  cmd->add_flag("--list", a->list, "List the routes with their trips per weekday, and stop");
  cmd->add_option("--route", a->route, "route_id, or route_short_name when no route_id matches");
  cmd->add_option("--direction", a->direction,
                  "0, 1 or both (default: both when both directions run in the window)");
  cmd->add_option("--date", a->date, "Service date YYYYMMDD (calendar.txt and calendar_dates.txt)");
  cmd->add_option("--from", a->from, "Window start HH:MM: trips whose first departure is in [from, to)");
  cmd->add_option("--to", a->to, "Window end HH:MM (may pass 24:00)");
  cmd->add_option("--out", a->out, "Scenario file to write (TOML)");
  cmd->add_option("--name", a->name, "Scenario name (default gtfs-ROUTE)");
  cmd->add_option("--joint-time", a->joint_time,
                  "Seconds: the gap between the directions where no trip has a matching block trip; the "
                  "deadhead of a gap joint; a merged joint's layover where no trip has a matching trip");
  cmd->add_option("--timepoints", a->timepoints,
                  "joints: the later direction's first station is a timepoint holding the layover; feed: also "
                  "the stations with stop_times.timepoint = 1 and slack; none: no timepoint (model.md §10)")
      ->capture_default_str()
      ->check(CLI::IsMember({"joints", "feed", "none"}));
  cmd->add_option("--demand-rate", a->demand_rate, "beta_j at every station (default 0.01)")->capture_default_str();
  cmd->add_option("--boardings", a->boardings,
                  "CSV stop_id,boardings_per_hour: written as passenger mode's [passengers].arrival_rate "
                  "lambda_j (model.md §9), board_time 2 s");
  cmd->add_option("--alight-share", a->alight_share,
                  "With --boardings: [passengers].alight_share a_j at every station (GTFS has no "
                  "alightings; 0.2 gives a mean ride of about five stops)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--volume-cost", a->volume_cost, "q_j at every station")->capture_default_str();
  cmd->add_option("--signals", a->signals, "Signals on every segment (instead of --signals-per-km)");
  cmd->add_option("--signals-per-km", a->signals_per_km, "n_j = round(length_km * this)")->capture_default_str();
  cmd->add_option("--speed-band", a->speed_band,
                  "MIN,MAX: speed_min and speed_max as ratios of length/run_time (the paper's 3.88/4 and 4.14/4)")
      ->capture_default_str();
  cmd->add_option("--same-place-radius", a->radius, "Metres within which two stops are one place")
      ->capture_default_str();
  cmd->callback([a] { run_import(*a); });

  auto v = std::make_shared<AvlArgs>();
  CLI::App* avl = app.add_subcommand(
      "import-avl", "Observed stop arrivals (CSV trip_id,stop_id,arrival_time[,vehicle_id,date]) -> the "
                    "scenario's empirical delay file (CSV segment,delay)");
  avl->add_option("arrivals", v->log, "Arrival log CSV (format: scenarios/README.md)")->required();
  avl->add_option("--scenario", v->scenario, "Imported scenario (with [stations].id)")->required();
  avl->add_option("--out", v->out, "Delay file to write (segment,delay)")->required();
  avl->add_flag("--fill-missing", v->fill_missing, "Give segments without observations one delay of 0 s");
  avl->callback([v] {
    const Scenario s = debunch::load_scenario(v->scenario);
    const gtfs::AvlResult r = gtfs::import_avl(v->log, s, v->fill_missing);
    write_file_atomic(v->out, r.csv);
    std::fputs(r.summary.c_str(), stdout);
    std::printf("wrote %s (use it with [disturbance.delay] distribution = \"empirical\", file = \"%s\")\n",
                v->out.c_str(), std::filesystem::path(v->out).filename().c_str());
  });

  auto p = std::make_shared<PlotArgs>();
  CLI::App* plot = app.add_subcommand(
      "plot-line", "Draw a scenario's stops by coordinates, with names and the direction of travel");
  plot->add_option("--scenario", p->scenario, "Built-in scenario name or TOML file with [stations].lat/lon")->required();
  plot->add_option("--out", p->out, "Figure: .png or .svg")->required();
  plot->add_option("--visits", p->visits, "visits.csv of a `debunch simulate` run: adds its time-space diagram");
  plot->add_option("--python", p->python, "Python with matplotlib (default /usr/bin/python3, else python3)");
  plot->add_option("--plot-script", p->script, "The plotting script (default: figures/plot_line.py of the sources)");
  plot->callback([p] { run_plot(*p); });
}

}  // namespace debunch::cli
