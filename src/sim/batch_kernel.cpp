// The batched closed loop behind simulate_batch (sim/batch.hpp): up to one vector register's width of runs, each
// with its own scenario and gains, advance together, one control step at a time, one run per SIMD lane (structure
// of arrays). It is simulate() (simulator.cpp) operation for operation: the same IEEE operations on each lane in
// the same order, no fused multiply-add (this file compiles with -ffp-contract=off), the same polynomial sin/cos
// (robot/sincos.hpp), the C library's pow and tanh called lane by lane where simulate() calls them (or, for tanh, a
// vectorised copy checked to be the library's, libm_tanh-inl.h), and the same disturbance signals
// (disturbance_signal.hpp). So every lane's result equals simulate() of its scenario and gains bit for bit
// (tests/test_batch.cpp), whichever instruction set runs it.
//
// Google Highway compiles this file once per x86 target (foreach_target.h re-includes it) and HWY_DYNAMIC_DISPATCH
// picks the best one the processor has at run time: AVX-512 (8 doubles), AVX2 (4), SSE4 (2), or an emulated
// 128-bit target everywhere else.
//
// Lanes whose run has ended (diverged, singular, left the workspace) are recorded at once, then ride along on the
// reference state so that they stay finite and cheap; unused lanes of a partial batch do the same from the start.
#include "batch_kernel.hpp"
#include "disturbance_signal.hpp"
#include "run_record.hpp"

#include <deltatune/robot/sincos.hpp>
#include <deltatune/sim/feedforward.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "sim/batch_kernel.cpp"
// SSSE3 adds nothing over SSE4 for doubles; the scalable vector targets (their vectors are sizeless and cannot be
// held in arrays, as this file does) fall back to the 128-bit ones on ARM and RISC-V.
#ifndef HWY_DISABLED_TARGETS
#define HWY_DISABLED_TARGETS (HWY_SSSE3 | HWY_SVE | HWY_SVE2 | HWY_SVE_256 | HWY_SVE2_128 | HWY_RVV)
#endif
#include <hwy/foreach_target.h>  // must come before highway.h
#include <hwy/highway.h>

#include "libm_tanh-inl.h"  // per target, like this file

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
  const V<D> rs = (hn::Set(d, S2) + z * (hn::Set(d, S3) + z * hn::Set(d, S4))) + z * w * (hn::Set(d, S5) + z * hn::Set(d, S6));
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

// ---- the geometry all lanes share and the masses each lane has

template <class D>
struct Geometry {
  V<D> Rr, LA, LB2, par_tol, ser_tol, tiny_nn;
  V<D> ux[3], uy[3];
  Geometry(D d, const DeltaModel& m) {
    const double LA_ = m.L_A(), LB_ = m.L_B();
    Rr = hn::Set(d, m.R() - m.r());
    LA = hn::Set(d, LA_);
    LB2 = hn::Set(d, LB_ * LB_);
    par_tol = hn::Set(d, DeltaModel::kParallelSingularTol * (LB_ * LB_ * LB_));
    ser_tol = hn::Set(d, DeltaModel::kSerialSingularTol * (LA_ * LB_));
    tiny_nn = hn::Set(d, 1e-24);
    for (int i = 0; i < 3; ++i) {
      ux[i] = hn::Set(d, m.u(i).x());
      uy[i] = hn::Set(d, m.u(i).y());
    }
  }
};

// KinStatus as a lane value (its enumerator), so that statuses can be selected like numbers.
constexpr double kOk = static_cast<double>(KinStatus::ok), kUnreachable = static_cast<double>(KinStatus::unreachable),
                 kSerial = static_cast<double>(KinStatus::serial_singular),
                 kParallel = static_cast<double>(KinStatus::parallel_singular);
KinStatus status_of(double code) { return static_cast<KinStatus>(static_cast<int>(code)); }

// DynamicsTerms of delta_model.hpp plus the plant's M^-1 and h, for every lane (PlantOde::Eval of simulator.cpp).
template <class D>
struct Eval {
  V<D> x[3], JtJ[6], JJq[3], Jtez[3], cq[3];  // JtJ: 00 01 02 11 12 22
  V<D> Minv[6], h[3];
  V<D> status;
};
constexpr int kSym[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};

