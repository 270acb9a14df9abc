// GTFS import speed (model.md §10): stop_times rows per second on a large generated feed (target
// >= 2 M rows/s), and the peak memory of the import, which must grow with the chosen
// route's rows, not with the feed's size (stop_times.txt is streamed).
// The feed: 200 loop routes of 40 stops, a trip every 4 minutes from 05:00 to 24:00 (285
// per route): 2.28 M stop_times rows, about 100 MB. The route imported holds 1/200 of them.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "debunch/gtfs/import.hpp"

namespace {

namespace fs = std::filesystem;

constexpr int kRoutes = 200, kStops = 40, kTrips = 285;

struct Feed {
  fs::path dir;
  long long rows = 0;
  uintmax_t bytes = 0;
};

const Feed& generated_feed() {
  static const Feed feed = [] {
    Feed f;
    std::string tmpl = (fs::temp_directory_path() / "debunch-gtfs-bench-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) std::abort();
    f.dir = tmpl;
    auto open = [&](const char* name) { return std::fopen((f.dir / name).c_str(), "wb"); };
    FILE* routes = open("routes.txt");
    FILE* stops = open("stops.txt");
    FILE* trips = open("trips.txt");
    FILE* times = open("stop_times.txt");
    FILE* cal = open("calendar.txt");
    std::fputs("service_id,monday,tuesday,wednesday,thursday,friday,saturday,sunday,start_date,end_date\n"
               "WK,1,1,1,1,1,0,0,20260101,20261231\n", cal);
    std::fputs("route_id,route_short_name,route_type\n", routes);
    std::fputs("stop_id,stop_name,stop_lat,stop_lon\n", stops);
    std::fputs("route_id,service_id,trip_id,direction_id,block_id\n", trips);
    std::fputs("trip_id,arrival_time,departure_time,stop_id,stop_sequence\n", times);
    for (int r = 0; r < kRoutes; ++r) {
      std::fprintf(routes, "R%d,%d,3\n", r, r);
      for (int s = 0; s < kStops; ++s)  // a ring of stops about 300 m apart
        std::fprintf(stops, "S%d_%d,Stop %d of %d,%.6f,%.6f\n", r, s, s, r, 0.05 * r + 0.01 * std::sin(s * 0.157),
                     0.01 * std::cos(s * 0.157));
      for (int t = 0; t < kTrips; ++t) {
        std::fprintf(trips, "R%d,WK,R%d_T%d,0,B%d_%d\n", r, r, t, r, t % 8);
        int clock = 5 * 3600 + t * 240;
        for (int s = 0; s <= kStops; ++s) {  // back to stop 0: a loop
          std::fprintf(times, "R%d_T%d,%02d:%02d:%02d,%02d:%02d:%02d,S%d_%d,%d\n", r, t, clock / 3600, clock / 60 % 60,
                       clock % 60, clock / 3600, clock / 60 % 60, clock % 60, r, s % kStops, s + 1);
          clock += 60 + (s % 3) * 10;
          ++f.rows;
        }
      }
    }
    for (FILE* x : {routes, stops, trips, times, cal}) std::fclose(x);
    f.bytes = fs::file_size(f.dir / "stop_times.txt");
    return f;
  }();
  return feed;
}

long max_rss_kb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

void BM_ImportGtfs(benchmark::State& state) {
  const Feed& feed = generated_feed();
  debunch::gtfs::ImportOptions o;
  o.route = "R7";
  o.date = 20260609;
  o.from = 7 * 3600;
  o.to = 9 * 3600;
  const long rss_before = max_rss_kb();
  for (auto _ : state) {
    auto r = debunch::gtfs::import_route(feed.dir, o);
    benchmark::DoNotOptimize(r);
  }
  state.counters["rows/s"] =
      benchmark::Counter(static_cast<double>(feed.rows) * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate);
  state.counters["rows"] = static_cast<double>(feed.rows);
  state.counters["stop_times_MB"] = static_cast<double>(feed.bytes) / 1e6;
  state.counters["peak_rss_MB"] = static_cast<double>(max_rss_kb()) / 1024.0;
  state.counters["rss_growth_MB"] = static_cast<double>(max_rss_kb() - rss_before) / 1024.0;
}
BENCHMARK(BM_ImportGtfs)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace
