// The C library's tanh on every lane, bit for bit, for the batched simulator's Coulomb friction (batch_kernel.cpp).
//
// simulate() smooths Coulomb friction with std::tanh, and a batch lane must give simulate()'s bits. Calling the
// library lane by lane costs about 17 ns a call, which made a friction scenario's lane cost more than the whole
// vectorised plant. This file computes what GNU libc computes: its tanh is the fdlibm formula
//   |x| >= 1: 1 - 2 / (expm1(2|x|) + 2),   |x| < 1: -t / (t + 2) with t = expm1(-2|x|),   the sign of x,
// and its expm1 on an x86-64 processor with FMA and AVX2 is fdlibm's s_expm1.c compiled with fused multiply-adds
// (glibc's "__expm1_fma"). The operations below are that build's, instruction by instruction, fused where it fuses.
//
// Nothing here is trusted blindly: tanh_matches_library() compares it with the library on arguments that cover every
// branch once per process and instruction set, and the kernel calls the library lane by lane unless it matches
// (another C library, another build of it, a processor without FMA). Its domain is 2^-55 <= |x| < 19 (expm1's
// argument below 56 ln 2); lanes outside it call the library too.
#if defined(DELTATUNE_SIM_LIBM_TANH_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef DELTATUNE_SIM_LIBM_TANH_INL_H_
#undef DELTATUNE_SIM_LIBM_TANH_INL_H_
#else
#define DELTATUNE_SIM_LIBM_TANH_INL_H_
#endif

#include <hwy/highway.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

