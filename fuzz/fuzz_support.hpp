// One-input checks shared by the libFuzzer targets (fuzz/fuzz_*.cpp) and the regression
// test over the seed corpus and tests/bad_inputs (tests/apps/bad_input_test.cpp).
//
// Each check_*() feeds one input to a parser. A debunch::Error is the expected way to
// refuse a file. Anything else is a finding and raises Violation:
//   - any other exception escaping a parser (the CLI reports those as "internal error"),
//   - an accepted input that breaks what the rest of the program relies on: a scenario
//     that validated but whose run has a move of zero or negative length, a non-finite
//     time or a force outside its range; a trace whose replay does the same; a model or a
//     checkpoint that does not survive its own round trip; a model that decides non-finite
//     or infeasible forces.
// Sanitizer reports (ASan, UBSan) and hangs are findings too; libFuzzer sees those itself.
//
// Environment knobs, for local fuzzing only: to get past a finding that is known and
// reported but not fixed yet, DEBUNCH_FUZZ_ALLOW (comma-separated) can hold
//   records            skip the checks on a run's records (finite numbers, forces in range,
//                      moves of positive length): unbounded input values break them,
//   foreign-exception  count a non-debunch exception from a parser as a refusal,
//   float-cast         skip JSON inputs with a number beyond +-9.2e18 (a float read as an
//                      integer is undefined behaviour that UBSan stops at).
// Leave it unset in CI and in the tests.
#pragma once

#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "debunch/control/controller.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/common/error.hpp"
#include "debunch/gtfs/csv.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/eval/measures.hpp"
#include "debunch/learn/policy.hpp"
#include "debunch/learn/policy_controller.hpp"
#include "debunch/scenario/scenario.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/model/schedule.hpp"
#include "debunch/sim/simulation.hpp"
#include "debunch/learn/trainer.hpp"

namespace debunch::fuzz {

// A broken invariant: a bug the input exposed (not a refused input).
class Violation : public std::logic_error {
 public:
  explicit Violation(const std::string& what) : std::logic_error(what) {}
};

// Runs larger than this are not simulated by the harness (the parser limits are tested
// elsewhere); it keeps one fuzz input well under a second.
inline constexpr long long kMaxSimulatedVisits = 20000;

// The fixed line that traces and empirical delays are fuzzed against: 2 buses, 3 stations,
// one loop, so a trace has 6 rows (bus 0-1, visit 0-2) and empirical data 3 segments.
// The same text is tests/bad_inputs/valid/tiny.toml (the CLI-level tests use that file).
inline constexpr std::string_view kTinyScenario = R"(name = "tiny"
[service]
buses = 2
headway = 100.0
loops = 1
[stations]
run_time = [50.0, 60.0, 70.0]
demand_rate = [0.1, 0.2, 0.0]
slack = 5.0
volume_cost = [1.0, 2.0, 0.0]
)";

inline bool allowed(std::string_view what) {
  const char* env = std::getenv("DEBUNCH_FUZZ_ALLOW");
  return env != nullptr && std::string_view(env).find(what) != std::string_view::npos;
}

// Whether a JSON text holds a number that no 64-bit integer can hold (knob float-cast).
inline bool has_huge_number(std::string_view text) {
  const nlohmann::json j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded()) return false;
  std::vector<const nlohmann::json*> todo{&j};
  while (!todo.empty()) {
    const nlohmann::json* v = todo.back();
    todo.pop_back();
    if (v->is_number_float() && std::fabs(v->get<double>()) > 9.2e18) return true;
    if (v->is_structured())
      for (const auto& child : *v) todo.push_back(&child);
  }
  return false;
}

[[noreturn]] inline void violation(const std::string& what) { throw Violation(what); }

inline const Scenario& tiny_scenario() {
  static const Scenario s = parse_scenario(kTinyScenario, "tiny.toml");
  return s;
}

// An empty directory that relative paths in fuzzed scenarios (the empirical delay file)
// resolve against, holding one valid delay file for the 3-station line: delays.csv.
inline const std::filesystem::path& fixture_dir() {
  static const std::filesystem::path dir = [] {
    namespace fs = std::filesystem;
    const fs::path d = fs::temp_directory_path() / "debunch-fuzz-fixture";
    std::error_code ec;
    fs::create_directories(d, ec);
    const fs::path f = d / "delays.csv";
    if (!fs::exists(f, ec)) {
      FILE* out = std::fopen(f.c_str(), "wb");
      if (out != nullptr) {
        std::fputs("segment,delay\n0,1.5\n1,-2\n2,4\n0,3\n", out);
        std::fclose(out);
      }
    }
    return d;
  }();
  return dir;
}

