// The bounds along a log (log_bounds.hpp).
#include "log_bounds.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <limits>
#include <string>
#include <vector>

namespace deltatune::fit_detail {

namespace {

// Whether d(t) gets the high-frequency torque term (fit.hpp, step 3); sets S.hf_inertia_relative_se when considered.
// The correction is zero when the reference is the identified model itself, or when no inertia was identified.
bool decide_hf_correction(const FitOptions& opt, FitSummary& S) {
  const LumpedParams& ref = S.reference_model;
  if (!(opt.torque_hf_correction && S.has_torque &&
        (S.identified_model.I_b != ref.I_b || S.identified_model.m_nt != ref.m_nt)))
    return false;
  // The term carries the identified inertia's relative error onto the high-frequency torque: with I_b and m_nt
  // known to hf_max_relative_se (1 sigma) it is known to about twice that; with a worse inertia (a short or poorly
  // exciting log, or one biased by an external disturbance) it could add more error than it removes.
  double worst = 0;
  for (int j : {0, 1}) {
    const FitParameter& P = S.parameters[j];
    const double rel = P.std_error && P.value > 0 ? *P.std_error / P.value : std::numeric_limits<double>::infinity();
    worst = std::max(worst, rel);
  }
  S.hf_inertia_relative_se = worst;
  return worst <= opt.hf_max_relative_se;
}

// The maxima along the log of step 3 and the samples where they occur.
struct BoundsScan {
  double mu = 0, kc = 0, vm = 0, b1 = std::numeric_limits<double>::infinity(), b2 = 0, kg = 0;
  std::size_t k_mu = 0, k_kc = 0, k_vm = 0, k_d = 0;
  std::vector<double> dn;  // ||d(t)|| per sample, with torques
};

// Evaluates (3), ||C||, ||C|| / ||qdot||, ||qdot|| (and with the identified reference the eigenvalues of M and
// ||G||) per sample with the reference model, in one pass over the log; fills S.series (every stride-th sample).
BoundsScan scan_bounds(const LogData& log, const SignalFilter& sf, const DeltaModel& model, bool hf,
                       const FitOptions& opt, FitSummary& S) {
  const std::size_t N = log.size();
  const double g = model.gravity();
  const LumpedParams& ref = S.reference_model;
  BoundsScan b;
  if (S.has_torque) b.dn.reserve(N);
  FitSeries& ser = S.series;
  ser.stride = opt.max_series_samples > 0 && N > opt.max_series_samples
                   ? (N + opt.max_series_samples - 1) / opt.max_series_samples
                   : 1;
  const std::size_t kept = (N + ser.stride - 1) / ser.stride;
  ser.t.reserve(kept);
  ser.c_norm.reserve(kept);
  ser.qdot_norm.reserve(kept);
  if (S.has_torque) {
    ser.tau_measured.reserve(kept);
    ser.tau_model.reserve(kept);
    if (ser.stride > 1) ser.d_norm.reserve(kept);
  }
  Vec3 fv = Vec3::Zero(), fc = Vec3::Zero();
  for (int i = 0; i < 3; ++i) fv[i] = S.parameters[3 + i].value, fc[i] = S.parameters[6 + i].value;
  Mat3 M, C, Mi, Ci;
  Vec3 G, Gi;
  for_each_block(log, sf, &model, false, "bounds", opt, [&](const SampleBlock& blk) {
    for (std::size_t n = 0; n < blk.size; ++n) {
      const std::size_t k = blk.k0 + n;
      const bool keep = k % ser.stride == 0;
      const SampleGeometry& geo = blk.geo[n];
      const Vec3 &q = blk.q[n], &qd = blk.qd[n], &qdd = blk.qdd[n];
      lumped_dynamics(ref, g, geo, q, M, C, G);
      const double cn = spectral_norm(C), vn = qd.norm();
      if (keep) {
        ser.t.push_back(log.t[k]);
        ser.c_norm.push_back(cn);
        ser.qdot_norm.push_back(vn);
      }
      if (cn > b.mu) b.mu = cn, b.k_mu = k;
      // C is linear in qdot, so ||C(q, qdot)|| / ||qdot|| = ||C(q, qdot / ||qdot||)|| (P2): defined for any qdot != 0.
      if (vn > 0 && cn / vn > b.kc) b.kc = cn / vn, b.k_kc = k;
      if (vn > b.vm) b.vm = vn, b.k_vm = k;
      if (opt.reference == ReferenceModel::identified) {
        Eigen::SelfAdjointEigenSolver<Mat3> es(M, Eigen::EigenvaluesOnly);
        b.b1 = std::min(b.b1, es.eigenvalues()[0]);
        b.b2 = std::max(b.b2, es.eigenvalues()[2]);
        b.kg = std::max(b.kg, G.norm());
      }
      if (!S.has_torque) continue;
      const Vec3& tau = blk.tau[n];
      lumped_dynamics(S.identified_model, g, geo, q, Mi, Ci, Gi);
      Vec3 d = tau - M * qdd - C * qd - G;  // (3) with the filtered signals
      if (hf) {
        // Torque content above the filter's cut-off, through the identified inertia (fit.hpp, step 3).
        const Vec3 tau_hf = (*log.tau)[k] - tau;
        d += tau_hf - M * Mi.llt().solve(tau_hf);
      }
      b.dn.push_back(d.norm());
      if (b.dn.back() >= b.dn[b.k_d]) b.k_d = k;
      if (!keep) continue;
      // What the identification fits: (R1) with the identified model, friction and periodic terms.
      Vec3 model_tau = Mi * qdd + Ci * qd + Gi;
      for (int i = 0; i < 3; ++i) model_tau[i] += fv[i] * qd[i] + fc[i] * std::tanh(qd[i] / opt.coulomb_velocity);
      for (const auto& pc : S.periodic) {
        const double w = 2.0 * M_PI * pc.frequency * log.t[k];
        model_tau += pc.sin_coef * std::sin(w) + pc.cos_coef * std::cos(w);
      }
      ser.tau_measured.push_back(tau);
      ser.tau_model.push_back(model_tau);
      if (ser.stride > 1) ser.d_norm.push_back(b.dn.back());
    }
  });
  return b;
}

// l_d (max of ||d(t)||), its Q-quantile and an approximate upper confidence value of that quantile, and the note.
void set_disturbance_bound(const LogData& log, BoundsScan& b, const std::string& along, const FitOptions& opt,
                           FitSummary& S) {
  const std::size_t N = log.size();
  if (S.series.stride == 1) S.series.d_norm = b.dn;
  std::vector<double> sorted = std::move(b.dn);
  std::sort(sorted.begin(), sorted.end());
  const double Q = opt.quantile;
  S.l_d_quantile = nearest_rank(sorted, Q);
  // Order-statistic upper confidence value under a normal approximation of the binomial rank, with the filter's
  // correlation counted as one independent sample per window (an approximation, said so in the note).
  const double n_eff = std::max(1.0, static_cast<double>(N) / opt.filter.window);
  const double Q_hi = Q + 1.645 * std::sqrt(Q * (1 - Q) / n_eff);
  std::string upper_txt;
  if (Q_hi < 1.0 && std::ceil(Q_hi * static_cast<double>(N)) <= static_cast<double>(N)) {
    S.l_d_quantile_upper = nearest_rank(sorted, Q_hi);
    upper_txt = fmt::format(", 95% upper confidence value {:.4g} N m", *S.l_d_quantile_upper);
  } else {
    // Q_hi < 1 needs n_eff > 1.645^2 Q / (1 - Q) independent samples.
    const double n_needed = 1.645 * 1.645 * Q / (1 - Q) * opt.filter.window;
    upper_txt = fmt::format(", the log is too short for a 95% upper confidence value of this quantile (that needs "
                            "more than about {:.0f} samples at window {})",
                            n_needed, opt.filter.window);
  }
  S.l_d = FitBound{sorted.back(), fmt::format("max ||d(t)|| along the log (at t = {:.4f} s; {}); q{} = {:.4g} N m{}",
                                              log.t[b.k_d], along, Q, *S.l_d_quantile, upper_txt)};
  S.notes.push_back(fmt::format(
      "l_d is the max of ||d(t)|| over the log. The {} quantile ({:.4g} N m) is the level that {:.4g}% of this log's "
      "samples stay below: a statistic of this log, not a bound; the theorem's (8) asks ||d(t)|| <= l_d at all times.",
      Q, *S.l_d_quantile, 100 * Q));
}

// The notes that explain the bounds: what they cover, the high-frequency term, the filters, the standard errors.
void note_bounds(bool hf, double h, const FitOptions& opt, FitSummary& S) {
  S.notes.push_back(
      "mu, K_c and V_m are observed along this log only, not over a region: certify's own estimates cover the "
      "trajectory's tube.");
  if (S.hf_inertia_relative_se)
    S.notes.push_back(
        hf ? fmt::format(
                 "The high-frequency term of d(t) uses the identified inertia (largest relative standard error of "
                 "I_b, m_nt: {:.2g}%, limit {:.2g}%).",
                 100 * *S.hf_inertia_relative_se, 100 * opt.hf_max_relative_se)
        : std::isfinite(*S.hf_inertia_relative_se)
            ? fmt::format("The high-frequency term of d(t) is not applied: the identified inertia is not known well "
                          "enough (largest relative standard error of I_b, m_nt: {:.2g}%, limit {:.2g}%).",
                          100 * *S.hf_inertia_relative_se, 100 * opt.hf_max_relative_se)
            : std::string("The high-frequency term of d(t) is not applied: I_b or m_nt was not identified."));
  if (S.has_torque)
    S.notes.push_back(
        hf ? fmt::format("d(t) is computed from filtered signals (cut-off about {:.0f} Hz); the torque content above "
                         "the cut-off (chattering) is added back through the identified inertia, "
                         "(I - M_ref M_hat^-1)(tau - tau_filtered).",
                         savgol_cutoff_hz(opt.filter, h))
           : fmt::format("d(t) is computed from filtered signals (cut-off about {:.0f} Hz): torque content above the "
                         "cut-off (chattering) is not in it{}.",
                         savgol_cutoff_hz(opt.filter, h),
                         opt.reference == ReferenceModel::identified
                             ? std::string(" (with the identified model as reference it cancels exactly)")
                             : std::string(": it needs an identified inertia known to the limit above")));
  if (S.identification_run)
    S.notes.push_back("Standard errors are sigma-scaled from ceres::Covariance and assume independent residuals; the "
                      "filters correlate neighbouring samples, so read them as lower bounds on the uncertainty.");
}

}  // namespace

// Step 3 of fit.hpp: the bounds along the log with the reference model.
void compute_bounds(const LogData& log, const SignalFilter& sf, const DeltaModel& model, const FitOptions& opt,
                    FitSummary& S) {
  const bool hf = decide_hf_correction(opt, S);
  S.hf_correction_applied = hf;
  BoundsScan b = scan_bounds(log, sf, model, hf, opt, S);
  const std::string model_name = opt.reference == ReferenceModel::nominal ? std::string("the problem's nominal model")
                                                                          : std::string("the identified model");
  const std::string along =
      fmt::format("{} samples of {}, {}", log.size(), std::filesystem::path(log.path).filename().string(), model_name);
  S.mu = {b.mu, fmt::format("max ||C(q, qdot)|| along the log (at t = {:.4f} s; {})", log.t[b.k_mu], along)};
  S.K_c = {b.kc,
           fmt::format("max ||C(q, qdot)|| / ||qdot|| along the log (at t = {:.4f} s; {})", log.t[b.k_kc], along)};
  S.V_m = {b.vm, fmt::format("max ||qdot|| along the log (at t = {:.4f} s), Savitzky-Golay window {}, order {}",
                             log.t[b.k_vm], opt.filter.window, opt.filter.order)};
  if (opt.reference == ReferenceModel::identified) {
    S.beta_1 = FitBound{b.b1, "min eigenvalue of M(q) along the log, identified model"};
    S.beta_2 = FitBound{b.b2, "max eigenvalue of M(q) along the log, identified model"};
    S.K_G = FitBound{b.kg, "max ||G(q)|| along the log, identified model"};
  }
  if (S.has_torque) set_disturbance_bound(log, b, along, opt, S);
  else S.notes.push_back("l_d needs torques: the log has no tau1..tau3 columns, so only mu, K_c and V_m are given.");
  note_bounds(hf, log.period, opt, S);
}


}  // namespace deltatune::fit_detail
