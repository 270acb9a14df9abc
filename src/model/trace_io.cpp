// Disturbance traces (model.md §2.7) and empirical delay data (model.md §2.3) as CSV.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <string>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/common/io.hpp"
#include "debunch/scenario/scenario_io.hpp"

namespace debunch {

namespace {

// A minimal CSV reader: comma-separated fields, no quoting (the files hold numbers only).
// Accepts \n or \r\n line ends, a UTF-8 byte-order mark and blank lines (skipped).
class CsvReader {
 public:
  CsvReader(std::string_view text, const std::string& source) : text_(text), source_(source) {
    if (text_.substr(0, 3) == "\xEF\xBB\xBF") text_.remove_prefix(3);
  }

  // The next non-blank line, split into fields; false at the end of the text.
  bool next(std::vector<std::string_view>& fields) {
    while (pos_ < text_.size()) {
      size_t end = text_.find('\n', pos_);
      if (end == std::string_view::npos) end = text_.size();
      std::string_view line = text_.substr(pos_, end - pos_);
      pos_ = end + 1;
      ++line_;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (line.empty()) continue;
      fields.clear();
      size_t start = 0;
      for (;;) {
        const size_t comma = line.find(',', start);
        fields.push_back(trim(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
        if (comma == std::string_view::npos) break;
        start = comma + 1;
      }
      raw_ = line;
      return true;
    }
    return false;
  }

  // The header must be exactly `expected` (model.md §2.7).
  void header(const std::string& expected) {
    std::vector<std::string_view> fields;
    if (!next(fields)) throw Error(source_ + ": empty file, expected the header " + expected);
    if (raw_ != expected)
      throw Error(line_prefix() + "expected the header " + expected + ", got " + std::string(raw_));
  }

  [[noreturn]] void fail(const std::string& reason) const { throw Error(line_prefix() + reason); }

  void columns(const std::vector<std::string_view>& fields, size_t n) const {
    if (fields.size() != n)
      fail("expected " + std::to_string(n) + " columns, got " + std::to_string(fields.size()));
  }
  long long integer(std::string_view field, const char* column) const {
    long long v = 0;
    auto [p, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
    if (field.empty() || ec != std::errc{} || p != field.data() + field.size())
      fail(std::string(column) + " must be an integer, got \"" + std::string(field) + "\"");
    return v;
  }
  double real(std::string_view field, const char* column) const {
    double v = 0;
    auto [p, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
    if (field.empty() || ec != std::errc{} || p != field.data() + field.size())
      fail(std::string(column) + " must be a number, got \"" + std::string(field) + "\"");
    if (!std::isfinite(v)) fail(std::string(column) + " must be finite, got " + std::string(field));
    return v;
  }
  int line() const { return line_; }

 private:
  static std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
    return s;
  }
  std::string line_prefix() const { return source_ + ":" + std::to_string(line_) + ": "; }

  std::string_view text_;
  std::string source_;
  size_t pos_ = 0;
  int line_ = 0;
  std::string_view raw_;
};

}  // namespace

// model.md §2.3: observed delays per segment, resampled by the "empirical" source.
std::vector<std::vector<double>> parse_empirical_delays(std::string_view csv_text, const std::string& source,
                                                        int segments) {
  CsvReader csv(csv_text, source);
  csv.header("segment,delay");
  std::vector<std::vector<double>> samples(static_cast<size_t>(std::max(segments, 0)));
  std::vector<std::string_view> f;
  while (csv.next(f)) {
    csv.columns(f, 2);
    const long long j = csv.integer(f[0], "segment");
    if (j < 0 || j >= segments)
      csv.fail("segment " + std::to_string(j) + " out of range 0.." + std::to_string(segments - 1));
    const double w = csv.real(f[1], "delay");
    if (std::fabs(w) > kMaxSeconds)
      csv.fail("delay must be at most " + format_double(kMaxSeconds) + " s in magnitude, got " + std::string(f[1]));
    samples[static_cast<size_t>(j)].push_back(w);
  }
  for (size_t j = 0; j < samples.size(); ++j)
    if (samples[j].empty())
      throw Error(source + ": segment " + std::to_string(j) + " has no delays (every segment 0.." +
                  std::to_string(segments - 1) + " needs at least one row)");
  return samples;
}

std::vector<std::vector<double>> load_empirical_delays(const std::filesystem::path& path, int segments) {
  return parse_empirical_delays(read_file(path), path.string(), segments);
}

// model.md §2.7: exactly one row per (bus, visit < L*N), in any order, values used as given.
Trace parse_trace(std::string_view csv_text, const std::string& source, const Scenario& scenario) {
  Trace trace(scenario.buses, scenario.loops * scenario.station_count());
  std::vector<int> seen_on(trace.delay.size(), 0);  // line of each row, 0 = not yet seen
  CsvReader csv(csv_text, source);
  csv.header("bus,visit,delay,demand_noise");
  std::vector<std::string_view> f;
  while (csv.next(f)) {
    csv.columns(f, 4);
    const long long bus = csv.integer(f[0], "bus");
    const long long visit = csv.integer(f[1], "visit");
    if (bus < 0 || bus >= trace.buses)
      csv.fail("bus " + std::to_string(bus) + " out of range 0.." + std::to_string(trace.buses - 1));
    if (visit < 0 || visit >= trace.moves)
      csv.fail("visit " + std::to_string(visit) + " out of range 0.." + std::to_string(trace.moves - 1));
    const size_t k = trace.index(static_cast<int>(bus), static_cast<int>(visit));
    if (seen_on[k])
      csv.fail("repeated row for (bus " + std::to_string(bus) + ", visit " + std::to_string(visit) +
               "), first given on line " + std::to_string(seen_on[k]));
    // Values are used as given (model.md §2.7), but one that makes the move last no time, or a
    // demand rate outside (-1, 1), is out of range.
    const double w = csv.real(f[2], "delay"), db = csv.real(f[3], "demand_noise");
    const int station = static_cast<int>(visit % scenario.station_count());
    const double shortest = shortest_move_before_delay(scenario, station);
    if (std::fabs(w) > kMaxSeconds)
      csv.fail("delay must be at most " + format_double(kMaxSeconds) + " s in magnitude, got " + std::string(f[2]));
    if (!(shortest + w > 0))
      csv.fail("delay " + std::string(f[2]) + " lets the move from station " + std::to_string(station) +
               " take " + format_double(shortest + w) + " s (at least " + format_double(shortest) +
               " s before the delay); a move must take > 0 s");
    if (!(db > -1 && db < 1)) csv.fail("demand_noise must be in (-1, 1), got " + std::string(f[3]));
    trace.delay[k] = w;
    trace.demand_noise[k] = db;
    seen_on[k] = csv.line();
  }
  size_t missing = 0, first = 0;
  for (size_t k = 0; k < seen_on.size(); ++k)
    if (!seen_on[k] && missing++ == 0) first = k;
  if (missing) {
    const size_t moves = static_cast<size_t>(trace.moves);
    std::string more = missing > 1 ? " and " + std::to_string(missing - 1) + " more" : "";
    throw Error(source + ": missing row for (bus " + std::to_string(first / moves) + ", visit " +
                std::to_string(first % moves) + ")" + more + "; a trace needs one row per bus 0.." +
                std::to_string(trace.buses - 1) + " and visit 0.." + std::to_string(trace.moves - 1));
  }
  return trace;
}

Trace load_trace(const std::filesystem::path& path, const Scenario& scenario) {
  return parse_trace(read_file(path), path.string(), scenario);
}

std::string format_trace(const Trace& trace) {
  std::string out = "bus,visit,delay,demand_noise\n";
  for (int bus = 0; bus < trace.buses; ++bus)
    for (int visit = 0; visit < trace.moves; ++visit) {
      const size_t k = trace.index(bus, visit);
      out += std::to_string(bus) + ',' + std::to_string(visit) + ',' + format_double(trace.delay[k]) + ',' +
             format_double(trace.demand_noise[k]) + '\n';
    }
  return out;
}

}  // namespace debunch
