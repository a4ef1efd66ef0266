// The batched simulator's vocabulary (batch_kernel.cpp): lane arrays, Eigen's 3-vector arithmetic in Eigen's order,
// std::max and std::clamp as selects, the polynomial sin/cos of robot/sincos.hpp, and one lane in or out of a
// register.
// Per Highway target, like batch_kernel.cpp, which includes it (and only it: the functions are file-local).
#if defined(DELTATUNE_SIM_BATCH_SIMD_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef DELTATUNE_SIM_BATCH_SIMD_INL_H_
#undef DELTATUNE_SIM_BATCH_SIMD_INL_H_
#else
#define DELTATUNE_SIM_BATCH_SIMD_INL_H_
#endif

#include "batch_kernel.hpp"

#include <deltatune/robot/sincos.hpp>

#include <cmath>
#include <cstdint>

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace deltatune::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;
namespace {

constexpr int L = kMaxBatchLanes;
using Lanes = double[L];  // one value per lane, aligned for whole-register loads

// ---- small helpers over three lanes-vectors (a Vec3 per lane)

template <class D>
using V = hn::Vec<D>;
template <class D>
using M = hn::Mask<D>;

// Row i of a plain 3x3 matrix times a 3-vector, as Eigen 3.4 evaluates `Mat3 * Vec3` here (SSE2, two doubles per
// packet): rows 0 and 1 as one packet, accumulated in order, (m_i0 v0 + m_i1 v1) + m_i2 v2; row 2, the tail, as a
// coefficient redux that splits in halves, m_20 v0 + (m_21 v1 + m_22 v2). tests/test_batch.cpp holds both to it.
template <class D>
HWY_INLINE V<D> MatRow(int i, V<D> m0, V<D> m1, V<D> m2, const V<D>* v) {
  return i < 2 ? (m0 * v[0] + m1 * v[1]) + m2 * v[2] : m0 * v[0] + (m1 * v[1] + m2 * v[2]);
}
template <class D>
HWY_INLINE V<D> Dot(const V<D>* a, const V<D>* b) {
  return (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2];  // Eigen's order for a 3-vector: (a0 b0 + a1 b1) + a2 b2
}
template <class D>
HWY_INLINE void Cross(const V<D>* a, const V<D>* b, V<D>* out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}
// std::max(a, b) lane by lane: (a < b) ? b : a.
template <class D>
HWY_INLINE V<D> StdMax(V<D> a, V<D> b) {
  return hn::IfThenElse(a < b, b, a);
}
// std::clamp(v, lo, hi): v < lo ? lo : (hi < v ? hi : v).
template <class D>
HWY_INLINE V<D> StdClamp(V<D> v, V<D> lo, V<D> hi) {
  return hn::IfThenElse(v < lo, lo, hn::IfThenElse(hi < v, hi, v));
}
template <class D>
HWY_INLINE std::uint64_t Bits(D d, M<D> m) {
  std::uint8_t b[8] = {};
  hn::StoreMaskBits(d, m, b);
  return b[0];
}

// robot/sincos.hpp's sin_cos on every lane: the same reduction, polynomials and quadrant signs, as selects.
template <class D>
HWY_INLINE void SinCos(D d, V<D> x, V<D>& s, V<D>& c) {
  using namespace sin_cos_constants;
  const V<D> ax = hn::Abs(x);
  const M<D> big = ax > hn::Set(d, kPio4);
  const V<D> fn = (x * hn::Set(d, kInvPio2) + hn::Set(d, kShift)) - hn::Set(d, kShift);
  const V<D> y = hn::IfThenElse(big, (x - fn * hn::Set(d, kPio2Hi)) - fn * hn::Set(d, kPio2Lo), x);
  const V<D> fq = hn::IfThenElseZero(big, fn);
  const V<D> n = fq - hn::Set(d, 4.0) * hn::Floor(fq * hn::Set(d, 0.25));  // static_cast<int>(fn) & 3, exactly
  const V<D> z = y * y, w = z * z;
  const V<D> rs =
      (hn::Set(d, S2) + z * (hn::Set(d, S3) + z * hn::Set(d, S4))) + z * w * (hn::Set(d, S5) + z * hn::Set(d, S6));
  const V<D> ks = y + z * y * (hn::Set(d, S1) + z * rs);
  const V<D> rc = z * (hn::Set(d, C1) + z * (hn::Set(d, C2) + z * hn::Set(d, C3))) +
                  w * w * (hn::Set(d, C4) + z * (hn::Set(d, C5) + z * hn::Set(d, C6)));
  const V<D> one = hn::Set(d, 1.0);
  const V<D> hz = hn::Set(d, 0.5) * z, one_minus_hz = one - hz;
  const V<D> kc = one_minus_hz + (((one - one_minus_hz) - hz) + z * rc);
  const M<D> n0 = n == hn::Zero(d), n1 = n == one, n2 = n == hn::Set(d, 2.0);
  s = hn::IfThenElse(n0, ks, hn::IfThenElse(n1, kc, hn::IfThenElse(n2, hn::Neg(ks), hn::Neg(kc))));
  c = hn::IfThenElse(n0, kc, hn::IfThenElse(n1, hn::Neg(ks), hn::IfThenElse(n2, hn::Neg(kc), ks)));
  const M<D> tiny = ax < hn::Set(d, kTiny);
  s = hn::IfThenElse(tiny, x, s);
  c = hn::IfThenElse(tiny, one, c);
  const M<D> in_range = ax < hn::Set(d, kReduceLimit);
  if (HWY_UNLIKELY(!hn::AllTrue(d, in_range))) {  // beyond the reduction's range, NaN, inf: the library's
    alignas(64) Lanes xs, ss, cs;
    hn::Store(x, d, xs);
    hn::Store(s, d, ss);
    hn::Store(c, d, cs);
    for (size_t l = 0; l < hn::Lanes(d); ++l)
      if (!(std::abs(xs[l]) < kReduceLimit)) {
        ss[l] = std::sin(xs[l]);
        cs[l] = std::cos(xs[l]);
      }
    s = hn::Load(d, ss);
    c = hn::Load(d, cs);
  }
}

// One mask per lane: lane l alone. A lane's new value goes in by a broadcast and a masked blend, all in registers:
// writing it into a stored copy of the vector and loading that back would stall the load until the narrow store
// reaches the cache (a failed store-to-load forward, tens of cycles on the run's critical path).
template <class D>
struct LaneSet {
  M<D> at[L];
  explicit LaneSet(D d) {
    for (size_t l = 0; l < hn::Lanes(d); ++l) at[l] = hn::Iota(d, 0.0) == hn::Set(d, static_cast<double>(l));
  }
  // v with lane l replaced by x.
  HWY_INLINE V<D> put(D d, V<D> v, size_t l, double x) const { return hn::IfThenElse(at[l], hn::Set(d, x), v); }
};

// Calls f(l, x_l) for every lane l of mask m, in increasing order.
template <class D, class F>
HWY_INLINE void ForLanes(D d, M<D> m, F f) {
  for (std::uint64_t bits = Bits(d, m); bits != 0; bits &= bits - 1) f(hwy::Num0BitsBelowLS1Bit_Nonzero64(bits));
}

// f(x) lane by lane for the lanes of mask m (the others keep `others`): the C library's tanh and pow, as simulate()
// calls them (their results depend on the library and the processor, so only the library can give the same bits).
template <class D, class F>
HWY_INLINE V<D> PerLane(D d, const LaneSet<D>& lanes, M<D> m, V<D> others, V<D> x, F f) {
  alignas(64) Lanes a;
  hn::Store(x, d, a);  // read back one lane at a time: a narrow load forwards from the wide store
  V<D> out = others;
  ForLanes(d, m, [&](size_t l) { out = lanes.put(d, out, l, f(l, a[l])); });
  return out;
}

template <class D>
HWY_INLINE V<D> Lane3(D d, const Vec3 (&per_lane)[L], int j) {
  alignas(64) Lanes a = {};
  for (size_t l = 0; l < hn::Lanes(d); ++l) a[l] = per_lane[l][j];
  return hn::Load(d, a);
}
template <class D>
HWY_INLINE Vec3 LaneOf(D d, const V<D>* v, size_t l) {
  alignas(64) Lanes a[3];
  for (int j = 0; j < 3; ++j) hn::Store(v[j], d, a[j]);
  return Vec3(a[0][l], a[1][l], a[2][l]);
}

}  // namespace
}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // DELTATUNE_SIM_BATCH_SIMD_INL_H_
