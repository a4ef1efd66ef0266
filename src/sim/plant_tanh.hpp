#pragma once
// tanh for the plant's Coulomb friction f_c tanh(qdot / v_c), written out so that the batched simulator
// (batch_kernel.cpp) can evaluate the same operations on every SIMD lane and match the scalar simulator bit for bit,
// and so that the plant's bits do not depend on the C library (glibc picks an FMA or a plain tanh by processor).
// Internal.
//
// Method: tanh a = e / (e + 2) with e = expm1(2a), for a = |x| (the sign restored at the end; tanh a = 1 to
// rounding for a > 20). expm1(y): a degree-14 Taylor polynomial for y below ln2 / 2 (truncation below 1e-18
// relative there); above, y = k ln2 + r with |r| <= ln2 / 2 (Cody-Waite, ln2 in two parts, k = rint(y / ln2)),
// expm1(y) = 2^k expm1(r) + (2^k - 1), exact scaling and no cancellation. A few ulps from the correctly rounded
// value (tests/test_sim.cpp checks against std::tanh).

#include <bit>
#include <cmath>
#include <cstdint>

namespace deltatune::detail {

namespace tanh_constants {
inline constexpr double kSaturate = 20.0;                      // tanh a = 1 to rounding beyond
inline constexpr double kHalfLn2 = 0.34657359027997264;        // ln2 / 2
inline constexpr double kInvLn2 = 1.4426950408889634;          // 1 / ln2
inline constexpr double kLn2Hi = 6.93147180369123816490e-01;   // fdlibm's ln2_hi (32 significant bits)
inline constexpr double kLn2Lo = 1.90821492927058770002e-10;   // ln2 - kLn2Hi
inline constexpr double kShift = 6755399441055744.0;           // 1.5 * 2^52: x + kShift - kShift = rint(x)
// 1/n! for n = 2 .. 14, the Taylor coefficients of expm1(y) / y - 1.
inline constexpr double kInvFact[13] = {1.0 / 2,          1.0 / 6,           1.0 / 24,          1.0 / 120,
                                        1.0 / 720,        1.0 / 5040,        1.0 / 40320,       1.0 / 362880,
                                        1.0 / 3628800,    1.0 / 39916800,    1.0 / 479001600,   1.0 / 6227020800,
                                        1.0 / 87178291200};
}  // namespace tanh_constants

/// expm1(y) for |y| <= ln2 / 2: y (1 + y (1/2! + y (1/3! + ... + y / 14!))).
inline double expm1_small(double y) {
  using namespace tanh_constants;
  double p = kInvFact[12];
  for (int i = 11; i >= 0; --i) p = kInvFact[i] + y * p;
  return y * (1.0 + y * p);
}

/// tanh(x), NaN for NaN.
inline double plant_tanh(double x) {
  using namespace tanh_constants;
  if (std::isnan(x)) return x;
  const double a = std::abs(x);
  const double y = 2.0 * (kSaturate < a ? kSaturate : a);
  double e;
  if (y < kHalfLn2) {
    e = expm1_small(y);
  } else {
    const double fn = (y * kInvLn2 + kShift) - kShift;
    const double r = (y - fn * kLn2Hi) - fn * kLn2Lo;
    const double p = std::bit_cast<double>(static_cast<std::uint64_t>(static_cast<std::int64_t>(fn) + 1023) << 52);  // 2^fn
    e = p * expm1_small(r) + (p - 1.0);
  }
  const double t = a > kSaturate ? 1.0 : e / (e + 2.0);
  return std::copysign(t, x);
}

}  // namespace deltatune::detail
