// Disturbances (model.md §2.3, §2.7): the delay w on each move and the demand noise delta-beta
// at each visit. A random disturbance is sampled into a Trace by (seed, bus, visit) only,
// so a replayed trace and a sampled one go through the same simulator code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "debunch/model/schedule.hpp"

namespace debunch {

// w and delta-beta for every (bus, visit < L*N): the move after each visit.
struct Trace {
  int buses = 0;
  int moves = 0;  // per bus: L*N
  std::vector<double> delay;         // w_p^i at [bus * moves + visit]
  std::vector<double> demand_noise;  // delta-beta_p^i at [bus * moves + visit]
  // Passenger mode (model.md §9): the seed of the rider streams. sample() sets it to its seed;
  // a replayed trace takes the run's seed.
  uint64_t rider_seed = 0;

  Trace() = default;
  Trace(int buses_, int moves_)
      : buses(buses_), moves(moves_),
        delay(static_cast<size_t>(buses_) * static_cast<size_t>(moves_), 0.0),
        demand_noise(delay.size(), 0.0) {}
  size_t index(int bus, int visit) const {
    return static_cast<size_t>(bus) * static_cast<size_t>(moves) + static_cast<size_t>(visit);
  }
};

// Truncated normal by inversion: mu + sigma * Phi^-1(Phi(a) + u (Phi(b) - Phi(a))),
// a = (lo - mu) / sigma, b = (hi - mu) / sigma, u in (0, 1).
double truncated_normal(double mu, double sigma, double lo, double hi, double u);
// Closed-form mean and standard deviation of that truncated normal.
double truncated_normal_mean(double mu, double sigma, double lo, double hi);
double truncated_normal_std(double mu, double sigma, double lo, double hi);

// Correlated delays (model.md §2.3): the uniforms Phi(z_k) of one segment's chain, from the
// uniforms U_k of its links in chain order (k = loop * M + bus):
// eps_k = Phi^-1(U_k), z_0 = eps_0, z_k = phi z_{k-1} + sqrt(1 - phi^2) eps_k, with the
// portable Phi and Phi^-1 of random.hpp. In place: u[k] = U_k on entry, Phi(z_k) on exit.
// The delay of link k is then Q_j(u[k]) (DisturbanceModel::delay). phi in (0, 1).
void correlate_uniforms(double phi, double* u, size_t count);

// The scenario's delay and demand distributions with per-segment constants computed once.
class DisturbanceModel {
 public:
  explicit DisturbanceModel(const Schedule& schedule);

  // Fills `trace` (resized as needed) with the draws of `seed`. Draw order is irrelevant:
  // w_p^i uses counter (seed, Delay, i, p), delta-beta_p^i uses (seed, Demand, i, p).
  // With [disturbance.delay].correlation = phi > 0 the delays of each segment form a
  // chain (model.md §2.3): see correlate_uniforms().
  void sample(uint64_t seed, Trace& trace) const;
  Trace sample(uint64_t seed) const;

  // Delay draw for segment j from a uniform u in (0, 1) (model.md §2.3): Q_j(u).
  double delay(int segment, double u) const;
  // The correlation phi of the scenario's delays (0: independent).
  double correlation() const;
  double demand_noise(double u) const;
  // mu_j = mu_0 + kappa * rho_j: the mean of the normal before truncation.
  double delay_location(int segment) const { return mu_[static_cast<size_t>(segment)]; }
  // Standard deviation of the delay on segment j (closed form, or sample std for
  // empirical data): the noise floor of a causal controller.
  double delay_std(int segment) const;
  double delay_mean(int segment) const;

 private:
  const Schedule* schedule_;
  std::vector<double> mu_, cdf_lo_, cdf_span_;
};

}  // namespace debunch