// Wraps a parser call: debunch::Error is a refusal (returns false), any other exception a
// violation.
template <class F>
bool accepted(const char* what, F&& parse) {
  try {
    parse();
    return true;
  } catch (const Error&) {
    return false;
  } catch (const Violation&) {
    throw;
  } catch (const std::exception& e) {
    if (allowed("foreign-exception")) return false;
    violation(std::string(what) + " threw a non-debunch exception: " + e.what());
  }
}

inline std::string where(int bus, int visit) {
  return " (bus " + std::to_string(bus) + ", visit " + std::to_string(visit) + ")";
}

// What every run must satisfy, whatever the controller: finite numbers, forces within the
// ranges, departure after arrival and dwell, and every move of positive length (model.md §2.4).
inline void check_records(const Schedule& schedule, const Trace& trace,
                          const std::vector<VisitRecord>& records) {
  const Scenario& sc = schedule.scenario();
  const int visits = schedule.visits_per_bus();
  if (records.size() != static_cast<size_t>(sc.buses) * static_cast<size_t>(visits))
    violation("run has " + std::to_string(records.size()) + " records");
  constexpr double tol = 1e-6;
  const int capacity = sc.passengers && sc.passengers->capacity > 0 ? sc.passengers->capacity : INT_MAX;
  for (int i = 0; i < sc.buses; ++i) {
    long long aboard = 0;  // model.md §9 invariants: load = sum (B - A), 0 <= load <= C, all alight
    for (int p = 0; p < visits; ++p) {
      const VisitRecord& r = records[static_cast<size_t>(i) * static_cast<size_t>(visits) +
                                     static_cast<size_t>(p)];
      aboard += r.boardings - r.alightings;
      if (aboard != r.load || r.load < 0 || r.load > capacity || r.left_behind < 0 || r.wait < 0)
        violation("rider counts broken (load " + std::to_string(r.load) + ", boardings - alightings " +
                  std::to_string(aboard) + ")" + where(i, p));
      if (p == visits - 1 && r.load != 0) violation("riders still aboard after the last visit" + where(i, p));
      const double fields[] = {r.scheduled_arrival, r.arrival, r.headway, r.schedule_deviation,
                               r.headway_deviation, r.weighted_headway_deviation};
      for (double x : fields)
        if (!std::isfinite(x)) violation("non-finite arrival field" + where(i, p));
      if (!r.has_move) {
        if (p != visits - 1) violation("record without a move before the last visit" + where(i, p));
        continue;
      }
      const double move_fields[] = {r.departure, r.dwell, r.u.hold, r.u.signal, r.u.cruise,
                                    r.delay, r.demand_noise, r.cost, r.reward};
      for (double x : move_fields)
        if (!std::isfinite(x)) violation("non-finite move field" + where(i, p));
      const SegmentRanges& g = schedule.ranges(p % schedule.stations());
      if (r.u.hold < g.hold.lo - tol || r.u.hold > g.hold.hi + tol ||
          r.u.signal < g.signal.lo - tol || r.u.signal > g.signal.hi + tol ||
          r.u.cruise < g.cruise.lo - tol || r.u.cruise > g.cruise.hi + tol)
        violation("force outside its range" + where(i, p));
      if (r.dwell < 0) violation("negative dwell" + where(i, p));
      if (r.departure < r.arrival + r.dwell - tol * (1 + std::fabs(r.arrival)))
        violation("departure before arrival + dwell" + where(i, p));
      const size_t k = trace.index(i, p);
      if (r.delay != trace.delay[k] || r.demand_noise != trace.demand_noise[k])
        violation("recorded draws differ from the trace" + where(i, p));
      const VisitRecord& next = records[static_cast<size_t>(i) * static_cast<size_t>(visits) +
                                        static_cast<size_t>(p) + 1];
      if (!(next.arrival > r.departure))
        violation("move of length " + std::to_string(next.arrival - r.departure) +
                  " s (arrival at the next visit not after the departure)" + where(i, p));
    }
  }
}

inline void check_run(const Schedule& schedule, const Trace& trace, Controller& controller) {
  std::vector<VisitRecord> records;
  // A run may refuse with a debunch::Error (a diverging line, kMaxClock); it must not
  // write non-finite numbers instead.
  if (!accepted("simulate", [&] { records = simulate(schedule, trace, controller, options_for(controller, {})); }))
    return;
  if (!allowed("records")) check_records(schedule, trace, records);
  (void)measure(schedule, records);  // must not crash; values may be NaN for odd lines
}

inline long long visit_count(const Scenario& s) {
  return static_cast<long long>(s.buses) *
         (static_cast<long long>(s.loops) * static_cast<long long>(s.stations.size()) + 1);
}

