// `debunch import-gtfs`: one route of a GTFS static feed -> a scenario file (model.md §10).
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "debunch/gtfs/feed.hpp"

namespace debunch::gtfs {

// `--timepoints` (model.md §10 step 7): which stations become timepoints (model.md §2.4).
enum class TimepointMode {
  Joints,  // the later direction's first station at each joint but the terminal (default)
  Feed,    // those, plus stations j != 0 with slack > 0 and stop_times.timepoint = 1 on >= half the trips
  None,    // none, and the joints as imports before timepoints had them (for comparisons)
};
// "joints", "feed" or "none"; an Error naming `what` otherwise.
TimepointMode parse_timepoint_mode(const std::string& text, const std::string& what);

struct ImportOptions {
  std::string route;               // route_id, else route_short_name
  std::string direction;           // "0", "1", "both" or "" (both when both run, else the one that runs)
  int date = 0;                    // YYYYMMDD
  int from = 0, to = 0;            // window [from, to), s after midnight
  std::optional<double> joint_time;  // s: a joint's gap without matching trips, a gap joint's deadhead,
                                     // a merged joint's layover without matching trips (model.md §10)
  double demand_rate = 0.01;       // beta_j at every station
  std::string boardings_file;      // stop_id,boardings_per_hour (instead of demand_rate)
  double board_time = 2.0;         // b, s per boarding: beta_j = lambda_j b
  double alight_share = 0.2;       // a_j with --boardings (GTFS has no alightings): mean ride ~5 stops
  double volume_cost = 1.0;        // q_j
  std::optional<int> signals;      // n_j on every segment, instead of signals_per_km
  double signals_per_km = 1.0;
  double speed_min_ratio = 0.97;   // v_min = ratio * l_j / r_j (the paper's 3.88 / 4.0)
  double speed_max_ratio = 1.035;  // v_max = ratio * l_j / r_j (the paper's 4.14 / 4.0)
  double same_place_radius = 150.0;  // m
  TimepointMode timepoints = TimepointMode::Joints;
  std::string name;                // scenario name (default: gtfs-ROUTE)
  FeedLimits limits;
};

struct ImportResult {
  std::string toml;     // the scenario file's text (already parsed back and validated)
  std::string summary;  // what the command prints
};

// Throws debunch::Error naming the file, line and column (or the joint, stop, route) on a
// refusal; writes nothing.
ImportResult import_route(const std::filesystem::path& feed, const ImportOptions& options);

// `--list`: every route with its trips per weekday (calendar.txt) and service dates.
std::string list_routes(const std::filesystem::path& feed, const FeedLimits& limits = {});

// "HH:MM" or "HH:MM:SS" -> seconds; an Error naming `what` when malformed.
int parse_clock(const std::string& text, const std::string& what);
// "YYYYMMDD" -> the number; an Error naming `what` when malformed or not a calendar date.
int parse_date(const std::string& text, const std::string& what);

// Great-circle distance on a sphere of radius 6 371 000 m (model.md §10).
double great_circle_m(double lat1, double lon1, double lat2, double lon2);

}  // namespace debunch::gtfs
