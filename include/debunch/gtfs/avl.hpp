// `debunch import-avl`: a stop-level arrival log -> the empirical delay file of an imported
// scenario (model.md §2.3 "empirical", columns segment,delay). scenarios/README.md documents
// the log format for agencies.
#pragma once

#include <filesystem>
#include <string>

#include "debunch/gtfs/feed.hpp"
#include "debunch/scenario/scenario.hpp"

namespace debunch::gtfs {

struct AvlResult {
  std::string csv;      // segment,delay rows, by segment then log order
  std::string summary;  // observations used, skipped, clipped, per-segment counts
};

// Log: header with trip_id, stop_id, arrival_time, optionally vehicle_id and date. A run is
// the rows of one (date, vehicle_id) or, without vehicle ids, one (date, trip_id), in time
// order; each consecutive pair of its rows whose stops are the ids of stations j and j+1
// gives one delay of segment j: observed arrival-to-arrival time minus the scheduled one,
// beta_j H + s_j + r_j (model.md §2.2 without the terminal layover R: a trip's first row is its
// departure from the terminal). The scenario needs [stations].id. Segments without any
// observation are an error unless `fill_missing` (then one delay 0 s each).
AvlResult import_avl(const std::filesystem::path& log, const Scenario& scenario, bool fill_missing = false,
                     const FeedLimits& limits = {});

// A log time in seconds: "HH:MM:SS" (GTFS, may pass 24), ISO 8601
// "YYYY-MM-DDTHH:MM:SS[.f][Z|+HH:MM]" (seconds since 1970), or plain seconds. NaN if malformed.
double parse_log_time(std::string_view text);

}  // namespace debunch::gtfs
