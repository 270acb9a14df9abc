// The per-run files of model.md §6: visits.csv and summary.json.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "debunch/eval/measures.hpp"

namespace debunch {

// The exact column list of visits.csv (model.md §6).
inline constexpr const char* kVisitsHeader =
    "bus,visit,trip,station,scheduled_arrival,arrival,departure,headway,schedule_deviation,"
    "headway_deviation,weighted_headway_deviation,dwell,hold,signal,cruise,delay,"
    "demand_noise,reward";
// Passenger mode appends these (model.md §9).
inline constexpr const char* kVisitsRiderColumns = ",boardings,alightings,load,left_behind";

// A CSV field, quoted (RFC 4180) when it holds a comma, a quote or a line break.
std::string csv_field(const std::string& text);

// One row per (bus, visit), sorted by bus then visit; numbers read back to the same
// double; the last visit of a bus leaves departure ... reward empty.
std::string visits_csv(const Schedule& schedule, const std::vector<VisitRecord>& records);
// Only the visits made: bus i's rows 0 ... made[i] (a run that ended early, e.g. SUMO's
// missed stop; made[i] = -1: none).
std::string visits_csv(const Schedule& schedule, const std::vector<VisitRecord>& records,
                       const std::vector<int>& made);

struct RunInfo {
  std::string scenario;
  std::string scenario_hash;
  std::string controller;
  uint64_t seed = 0;
  int downstream = 5;
  bool passengers = false;  // passenger mode: add the rider measures of model.md §9
  // A replayed trace on a scenario with [disturbance.delay].correlation = phi > 0: phi,
  // which the trace's own delays ignore; the summary then says so (model.md §2.3, §6).
  double correlation_not_applied = 0.0;
};
std::string summary_json(const RunInfo& info, const Measures& measures);

}  // namespace debunch
