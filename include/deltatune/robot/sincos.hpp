#pragma once
// sin and cos of one angle together, for the hot loop: every dynamics evaluation needs both for each of the
// three joints (E_i, b_i, G of docs/design.md §4), and glibc's sincos was about a quarter of a simulation step.
//
// Method (fdlibm / FreeBSD msun): reduce x = n pi/2 + y with |y| <= pi/4, n = rint(x 2/pi), subtracting n pi/2 in
// two parts (Cody-Waite: pi/2 = kPio2Hi + kPio2Lo, kPio2Hi with 33 significant bits, so n kPio2Hi and x - n kPio2Hi
// are exact for |n| < 2^20), then the minimax polynomials of k_sin.c and k_cos.c on [-pi/4, pi/4] (each below
// 1 ulp there), and the quadrant n mod 4 picks signs. The result is within about 1 ulp of the correctly rounded
// value (tests/test_robot.cpp checks against std::sin/std::cos). Beyond |x| = 2^13 pi/2 (never a joint angle) the
// rounding of n kPio2Lo would cost more than an ulp, so std::sin/std::cos answer.
//
// The reduction constants and kernel coefficients are those of fdlibm's e_rem_pio2.c, k_sin.c and k_cos.c, whose
// notice reads: "Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved. Developed at SunSoft, a Sun
// Microsystems, Inc. business. Permission to use, copy, modify, and distribute this software is freely granted,
// provided that this notice is preserved."

#include <cmath>

namespace deltatune {

/// The constants of sin_cos below, shared with the batched simulator's vector form of the same method.
namespace sin_cos_constants {
inline constexpr double kInvPio2 = 6.36619772367581382433e-01;  // 2/pi
inline constexpr double kPio2Hi = 1.57079632673412561417e+00;   // first 33 bits of pi/2
inline constexpr double kPio2Lo = 6.07710050650619224932e-11;   // pi/2 - kPio2Hi
inline constexpr double kReduceLimit = 12867.963509103793;       // 2^13 pi/2
inline constexpr double kTiny = 0x1p-27;                         // below: sin x = x, cos x = 1 to rounding
inline constexpr double kShift = 6755399441055744.0;             // 1.5 * 2^52
inline constexpr double kPio4 = 7.85398163397448278999e-01;
// k_sin.c: sin y = y + y^3 (S1 + y^2 r), |error| < 2^-58.78 relative on [-pi/4, pi/4].
inline constexpr double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                        S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                        S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
// k_cos.c: cos y = 1 - y^2/2 + y^4 r, with 1 - y^2/2 split so that its rounding error is recovered.
inline constexpr double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                        C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                        C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
}  // namespace sin_cos_constants

inline void sin_cos(double x, double& sin_x, double& cos_x) {
  using namespace sin_cos_constants;
  const double ax = std::abs(x);
  if (!(ax < kReduceLimit)) {  // also NaN and inf, which std::sin/std::cos turn into NaN
    sin_x = std::sin(x);
    cos_x = std::cos(x);
    return;
  }
  if (ax < kTiny) {  // sin x = x and cos x = 1 to rounding (keeps the sign of -0)
    sin_x = x;
    cos_x = 1.0;
    return;
  }
  // rint(x 2/pi) in round-to-nearest without a library call: adding 1.5 * 2^52 (kShift) leaves no fraction bits.
  // For |x| <= pi/4, n = 0 and y = x exactly, so the reduction is skipped (same result, shorter dependency chain).
  double y = x;
  int n = 0;
  if (ax > kPio4) {
    const double fn = (x * kInvPio2 + kShift) - kShift;
    y = (x - fn * kPio2Hi) - fn * kPio2Lo;
    n = static_cast<int>(fn) & 3;
  }

  const double z = y * y, w = z * z;
  const double rs = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
  const double ks = y + z * y * (S1 + z * rs);
  const double rc = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
  const double hz = 0.5 * z, one_minus_hz = 1.0 - hz;
  const double kc = one_minus_hz + (((1.0 - one_minus_hz) - hz) + z * rc);

  switch (n) {
    case 0: sin_x = ks; cos_x = kc; break;
    case 1: sin_x = kc; cos_x = -ks; break;
    case 2: sin_x = -ks; cos_x = -kc; break;
    default: sin_x = -kc; cos_x = ks; break;
  }
}

}  // namespace deltatune
