// Portable samplers (model.md §2.3). The independent samplers use IEEE arithmetic, sqrt, and
// libm's log and erfc; the portable_* functions (correlated delays) IEEE arithmetic only.
// This file is compiled with -ffp-contract=off (src/common/CMakeLists.txt): a fused
// multiply-add would round differently from the separate operations.
#include "debunch/common/random.hpp"

#include <cmath>

namespace debunch {

namespace {

double libm_log(double x) { return std::log(x); }

// Wichura, "Algorithm AS 241: The percentage points of the normal distribution",
// Applied Statistics 37 (1988), PPND16, with the logarithm `Log`.
template <double (*Log)(double)>
double as241(double p) {
  const double q = p - 0.5;
  if (std::fabs(q) <= 0.425) {
    const double r = 0.180625 - q * q;
    return q *
           (((((((2509.0809287301226727 * r + 33430.575583588128105) * r +
                 67265.770927008700853) * r + 45921.953931549871457) * r +
               13731.693765509461125) * r + 1971.5909503065514427) * r +
             133.14166789178437745) * r + 3.387132872796366608) /
           (((((((5226.495278852545925 * r + 28729.085735721942674) * r +
                 39307.89580009271061) * r + 21213.794301586595867) * r +
               5394.1960214247511077) * r + 687.1870074920579083) * r +
             42.313330701600911252) * r + 1.0);
  }
  double r = q < 0.0 ? p : 1.0 - p;
  if (r <= 0.0) return q < 0.0 ? -INFINITY : INFINITY;
  r = std::sqrt(-Log(r));
  double x;
  if (r <= 5.0) {
    r -= 1.6;
    x = (((((((7.7454501427834140764e-4 * r + 0.0227238449892691845833) * r +
              0.24178072517745061177) * r + 1.27045825245236838258) * r +
            3.64784832476320460504) * r + 5.7694972214606914055) * r +
          4.6303378461565452959) * r + 1.42343711074968357734) /
        (((((((1.05075007164441684324e-9 * r + 5.475938084995344946e-4) * r +
              0.0151986665636164571966) * r + 0.14810397642748007459) * r +
            0.68976733498510000455) * r + 1.6763848301838038494) * r +
          2.05319162663775882187) * r + 1.0);
  } else {
    r -= 5.0;
    x = (((((((2.01033439929228813265e-7 * r + 2.71155556874348757815e-5) * r +
              0.0012426609473880784386) * r + 0.026532189526576123093) * r +
            0.29656057182850489123) * r + 1.7848265399172913358) * r +
          5.4637849111641143699) * r + 6.6579046435011037772) /
        (((((((2.04426310338993978564e-15 * r + 1.4215117583164458887e-7) * r +
              1.8463183175100546818e-5) * r + 7.868691311456132591e-4) * r +
            0.0148753612908506148525) * r + 0.13692988092273580531) * r +
          0.59983220655588793769) * r + 1.0);
  }
  return q < 0.0 ? -x : x;
}

// W. J. Cody, "Rational Chebyshev approximations for the error function", Math. Comp. 23
// (1969) 631-638; the coefficients of netlib specfun CALERF (1990), for IEEE doubles.
constexpr double kErfA[5] = {3.16112374387056560e00, 1.13864154151050156e02, 3.77485237685302021e02,
                             3.20937758913846947e03, 1.85777706184603153e-1};
constexpr double kErfB[4] = {2.36012909523441209e01, 2.44024637934444173e02, 1.28261652607737228e03,
                             2.84423683343917062e03};
constexpr double kErfC[9] = {5.64188496988670089e-1, 8.88314979438837594e00, 6.61191906371416295e01,
                             2.98635138197400131e02, 8.81952221241769090e02, 1.71204761263407058e03,
                             2.05107837782607147e03, 1.23033935479799725e03, 2.15311535474403846e-8};
constexpr double kErfD[8] = {1.57449261107098347e01, 1.17693950891312499e02, 5.37181101862009858e02,
                             1.62138957456669019e03, 3.29079923573345963e03, 4.36261909014324716e03,
                             3.43936767414372164e03, 1.23033935480374942e03};
constexpr double kErfP[6] = {3.05326634961232344e-1, 3.60344899949804439e-1, 1.25781726111229246e-1,
                             1.60837851487422766e-2, 6.58749161529837803e-4, 1.63153871373020978e-2};
constexpr double kErfQ[5] = {2.56852019228982242e00, 1.87295284992346047e00, 5.27905102951428412e-1,
                             6.05183413124413191e-2, 2.33520497626869185e-3};
constexpr double kInvSqrtPi = 5.6418958354775628695e-1;

// exp(-y^2) for y >= 0 without the rounding of y^2 blowing up: y = a + (y - a) with a a
// multiple of 1/16, so a^2 is exact, and exp(-y^2) = exp(-a^2) exp(-(y - a)(y + a)).
double exp_minus_square(double y) {
  const double a = std::trunc(y * 16.0) / 16.0;
  return portable_exp(-a * a) * portable_exp(-(y - a) * (y + a));
}

}  // namespace

double normal_quantile(double p) { return as241<libm_log>(p); }

double portable_normal_quantile(double p) { return as241<portable_log>(p); }

// fdlibm (Sun, 1993) e_exp.c: x = k ln2 + r, |r| <= ln2 / 2, ln2 split in two so that
// k ln2_hi is exact; exp(r) by a rational form of a degree-5 minimax polynomial in r^2.
double portable_exp(double x) {
  if (x != x) return x;
  if (x > 7.09782712893383973096e+02) return INFINITY;
  if (x < -7.45133219101941108420e+02) return 0.0;
  constexpr double ln2_hi = 6.93147180369123816490e-01, ln2_lo = 1.90821492927058770002e-10;
  constexpr double inv_ln2 = 1.44269504088896338700e+00;
  constexpr double P1 = 1.66666666666666019037e-01, P2 = -2.77777777770155933842e-03,
                   P3 = 6.61375632143793436117e-05, P4 = -1.65339022054652515390e-06,
                   P5 = 4.13813679705723846039e-08;
  const double k = std::floor(x * inv_ln2 + 0.5);  // the nearest integer (floor is exact)
  const double hi = x - k * ln2_hi, lo = k * ln2_lo;
  const double r = hi - lo;
  const double t = r * r;
  const double c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))));
  const double y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
  return std::ldexp(y, static_cast<int>(k));  // exact scaling (IEEE scaleB)
}

