// Correlated delays (model.md §2.3, docs/model.md 2.3): every delay keeps its marginal, the
// normal scores of a segment's chain have lag-1 correlation phi, short chains equal a
// second computation in Python (tests/model/correlated_delays_golden.py), and phi = 0 or
// no key leaves every output and the scenario hash as they were.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "debunch/common/error.hpp"
#include "debunch/common/random.hpp"
#include "debunch/control/controller.hpp"
#include "debunch/eval/output.hpp"
#include "debunch/eval/sweep.hpp"
#include "debunch/model/disturbance.hpp"
#include "debunch/scenario/scenario_io.hpp"
#include "debunch/scenario/scenario_random.hpp"
#include "support/test_scenarios.hpp"

namespace debunch {
namespace {

using ::testing::HasSubstr;

// Phi by libm's erfc: a second Phi, not the portable one the sampler uses.
double phi_libm(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Closed-form CDF of N(mu, sigma) truncated to [lo, hi].
std::function<double(double)> truncated_cdf(double mu, double sigma, double lo, double hi) {
  const double fa = phi_libm((lo - mu) / sigma), fb = phi_libm((hi - mu) / sigma);
  return [=](double x) {
    if (x <= lo) return 0.0;
    if (x >= hi) return 1.0;
    return (phi_libm((x - mu) / sigma) - fa) / (fb - fa);
  };
}

Scenario beijing_with(double phi, DelayDistribution d = DelayDistribution::TruncatedNormal, int buses = 19,
                      int loops = 2) {
  Scenario s = testing::beijing(buses, loops);
  s.delay.distribution = d;
  s.delay.correlation = phi;
  return s;
}

// Every delay of `seeds` draws, pooled over segments, buses and visits.
std::vector<double> pooled_delays(const Scenario& s, int seeds) {
  const Schedule schedule(s);
  const DisturbanceModel model(schedule);
  std::vector<double> all;
  Trace t;
  for (int seed = 0; seed < seeds; ++seed) {
    model.sample(static_cast<uint64_t>(seed), t);
    all.insert(all.end(), t.delay.begin(), t.delay.end());
  }
  return all;
}

// The largest |F_n(x) - F(x)| at the sample's deciles q = 0.1 ... 0.9: F evaluated at the
// empirical q-quantile should be q.
double worst_decile_error(std::vector<double> xs, const std::function<double(double)>& cdf) {
  std::sort(xs.begin(), xs.end());
  double worst = 0.0;
  for (int d = 1; d <= 9; ++d) {
    const double q = d / 10.0;
    const double x = xs[static_cast<size_t>(q * static_cast<double>(xs.size()))];
    worst = std::max(worst, std::fabs(cdf(x) - q));
  }
  return worst;
}

// Tolerance of the marginal tests: 500 seeds x 19 buses x 40 moves = 380,000 draws in
// chains of 38 links. Correlation phi inflates the variance of a sample proportion by at
// most (1 + phi) / (1 - phi) (= 9 at phi = 0.8), so the effective sample is >= 42,000
// independent draws and a decile's error has standard deviation <= 0.5 / sqrt(42,000)
// = 0.0024: 0.012 is 5 of them. Dropping the sqrt(1 - phi^2) factor would widen the
// normal scores by 1/0.6 and move the first decile by ~0.1.
constexpr int kSeeds = 500;
constexpr double kDecileTolerance = 0.012;

TEST(CorrelatedDelays, TruncatedNormalKeepsItsMarginal) {
  for (double mean : {0.0, -20.0}) {  // -20: the window lies above mu_j, the sampler mirrors
    Scenario s = beijing_with(0.8);
    s.delay.mean = mean;
    const double mu = mean + 10.0 * 0.01;  // mu_j = mu_0 + kappa rho_j, rho_j = 1/100
    const std::vector<double> w = pooled_delays(s, kSeeds);
    EXPECT_GE(*std::min_element(w.begin(), w.end()), -5.0);
    EXPECT_LE(*std::max_element(w.begin(), w.end()), 30.0);
    EXPECT_LT(worst_decile_error(w, truncated_cdf(mu, 10.0, -5.0, 30.0)), kDecileTolerance)
        << "mean " << mean;
    double m = 0, m2 = 0;
    for (double x : w) m += x;
    m /= static_cast<double>(w.size());
    for (double x : w) m2 += (x - m) * (x - m);
    const double sd = std::sqrt(m2 / static_cast<double>(w.size()));
    // Standard error of the mean <= sd * sqrt(9 / 380,000) ~ 0.034 s: 0.15 s is 4.5 of them.
    EXPECT_NEAR(m, truncated_normal_mean(mu, 10.0, -5.0, 30.0), 0.15) << "mean " << mean;
    EXPECT_NEAR(sd, truncated_normal_std(mu, 10.0, -5.0, 30.0), 0.15) << "mean " << mean;
  }
}

TEST(CorrelatedDelays, UniformAndEmpiricalKeepTheirMarginals) {
  const std::vector<double> w = pooled_delays(beijing_with(0.8, DelayDistribution::Uniform), kSeeds);
  EXPECT_GE(*std::min_element(w.begin(), w.end()), -5.0);
  EXPECT_LE(*std::max_element(w.begin(), w.end()), 30.0);
  EXPECT_LT(worst_decile_error(w, [](double x) { return (x + 5.0) / 35.0; }), kDecileTolerance);

  Scenario s = beijing_with(0.8, DelayDistribution::Empirical);
  s.delay.samples.assign(20, {-1.0, 2.0, 6.0});  // each observation has probability 1/3
  const std::vector<double> e = pooled_delays(s, kSeeds);
  for (double v : {-1.0, 2.0, 6.0}) {
    const double share = static_cast<double>(std::count(e.begin(), e.end(), v)) / static_cast<double>(e.size());
    EXPECT_NEAR(share, 1.0 / 3.0, kDecileTolerance) << v;
  }
}

// Pearson correlation of pairs (a_k, b_k).
double correlation(const std::vector<double>& a, const std::vector<double>& b) {
  double ma = 0, mb = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    ma += a[k];
    mb += b[k];
  }
  ma /= static_cast<double>(a.size());
  mb /= static_cast<double>(b.size());
  double sab = 0, saa = 0, sbb = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    sab += (a[k] - ma) * (b[k] - mb);
    saa += (a[k] - ma) * (a[k] - ma);
    sbb += (b[k] - mb) * (b[k] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

// The normal scores Phi^-1(F(w)) of a segment's chain, in chain order (k = loop M + bus),
// with F the closed form; then lag-1 and lag-2 pairs along the chain, and pairs of the same
// bus on neighbouring segments (different chains: independent).
struct ChainPairs {
  std::vector<double> lag1_a, lag1_b, lag2_a, lag2_b, cross_a, cross_b;
};

constexpr int kChainSeeds = 300;

ChainPairs chain_pairs(const Scenario& s, const std::function<double(double)>& cdf) {
  const Schedule schedule(s);
  const DisturbanceModel model(schedule);
  const int n = s.station_count(), m = s.buses;
  ChainPairs out;
  Trace t;
  std::vector<double> scores(static_cast<size_t>(m) * static_cast<size_t>(s.loops * n));
  for (int seed = 0; seed < kChainSeeds; ++seed) {
    model.sample(static_cast<uint64_t>(seed), t);
    for (size_t k = 0; k < t.delay.size(); ++k) scores[k] = normal_quantile(cdf(t.delay[k]));
    auto score = [&](int bus, int visit) { return scores[t.index(bus, visit)]; };
    for (int j = 0; j < n; ++j) {
      std::vector<double> z;
      for (int loop = 0; loop < s.loops; ++loop)
        for (int i = 0; i < m; ++i) z.push_back(score(i, loop * n + j));
      for (size_t k = 1; k < z.size(); ++k) {
        out.lag1_a.push_back(z[k - 1]);
        out.lag1_b.push_back(z[k]);
        if (k >= 2) {
          out.lag2_a.push_back(z[k - 2]);
          out.lag2_b.push_back(z[k]);
        }
      }
      if (j + 1 < n)
        for (int i = 0; i < m; ++i) {
          out.cross_a.push_back(score(i, j));
          out.cross_b.push_back(score(i, j + 1));
        }
    }
  }
  return out;
}

// 300 seeds x 20 segments x 37 neighbours = 222,000 lag-1 pairs. For an AR(1) the sample
// lag-1 correlation has variance about (1 - phi^2) / n (Bartlett), so its standard error is
// below 0.0021 (phi = 0.3; 0.0013 at phi = 0.8; lag 2 and independent pairs alike): 0.01 is
// nearly 5 of them. A chain in another order (bus-major, say) would give lag-1 pairs across
// loops of one bus and neighbours on other segments, both near 0 here.
constexpr double kCorrelationTolerance = 0.01;

TEST(CorrelatedDelays, NormalScoresOfAChainHaveLagOneCorrelationPhi) {
  for (double phi : {0.3, 0.8}) {
    const auto tn = chain_pairs(beijing_with(phi), truncated_cdf(0.1, 10.0, -5.0, 30.0));
    EXPECT_NEAR(correlation(tn.lag1_a, tn.lag1_b), phi, kCorrelationTolerance) << "phi " << phi;
    EXPECT_NEAR(correlation(tn.lag2_a, tn.lag2_b), phi * phi, kCorrelationTolerance) << "phi " << phi;
    EXPECT_NEAR(correlation(tn.cross_a, tn.cross_b), 0.0, kCorrelationTolerance) << "phi " << phi;
    const auto un = chain_pairs(beijing_with(phi, DelayDistribution::Uniform), [](double w) { return (w + 5.0) / 35.0; });
    EXPECT_NEAR(correlation(un.lag1_a, un.lag1_b), phi, kCorrelationTolerance) << "uniform, phi " << phi;
  }
  // No key: independent draws.
  const auto ind = chain_pairs(beijing_with(0.0), truncated_cdf(0.1, 10.0, -5.0, 30.0));
  EXPECT_NEAR(correlation(ind.lag1_a, ind.lag1_b), 0.0, kCorrelationTolerance);
}

// Values printed by tests/model/correlated_delays_golden.py (Python's math.erfc and
// statistics.NormalDist, not this code's Phi and Phi^-1): Beijing line 16 with 3 buses and
// 2 loops, segment 5, so the chain is the moves p = 5, 25 of buses 0, 1, 2 in turn.
TEST(CorrelatedDelays, ShortChainsMatchAnIndependentScript) {
  const int j = 5;
  auto chain = [&](const Scenario& s, uint64_t seed) {
    const Schedule schedule(s);
    const Trace t = DisturbanceModel(schedule).sample(seed);
    std::vector<double> w;
    for (int loop = 0; loop < 2; ++loop)
      for (int i = 0; i < 3; ++i) w.push_back(t.delay[t.index(i, loop * 20 + j)]);
    return w;
  };
  auto expect_near = [](const std::vector<double>& got, const std::vector<double>& want, double tol,
                        const char* what) {
    ASSERT_EQ(got.size(), want.size());
    for (size_t k = 0; k < want.size(); ++k) EXPECT_NEAR(got[k], want[k], tol) << what << ", link " << k;
  };
  // The U_k of seed 7: the counter of the independent case, exactly.
  const std::vector<double> u = {0.40509447102384877, 0.2376779355458446, 0.96584092719894177,
                                 0.94351001437756732, 0.89849485463988199, 0.80366105971332968};
  for (int k = 0; k < 6; ++k)
    EXPECT_EQ(to_unit_open(counter_bits(7, Stream::Delay, static_cast<uint32_t>(k % 3),
                                        static_cast<uint32_t>((k / 3) * 20 + j))),
              u[static_cast<size_t>(k)]);

  expect_near(chain(beijing_with(0.6, DelayDistribution::TruncatedNormal, 3, 2), 7),
              {2.27244004814722, -0.66314019767510235, 12.548143445581514, 20.244446774397623, 22.561948480303904,
               21.02717830957085},
              1e-9, "truncated normal, phi 0.6");
  Scenario mirrored = beijing_with(0.9, DelayDistribution::TruncatedNormal, 3, 2);
  mirrored.delay.mean = -20.0;
  expect_near(chain(mirrored, 11),
              {1.9318956089326775, 3.2641857195985615, 1.62548398283203, 3.3184812055506683, 2.0284467689758081,
               0.80046563476660992},
              1e-9, "truncated normal mirrored, phi 0.9");
  expect_near(chain(beijing_with(0.3, DelayDistribution::Uniform, 3, 2), 7),
              {9.1783064858347068, 2.9007020304242594, 27.720317612505966, 29.136972391504422, 28.753837913503745,
               26.939336857251039},
              1e-9, "uniform, phi 0.3");
  Scenario empirical = beijing_with(0.6, DelayDistribution::Empirical, 3, 2);
  empirical.delay.samples.assign(20, {0.0});
  empirical.delay.samples[j] = {-2.0, 0.0, 1.0, 4.0, 9.0};
  expect_near(chain(empirical, 7), {1, 0, 9, 9, 9, 9}, 0.0, "empirical, phi 0.6");
  // Independent draws of the same seed differ from the chain after its first link only.
  const std::vector<double> ind = chain(beijing_with(0.0, DelayDistribution::Uniform, 3, 2), 7);
  const std::vector<double> cor = chain(beijing_with(0.3, DelayDistribution::Uniform, 3, 2), 7);
  EXPECT_NEAR(ind[0], cor[0], 1e-12);  // z_0 = eps_0
  EXPECT_EQ(ind[0], -5.0 + 35.0 * u[0]);
  EXPECT_GT(std::fabs(ind[1] - cor[1]), 0.1);
}

// Demand noise and rider seed do not depend on phi; nor does a chain on any controller
// (sample() sees only the seed): the same seed gives the same trace twice.
TEST(CorrelatedDelays, OnlyTheDelaysChange) {
  const Schedule a(beijing_with(0.0)), b(beijing_with(0.7));
  const Trace ta = DisturbanceModel(a).sample(5), tb = DisturbanceModel(b).sample(5);
  EXPECT_EQ(ta.demand_noise, tb.demand_noise);
  EXPECT_EQ(ta.rider_seed, tb.rider_seed);
  EXPECT_NE(ta.delay, tb.delay);
  EXPECT_EQ(DisturbanceModel(b).sample(5).delay, tb.delay);
}

std::string visits_of(const Scenario& s, uint64_t seed, Controller& c) {
  const Schedule schedule(s);
  Trace trace = DisturbanceModel(schedule).sample(seed);
  return visits_csv(schedule, simulate(schedule, trace, c));
}

// FNV-1a 64 of a text, to pin a whole visits.csv in one number.
uint64_t fnv1a(const std::string& text) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : text) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

// Today's bytes, recorded before correlated delays existed: `debunch simulate --scenario
// NAME --seed 3 -c none|headway` built from commit 35f5790, the scenario_hash of its
// summary.json and the FNV-1a 64 of its visits.csv (the build of this branch writes the
// same files, byte for byte).
struct Recorded {
  const char* name;
  const char* hash;
  uint64_t visits_none, visits_headway;
};
constexpr Recorded kBeforeCorrelation[] = {
      {"beijing-line-16", "9f32972cd1c5846d", 0x0b522882dc20ea09ULL, 0x93c2ff11b7b70391ULL},
      {"beijing-line-16-crowded", "c35624db069f7d15", 0x09946b77707280f9ULL, 0x153e871629352af2ULL},
      {"beijing-line-16-high-volume", "bb865421b3a40d1f", 0xc06a19272b530f8dULL, 0x1022e91526eee702ULL},
      {"beijing-line-16-passengers", "696469fd8f9397a4", 0x9afa4c8e6975decaULL, 0x73c93ef366d13c96ULL},
      {"beijing-line-16-train", "c4f3825d359f0ff2", 0x15c85fab947d11ceULL, 0x56b477422af3b189ULL},
      {"beijing-line-16-volume", "c5660b3bd896bcc6", 0x60f7a89a75427763ULL, 0x984528ad952a0f3cULL},
      {"usf-bullrunner-d", "2241d70bd648633b", 0xa8a73afcc005b129ULL, 0x003df08a0e081911ULL},
};

// phi = 0 written out (as an integer or a float) is the file without the key: the same
// hash, the same file when formatted, the same trace and visits.csv, on every built-in;
// and both are what the code gave before correlated delays.
TEST(CorrelatedDelays, ZeroOrNoKeyChangesNoByteOnEveryBuiltinScenario) {
  const std::vector<std::string> names = builtin_scenario_names();
  ASSERT_EQ(names.size(), std::size(kBeforeCorrelation));
  for (const Recorded& r : kBeforeCorrelation) {
    ASSERT_NE(std::find(names.begin(), names.end(), r.name), names.end()) << r.name;
    const Scenario base = load_scenario(r.name);
    EXPECT_EQ(scenario_hash(base), r.hash) << r.name;
    NoControl none;
    HeadwayHolding headway;
    EXPECT_EQ(fnv1a(visits_of(base, 3, none)), r.visits_none) << r.name;
    EXPECT_EQ(fnv1a(visits_of(base, 3, headway)), r.visits_headway) << r.name;
  }
  for (const std::string& name : names) {
    const Scenario base = load_scenario(name);
    ASSERT_EQ(base.delay.correlation, 0.0) << name;
    for (const char* zero : {"0", "0.0", "-0.0"}) {
      const Scenario s = load_scenario(name, {}, {{"disturbance.delay.correlation", zero}});
      EXPECT_EQ(scenario_hash(s), scenario_hash(base)) << name << " " << zero;
      EXPECT_EQ(format_scenario(s), format_scenario(base)) << name << " " << zero;
      for (uint64_t seed : {0ULL, 7ULL}) {
        const Schedule sb(base), ss(s);
        const Trace tb = DisturbanceModel(sb).sample(seed), ts = DisturbanceModel(ss).sample(seed);
        ASSERT_EQ(tb.delay.size(), ts.delay.size());
        EXPECT_EQ(std::memcmp(tb.delay.data(), ts.delay.data(), tb.delay.size() * sizeof(double)), 0) << name;
        EXPECT_EQ(std::memcmp(tb.demand_noise.data(), ts.demand_noise.data(), tb.delay.size() * sizeof(double)), 0)
            << name;
      }
      NoControl none;
      HeadwayHolding headway;
      EXPECT_EQ(visits_of(s, 3, none), visits_of(base, 3, none)) << name << " " << zero;
      EXPECT_EQ(visits_of(s, 3, headway), visits_of(base, 3, headway)) << name << " " << zero;
    }
    // A non-zero phi is part of the model: another hash, another trace.
    const Scenario c = load_scenario(name, {}, {{"disturbance.delay.correlation", "0.3"}});
    EXPECT_NE(scenario_hash(c), scenario_hash(base)) << name;
    EXPECT_NE(load_scenario(name, {}, {{"disturbance.delay.correlation", "0.4"}}).delay.correlation,
              c.delay.correlation);
  }
}

}  // namespace
}  // namespace debunch
