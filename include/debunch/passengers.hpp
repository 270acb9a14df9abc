// Passenger mode (SPEC 9): the per-scenario constants of the rider streams and the
// samplers that make every rider a pure function of (seed, station, k). The mutable
// queues and loads live in Simulation; this part is immutable and shared.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "debunch/random.hpp"
#include "debunch/scenario.hpp"

namespace debunch {

// Rider draws (SPEC 9). Counter layout: counter_bits(seed, Stream::Riders, station, k,
// index) with index 0 for the gap X_{j,k} ~ Exp(lambda_j) before rider k and index 1 for
// rider k's destination. Stream::Riders is its own stream id, so these counters never
// meet the (seed, Delay|Demand, bus, visit) ones of SPEC 2.3.
// Samplers: X = -ln(u) / lambda_j (inversion, u in (0, 1)); the destination by inversion
// of P(m) (SPEC 9), walking m = 1, 2, ... and accumulating a_{j+m} prod (1 - a_{j+l})
// until the running sum passes u; the rest of the mass goes to the last allowed m.
class RiderModel {
 public:
  RiderModel() = default;
  // `bus0_arrival[j]` is t_j^0, bus 0's scheduled arrival at visit j (Eq. 1).
  RiderModel(const Scenario& s, const std::vector<double>& bus0_arrival);

  bool enabled() const { return enabled_; }
  double rate(int station) const { return rate_[static_cast<size_t>(station)]; }
  // tau_start,j = t_j^0 - H: the stream of station j starts one headway before bus 0.
  double start(int station) const { return start_[static_cast<size_t>(station)]; }
  // The part of counter_bits(seed, Stream::Riders, ., ., index) that depends on the seed
  // alone, for index 0 (gaps) and 1 (destinations): a run computes it once, and each draw
  // is then one mix64 (the same bits as counter_bits).
  struct Keys {
    uint64_t gap = 0, destination = 0;
  };
  static Keys keys(uint64_t seed) {
    const uint64_t h = mix64(seed), s = static_cast<uint64_t>(Stream::Riders) << 32;
    return {mix64(h ^ s), mix64(h ^ (s | 1))};
  }
  // X_{j,k}: the gap before rider k of station j (infinite when lambda_j = 0).
  double gap(const Keys& keys, int station, uint32_t k) const {
    const double u = to_unit_open(mix64(keys.gap ^ (static_cast<uint64_t>(station) << 32 | k)));
    return -std::log(u) * inv_rate_[static_cast<size_t>(station)];
  }
  double gap(uint64_t seed, int station, uint32_t k) const { return gap(keys(seed), station, k); }
  // The station where rider k of station j gets off: (j + m) mod N.
  int destination(const Keys& keys, int station, uint32_t k) const;
  int destination(uint64_t seed, int station, uint32_t k) const { return destination(keys(seed), station, k); }
  // P(m) of SPEC 9 at index m for a rider of `station` (m = 1 ... last; 0 elsewhere).
  std::vector<double> destination_pmf(int station) const;
  // D = dead_time [A + B > 0] + max(b B, b_a A) (parallel) or + b B + b_a A (serial).
  double dwell(int boardings, int alightings) const {
    if (boardings + alightings == 0) return 0.0;
    const double b = board_time_ * boardings, a = alight_time_ * alightings;
    return dead_time_ + (serial_ ? b + a : (b > a ? b : a));
  }
  // C, or the largest int when capacity = 0 (unlimited).
  int capacity() const { return capacity_; }

 private:
  bool enabled_ = false;
  bool serial_ = false;
  int n_ = 0;
  int capacity_ = 0;
  double board_time_ = 0.0, alight_time_ = 0.0, dead_time_ = 0.0;
  std::vector<double> rate_, inv_rate_, start_, share_;
};

}  // namespace debunch