// A scenario that validated: its schedule and draws, then a run under each classic
// controller, must keep every invariant.
inline void check_valid_scenario(const Scenario& s) {
  if (visit_count(s) > kMaxSimulatedVisits) return;
  const Schedule schedule(s);
  const DisturbanceModel model(schedule);
  const Trace trace = model.sample(12345);
  for (size_t k = 0; k < trace.delay.size(); ++k) {
    const double w = trace.delay[k], b = trace.demand_noise[k];
    if (!std::isfinite(w) || !std::isfinite(b)) violation("non-finite draw at index " + std::to_string(k));
    const bool bounded = s.delay.distribution == DelayDistribution::TruncatedNormal ||
                         s.delay.distribution == DelayDistribution::Uniform;
    if (bounded && (w < s.delay.min || w > s.delay.max))
      violation("delay draw " + std::to_string(w) + " outside [min, max]");
    if (s.demand.distribution == DemandDistribution::Uniform && (b < s.demand.min || b > s.demand.max))
      violation("demand draw " + std::to_string(b) + " outside [min, max]");
  }
  NoControl none;
  ScheduleHolding schedule_holding;
  HeadwayHolding headway_holding(0.5);
  check_run(schedule, trace, none);
  check_run(schedule, trace, schedule_holding);
  check_run(schedule, trace, headway_holding);
}

// --- the formats -------------------------------------------------------------------------
// (each target's LLVMFuzzerTestOneInput is run_target with one of these checks)

inline void check_scenario(std::string_view text) {
  Scenario s;
  if (!accepted("parse_scenario", [&] { s = parse_scenario(text, "fuzz.toml", fixture_dir()); })) return;
  check_valid_scenario(s);
}

inline void check_trace(std::string_view text) {
  const Scenario& s = tiny_scenario();
  Trace trace;
  if (!accepted("parse_trace", [&] { trace = parse_trace(text, "fuzz.csv", s); })) return;
  const Schedule schedule(s);
  NoControl none;
  HeadwayHolding headway_holding(0.5);
  check_run(schedule, trace, none);
  check_run(schedule, trace, headway_holding);
  // A trace that parsed writes back to text that parses to the same values.
  Trace again;
  if (!accepted("parse_trace (round trip)", [&] { again = parse_trace(format_trace(trace), "again.csv", s); }))
    violation("format_trace output is refused by parse_trace");
  if (again.delay != trace.delay || again.demand_noise != trace.demand_noise)
    violation("trace changed in a format/parse round trip");
}

inline void check_empirical(std::string_view text) {
  Scenario s = tiny_scenario();
  if (!accepted("parse_empirical_delays", [&] {
        s.delay.samples = parse_empirical_delays(text, "fuzz.csv", s.station_count());
      }))
    return;
  if (s.delay.samples.size() != s.stations.size())
    violation("parse_empirical_delays returned " + std::to_string(s.delay.samples.size()) + " segments");
  for (const auto& seg : s.delay.samples) {
    if (seg.empty()) violation("parse_empirical_delays accepted a segment without delays");
    for (double w : seg)
      if (!std::isfinite(w)) violation("parse_empirical_delays accepted a non-finite delay");
  }
  s.delay.distribution = DelayDistribution::Empirical;
  s.delay.file = "fuzz.csv";
  if (!accepted("validate", [&] { validate(s, "fuzz.toml"); })) return;
  check_valid_scenario(s);
}

// The checksum guards a model file against corruption, which also stops a fuzzer at the
// door; a mismatch is repaired once (from the parser's own message) so that mutated
// weights reach the controller.
inline bool repair_checksum(std::string_view text, const std::string& message, std::string& repaired) {
  const std::string key = "parameters give ";
  const size_t at = message.find(key);
  if (at == std::string::npos) return false;
  const std::string actual = message.substr(at + key.size(), 16);
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return false;
  j["checksum"] = actual;
  repaired = j.dump();
  return true;
}

inline void check_model(std::string_view text) {
  if (allowed("float-cast") && has_huge_number(text)) return;
  PolicyModel m;
  std::string message;
  auto parse = [&](std::string_view t) {
    try {
      m = parse_model(t, "fuzz.json");
      return true;
    } catch (const Error& e) {
      message = e.what();
      return false;
    } catch (const std::exception& e) {
      if (allowed("foreign-exception")) return false;
      violation(std::string("parse_model threw a non-debunch exception: ") + e.what());
    }
  };
  if (!parse(text)) {
    std::string repaired;
    if (!repair_checksum(text, message, repaired) || !parse(repaired)) return;
  }
  // Round trip: what format_model writes, parse_model reads back to the same text.
  const std::string once = format_model(m);
  PolicyModel again;
  try {
    again = parse_model(once, "again.json");
  } catch (const std::exception& e) {
    violation(std::string("format_model output is refused by parse_model: ") + e.what());
  }
  if (format_model(again) != once) violation("model changed in a format/parse round trip");
  // Its decisions on a small line are finite and feasible.
  const Schedule schedule(tiny_scenario());
  const Trace trace = DisturbanceModel(schedule).sample(7);
  PolicyController controller(m, "drl");
  check_run(schedule, trace, controller);
}

