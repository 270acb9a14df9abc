#include "debunch/model/disturbance.hpp"

#include <cmath>

#include "debunch/common/random.hpp"

namespace debunch {

double truncated_normal(double mu, double sigma, double lo, double hi, double u) {
  double a = (lo - mu) / sigma, b = (hi - mu) / sigma;
  // Invert in the lower tail for accuracy: for a > 0 sample the mirror image.
  const bool mirror = a > 0.0;
  if (mirror) {
    const double t = a;
    a = -b;
    b = -t;
  }
  const double fa = normal_cdf(a), fb = normal_cdf(b);
  double z = normal_quantile(fa + u * (fb - fa));
  z = z < a ? a : (z > b ? b : z);  // rounding at the edges
  return mu + sigma * (mirror ? -z : z);
}

double truncated_normal_mean(double mu, double sigma, double lo, double hi) {
  const double a = (lo - mu) / sigma, b = (hi - mu) / sigma;
  const double z = normal_cdf(b) - normal_cdf(a);
  return mu + sigma * (normal_pdf(a) - normal_pdf(b)) / z;
}

double truncated_normal_std(double mu, double sigma, double lo, double hi) {
  const double a = (lo - mu) / sigma, b = (hi - mu) / sigma;
  const double z = normal_cdf(b) - normal_cdf(a);
  const double m = (normal_pdf(a) - normal_pdf(b)) / z;
  const double v = 1.0 + (a * normal_pdf(a) - b * normal_pdf(b)) / z - m * m;
  return sigma * std::sqrt(v);
}

DisturbanceModel::DisturbanceModel(const Schedule& schedule) : schedule_(&schedule) {
  const Scenario& s = schedule.scenario();
  const int n = s.station_count();
  mu_.resize(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j) {
    // model.md §2.3: mu_j = mu_0 + kappa rho_j.
    mu_[static_cast<size_t>(j)] = s.delay.mean + s.delay.volume_shift * schedule.rho(j);
  }
}

double DisturbanceModel::delay(int segment, double u) const {
  const DelayModel& d = schedule_->scenario().delay;
  switch (d.distribution) {
    case DelayDistribution::TruncatedNormal:
      return truncated_normal(mu_[static_cast<size_t>(segment)], d.std, d.min, d.max, u);
    case DelayDistribution::Uniform:
      return d.min + u * (d.max - d.min);
    case DelayDistribution::Empirical: {
      // Resample the observed delays of this segment (the paper's non-parametric source).
      const std::vector<double>& xs = d.samples[static_cast<size_t>(segment)];
      size_t k = static_cast<size_t>(u * static_cast<double>(xs.size()));
      if (k >= xs.size()) k = xs.size() - 1;
      return xs[k];
    }
    case DelayDistribution::None:
      break;
  }
  return 0.0;
}

double DisturbanceModel::demand_noise(double u) const {
  const DemandModel& d = schedule_->scenario().demand;
  if (d.distribution == DemandDistribution::None) return 0.0;
  return d.min + u * (d.max - d.min);
}

double DisturbanceModel::correlation() const { return schedule_->scenario().delay.correlation; }

void correlate_uniforms(double phi, double* u, size_t count) {
  const double innovation = std::sqrt(1.0 - phi * phi);
  double z = 0.0;
  for (size_t k = 0; k < count; ++k) {
    const double eps = portable_normal_quantile(u[k]);
    z = k == 0 ? eps : phi * z + innovation * eps;
    u[k] = portable_normal_cdf(z);
  }
}

void DisturbanceModel::sample(uint64_t seed, Trace& trace) const {
  const Scenario& s = schedule_->scenario();
  const int moves = s.loops * s.station_count();
  if (trace.buses != s.buses || trace.moves != moves) trace = Trace(s.buses, moves);
  trace.rider_seed = seed;
  const int n = s.station_count();
  // phi = 0 (or no key): Q_j(U) directly, not through Phi(Phi^-1(U)), so that the bytes
  // are those of independent draws (model.md §2.3).
  const double phi = s.delay.correlation;
  const bool chained = phi != 0.0 && s.delay.distribution != DelayDistribution::None;
  for (int i = 0; i < s.buses; ++i) {
    for (int p = 0; p < moves; ++p) {
      const size_t k = trace.index(i, p);
      const auto bus = static_cast<uint32_t>(i), visit = static_cast<uint32_t>(p);
      const double u = to_unit_open(counter_bits(seed, Stream::Delay, bus, visit));
      trace.delay[k] = chained ? u : delay(p % n, u);  // chained: U_k for now
      trace.demand_noise[k] =
          demand_noise(to_unit_open(counter_bits(seed, Stream::Demand, bus, visit)));
    }
  }
  if (!chained) return;
  // Segment j's chain: move p = loop N + j of bus i is link k = loop M + i, the
  // timetable's order (overtaking does not reorder it).
  std::vector<double> chain(static_cast<size_t>(s.loops) * static_cast<size_t>(s.buses));
  for (int j = 0; j < n; ++j) {
    for (int loop = 0, k = 0; loop < s.loops; ++loop)
      for (int i = 0; i < s.buses; ++i) chain[static_cast<size_t>(k++)] = trace.delay[trace.index(i, loop * n + j)];
    correlate_uniforms(phi, chain.data(), chain.size());
    for (int loop = 0, k = 0; loop < s.loops; ++loop)
      for (int i = 0; i < s.buses; ++i)
        trace.delay[trace.index(i, loop * n + j)] = delay(j, chain[static_cast<size_t>(k++)]);
  }
}

Trace DisturbanceModel::sample(uint64_t seed) const {
  Trace t;
  sample(seed, t);
  return t;
}

double DisturbanceModel::delay_mean(int segment) const {
  const DelayModel& d = schedule_->scenario().delay;
  switch (d.distribution) {
    case DelayDistribution::TruncatedNormal:
      return truncated_normal_mean(mu_[static_cast<size_t>(segment)], d.std, d.min, d.max);
    case DelayDistribution::Uniform:
      return 0.5 * (d.min + d.max);
    case DelayDistribution::Empirical: {
      const std::vector<double>& xs = d.samples[static_cast<size_t>(segment)];
      double sum = 0.0;
      for (double x : xs) sum += x;
      return sum / static_cast<double>(xs.size());
    }
    case DelayDistribution::None:
      break;
  }
  return 0.0;
}

double DisturbanceModel::delay_std(int segment) const {
  const DelayModel& d = schedule_->scenario().delay;
  switch (d.distribution) {
    case DelayDistribution::TruncatedNormal:
      return truncated_normal_std(mu_[static_cast<size_t>(segment)], d.std, d.min, d.max);
    case DelayDistribution::Uniform:
      return (d.max - d.min) / std::sqrt(12.0);
    case DelayDistribution::Empirical: {
      // The std of the resampled (empirical) distribution itself: divide by n.
      const std::vector<double>& xs = d.samples[static_cast<size_t>(segment)];
      const double m = delay_mean(segment);
      double ss = 0.0;
      for (double x : xs) ss += (x - m) * (x - m);
      return std::sqrt(ss / static_cast<double>(xs.size()));
    }
    case DelayDistribution::None:
      break;
  }
  return 0.0;
}

}  // namespace debunch
