// The batched simulator's control law (batch_kernel.cpp): each lane's gains, control_torque (controller.cpp) and
// saturate() (control/controller.hpp) on every lane.
// Per Highway target, like batch_kernel.cpp, which includes it (and only it: the functions are file-local).
#if defined(DELTATUNE_SIM_BATCH_LAW_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef DELTATUNE_SIM_BATCH_LAW_INL_H_
#undef DELTATUNE_SIM_BATCH_LAW_INL_H_
#else
#define DELTATUNE_SIM_BATCH_LAW_INL_H_
#endif

#include "batch_kernel.hpp"
#include "batch_simd-inl.h"

#include <deltatune/control/controller.hpp>

#include <algorithm>
#include <cmath>

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace deltatune::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;
namespace {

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
        const V<D> sgn = hn::IfThenElse(s > hn::Zero(d), hn::Set(d, 1.0),
                                        hn::IfThenElse(s < hn::Zero(d), hn::Set(d, -1.0), hn::Zero(d)));
        sw = g.any_sat ? hn::IfThenElse(g.sat, sw, sgn) : sgn;
      }
      tau[i] = tau[i] + hn::Load(d, g.H) * sw;
    }
  }
}

// saturate() (control/controller.hpp) on every lane, each with its own limit: tau_j <- copysign(limit, tau_j) where
// |tau_j| >= limit. The same comparison and the same copysign per lane, so the same bits as saturate() on every
// input, -0, infinities and NaN included (tests/test_batch.cpp compares the two). Returns the lanes it clamped.
template <class D>
HWY_INLINE M<D> Saturate(D d, V<D> limit, V<D>* tau) {
  M<D> clamped = hn::FirstN(d, 0);  // none
  for (int j = 0; j < 3; ++j) {
    const M<D> at_limit = hn::Abs(tau[j]) >= limit;
    tau[j] = hn::IfThenElse(at_limit, hn::CopySign(limit, tau[j]), tau[j]);
    clamped = hn::Or(clamped, at_limit);
  }
  return clamped;
}

}  // namespace
}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // DELTATUNE_SIM_BATCH_LAW_INL_H_