// dynamics_terms (delta_model.cpp) on every lane.
// `between` runs once the joints' sin/cos are issued: work that does not depend on the terms (the plant's friction
// and w(t)) placed there overlaps with the rest of the chain; placed before, its library calls delay the chain's start
// (measured: 17 ns less per 8-lane step with a friction lane; later in Terms is slower again).
template <class D, class Between = void (*)()>
HWY_INLINE void Terms(D d, const Geometry<D>& g, const V<D>* q, const V<D>* qd, Eval<D>& e, Between between = [] {}) {
  V<D> c[3][3], b[3][3], sq[3];
  for (int i = 0; i < 3; ++i) {
    SinCos(d, q[i], sq[i], e.cq[i]);
    const V<D> radial = g.Rr + g.LA * e.cq[i], lever = g.LA * sq[i];
    c[i][0] = radial * g.ux[i];
    c[i][1] = radial * g.uy[i];
    c[i][2] = hn::Neg(lever);
    b[i][0] = hn::Neg(lever) * g.ux[i];
    b[i][1] = hn::Neg(lever) * g.uy[i];
    b[i][2] = hn::Neg(g.LA) * e.cq[i];
  }
  between();
  // plate_from_centres
  V<D> a[3], bb[3], n[3], bxn[3], nxa[3], dv[3];
  for (int j = 0; j < 3; ++j) {
    a[j] = c[1][j] - c[0][j];
    bb[j] = c[2][j] - c[0][j];
  }
  Cross<D>(a, bb, n);
  const V<D> nn = Dot<D>(n, n);
  M<D> unreachable = hn::Not(nn > g.tiny_nn);
  const V<D> inv_nn = hn::Set(d, 1.0) / nn;
  const V<D> ha = hn::Set(d, 0.5) * Dot<D>(a, a), hb = hn::Set(d, 0.5) * Dot<D>(bb, bb);
  Cross<D>(bb, n, bxn);
  Cross<D>(n, a, nxa);
  for (int j = 0; j < 3; ++j) dv[j] = (ha * bxn[j] + hb * nxa[j]) * inv_nn;
  const V<D> rad = g.LB2 - Dot<D>(dv, dv);
  unreachable = hn::Or(unreachable, rad < hn::Zero(d));
  const V<D> t = hn::Sqrt(rad * inv_nn);
  const V<D> tt = hn::IfThenElse(n[2] < hn::Zero(d), t, hn::Neg(t));
  for (int j = 0; j < 3; ++j) e.x[j] = (c[0][j] + dv[j]) + tt * n[j];
  // s_i = x - c_i, B = diag(s_i . b_i), adj(A) columns k_j, det A.
  V<D> s[3][3], Bd[3], k[3][3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) s[i][j] = e.x[j] - c[i][j];
    Bd[i] = Dot<D>(s[i], b[i]);
  }
  Cross<D>(s[1], s[2], k[0]);
  Cross<D>(s[2], s[0], k[1]);
  Cross<D>(s[0], s[1], k[2]);
  const V<D> det = Dot<D>(s[0], k[0]);
  const M<D> parallel = hn::AndNot(unreachable, hn::Abs(det) < g.par_tol);
  const V<D> min_bd = hn::Min(hn::Min(hn::Abs(Bd[0]), hn::Abs(Bd[1])), hn::Abs(Bd[2]));
  const M<D> serial = min_bd < g.ser_tol;
  e.status = hn::IfThenElse(unreachable, hn::Set(d, kUnreachable),
                            hn::IfThenElse(parallel, hn::Set(d, kParallel),
                                           hn::IfThenElse(serial, hn::Set(d, kSerial), hn::Set(d, kOk))));
  const V<D> inv_det = hn::Set(d, 1.0) / det;
  V<D> J[3][3];  // J[r][j]
  for (int j = 0; j < 3; ++j) {
    const V<D> w = Bd[j] * inv_det;
    for (int r = 0; r < 3; ++r) J[r][j] = k[j][r] * w;
  }
  V<D> xdot[3];
  const V<D> bq0 = Bd[0] * qd[0], bq1 = Bd[1] * qd[1], bq2 = Bd[2] * qd[2];
  for (int r = 0; r < 3; ++r) xdot[r] = ((k[0][r] * bq0 + k[1][r] * bq1) + k[2][r] * bq2) * inv_det;
  V<D> rr[3];
  for (int i = 0; i < 3; ++i) {
    V<D> sdot[3];
    for (int j = 0; j < 3; ++j) sdot[j] = xdot[j] - b[i][j] * qd[i];
    const V<D> s_bdot = g.LA * (sq[i] * s[i][2] - e.cq[i] * (s[i][0] * g.ux[i] + s[i][1] * g.uy[i])) * qd[i];
    rr[i] = (Dot<D>(sdot, b[i]) + s_bdot) * qd[i] - Dot<D>(sdot, xdot);
  }
  V<D> Jdq[3];
  for (int r = 0; r < 3; ++r) Jdq[r] = ((k[0][r] * rr[0] + k[1][r] * rr[1]) + k[2][r] * rr[2]) * inv_det;
  for (int i = 0; i < 3; ++i) {
    const V<D> Ji[3] = {J[0][i], J[1][i], J[2][i]};
    for (int j = i; j < 3; ++j) {
      const V<D> Jj[3] = {J[0][j], J[1][j], J[2][j]};
      e.JtJ[kSym[i][j]] = Dot<D>(Ji, Jj);
    }
    e.JJq[i] = Dot<D>(Ji, Jdq);
    e.Jtez[i] = J[2][i];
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

// Per-lane masses of the plant (plant_params), torque limits, friction and disturbance w(t) of (1).
template <class D>
struct LaneData {
  alignas(64) Lanes I_b, m_nt, k_b, torque_limit;
  alignas(64) Lanes viscous[3], coulomb[3], coulomb_velocity, tanh_one_speed;  // 19.6 v_c
  alignas(64) Lanes w_start, w_amplitude[3];
  V<D> noise_w[3];  // the noise kind's w, held per period
  LaneSet<D> lanes;
  M<D> friction, coulomb_on[3], disturbance, step, sine, noise_kind;
  bool any_friction = false, any_coulomb[3] = {}, any_disturbance = false, any_sine = false;
  bool vector_tanh = false;  // libm_tanh::Tanh is the C library's tanh here
  const SineSignal* sine_of[L] = {};  // the sine lanes' sin(2 pi f (t - start) + phase) and their cursors
  mutable std::size_t sine_cursor[L] = {};

  LaneData(D d, const DeltaModel& nominal, const Scenario* const* scenarios) : lanes(d) {
    alignas(64) Lanes has_f, has_c[3], has_w, is_step, is_sine, is_noise;
    for (size_t l = 0; l < hn::Lanes(d); ++l) {
      const PlantSpec& ps = scenarios[l]->plant;
      const DeltaModel plant(plant_params(nominal.params(), ps));
      I_b[l] = plant.I_b();
      m_nt[l] = plant.m_nt();
      k_b[l] = plant.arm_gravity_lever();
      torque_limit[l] = ps.torque_limit;
      for (int j = 0; j < 3; ++j) {
        viscous[j][l] = ps.viscous[j];
        coulomb[j][l] = ps.coulomb[j];
        has_c[j][l] = ps.coulomb[j] != 0.0;
        any_coulomb[j] = any_coulomb[j] || ps.coulomb[j] != 0.0;
        w_amplitude[j][l] = ps.disturbance.amplitude[j];
      }
      coulomb_velocity[l] = ps.coulomb_velocity;
      tanh_one_speed[l] = 19.6 * ps.coulomb_velocity;
      has_f[l] = ps.viscous != Vec3::Zero() || ps.coulomb != Vec3::Zero();
      const DisturbanceKind kind = ps.disturbance.kind;
      has_w[l] = kind != DisturbanceKind::none;
      is_step[l] = kind == DisturbanceKind::step;
      is_sine[l] = kind == DisturbanceKind::sine;
      is_noise[l] = kind == DisturbanceKind::noise;
      w_start[l] = ps.disturbance.start;
      any_friction = any_friction || has_f[l] != 0.0;
      any_disturbance = any_disturbance || has_w[l] != 0.0;
      any_sine = any_sine || is_sine[l] != 0.0;
    }
    for (int j = 0; j < 3; ++j) noise_w[j] = hn::Zero(d);
    auto mask = [&](const Lanes& a) { return hn::Load(d, a) != hn::Zero(d); };
    friction = mask(has_f);
    vector_tanh = any_friction && libm_tanh::tanh_matches_library();
    for (int j = 0; j < 3; ++j) coulomb_on[j] = mask(has_c[j]);
    disturbance = mask(has_w);
    step = mask(is_step);
    sine = mask(is_sine);
    noise_kind = mask(is_noise);
  }
};

// assemble + symmetric_inverse (simulator.cpp) with the lanes' masses.
template <class D>
HWY_INLINE void Assemble(D d, const LaneData<D>& ld, V<D> gravity, Eval<D>& e) {
  const V<D> Ib = hn::Load(d, ld.I_b), mnt = hn::Load(d, ld.m_nt), kb = hn::Load(d, ld.k_b);
  V<D> Mm[6];
  for (int i = 0; i < 6; ++i) Mm[i] = mnt * e.JtJ[i];
  for (int i : {0, 3, 5}) Mm[i] = Mm[i] + Ib;
  for (int i = 0; i < 3; ++i) e.h[i] = mnt * (e.JJq[i] + gravity * e.Jtez[i]) - kb * e.cq[i];
  const V<D> M00 = Mm[0], M01 = Mm[1], M02 = Mm[2], M11 = Mm[3], M12 = Mm[4], M22 = Mm[5];
  const V<D> c00 = M11 * M22 - M12 * M12, c01 = M02 * M12 - M01 * M22, c02 = M01 * M12 - M02 * M11;
  const V<D> c11 = M00 * M22 - M02 * M02, c12 = M01 * M02 - M00 * M12, c22 = M00 * M11 - M01 * M01;
  const V<D> inv_det = hn::Set(d, 1.0) / ((M00 * c00 + M01 * c01) + M02 * c02);
  e.Minv[0] = c00 * inv_det;
  e.Minv[1] = c01 * inv_det;
  e.Minv[2] = c02 * inv_det;
  e.Minv[3] = c11 * inv_det;
  e.Minv[4] = c12 * inv_det;
  e.Minv[5] = c22 * inv_det;
}

// The plant's torques besides the law's, friction(qd) and w(t) of (1), for every lane: they depend on the velocity
// and the time only, not on the configuration, so they are computed inside Terms of the same state (its `between`)
// or before the law: the C library calls they need then run while a long dependency chain is in flight.
template <class D>
struct PlantLoad {
  V<D> friction[3], w[3];
  M<D> w_on;
};

// When one lane alone needs tanh (on any of its joints): its three joints' tanh(qdot_j / v_c) as one vector of
// libm_tanh-inl.h's copy, inline (three library calls would spill every live vector register around each of them);
// false, doing nothing, otherwise. A joint outside the copy's domain calls the library.
template <class D>
HWY_INLINE bool PackedTanh(D d, const LaneData<D>& ld, const V<D>* qd, const M<D>* call, V<D>* th) {
  const M<D> any = hn::Or(hn::Or(call[0], call[1]), call[2]);
  if (hn::CountTrue(d, any) != 1) return false;
  const size_t l = hwy::Num0BitsBelowLS1Bit_Nonzero64(Bits(d, any));
  alignas(64) Lanes x[3], res = {};
  for (int j = 0; j < 3; ++j) hn::Store(qd[j] / hn::Load(d, ld.coulomb_velocity), d, x[j]);
  const V<D> packed = hn::IfThenElse(hn::FirstN(d, 1), hn::Set(d, x[0][l]),
                                     hn::IfThenElse(hn::FirstN(d, 2), hn::Set(d, x[1][l]), hn::Set(d, x[2][l])));
  const std::uint64_t in = Bits(d, libm_tanh::InDomain(d, packed));
  hn::Store(libm_tanh::Tanh(d, packed), d, res);
  for (int j = 0; j < 3; ++j)
    if (!hn::AllFalse(d, call[j])) th[j] = ld.lanes.put(d, th[j], l, (in >> j & 1) ? res[j] : std::tanh(x[j][l]));
  return true;
}

// tanh(qdot_j / v_c), the division simulate() makes, for the (joint, lane) pairs of call[j], into th[j].
// libm_tanh-inl.h's copy of the C library's tanh costs about one library call per vector, whatever the number of
// lanes it serves, and its latency sits on the step's critical path like a call's: it is used for a joint whose
// tanh two or more lanes need (a Monte Carlo or falsify batch, where most plants have friction), and, with `pack`,
// for the joints of a single lane packed into one vector. One lane otherwise, lanes outside the copy's domain, and
// processors where the copy is not the library's (checked once per process) call the library, lane by lane.
template <class D>
HWY_INLINE void CoulombTanh(D d, const LaneData<D>& ld, const V<D>* qd, const M<D>* call, V<D>* th, bool pack) {
  if (pack && ld.vector_tanh && PackedTanh(d, ld, qd, call, th)) return;
  for (int j = 0; j < 3; ++j) {
    if (hn::AllFalse(d, call[j])) continue;
    const V<D> x = qd[j] / hn::Load(d, ld.coulomb_velocity);
    M<D> rest = call[j];
    if (ld.vector_tanh && hn::CountTrue(d, rest) >= 2) {
      const M<D> vec = hn::And(rest, libm_tanh::InDomain(d, x));
      th[j] = hn::IfThenElse(vec, libm_tanh::Tanh(d, x), th[j]);
      rest = hn::AndNot(vec, rest);
    }
    if (!hn::AllFalse(d, rest)) th[j] = PerLane(d, ld.lanes, rest, th[j], x, [](size_t, double v) { return std::tanh(v); });
  }
}

// PlantOde::friction and PlantOde::disturbance (simulator.cpp) on every lane (zero, unused, where a lane has none).
// pack_tanh: a single friction lane's joints go through one vector of the tanh copy (PackedTanh); used inside an
// evaluation's Terms, where library calls would spill the kinematics in flight (1 % of a step on the default
// problem), not at the sample instant, where the library's lower latency sits on the chain.
template <class D>
HWY_INLINE PlantLoad<D> Load(D d, const LaneData<D>& ld, double t, const V<D>* qd, bool pack_tanh = false) {
  PlantLoad<D> pl;
  if (ld.any_friction) {
    // tanh(qdot / v_c) where a lane has Coulomb friction: glibc's tanh is exactly +-1 for |x| >= 19.5
    // (1 - 2 / (expm1(2|x|) + 2) is then within half an ulp of 1; tests/test_batch.cpp checks it), and
    // |qdot| >= 19.6 v_c guarantees that, so those lanes skip it.
    V<D> th[3];
    M<D> call[3];
    bool any_call = false;
    for (int j = 0; j < 3; ++j) {
      th[j] = hn::CopySign(hn::Set(d, 1.0), qd[j]);
      call[j] = ld.any_coulomb[j] ? hn::AndNot(hn::Abs(qd[j]) >= hn::Load(d, ld.tanh_one_speed), ld.coulomb_on[j])
                                  : hn::FirstN(d, 0);
      any_call = any_call || !hn::AllFalse(d, call[j]);
    }
    if (any_call) CoulombTanh(d, ld, qd, call, th, pack_tanh);
    for (int j = 0; j < 3; ++j) {
      V<D> f = hn::Load(d, ld.viscous[j]) * qd[j];
      if (ld.any_coulomb[j]) f = hn::IfThenElse(ld.coulomb_on[j], f + hn::Load(d, ld.coulomb[j]) * th[j], f);
      pl.friction[j] = f;
    }
  }
  if (ld.any_disturbance) {
    const V<D> tv = hn::Set(d, t), start = hn::Load(d, ld.w_start);
    pl.w_on = hn::AndNot(tv < start, ld.disturbance);
    V<D> s = hn::Zero(d);
    if (ld.any_sine)
      ForLanes(d, ld.sine, [&](size_t l) { s = ld.lanes.put(d, s, l, ld.sine_of[l]->at(t, ld.sine_cursor[l])); });
    for (int j = 0; j < 3; ++j) {
      const V<D> a = hn::Load(d, ld.w_amplitude[j]);
      pl.w[j] = hn::IfThenElse(ld.step, a, hn::IfThenElse(ld.sine, a * s, ld.noise_w[j]));
    }
  }
  return pl;
}

// PlantOde::accel: qddot = M^-1 (tau - friction(qd) - w(t) - h) on every lane; friction and w subtracted only where a
// lane has them, as simulate() does (w = 0 before its onset: subtracting it changes nothing).
template <class D>
HWY_INLINE void Accel(const LaneData<D>& ld, const Eval<D>& e, const PlantLoad<D>& pl, const V<D>* tau, V<D>* qdd) {
  V<D> v[3];
  for (int j = 0; j < 3; ++j) {
    V<D> rhs = tau[j];
    if (ld.any_friction) rhs = hn::IfThenElse(ld.friction, rhs - pl.friction[j], rhs);
    if (ld.any_disturbance) rhs = hn::IfThenElse(pl.w_on, rhs - pl.w[j], rhs);
    v[j] = rhs - e.h[j];
  }
  for (int i = 0; i < 3; ++i)
    qdd[i] = MatRow<D>(i, e.Minv[kSym[i][0]], e.Minv[kSym[i][1]], e.Minv[kSym[i][2]], v);
}

// Each lane's gains (a batch may hold several candidates' runs): the law's constants and the two gain functions'
// thresholds (GainSchedule), one value per lane.
template <class D>
struct LaneGains {
  // One gain function of (13)-(14) per lane (GainSchedule::Piece).
  struct Pieces {
    GainSchedule::Piece piece[L];
    alignas(64) Lanes delta, x_lo, x_hi, k_below, k_above;
    M<D> constant;
    bool all_constant = true, any_constant = false;
  };
  alignas(64) Lanes K_p0, K_d0, lambda, phi, H;
  Pieces p, d;
  M<D> sat;  // lanes whose switching is the boundary layer sat(s / phi); the others sgn(s)
  bool any_sat = false, any_sgn = false;

  LaneGains(D dd, const BatchJob& job) {  // the unused lanes of a partial batch on the first lane's gains
    alignas(64) Lanes is_sat, p_const, d_const;
    for (size_t l = 0; l < hn::Lanes(dd); ++l) {
      const Gains& g = *job.gains[static_cast<int>(l) < job.lanes ? l : 0];
      K_p0[l] = g.K_p0;
      K_d0[l] = g.K_d0;
      lambda[l] = g.lambda;
      phi[l] = g.phi;
      H[l] = g.H;
      is_sat[l] = g.switching == Switching::sat ? 1.0 : 0.0;
      any_sat = any_sat || g.switching == Switching::sat;
      any_sgn = any_sgn || g.switching != Switching::sat;
      const GainSchedule sched(g);
      fill(p, l, sched.proportional(), p_const[l]);
      fill(d, l, sched.derivative(), d_const[l]);
    }
    sat = hn::Load(dd, is_sat) != hn::Zero(dd);
    p.constant = hn::Load(dd, p_const) != hn::Zero(dd);
    d.constant = hn::Load(dd, d_const) != hn::Zero(dd);
  }

 private:
  static void fill(Pieces& ps, size_t l, const GainSchedule::Piece& piece, double& is_constant) {
    ps.piece[l] = piece;
    ps.delta[l] = piece.delta;
    ps.x_lo[l] = piece.x_lo;
    ps.x_hi[l] = piece.x_hi;
    ps.k_below[l] = piece.k_below;
    ps.k_above[l] = piece.k_above;
    is_constant = piece.constant ? 1.0 : 0.0;
    ps.all_constant = ps.all_constant && piece.constant;
    ps.any_constant = ps.any_constant || piece.constant;
  }
};

// (13)-(14) on every lane, each with its own gain function: GainSchedule::Piece::gain, the library's pow lane by lane
// inside the clamps' band.
template <class D>
HWY_INLINE V<D> Gain(D d, const LaneSet<D>& lanes, const typename LaneGains<D>::Pieces& p, V<D> e) {
  if (p.all_constant) return hn::Load(d, p.k_below);
  V<D> x = hn::Abs(e);
  const V<D> delta = hn::Load(d, p.delta);
  x = hn::IfThenElse(x < delta, delta, x);
  const M<D> below = x <= hn::Load(d, p.x_lo), above = x >= hn::Load(d, p.x_hi);
  V<D> k = hn::IfThenElse(below, hn::Load(d, p.k_below), hn::Load(d, p.k_above));
  M<D> band = hn::Not(hn::Or(below, above));
  if (p.any_constant) {
    k = hn::IfThenElse(p.constant, hn::Load(d, p.k_below), k);
    band = hn::AndNot(p.constant, band);
  }
  if (hn::AllFalse(d, band)) return k;
  return PerLane(d, lanes, band, k, x, [&](size_t l, double xl) {
    const GainSchedule::Piece& q = p.piece[l];
    return std::clamp(q.K0 * std::pow(xl, q.alpha - 1.0), q.kmin, q.kmax);
  });
}

// control_torque (controller.cpp) on every lane, with each lane's gains.
template <class D>
HWY_INLINE void Law(D d, const LaneSet<D>& lanes, ControllerType type, const LaneGains<D>& g, const V<D>* e,
                    const V<D>* ed, V<D>* tau) {
  const bool nonlinear = (type == ControllerType::npd || type == ControllerType::npdsmc);
  const bool smc = (type == ControllerType::pdsmc || type == ControllerType::npdsmc);
  for (int i = 0; i < 3; ++i) {
    const V<D> kp = nonlinear ? Gain<D>(d, lanes, g.p, e[i]) : hn::Load(d, g.K_p0);
    const V<D> kd = nonlinear ? Gain<D>(d, lanes, g.d, ed[i]) : hn::Load(d, g.K_d0);
    tau[i] = kp * e[i] + kd * ed[i];
    if (smc) {
      const V<D> s = ed[i] + hn::Load(d, g.lambda) * e[i];
      V<D> sw = hn::Zero(d);
      if (g.any_sat) sw = StdClamp<D>(s / hn::Load(d, g.phi), hn::Set(d, -1.0), hn::Set(d, 1.0));
      if (g.any_sgn) {
        const V<D> sgn = hn::IfThenElse(s > hn::Zero(d), hn::Set(d, 1.0), hn::IfThenElse(s < hn::Zero(d), hn::Set(d, -1.0), hn::Zero(d)));
        sw = g.any_sat ? hn::IfThenElse(g.sat, sw, sgn) : sgn;
      }
      tau[i] = tau[i] + hn::Load(d, g.H) * sw;
    }
  }
}

// Per lane: the sums of run_record.hpp, one register each.
template <class D>
struct Sums {
  V<D> se_x, se_y, se_z, sum_tau2, sum_dtau, max_ex2, max_settled2, last_ex2, max_qd2, max_d2, peak, n_sat;
  explicit Sums(D d)
      : se_x(hn::Zero(d)), se_y(se_x), se_z(se_x), sum_tau2(se_x), sum_dtau(se_x), max_ex2(se_x), max_settled2(se_x),
        last_ex2(se_x), max_qd2(se_x), max_d2(se_x), peak(se_x), n_sat(se_x) {}
  RunSums lane(D d, size_t l, std::size_t n) const {
    auto at = [&](V<D> v) {
      alignas(64) Lanes a = {};
      hn::Store(v, d, a);
      return a[l];
    };
    RunSums r;
    r.se_x = at(se_x);
    r.se_y = at(se_y);
    r.se_z = at(se_z);
    r.sum_tau2 = at(sum_tau2);
    r.sum_dtau = at(sum_dtau);
    r.max_ex2 = at(max_ex2);
    r.max_settled2 = at(max_settled2);
    r.last_ex2 = at(last_ex2);
    r.max_qd2 = at(max_qd2);
    r.max_d2 = at(max_d2);
    r.peak_torque = at(peak);
    r.n_sat = static_cast<std::size_t>(at(n_sat));
    r.n = n;
    return r;
  }
};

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

// std::round (half away from zero) on every lane, exactly: x - trunc(x) is exact.
template <class D>
HWY_INLINE V<D> RoundHalfAway(D d, V<D> x) {
  const V<D> t = hn::Trunc(x);
  return hn::IfThenElse(hn::Abs(x - t) >= hn::Set(d, 0.5), t + hn::CopySign(hn::Set(d, 1.0), x), t);
}

// The sensors of simulator.cpp on every lane: each lane's delayed sample, encoder quantisation and the
// backward-difference velocity where a lane has an encoder, and each lane's reference sample (its own delayed sample
// for a computation delay). The delay line is written ahead instead of read behind: at step k lane l stores its
// state in the slot step k + d_l will read, so that every step reads one aligned register per coordinate (a
// gather would be several times slower). The lanes' reference samples are taken per distinct delay and blended.
template <class D>
struct Measurement {
  alignas(64) double qh[16][3][L], qdh[16][3][L];
  alignas(64) Lanes enc, qm_prev[3] = {};
  std::size_t delay[L] = {};
  M<D> has_encoder, now;  // lanes with an encoder; lanes without delay
  bool any_delay = false, any_now = false;
  // Distinct delays and their lanes (the write ahead is one masked store per group and coordinate).
  int delay_groups = 0;
  std::size_t group_delay[L] = {};
  M<D> group_mask[L];
  // Distinct reference delays (0 for the measurement kind) and the lanes that have each.
  int ref_groups = 0;
  std::size_t ref_delay[L] = {};
  M<D> ref_mask[L];
  Measurement(D d, const int* delays, const bool* computation, const double* enc_res) {
    alignas(64) Lanes zero_delay;
    for (size_t l = 0; l < hn::Lanes(d); ++l) {
      delay[l] = static_cast<std::size_t>(delays[l]);
      enc[l] = enc_res[l];
      zero_delay[l] = delays[l] == 0 ? 1.0 : 0.0;
      any_delay = any_delay || delays[l] > 0;
    }
    has_encoder = hn::Load(d, enc) > hn::Zero(d);
    now = hn::Load(d, zero_delay) > hn::Zero(d);
    any_now = !hn::AllFalse(d, now);
    for (size_t l = 0; l < hn::Lanes(d); ++l) {
      int gidx = 0;
      while (gidx < delay_groups && group_delay[gidx] != delay[l]) ++gidx;
      if (gidx < delay_groups) continue;
      alignas(64) Lanes in_group;
      for (size_t m = 0; m < hn::Lanes(d); ++m) in_group[m] = delay[m] == delay[l] ? 1.0 : 0.0;
      group_delay[delay_groups] = delay[l];
      group_mask[delay_groups++] = hn::Load(d, in_group) > hn::Zero(d);
    }
    for (size_t l = 0; l < hn::Lanes(d); ++l) {
      const std::size_t rd = computation[l] ? delay[l] : 0;
      int gidx = 0;
      while (gidx < ref_groups && ref_delay[gidx] != rd) ++gidx;
      alignas(64) Lanes in_group;
      for (size_t m = 0; m < hn::Lanes(d); ++m) in_group[m] = (computation[m] ? delay[m] : 0) == rd ? 1.0 : 0.0;
      if (gidx == ref_groups) {
        ref_delay[ref_groups] = rd;
        ref_mask[ref_groups++] = hn::Load(d, in_group) > hn::Zero(d);
      }
    }
  }
};

template <class D>
HWY_INLINE void Measure(D d, std::size_t k, double T, const Trajectory& traj, const V<D>* q,
                        const V<D>* qd, Measurement<D>& mc, V<D>* e, V<D>* ed) {
  if (mc.any_delay) {  // write ahead: slot (k + d_l) mod 16 of lane l; at k = 0 every slot up to d_l (kd = 0 until then)
    for (int gi = 0; gi < mc.delay_groups; ++gi) {
      const std::size_t dl = mc.group_delay[gi];
      for (std::size_t s = k == 0 ? 0 : dl; s <= dl; ++s)
        for (int j = 0; j < 3; ++j) {
          hn::BlendedStore(q[j], mc.group_mask[gi], d, mc.qh[(k + s) % 16][j]);
          hn::BlendedStore(qd[j], mc.group_mask[gi], d, mc.qdh[(k + s) % 16][j]);
        }
    }
  }
  // The reference of each lane: sample max(k - d, 0) for its group's delay d.
  V<D> rq[3], rqd[3];
  for (int gi = 0; gi < mc.ref_groups; ++gi) {
    const std::size_t rd = mc.ref_delay[gi];
    const TrajectorySample& r = traj[k >= rd ? k - rd : 0];
    for (int j = 0; j < 3; ++j) {
      rq[j] = gi == 0 ? hn::Set(d, r.q[j]) : hn::IfThenElse(mc.ref_mask[gi], hn::Set(d, r.q[j]), rq[j]);
      rqd[j] = gi == 0 ? hn::Set(d, r.qdot[j]) : hn::IfThenElse(mc.ref_mask[gi], hn::Set(d, r.qdot[j]), rqd[j]);
    }
  }
  const bool any_encoder = !hn::AllFalse(d, mc.has_encoder);
  for (int j = 0; j < 3; ++j) {
    V<D> qm = q[j], qdm = qd[j];
    if (mc.any_delay) {
      qm = hn::Load(d, mc.qh[k % 16][j]);
      qdm = hn::Load(d, mc.qdh[k % 16][j]);
      if (mc.any_now) {
        qm = hn::IfThenElse(mc.now, q[j], qm);
        qdm = hn::IfThenElse(mc.now, qd[j], qdm);
      }
    }
    if (any_encoder) {  // every lane at full width, kept where a lane has an encoder: one vector division costs
      // what one lane's does, and a lane's result put into its register costs more (measured: 38 ns less per step
      // than lane by lane with one encoder lane in eight)
      const V<D> enc = hn::Load(d, mc.enc);
      const V<D> quantised = RoundHalfAway(d, qm / enc) * enc;
      const V<D> velocity = k == 0 ? hn::Zero(d) : (quantised - hn::Load(d, mc.qm_prev[j])) / hn::Set(d, T);
      qm = hn::IfThenElse(mc.has_encoder, quantised, qm);
      qdm = hn::IfThenElse(mc.has_encoder, velocity, qdm);
      hn::Store(qm, d, mc.qm_prev[j]);
    }
    e[j] = rq[j] - qm;
    ed[j] = rqd[j] - qdm;
  }
}

// One batch from start to end: simulate()'s loop (simulator.cpp) on every lane, stage by stage.
template <class D>
class BatchRun {
 public:
  BatchRun(D d, const BatchJob& job)
      : d_(d), W_(hn::Lanes(d)), job_(job), nominal_(*job.nominal), traj_(*job.trajectory), g_(d, job),
        opt_(*job.options), geo_(d, nominal_), gravity_(hn::Set(d, nominal_.gravity())),
        N_(traj_.size()), T_(opt_.period), nsub_(std::max(1, opt_.substeps)), h_(T_ / nsub_),
        ld_(d, nominal_, lane_scenarios(job, lane_scenario_)), ff_(nominal_, traj_, opt_.feedforward), sums_(d) {
    start_lanes();
  }

  void run(SimResult* out) {
    if (opt_.feedforward.enabled() && N_ > 0 && !ff_.at(0, ff_next_))
      end_all(SimStatus::singular, 0.0, feedforward_singular_message(0.0));
    live_ = live_mask();
    for (std::size_t k = 0; k < N_ && !hn::AllFalse(d_, live_); ++k)
      if (!step(k)) break;
    for (size_t l = 0; l < W_; ++l)
      if (alive_[l]) {
        sums_.lane(d_, l, n_done_).finish(res_[l]);
        res_[l].end_time = last_t_;
      }
    for (int l = 0; l < job_.lanes; ++l) out[l] = std::move(res_[l]);
  }

 private:
  // The job's scenarios, the unused lanes on the first scenario's plant (never reported).
  static const Scenario* const* lane_scenarios(const BatchJob& job, const Scenario** lanes) {
    for (int l = 0; l < L; ++l) lanes[l] = job.scenarios[l < job.lanes ? l : 0];
    return lanes;
  }

  // Per-lane sensors, noise streams, traces and the initial state.
  void start_lanes() {
    int delay[L] = {};
    bool computation[L] = {};
    double enc_res[L] = {};
    Vec3 e0[L];
    for (size_t l = 0; l < W_; ++l) {
      const bool used = static_cast<int>(l) < job_.lanes;
      const PlantSpec& ps = lane_scenario_[l]->plant;
      alive_[l] = used;
      enc_res[l] = ps.encoder_counts > 0 ? 2.0 * M_PI / (ps.encoder_counts * nominal_.params().gear_ratio) : 0.0;
      delay[l] = ps.delay_steps;
      computation[l] = ps.delay_kind == DelayKind::computation;
      any_measurement_ = any_measurement_ || enc_res[l] > 0.0 || delay[l] > 0;
      // The disturbance's time-only parts, made once for every run of this scenario (disturbance_signal.hpp).
      if (ps.disturbance.kind == DisturbanceKind::sine) {
        sine_of_[l] = sine_signal(ps.disturbance, T_, nsub_, opt_.integrator, N_);
        ld_.sine_of[l] = sine_of_[l].get();
      }
      if (ps.disturbance.kind == DisturbanceKind::noise && N_ > 0) {
        noise_of_[l] = noise_realisation(ps.disturbance, T_, N_);
        any_noise_ = true;
        for (int i = 0; i < 3; ++i) ld_.noise_w[i] = ld_.lanes.put(d_, ld_.noise_w[i], l, (*noise_of_[l])[0][i]);
      }
      if (used && opt_.record_trace) {
        res_[l].trace.emplace();
        res_[l].trace->reserve(N_, opt_.feedforward.enabled());
      }
      e0[l] = ps.initial_error;
    }
    mc_.emplace(d_, delay, computation, enc_res);
    for (int j = 0; j < 3; ++j) {
      q_[j] = hn::Set(d_, traj_[0].q[j]) + Lane3(d_, e0, j);
      qd_[j] = hn::Zero(d_);
      tau_prev_[j] = hn::Zero(d_);
    }
  }

  M<D> live_mask() const {
    alignas(64) Lanes a = {};
    for (size_t l = 0; l < W_; ++l) a[l] = alive_[l] ? 1.0 : 0.0;
    return hn::Load(d_, a) != hn::Zero(d_);
  }
  void end_lane(size_t l, SimStatus st, double t, std::string msg) {
    sums_.lane(d_, l, n_done_).finish(res_[l]);
    fail_run(res_[l], st, t, std::move(msg));
    alive_[l] = false;
  }
  void end_all(SimStatus st, double t, const std::string& msg) {
    for (size_t l = 0; l < W_; ++l)
      if (alive_[l]) end_lane(l, st, t, msg);
  }
  // Ends the lanes of `which` with message(lane), then updates the live mask.
  template <class F>
  void end_lanes(M<D> which, F message_of) {
    if (hn::AllFalse(d_, which)) return;
    const std::uint64_t bits = Bits(d_, which);
    for (size_t l = 0; l < W_; ++l)
      if (bits >> l & 1) message_of(l);
    live_ = live_mask();
  }

  // One control step; false when the run ends here for every lane.
  bool step(std::size_t k) {
    const double t = static_cast<double>(k) * T_;
    const TrajectorySample& des = traj_[k];
    V<D> dq[3], dqd[3];
    const bool all_live = hn::AllTrue(d_, live_);
    for (int j = 0; j < 3; ++j) {  // ended lanes ride on the reference
      dq[j] = hn::Set(d_, des.q[j]);
      dqd[j] = hn::Set(d_, des.qdot[j]);
      if (all_live) continue;
      q_[j] = hn::IfThenElse(live_, q_[j], dq[j]);
      qd_[j] = hn::IfThenElse(live_, qd_[j], dqd[j]);
    }
    const PlantLoad<D> load = Load(d_, ld_, t, qd_);  // before the law: it needs qd only
    V<D> e[3], ed[3], tau[3], qdd[3];
    M<D> sat;
    Vec3 tau_ff = Vec3::Zero();
    if (!control(k, t, dq, dqd, e, ed, tau, sat, tau_ff)) return false;
    plant_at_sample(k, t, tau, load, qdd);
    const V<D> qd2 = Dot<D>(qd_, qd_);
    end_diverged(t, des, dq, qd2, qdd);
    if (hn::AllFalse(d_, live_)) return false;
    V<D> dist[3];
    accumulate(k, t, des, tau, sat, qd2, qdd, dist);
    if (opt_.record_trace) record(t, des, e, ed, tau, tau_ff, dist);
    last_t_ = t;
    if (k + 1 == N_) return false;
    integrate(t, tau, qdd);
    advance_noise(k + 1);
    return true;
  }

  // Sensors, the law, the feedforward and the saturation; false when the feedforward's reference is singular.
  bool control(std::size_t k, double t, const V<D>* dq, const V<D>* dqd, V<D>* e, V<D>* ed, V<D>* tau, M<D>& sat,
               Vec3& tau_ff) {
    if (!any_measurement_) {
      for (int j = 0; j < 3; ++j) {
        e[j] = dq[j] - q_[j];
        ed[j] = dqd[j] - qd_[j];
      }
    } else {
      Measure(d_, k, T_, traj_, q_, qd_, *mc_, e, ed);
    }
    Law(d_, ld_.lanes, job_.type, g_, e, ed, tau);
    const Feedforward& ff = opt_.feedforward;
    if (ff.enabled()) {
      tau_ff = ff_next_;
      if (!ff_.at(k + 1, ff_next_)) {
        end_all(SimStatus::singular, t, feedforward_singular_message(t + T_));
        return false;
      }
      if (ff.timing == FeedforwardTiming::midpoint) tau_ff = 0.5 * (tau_ff + ff_next_);
      for (int j = 0; j < 3; ++j) tau[j] = tau[j] + hn::Set(d_, tau_ff[j]);
    }
    const V<D> limit = hn::Load(d_, ld_.torque_limit);
    sat = hn::Not(hn::Zero(d_) == hn::Zero(d_));  // all false
    for (int j = 0; j < 3; ++j) {
      const M<D> at_limit = hn::Abs(tau[j]) >= limit;
      tau[j] = hn::IfThenElse(at_limit, hn::CopySign(limit, tau[j]), tau[j]);
      sat = hn::Or(sat, at_limit);
    }
    return true;
  }

  // The plant at the sample instant (verlet reuses the end of the previous period); ends the lanes whose
  // kinematics failed there, and those at a serial singularity.
  void plant_at_sample(std::size_t k, double t, const V<D>* tau, const PlantLoad<D>& load, V<D>* qdd) {
    if (opt_.integrator == Integrator::verlet && k > 0) {
      Accel(ld_, cur_, load, tau, qdd);
    } else {
      Terms(d_, geo_, q_, qd_, cur_);
      cur_status_ = hn::IfThenElse(live_, cur_.status, cur_status_);
      Assemble(d_, ld_, gravity_, cur_);
      Accel(ld_, cur_, load, tau, qdd);
      alignas(64) Lanes st;
      hn::Store(cur_status_, d_, st);
      end_lanes(hn::And(live_, failed_status(cur_status_)), [&](size_t l) {
        end_lane(l, plant_failure(status_of(st[l])), t, plant_at_message(status_of(st[l]), t));
      });
    }
    end_lanes(hn::And(live_, cur_status_ == hn::Set(d_, kSerial)),
              [&](size_t l) { end_lane(l, SimStatus::singular, t, serial_message(t)); });
  }
  M<D> failed_status(V<D> status) const {
    return hn::Or(status == hn::Set(d_, kUnreachable), status == hn::Set(d_, kParallel));
  }

  void end_diverged(double t, const TrajectorySample& des, const V<D>* dq, V<D> qd2, const V<D>* qdd) {
    V<D> q_err = hn::Abs(dq[0] - q_[0]);
    q_err = StdMax<D>(q_err, hn::Abs(dq[1] - q_[1]));
    q_err = StdMax<D>(q_err, hn::Abs(dq[2] - q_[2]));
    const double max_qd2 = opt_.max_joint_speed * opt_.max_joint_speed;
    M<D> fine = hn::And(qd2 <= hn::Set(d_, max_qd2), q_err <= hn::Set(d_, opt_.max_tracking_error));
    for (int j = 0; j < 3; ++j) fine = hn::And(fine, hn::And(hn::IsFinite(qdd[j]), hn::IsFinite(q_[j])));
    end_lanes(hn::AndNot(fine, live_), [&](size_t l) {
      const Vec3 ql = LaneOf(d_, q_, l), qdl = LaneOf(d_, qd_, l);
      end_lane(l, SimStatus::diverged, t, diverged_message(t, qdl.squaredNorm(), (des.q - ql).cwiseAbs().maxCoeff()));
    });
  }

  // The metrics' sums (run_record.hpp) on every lane (an ended lane's were taken when it ended), and d(t) of (3).
  void accumulate(std::size_t k, double t, const TrajectorySample& des, const V<D>* tau, M<D> sat, V<D> qd2,
                  const V<D>* qdd, V<D>* dist) {
    Sums<D>& s = sums_;
    V<D> ex[3];
    for (int j = 0; j < 3; ++j) ex[j] = cur_.x[j] - hn::Set(d_, des.x[j]);
    s.se_x = s.se_x + ex[0] * ex[0];
    s.se_y = s.se_y + ex[1] * ex[1];
    s.se_z = s.se_z + ex[2] * ex[2];
    s.last_ex2 = Dot<D>(ex, ex);
    s.max_ex2 = StdMax<D>(s.max_ex2, s.last_ex2);
    if (t >= opt_.settle_time) s.max_settled2 = StdMax<D>(s.max_settled2, s.last_ex2);
    s.sum_tau2 = s.sum_tau2 + Dot<D>(tau, tau);
    s.peak = StdMax<D>(s.peak, hn::Max(hn::Max(hn::Abs(tau[0]), hn::Abs(tau[1])), hn::Abs(tau[2])));
    if (k > 0)
      s.sum_dtau = s.sum_dtau + ((hn::Abs(tau[0] - tau_prev_[0]) + hn::Abs(tau[1] - tau_prev_[1])) + hn::Abs(tau[2] - tau_prev_[2]));
    s.n_sat = s.n_sat + hn::IfThenElseZero(sat, hn::Set(d_, 1.0));
    s.max_qd2 = StdMax<D>(s.max_qd2, qd2);
    for (int j = 0; j < 3; ++j) tau_prev_[j] = tau[j];
    ++n_done_;
    for (int j = 0; j < 3; ++j) dist[j] = hn::Zero(d_);
    if (!opt_.compute_disturbance) return;
    // (3) with the nominal masses: DynamicsTerms::torque.
    const V<D> Ib = hn::Set(d_, nominal_.I_b()), mnt = hn::Set(d_, nominal_.m_nt()), kb = hn::Set(d_, nominal_.arm_gravity_lever());
    for (int i = 0; i < 3; ++i) {
      const V<D> JtJq = MatRow<D>(i, cur_.JtJ[kSym[i][0]], cur_.JtJ[kSym[i][1]], cur_.JtJ[kSym[i][2]], qdd);
      const V<D> torque = (Ib * qdd[i] + mnt * ((JtJq + cur_.JJq[i]) + gravity_ * cur_.Jtez[i])) - kb * cur_.cq[i];
      dist[i] = tau[i] - torque;
    }
    s.max_d2 = StdMax<D>(s.max_d2, Dot<D>(dist, dist));
  }

  void record(double t, const TrajectorySample& des, const V<D>* e, const V<D>* ed, const V<D>* tau, const Vec3& tau_ff,
              const V<D>* dist) {
    for (size_t l = 0; l < W_; ++l) {
      if (!alive_[l]) continue;
      Trace& tr = *res_[l].trace;
      const Vec3 el = LaneOf(d_, e, l), edl = LaneOf(d_, ed, l);
      tr.t.push_back(t);
      tr.x_d.push_back(des.x);
      tr.x.push_back(LaneOf(d_, cur_.x, l));
      tr.q_d.push_back(des.q);
      tr.qdot_d.push_back(des.qdot);
      tr.qddot_d.push_back(des.qddot);
      tr.q.push_back(LaneOf(d_, q_, l));
      tr.qdot.push_back(LaneOf(d_, qd_, l));
      tr.tau.push_back(LaneOf(d_, tau, l));
      if (opt_.feedforward.enabled()) tr.tau_ff.push_back(tau_ff);
      tr.d.push_back(LaneOf(d_, dist, l));
      tr.s.push_back(edl + g_.lambda[l] * el);
    }
  }

  // Integrates over [t, t + T] with tau held; `ok` per lane as simulator.cpp's, statuses only where it evaluates.
  // Ends the lanes whose kinematics failed on the way.
  void integrate(double t, const V<D>* tau, V<D>* qdd) {
    M<D> ok = live_;
    const double h = h_;
    const V<D> vh = hn::Set(d_, h), half_h = hn::Set(d_, 0.5 * h);
    V<D>* q = q_;
    V<D>* qd = qd_;
    auto eval = [&](double te, const V<D>* qe, const V<D>* qde, Eval<D>& ev, V<D>& status, V<D>* acc) {
      PlantLoad<D> load;
      Terms(d_, geo_, qe, qde, ev, [&] { load = Load(d_, ld_, te, qde, true); });
      status = hn::IfThenElse(ok, ev.status, status);
      ok = hn::AndNot(failed_status(ev.status), ok);
      Assemble(d_, ld_, gravity_, ev);
      Accel(ld_, ev, load, tau, acc);
    };
    for (int jsub = 0; jsub < nsub_ && !hn::AllFalse(d_, ok); ++jsub) {
      const double ts = t + jsub * h;
      V<D> a1[3] = {qdd[0], qdd[1], qdd[2]};
      if (jsub > 0) Accel(ld_, cur_, Load(d_, ld_, ts, qd), tau, a1);
      switch (opt_.integrator) {
        case Integrator::semi_implicit_euler:
          for (int j = 0; j < 3; ++j) {
            qd[j] = qd[j] + vh * a1[j];
            q[j] = q[j] + vh * qd[j];
          }
          if (jsub + 1 < nsub_) eval(ts + h, q, qd, cur_, cur_status_, qdd);
          break;
        case Integrator::verlet: {
          const V<D> hh = hn::Set(d_, 0.5 * h * h);
          V<D> v_pred[3], a2[3];
          for (int j = 0; j < 3; ++j) {
            q[j] = q[j] + (vh * qd[j] + hh * a1[j]);
            v_pred[j] = qd[j] + vh * a1[j];
          }
          eval(ts + h, q, v_pred, cur_, cur_status_, a2);
          for (int j = 0; j < 3; ++j) qd[j] = qd[j] + half_h * (a1[j] + a2[j]);
          break;
        }
        case Integrator::rk2: {
          V<D> qm[3], vm[3], a2[3];
          for (int j = 0; j < 3; ++j) {
            qm[j] = q[j] + half_h * qd[j];
            vm[j] = qd[j] + half_h * a1[j];
          }
          eval(ts + 0.5 * h, qm, vm, tmp_, tmp_status_, a2);
          for (int j = 0; j < 3; ++j) {
            q[j] = q[j] + vh * (qd[j] + half_h * a1[j]);
            qd[j] = qd[j] + vh * a2[j];
          }
          if (jsub + 1 < nsub_) eval(ts + h, q, qd, cur_, cur_status_, qdd);
          break;
        }
        case Integrator::rk4: {
          V<D> v2[3], v3[3], v4[3], qs[3], a2[3], a3[3], a4[3];
          for (int j = 0; j < 3; ++j) {
            v2[j] = qd[j] + half_h * a1[j];
            qs[j] = q[j] + half_h * qd[j];
          }
          eval(ts + 0.5 * h, qs, v2, tmp_, tmp_status_, a2);
          for (int j = 0; j < 3; ++j) {
            v3[j] = qd[j] + half_h * a2[j];
            qs[j] = q[j] + half_h * v2[j];
          }
          eval(ts + 0.5 * h, qs, v3, tmp_, tmp_status_, a3);
          for (int j = 0; j < 3; ++j) {
            v4[j] = qd[j] + vh * a3[j];
            qs[j] = q[j] + vh * v3[j];
          }
          eval(ts + h, qs, v4, tmp_, tmp_status_, a4);
          const V<D> h6 = hn::Set(d_, h / 6.0), two = hn::Set(d_, 2.0);
          for (int j = 0; j < 3; ++j) {
            q[j] = q[j] + h6 * (((qd[j] + two * v2[j]) + two * v3[j]) + v4[j]);
            qd[j] = qd[j] + h6 * (((a1[j] + two * a2[j]) + two * a3[j]) + a4[j]);
          }
          if (jsub + 1 < nsub_) eval(ts + h, q, qd, cur_, cur_status_, qdd);
          break;
        }
      }
    }
    alignas(64) Lanes cs, ts;
    hn::Store(cur_status_, d_, cs);
    hn::Store(tmp_status_, d_, ts);
    end_lanes(hn::AndNot(ok, live_), [&](size_t l) {
      const KinStatus st = cs[l] != kOk ? status_of(cs[l]) : status_of(ts[l]);
      end_lane(l, plant_failure(st), t, plant_between_message(st, t, T_));
    });
  }

  void advance_noise(std::size_t k) {  // the noise lanes' w of sample k
    if (!any_noise_) return;
    for (size_t l = 0; l < W_; ++l)
      if (noise_of_[l])
        for (int i = 0; i < 3; ++i) ld_.noise_w[i] = ld_.lanes.put(d_, ld_.noise_w[i], l, (*noise_of_[l])[k][i]);
  }

  D d_;
  const size_t W_;
  const BatchJob& job_;
  const DeltaModel& nominal_;
  const Trajectory& traj_;
  const LaneGains<D> g_;
  const SimOptions& opt_;
  const Geometry<D> geo_;
  const V<D> gravity_;
  const std::size_t N_;
  const double T_;
  const int nsub_;
  const double h_;
  const Scenario* lane_scenario_[L] = {};
  LaneData<D> ld_;
  std::shared_ptr<const SineSignal> sine_of_[L];
  std::shared_ptr<const std::vector<Vec3>> noise_of_[L];
  ReferenceFeedforward ff_;
  Vec3 ff_next_ = Vec3::Zero();  // tau_ff at the next sample
  std::optional<Measurement<D>> mc_;
  bool any_measurement_ = false;  // a lane with a delay or an encoder
  SimResult res_[L];
  bool alive_[L] = {}, any_noise_ = false;
  V<D> q_[3], qd_[3], tau_prev_[3];
  // The lanes' own statuses of the last evaluation into `cur` and into `tmp` (simulator.cpp reports them).
  Eval<D> cur_, tmp_;
  V<D> cur_status_ = hn::Set(d_, kOk), tmp_status_ = hn::Set(d_, kOk);
  Sums<D> sums_;
  std::size_t n_done_ = 0;  // control samples every live lane has accumulated
  M<D> live_;
  double last_t_ = 0.0;     // the last control sample every live lane reached
};

template <class D>
void Run(D d, const BatchJob& job, SimResult* out) {
  BatchRun<D>(d, job).run(out);
}

}  // namespace

