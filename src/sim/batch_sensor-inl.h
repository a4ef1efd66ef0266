// The batched simulator's sensors (batch_kernel.cpp): each lane's delay line, encoder quantisation and
// backward-difference velocity, and its reference sample: the measurement of simulator.cpp on every lane.
// Per Highway target, like batch_kernel.cpp, which includes it (and only it: the functions are file-local).
#if defined(DELTATUNE_SIM_BATCH_SENSOR_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef DELTATUNE_SIM_BATCH_SENSOR_INL_H_
#undef DELTATUNE_SIM_BATCH_SENSOR_INL_H_
#else
#define DELTATUNE_SIM_BATCH_SENSOR_INL_H_
#endif

#include "batch_simd-inl.h"

#include <deltatune/sim/simulator.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <cstddef>

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace deltatune::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;
namespace {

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
  static constexpr std::size_t kSlots = kMaxDelaySteps + 1;  // simulate()'s delay line
  alignas(64) double qh[kSlots][3][L], qdh[kSlots][3][L];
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
  constexpr std::size_t kSlots = Measurement<D>::kSlots;
  // Write ahead: slot (k + d_l) mod kSlots of lane l; at k = 0 every slot up to d_l (kd = 0 until then).
  if (mc.any_delay) {
    for (int gi = 0; gi < mc.delay_groups; ++gi) {
      const std::size_t dl = mc.group_delay[gi];
      for (std::size_t s = k == 0 ? 0 : dl; s <= dl; ++s)
        for (int j = 0; j < 3; ++j) {
          hn::BlendedStore(q[j], mc.group_mask[gi], d, mc.qh[(k + s) % kSlots][j]);
          hn::BlendedStore(qd[j], mc.group_mask[gi], d, mc.qdh[(k + s) % kSlots][j]);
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
      qm = hn::Load(d, mc.qh[k % kSlots][j]);
      qdm = hn::Load(d, mc.qdh[k % kSlots][j]);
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

}  // namespace
}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // DELTATUNE_SIM_BATCH_SENSOR_INL_H_
