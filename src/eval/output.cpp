#include "debunch/eval/output.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "debunch/common/io.hpp"

namespace debunch {

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + '"';
}

std::string visits_csv(const Schedule& schedule, const std::vector<VisitRecord>& records) {
  return visits_csv(schedule, records, {});
}

std::string visits_csv(const Schedule& schedule, const std::vector<VisitRecord>& records,
                       const std::vector<int>& made) {
  const int n = schedule.stations(), visits = schedule.visits_per_bus();
  const int buses = schedule.scenario().buses;
  std::string out;
  out.reserve(records.size() * 200);
  const bool riders = schedule.scenario().passengers.has_value();
  // A scenario with stop ids (model.md §10) gains a last column station_id, after the model.md §6
  // columns and the rider columns of model.md §9, which stay as they are.
  const std::vector<std::string>& ids = schedule.scenario().labels.id;
  out += kVisitsHeader;
  if (riders) out += kVisitsRiderColumns;
  if (!ids.empty()) out += ",station_id";
  out += '\n';
  auto num = [&](double x) {
    out += ',';
    out += format_double(x);
  };
  for (int i = 0; i < buses; ++i) {
    const int last = made.empty() ? visits - 1 : std::min(visits - 1, made[static_cast<size_t>(i)]);
    for (int p = 0; p <= last; ++p) {
      const VisitRecord& r = records[static_cast<size_t>(i) * static_cast<size_t>(visits) +
                                     static_cast<size_t>(p)];
      out += std::to_string(i) + ',' + std::to_string(p) + ',' + std::to_string(p / n) + ',' +
             std::to_string(p % n);
      num(r.scheduled_arrival);
      num(r.arrival);
      if (r.has_move) num(r.departure); else out += ',';
      num(r.headway);
      num(r.schedule_deviation);
      num(r.headway_deviation);
      num(r.weighted_headway_deviation);
      if (r.has_move) {
        for (double x : {r.dwell, r.u.hold, r.u.signal, r.u.cruise, r.delay, r.demand_noise,
                         r.reward})
          num(x);
      } else {
        out += ",,,,,,,";
      }
      if (riders) {  // model.md §9: numbers on every row, the last visit included
        for (int x : {r.boardings, r.alightings, r.load, r.left_behind}) {
          out += ',';
          out += std::to_string(x);
        }
      }
      if (!ids.empty()) {
        out += ',';
        out += csv_field(ids[static_cast<size_t>(p % n)]);
      }
      out += '\n';
    }
  }
  return out;
}

std::string summary_json(const RunInfo& info, const Measures& measures) {
  // ordered_json keeps the keys in SPEC order for people reading the file.
  nlohmann::ordered_json j;
  j["scenario"] = info.scenario;
  j["scenario_hash"] = info.scenario_hash;
  j["controller"] = info.controller;
  j["seed"] = info.seed;
  j["downstream"] = info.downstream;
  const size_t count = kMeasureNames.size() + (info.passengers ? kRiderMeasureNames.size() : 0);
  for (size_t m = 0; m < count; ++m) j[std::string(measure_name(m))] = measures[m];
  if (info.correlation_not_applied != 0) {  // a replayed trace carries its own delays
    j["correlation"] = info.correlation_not_applied;
    j["correlation_applied"] = false;
  }
  return j.dump(2) + "\n";
}

}  // namespace debunch
