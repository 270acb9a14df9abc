#include "debunch/eval/measures.hpp"

#include <algorithm>
#include <cmath>

#include "debunch/common/random.hpp"

namespace debunch {

Measures measure(const Schedule& schedule, const std::vector<VisitRecord>& records) {
  const Scenario& s = schedule.scenario();
  const int n = schedule.stations(), visits = schedule.visits_per_bus();
  const double H = s.headway;
  double max_e = 0, max_d = 0, sum_e2 = 0, sum_d2 = 0, sum_h = 0, sum_h2 = 0;
  double bunched = 0, gaps = 0, arrivals = 0;
  double hold = 0, signal = 0, cruise = 0, reward = 0, cost = 0, moves = 0;
  double trip = 0, trips = 0;
  // model.md §9 (all zero in the paper's mode).
  double boarded = 0, alighted = 0, wait = 0, ride = 0, max_load = 0, load = 0, crowded = 0;
  double denied = 0, first_denied = 0, unserved = 0;
  const int capacity = s.passengers ? s.passengers->capacity : 0;
  std::vector<double> station_h(static_cast<size_t>(n)), station_h2(static_cast<size_t>(n));
  for (int i = 0; i < s.buses; ++i) {
    const VisitRecord* bus = &records[static_cast<size_t>(i) * static_cast<size_t>(visits)];
    for (int p = 0; p < visits; ++p) {
      const VisitRecord& r = bus[p];
      // Riders: waits of the boarders; ride = sum of alighting times - boarding times.
      boarded += r.boardings;
      alighted += r.alightings;
      wait += r.wait;
      ride += r.arrival * (r.alightings - r.boardings);
      denied += r.left_behind;
      first_denied += r.first_denied;
      unserved += r.unserved;
      max_load = std::max(max_load, static_cast<double>(r.load));
      if (r.has_move) {  // control effort, reward and cost over all moves
        load += r.load;
        crowded += capacity > 0 && r.load > 0.8 * capacity;
        hold += r.u.hold;
        signal += std::fabs(r.u.signal);
        cruise += std::fabs(r.u.cruise);
        reward += r.reward;
        cost += r.cost;
        moves += 1;
      }
      if (p >= 1) {  // deviations and headways over arrivals p >= 1 (model.md §7)
        const double e = r.schedule_deviation, d = r.headway_deviation, h = r.headway;
        max_e = std::max(max_e, std::fabs(e));
        max_d = std::max(max_d, std::fabs(d));
        sum_e2 += e * e;
        sum_d2 += d * d;
        sum_h += h;
        sum_h2 += h * h;
        bunched += h < 0.25 * H;
        gaps += h > 2.0 * H;
        arrivals += 1;
        station_h[static_cast<size_t>(p % n)] += h;
        station_h2[static_cast<size_t>(p % n)] += h * h;
      }
      if (p % n == 0 && p + n < visits) {  // one loop: terminal departure to return
        trip += bus[p + n].arrival - r.departure;
        trips += 1;
      }
    }
  }
  // Excess wait time (TfL): sum h^2 / (2 sum h) - H/2 per station, mean over stations.
  double ewt = 0;
  int ewt_stations = 0;
  for (int j = 0; j < n; ++j) {
    if (station_h[static_cast<size_t>(j)] > 0) {
      ewt += station_h2[static_cast<size_t>(j)] / (2 * station_h[static_cast<size_t>(j)]) - H / 2;
      ++ewt_stations;
    }
  }
  const auto safe = [](double x, double d) { return d > 0 ? x / d : 0.0; };
  const double mean_h = safe(sum_h, arrivals);
  const double var_h = std::max(0.0, safe(sum_h2, arrivals) - mean_h * mean_h);
  return {max_e,
          max_d,
          std::sqrt(safe(sum_e2, arrivals)),
          std::sqrt(safe(sum_d2, arrivals)),
          std::sqrt(var_h) / H,  // c_vh with the population std of h (TCQSM)
          safe(ewt, ewt_stations),
          safe(bunched, arrivals),
          safe(gaps, arrivals),
          safe(hold, moves),
          safe(signal, moves),
          safe(cruise, moves),
          safe(reward, moves),
          cost,
          safe(trip, trips),
          boarded,
          safe(wait, boarded),
          safe(wait, boarded) - (boarded > 0 ? H / 2 : 0.0),
          safe(ride, alighted),
          safe(wait + ride, alighted),
          max_load,
          safe(load, moves),
          safe(crowded, moves),
          denied,
          safe(first_denied, boarded),
          unserved};
}

std::vector<double> rider_waits(const Schedule& schedule, uint64_t seed, const std::vector<VisitRecord>& records) {
  std::vector<double> waits;
  const RiderModel& rm = schedule.riders();
  if (!rm.enabled()) return waits;
  const int n = schedule.stations(), visits = schedule.visits_per_bus(), buses = schedule.scenario().buses;
  struct Stop {
    double arrival;
    int bus;
    int boardings;
  };
  std::vector<Stop> stops;
  for (int j = 0; j < n; ++j) {
    stops.clear();
    for (int i = 0; i < buses; ++i)
      for (int p = j; p < visits - 1; p += n) {
        const VisitRecord& r = records[static_cast<size_t>(i) * static_cast<size_t>(visits) + static_cast<size_t>(p)];
        stops.push_back({r.arrival, i, r.boardings});
      }
    // Event order: time, ties by bus (model.md §2.4).
    std::sort(stops.begin(), stops.end(), [](const Stop& x, const Stop& y) {
      return x.arrival < y.arrival || (x.arrival == y.arrival && x.bus < y.bus);
    });
    uint32_t k = 0;
    double tau = rm.start(j);
    const RiderModel::Keys keys = RiderModel::keys(seed);
    for (const Stop& st : stops)
      for (int b = 0; b < st.boardings; ++b, ++k) {
        tau += rm.gap(keys, j, k);
        waits.push_back(st.arrival - tau);
      }
  }
  return waits;
}

// Hill (1970), "Algorithm 396: Student's t-quantiles", CACM 13(10), for the two-tailed
// probability p2; exact for df = 1, 2.
static double hill_t(double p2, double n) {
  if (n == 1.0) {
    const double x = p2 * M_PI_2;
    return std::cos(x) / std::sin(x);
  }
  if (n == 2.0) return std::sqrt(2.0 / (p2 * (2.0 - p2)) - 2.0);
  const double a = 1.0 / (n - 0.5);
  const double b = 48.0 / (a * a);
  double c = ((20700.0 * a / b - 98.0) * a - 16.0) * a + 96.36;
  const double d = ((94.5 / (b + c) - 3.0) / b + 1.0) * std::sqrt(a * M_PI_2) * n;
  double x = d * p2;
  double y = std::pow(x, 2.0 / n);
  if (y > 0.05 + a) {
    x = normal_quantile(0.5 * p2);
    y = x * x;
    if (n < 5.0) c += 0.3 * (n - 4.5) * (x + 0.6);
    c = (((0.05 * d * x - 5.0) * x - 7.0) * x - 2.0) * x + b + c;
    y = (((((0.4 * y + 6.3) * y + 36.0) * y + 94.5) / c - y - 3.0) / b + 1.0) * x;
    y = a * y * y;
    y = y > 0.002 ? std::exp(y) - 1.0 : 0.5 * y * y + y;
  } else {
    y = ((1.0 / (((n + 6.0) / (n * y) - 0.089 * d - 0.822) * (n + 2.0) * 3.0) +
          0.5 / (n + 4.0)) * y - 1.0) * (n + 1.0) / (n + 2.0) + 1.0 / y;
  }
  return std::sqrt(n * y);
}

double student_t_quantile(double p, int df) {
  if (p == 0.5) return 0.0;
  const double t = hill_t(2.0 * std::min(p, 1.0 - p), static_cast<double>(df));
  return p > 0.5 ? t : -t;
}

Interval mean_interval(const std::vector<double>& values) {
  const size_t n = values.size();
  if (n == 0) return {};
  double mean = 0;
  for (double v : values) mean += v;
  mean /= static_cast<double>(n);
  if (n == 1) return {mean, mean, mean};
  double ss = 0;
  for (double v : values) ss += (v - mean) * (v - mean);
  const double se = std::sqrt(ss / static_cast<double>(n - 1) / static_cast<double>(n));
  const double half = student_t_quantile(0.975, static_cast<int>(n) - 1) * se;
  return {mean, mean - half, mean + half};
}

Interval median_interval(std::vector<double> values) {
  if (values.empty()) return {};
  std::sort(values.begin(), values.end());
  const auto quantile = [&](double q) {
    const double pos = q * static_cast<double>(values.size() - 1);
    const size_t lo = static_cast<size_t>(std::floor(pos));
    const size_t hi = std::min(lo + 1, values.size() - 1);
    return values[lo] + (pos - static_cast<double>(lo)) * (values[hi] - values[lo]);
  };
  return {quantile(0.5), quantile(0.025), quantile(0.975)};
}

}  // namespace debunch