// fdlibm e_log.c: x = 2^k (1 + f), sqrt(2)/2 <= 1 + f < sqrt 2 (frexp is exact), then
// log(1 + f) = f - f^2/2 + s (f^2/2 + R(s^2)) with s = f / (2 + f).
double portable_log(double x) {
  if (x != x) return x;
  if (x < 0) return NAN;
  if (x == 0) return -INFINITY;
  if (x == INFINITY) return x;
  constexpr double ln2_hi = 6.93147180369123816490e-01, ln2_lo = 1.90821492927058770002e-10;
  constexpr double Lg1 = 6.666666666666735130e-01, Lg2 = 3.999999999940941908e-01,
                   Lg3 = 2.857142874366239149e-01, Lg4 = 2.222219843214978396e-01,
                   Lg5 = 1.818357216161805012e-01, Lg6 = 1.531383769920937332e-01,
                   Lg7 = 1.479819860511658591e-01;
  int e = 0;
  double m = std::frexp(x, &e);  // x = m 2^e, 0.5 <= m < 1
  if (m < 0.70710678118654752440) {
    m *= 2.0;
    --e;
  }
  const double f = m - 1.0;  // exact (Sterbenz)
  const double k = e;
  const double hfsq = 0.5 * f * f;
  const double s = f / (2.0 + f);
  const double z = s * s, w = z * z;
  const double t1 = w * (Lg2 + w * (Lg4 + w * Lg6));
  const double t2 = z * (Lg1 + w * (Lg3 + w * (Lg5 + w * Lg7)));
  const double R = t2 + t1;
  return k * ln2_hi - ((hfsq - (s * (hfsq + R) + k * ln2_lo)) - f);
}

double portable_erfc(double x) {
  if (x != x) return x;
  const double y = std::fabs(x);
  double result;
  if (y <= 0.46875) {  // erf(x) = x A(x^2) / B(x^2)
    const double ysq = y > 1.11e-16 ? y * y : 0.0;
    double num = kErfA[4] * ysq, den = ysq;
    for (int i = 0; i < 3; ++i) {
      num = (num + kErfA[i]) * ysq;
      den = (den + kErfB[i]) * ysq;
    }
    return 1.0 - x * (num + kErfA[3]) / (den + kErfB[3]);
  }
  if (y <= 4.0) {  // erfc(y) = exp(-y^2) C(y) / D(y)
    double num = kErfC[8] * y, den = y;
    for (int i = 0; i < 7; ++i) {
      num = (num + kErfC[i]) * y;
      den = (den + kErfD[i]) * y;
    }
    result = (num + kErfC[7]) / (den + kErfD[7]) * exp_minus_square(y);
  } else if (y >= 26.543) {  // erfc(y) < the smallest double
    result = 0.0;
  } else {  // erfc(y) = exp(-y^2) (1/sqrt(pi) - z P(z) / Q(z)) / y, z = 1 / y^2
    const double z = 1.0 / (y * y);
    double num = kErfP[5] * z, den = z;
    for (int i = 0; i < 4; ++i) {
      num = (num + kErfP[i]) * z;
      den = (den + kErfQ[i]) * z;
    }
    result = (kInvSqrtPi - z * (num + kErfP[4]) / (den + kErfQ[4])) / y * exp_minus_square(y);
  }
  return x < 0 ? 2.0 - result : result;
}

double portable_normal_cdf(double x) { return 0.5 * portable_erfc(-x / 1.41421356237309504880); }

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

double normal_pdf(double x) { return std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI); }

}  // namespace debunch
