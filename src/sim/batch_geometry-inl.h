// The batched simulator's kinematics (batch_kernel.cpp): the geometry all lanes share and dynamics_terms
// (delta_model.cpp) on every lane.
// Per Highway target, like batch_kernel.cpp, which includes it (and only it: the functions are file-local).
#if defined(DELTATUNE_SIM_BATCH_GEOMETRY_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef DELTATUNE_SIM_BATCH_GEOMETRY_INL_H_
#undef DELTATUNE_SIM_BATCH_GEOMETRY_INL_H_
#else
#define DELTATUNE_SIM_BATCH_GEOMETRY_INL_H_
#endif

#include "batch_simd-inl.h"

#include <deltatune/robot/delta_model.hpp>

#include <hwy/highway.h>

HWY_BEFORE_NAMESPACE();
namespace deltatune::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;
namespace {

// ---- the geometry all lanes share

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

}  // namespace
}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#endif  // DELTATUNE_SIM_BATCH_GEOMETRY_INL_H_
