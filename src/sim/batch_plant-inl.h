// The batched simulator's plant (batch_kernel.cpp): each lane's masses, friction and disturbance w(t) of (1), M^-1
// and h, and qddot: PlantOde of simulator.cpp on every lane.
// Per Highway target, like batch_kernel.cpp, which includes it (and only it: the functions are file-local).
#if defined(DELTATUNE_SIM_BATCH_PLANT_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef DELTATUNE_SIM_BATCH_PLANT_INL_H_
#undef DELTATUNE_SIM_BATCH_PLANT_INL_H_
#else
#define DELTATUNE_SIM_BATCH_PLANT_INL_H_
#endif

#include "batch_geometry-inl.h"
#include "batch_simd-inl.h"
#include "disturbance_signal.hpp"
#include "libm_tanh-inl.h"

#include <deltatune/sim/simulator.hpp>

#include <cmath>
#include <cstdint>

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace deltatune::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;
namespace {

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
      torque_limit[l] = ps.loop.torque_limit;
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
    if (!hn::AllFalse(d, rest))
      th[j] = PerLane(d, ld.lanes, rest, th[j], x, [](size_t, double v) { return std::tanh(v); });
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

}  // namespace
}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // DELTATUNE_SIM_BATCH_PLANT_INL_H_