// A training checkpoint (model.md §4, trainer.hpp) of a run on the tiny line. Worker count and
// episode total are overridden (1 worker, as stored) so that one input stays cheap; the
// stored worker count is checked by tests/bad_inputs/checkpoint-huge-workers.json.
inline void check_checkpoint(std::string_view text, const Scenario& scenario = tiny_scenario()) {
  if (allowed("float-cast") && has_huge_number(text)) return;
  if (!accepted("checkpoint_options", [&] { (void)checkpoint_options(text, "fuzz.json"); })) return;
  std::unique_ptr<Trainer> trainer;
  if (!accepted("Trainer (resume)", [&] {
        trainer = std::make_unique<Trainer>(scenario, text, "fuzz.json", 1, 0);
      }))
    return;
  // Round trip: the checkpoint it writes resumes to the same state.
  const std::string once = trainer->checkpoint_json();
  std::unique_ptr<Trainer> again;
  try {
    again = std::make_unique<Trainer>(scenario, once, "again.json", 1, 0);
  } catch (const std::exception& e) {
    violation(std::string("checkpoint_json output is refused on resume: ") + e.what());
  }
  if (again->checkpoint_json() != once) violation("checkpoint changed in a write/resume round trip");
}

// One fuzz input through `check`: a Violation is printed and aborts (libFuzzer keeps the
// input as a finding); a refusal or an accepted input returns 0.
// GTFS CSV (model.md §10): every record read in 256 KiB chunks equals the one read a byte at a
// time, the time parser accepts or refuses every field without UB, and rows written back
// (RFC 4180 quoting) read back to the same fields.
inline std::vector<std::vector<std::string>> read_gtfs_csv(std::unique_ptr<gtfs::ByteSource> src) {
  gtfs::CsvLimits limits;
  limits.max_record_bytes = 4096;
  limits.max_fields = 64;
  gtfs::CsvReader r(std::move(src), "fuzz.txt", limits);
  std::vector<std::vector<std::string>> rows;
  while (r.next()) {
    std::vector<std::string>& row = rows.emplace_back();
    for (size_t i = 0; i < r.field_count(); ++i) {
      row.emplace_back(r.field(static_cast<int>(i)));
      const int t = gtfs::parse_time(row.back());
      if (t < -2) violation("parse_time returned " + std::to_string(t));
    }
  }
  return rows;
}

class OneByteSource final : public gtfs::ByteSource {
 public:
  explicit OneByteSource(std::string text) : text_(std::move(text)) {}
  size_t read(char* dst, size_t n) override {
    if (pos_ >= text_.size() || n == 0) return 0;
    *dst = text_[pos_++];
    return 1;
  }

 private:
  std::string text_;
  size_t pos_ = 0;
};

inline void check_gtfs_csv(std::string_view text) {
  std::vector<std::vector<std::string>> rows;
  if (!accepted("CsvReader", [&] { rows = read_gtfs_csv(gtfs::string_source(std::string(text))); })) return;
  std::vector<std::vector<std::string>> bytewise;
  if (!accepted("CsvReader (byte by byte)",
                [&] { bytewise = read_gtfs_csv(std::make_unique<OneByteSource>(std::string(text))); }))
    violation("CsvReader refuses the input read a byte at a time but accepts it in chunks");
  if (bytewise != rows) violation("CsvReader gives other records when the input comes a byte at a time");
  std::string again = "header\n";  // (the reader keeps the header apart: rows are the data rows)
  for (size_t k = 0; k < rows.size(); ++k) {
    std::string line;
    for (size_t i = 0; i < rows[k].size(); ++i) {
      // A lone empty field is written quoted, else the line would be blank (and skipped).
      line += (i ? "," : "") + (rows[k].size() == 1 && rows[k][i].empty() ? "\"\"" : csv_field(rows[k][i]));
    }
    again += line + "\n";
  }
  std::vector<std::vector<std::string>> back;
  if (!accepted("CsvReader (round trip)", [&] { back = read_gtfs_csv(gtfs::string_source(again)); }))
    violation("rows written back with csv_field are refused");
  if (back != rows) violation("rows changed in a write-back round trip");
}

inline int run_target(const char* target, void (*check)(std::string_view), const uint8_t* data, size_t size) {
  try {
    check(std::string_view(reinterpret_cast<const char*>(data), size));
  } catch (const Violation& v) {
    std::fprintf(stderr, "%s: invariant violated: %s\n", target, v.what());
    std::abort();
  }
  return 0;
}

}  // namespace debunch::fuzz