void RunWidth4(const BatchJob& job, SimResult* out) { Run(hn::CappedTag<double, 4>(), job, out); }
void RunWidth8(const BatchJob& job, SimResult* out) { Run(hn::CappedTag<double, 8>(), job, out); }
int LanesWidth4() { return static_cast<int>(hn::Lanes(hn::CappedTag<double, 4>())); }
int LanesWidth8() { return static_cast<int>(hn::Lanes(hn::CappedTag<double, 8>())); }
const char* TargetHere() { return hwy::TargetName(HWY_TARGET); }
bool VectorTanhHere() { return libm_tanh::tanh_matches_library(); }
void TanhForTest(const double* x, double* out, std::size_t n) {
  const hn::ScalableTag<double> d;
  const size_t W = hn::Lanes(d);
  alignas(64) Lanes in = {}, res = {};
  for (std::size_t i = 0; i < n; i += W) {
    const std::size_t m = std::min<std::size_t>(W, n - i);
    for (size_t l = 0; l < W; ++l) in[l] = l < m ? x[i + l] : 1.0;
    const V<decltype(d)> v = hn::Load(d, in);
    hn::Store(hn::IfThenElse(libm_tanh::InDomain(d, v), libm_tanh::Tanh(d, v), hn::Set(d, std::nan(""))), d, res);
    for (size_t l = 0; l < m; ++l) out[i + l] = res[l];
  }
}

}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace deltatune::detail {

HWY_EXPORT(RunWidth4);
HWY_EXPORT(RunWidth8);
HWY_EXPORT(LanesWidth4);
HWY_EXPORT(LanesWidth8);
HWY_EXPORT(TargetHere);
HWY_EXPORT(VectorTanhHere);
HWY_EXPORT(TanhForTest);

int batch_kernel_lanes(int width) {
  return width <= 4 ? HWY_DYNAMIC_DISPATCH(LanesWidth4)() : HWY_DYNAMIC_DISPATCH(LanesWidth8)();
}

const char* batch_kernel_target() {
  return HWY_DYNAMIC_DISPATCH(TargetHere)();
}

bool batch_kernel_vector_tanh() { return HWY_DYNAMIC_DISPATCH(VectorTanhHere)(); }

void batch_kernel_tanh_for_test(const double* x, double* out, std::size_t n) {
  HWY_DYNAMIC_DISPATCH(TanhForTest)(x, out, n);
}

std::vector<std::string> batch_kernel_targets() {
  std::vector<std::string> names;
  for (const std::int64_t t : hwy::SupportedAndGeneratedTargets()) names.emplace_back(hwy::TargetName(t));
  return names;
}

void restrict_batch_kernel_target_for_test(int index) {
  hwy::SetSupportedTargetsForTest(0);  // the list of every target, not of the current restriction
  const std::vector<std::int64_t> targets = hwy::SupportedAndGeneratedTargets();
  hwy::SetSupportedTargetsForTest(index < 0 ? 0 : targets.at(static_cast<std::size_t>(index)));
}

void run_batch_kernel(const BatchJob& job, int width, SimResult* out) {
  if (width <= 4) HWY_DYNAMIC_DISPATCH(RunWidth4)(job, out);
  else HWY_DYNAMIC_DISPATCH(RunWidth8)(job, out);
}

}  // namespace deltatune::detail
#endif