HWY_BEFORE_NAMESPACE();
namespace deltatune::detail::HWY_NAMESPACE {
namespace libm_tanh {
namespace hn = hwy::HWY_NAMESPACE;

// fdlibm's constants (s_expm1.c), as the library holds them.
constexpr double kLn2Hi = 6.93147180369123816490e-01;  // 0x3fe62e42fee00000
constexpr double kLn2Lo = 1.90821492927058770002e-10;  // 0x3dea39ef35793c76
constexpr double kInvLn2 = 1.44269504088896338700e+00; // 0x3ff71547652b82fe
constexpr double kQ1 = -3.33333333333331316428e-02, kQ2 = 1.58730158725481460165e-03,
                 kQ3 = -7.93650757867487942473e-05, kQ4 = 4.00821782732936239552e-06,
                 kQ5 = -2.01099218183624371326e-07;

// Processors this file reproduces the library on: the targets with fused multiply-add.
constexpr bool kHasFma = HWY_TARGET == HWY_AVX2 || HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL;

// 2^k for integral k in [-1022, 1023] (held as doubles): the exponent field built directly.
template <class D>
HWY_INLINE hn::Vec<D> Pow2(D d, hn::Vec<D> k) {
  const hn::RebindToSigned<D> di;
  const auto biased = hn::ConvertTo(di, k) + hn::Set(di, 1023);
  return hn::BitCast(d, hn::ShiftLeft<52>(biased));
}

// glibc's expm1 (FMA build) for y < 56 ln 2 and |y| >= 2^-54, every lane.
template <class D>
HWY_INLINE hn::Vec<D> Expm1(D d, hn::Vec<D> y) {
  using V = hn::Vec<D>;
  const V one = hn::Set(d, 1.0), half = hn::Set(d, 0.5), ay = hn::Abs(y);
  const auto neg = y < hn::Zero(d);
  // Argument reduction by the high word of |y|: above 0.5 ln2 (0x3fd62e42), below 1.5 ln2 (0x3ff0a2b2).
  const auto reduce = ay >= hn::BitCast(d, hn::Set(hn::RebindToUnsigned<D>(), 0x3fd62e4300000000ull));
  const auto near = ay < hn::BitCast(d, hn::Set(hn::RebindToUnsigned<D>(), 0x3ff0a2b200000000ull));
  // k = (int)(invln2 y +- 0.5), truncated; near: k = +-1.
  const V kg = hn::Trunc(y * hn::Set(d, kInvLn2) + hn::IfThenElse(neg, hn::Set(d, -0.5), half));
  const V k1 = hn::IfThenElse(neg, hn::Set(d, -1.0), one);
  const V k = hn::IfThenElseZero(reduce, hn::IfThenElse(near, k1, kg));
  const V hi = hn::IfThenElse(near, hn::IfThenElse(neg, y + hn::Set(d, kLn2Hi), y - hn::Set(d, kLn2Hi)),
                              hn::NegMulAdd(kg, hn::Set(d, kLn2Hi), y));  // y - k ln2_hi, fused
  const V lo =
      hn::IfThenElse(near, hn::IfThenElse(neg, hn::Set(d, -kLn2Lo), hn::Set(d, kLn2Lo)), kg * hn::Set(d, kLn2Lo));
  const V xr_reduced = hi - lo;
  const V x = hn::IfThenElse(reduce, xr_reduced, y);
  const V c = hn::IfThenElseZero(reduce, (hi - xr_reduced) - lo);
  // The primary range.
  const V hfx = x * half, hxs = x * hfx;
  const V R1 = hn::MulAdd(hxs, hn::Set(d, kQ1), one), h2 = hxs * hxs;
  const V R2 = hn::MulAdd(hxs, hn::Set(d, kQ3), hn::Set(d, kQ2)), h4 = h2 * h2;
  const V R3 = hn::MulAdd(hxs, hn::Set(d, kQ5), hn::Set(d, kQ4));
  const V r1 = hn::MulAdd(h4, R3, hn::MulAdd(h2, R2, R1));
  const V t = hn::NegMulAdd(r1, hfx, hn::Set(d, 3.0));
  const V e = hxs * ((r1 - t) / hn::NegMulAdd(x, t, hn::Set(d, 6.0)));
  const V res0 = x - hn::MulSub(e, x, hxs);  // k = 0: x - (x e - hxs)
  const V ek = hn::MulSub(e - c, x, c) - hxs;  // e = x (e - c) - c; e -= hxs
  const V res_m1 = hn::MulAdd(half, x - ek, hn::Set(d, -0.5));  // k = -1
  const V res_p1 = hn::IfThenElse(x < hn::Set(d, -0.25), hn::Set(d, -2.0) * (ek - (x + half)),
                                  hn::MulAdd(x - ek, hn::Set(d, 2.0), one));  // k = 1
  const V scale = Pow2(d, k);
  const V res_low = ((one - (ek - x)) * scale) - one;  // k <= -2 (or k > 56, outside the domain)
  const V res_mid = ((one - Pow2(d, hn::Neg(k))) - (ek - x)) * scale;  // 2 <= k < 20: t = 1 - 2^-k
  const V res_high = ((x - (ek + Pow2(d, hn::Neg(k)))) + one) * scale;  // 20 <= k <= 56: t = 2^-k
  V r = hn::IfThenElse(k < hn::Set(d, 20.0), res_mid, res_high);
  r = hn::IfThenElse(k <= hn::Set(d, -2.0), res_low, r);
  r = hn::IfThenElse(k == one, res_p1, r);
  r = hn::IfThenElse(k == hn::Set(d, -1.0), res_m1, r);
  return hn::IfThenElse(k == hn::Zero(d), res0, r);
}

// Lanes where Tanh below is the library's: 2^-55 <= |x| < 19 (and not NaN).
template <class D>
HWY_INLINE hn::Mask<D> InDomain(D d, hn::Vec<D> x) {
  const auto ax = hn::Abs(x);
  return hn::And(ax >= hn::Set(d, 0x1p-55), ax < hn::Set(d, 19.0));
}

// glibc's tanh on the lanes of InDomain (the others hold anything).
template <class D>
HWY_INLINE hn::Vec<D> Tanh(D d, hn::Vec<D> x) {
  using V = hn::Vec<D>;
  const V ax = hn::Abs(x), two = hn::Set(d, 2.0);
  const auto big = ax >= hn::Set(d, 1.0);
  const V t = Expm1(d, hn::IfThenElse(big, ax + ax, ax * hn::Set(d, -2.0)));
  const V q = hn::IfThenElse(big, two, hn::Neg(t)) / (t + two);  // one division for both forms
  const V z = hn::IfThenElse(big, hn::Set(d, 1.0) - q, q);
  return hn::CopySign(z, x);
}

// Whether Tanh equals std::tanh here, on a fixed set of arguments through every branch of both functions: a grid
// over the domain, random arguments, and the neighbours of each threshold (the reduction's ranges, each k's edges,
// |x| = 1, the domain's ends). Made once per process for this instruction set.
inline bool tanh_matches_library() {
  static const bool matches = [] {
    if (!kHasFma) return false;
    std::vector<double> xs;
    for (int i = -20000; i <= 20000; ++i) xs.push_back(i * (18.999 / 20000.0));
    std::mt19937_64 rng(20261215);
    std::uniform_real_distribution<double> u(-19.0, 19.0), lg(-55.0, 4.2);
    for (int i = 0; i < 20000; ++i) {
      xs.push_back(u(rng));
      xs.push_back(std::copysign(std::exp2(lg(rng)), u(rng)));
    }
    std::vector<double> edges = {1.0, 0x1p-55, 18.999999999999996};
    // expm1's reduction ranges start where the high word of |y| passes 0x3fd62e42 (0.5 ln 2) and 0x3ff0a2b1
    // (1.5 ln 2); its argument is 2|x|.
    for (std::uint64_t bits : {0x3fd62e4300000000ull, 0x3ff0a2b200000000ull}) {
      double y;
      std::memcpy(&y, &bits, sizeof y);
      edges.push_back(y / 2.0);
    }
    for (int k = 2; k <= 56; ++k) edges.push_back((k - 0.5) / kInvLn2 / 2.0);  // where k changes
    for (double e : edges) {
      double v = e;
      for (int s = 0; s < 40; ++s) v = std::nextafter(v, 0.0);
      for (int s = 0; s < 80; ++s, v = std::nextafter(v, 100.0)) {
        xs.push_back(v);
        xs.push_back(-v);
      }
    }
    const hn::ScalableTag<double> d;
    const size_t N = hn::Lanes(d);
    std::vector<double> in(N), out(N);
    while (xs.size() % N != 0) xs.push_back(1.0);  // whole vectors (89,601 arguments, then padding)
    for (size_t i = 0; i < xs.size(); i += N) {
      for (size_t l = 0; l < N; ++l) in[l] = xs[i + l];
      const auto x = hn::LoadU(d, in.data());
      hn::StoreU(Tanh(d, x), d, out.data());
      const std::uint64_t dom = [&] {
        std::uint8_t b[8] = {};
        hn::StoreMaskBits(d, InDomain(d, x), b);
        return static_cast<std::uint64_t>(b[0]);
      }();
      for (size_t l = 0; l < N; ++l) {
        if (!(dom >> l & 1)) continue;
        const double ref = std::tanh(in[l]);
        if (std::memcmp(&ref, &out[l], sizeof(double)) != 0) return false;
      }
    }
    return true;
  }();
  return matches;
}

}  // namespace libm_tanh
}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // DELTATUNE_SIM_LIBM_TANH_INL_H_
