// Passenger mode (model.md §9): the per-scenario constants of the rider streams and the
// samplers that make every rider a pure function of (seed, station, k) (RiderModel,
// immutable and shared), and the mutable state of one run with the rules of an arrival
// (RiderQueues), which every corridor uses so that the worlds cannot disagree.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "debunch/common/random.hpp"
#include "debunch/scenario/scenario.hpp"

namespace debunch {

struct VisitRecord;  // simulation.hpp

// Rider draws (model.md §9). Counter layout: counter_bits(seed, Stream::Riders, station, k,
// index) with index 0 for the gap X_{j,k} ~ Exp(lambda_j) before rider k and index 1 for
// rider k's destination. Stream::Riders is its own stream id, so these counters never
// meet the (seed, Delay|Demand, bus, visit) ones of model.md §2.3.
// Samplers: X = -ln(u) / lambda_j (inversion, u in (0, 1)); the destination by inversion
// of P(m) (model.md §9), walking m = 1, 2, ... and accumulating a_{j+m} prod (1 - a_{j+l})
// until the running sum passes u; the rest of the mass goes to the last allowed m.
class RiderModel {
 public:
  RiderModel() = default;
  // `bus0_arrival[j]` is t_j^0, bus 0's scheduled arrival at visit j (Eq. 1).
  RiderModel(const Scenario& s, const std::vector<double>& bus0_arrival);

  bool enabled() const { return enabled_; }
  int stations() const { return n_; }  // N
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
  // P(m) of model.md §9 at index m for a rider of `station` (m = 1 ... last; 0 elsewhere).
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

// The riders of one run (model.md §9): every station's queue, the riders aboard every bus by
// destination and the loads, with the rules of an arrival (steps 1-3) and of
// passengers_unserved. Simulation and SumoCorridor both serve their riders through it.
// Reused across runs: once warm, a run allocates nothing.
class RiderQueues {
 public:
  RiderQueues() = default;
  // For `buses` buses of `visits` visits each (L N + 1); disabled (enabled() false, no
  // storage) when the model is, i.e. in the paper's mode. `model` must outlive this.
  RiderQueues(const RiderModel& model, int buses, int visits);

  bool enabled() const { return model_ != nullptr; }
  // A new run on the rider streams of `seed` (Trace::rider_seed): empty queues, empty buses.
  void reset(uint64_t seed);
  // Steps 1-3 at the arrival of `bus` at `visit` (time `arrival`): alighting, boarding
  // first come first served up to the capacity, left behind. Sets r's alightings,
  // boardings, load, left_behind, first_denied and wait; returns the queue the bus found
  // (riders with tau <= arrival not yet boarded; 0 at the last visit L N). A station's
  // arrivals must come in event order (time, ties by bus: model.md §2.4).
  int serve(int bus, int visit, double arrival, VisitRecord& r);
  // A departure from `station` at `departure`, recorded in records[record]: the last one
  // bounds passengers_unserved there.
  void departed(int station, double departure, size_t record);
  // At the end of the run: passengers_unserved (riders who arrived at a station before its
  // last departure and never boarded) on the record of that departure.
  void count_unserved(std::vector<VisitRecord>& records) const;

 private:
  // Riders of one station. Riders board first come first served, so the boarded ones are
  // always riders 0 ... boarded-1: the queue is riders boarded ... arrived-1, whose arrival
  // times are waiting[head ...]. `next_tau` is rider `arrived`'s arrival time (drawn, not
  // yet reached).
  struct StationRiders {
    std::vector<double> waiting;  // reused across runs: no allocation once warm
    size_t head = 0;
    uint32_t arrived = 0;         // riders generated with tau <= the last bus's arrival
    uint32_t boarded = 0;
    uint32_t denied_upto = 0;     // riders < this that were left behind are counted
    double next_tau = 0.0;
    double last_departure = -1.0;  // the last departure from here so far, and its record
    size_t last_record = 0;
  };
  const RiderModel* model_ = nullptr;
  int n_ = 0, visits_ = 0;
  RiderModel::Keys keys_;           // the rider draws' keys for the run's seed
  std::vector<StationRiders> stations_;
  std::vector<int> aboard_;         // [bus * N + destination]: riders aboard
  std::vector<int> load_;           // per bus
};

}  // namespace debunch
