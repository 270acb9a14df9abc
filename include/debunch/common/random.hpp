// Portable, counter-based random numbers (model.md §2.3). A draw is a pure function of
// (seed, stream, bus, visit, index), so every controller sees the same numbers for a seed
// (common random numbers) and the bytes are the same on every machine and compiler:
// integer hashing plus samplers written here, never std::*_distribution.
#pragma once

#include <cstdint>

namespace debunch {

// SplitMix64 finalizer (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
constexpr uint64_t mix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

// Random streams: which quantity a draw is for.
enum class Stream : uint32_t { Delay = 1, Demand = 2, Training = 3, Riders = 4 };

// 64 random bits for (seed, stream, bus, visit, index).
constexpr uint64_t counter_bits(uint64_t seed, Stream stream, uint32_t bus, uint32_t visit,
                                uint32_t index = 0) {
  uint64_t h = mix64(seed);
  h = mix64(h ^ (static_cast<uint64_t>(stream) << 32 | index));
  h = mix64(h ^ (static_cast<uint64_t>(bus) << 32 | visit));
  return h;
}

// Uniform on the open interval (0, 1): 52 bits and a half step, (k + 1/2) / 2^52, exact
// in a double, so never 0 or 1 (with 53 bits the top value would round to 1).
constexpr double to_unit_open(uint64_t bits) {
  return (static_cast<double>(bits >> 12) + 0.5) * (1.0 / 4503599627370496.0);
}

// Standard normal quantile Phi^{-1}(p), Wichura's AS 241 (PPND16), relative error ~1e-16.
double normal_quantile(double p);
// Standard normal CDF Phi(x).
double normal_cdf(double x);
// Standard normal density.
double normal_pdf(double x);

// The same functions built from IEEE arithmetic only (+, -, *, /, sqrt, and exact scaling
// by powers of two): no libm approximation, so the result is the same double on every
// machine and compiler. Correlated delays (model.md §2.3) use them; the independent samplers
// above keep their libm calls, so that their outputs stay as they were.
// exp and log to within about 1 ulp (fdlibm's reductions and polynomials, written here).
double portable_exp(double x);
double portable_log(double x);
// erfc by W. J. Cody's rational Chebyshev approximations (Math. Comp. 1969; netlib
// specfun CALERF, 1990), with portable_exp: relative error ~1e-16 down to ~1e-308.
double portable_erfc(double x);
// Phi(x) = erfc(-x / sqrt 2) / 2.
double portable_normal_cdf(double x);
// Phi^{-1}(p): AS 241 (PPND16) as normal_quantile, with portable_log.
double portable_normal_quantile(double p);

// A sequential generator for the learner's own needs (initialization, action sampling),
// same output everywhere: SplitMix64 as a stream.
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t next() {
    state_ += 0x9E3779B97F4A7C15ULL;
    uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  double uniform() { return to_unit_open(next()); }          // (0, 1)
  double normal() { return normal_quantile(uniform()); }     // N(0, 1), by inversion
  uint64_t state() const { return state_; }
  void set_state(uint64_t s) { state_ = s; }

 private:
  uint64_t state_;
};

}  // namespace debunch
