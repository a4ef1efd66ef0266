#pragma once
// What the scalar simulator (simulator.cpp) and the batched one (batch_kernel.cpp) share so that a lane of a batch
// reports exactly what simulate() reports for its scenario: the running sums behind Metrics, and the wording of
// every failure. Internal.
#include <deltatune/sim/feedforward.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <algorithm>

#include <cmath>
#include <fmt/format.h>
#include <string>

namespace deltatune::detail {

/// The sums and maxima a run accumulates, one control sample at a time; finish() turns them into Metrics.
/// Maxima are of squared norms: sqrt is monotonic, so one sqrt at the end gives the maxima of the norms exactly.
struct RunSums {
  double se_x = 0, se_y = 0, se_z = 0, sum_tau2 = 0, sum_dtau = 0;
  double max_ex2 = 0, max_settled2 = 0, last_ex2 = 0, max_qd2 = 0, max_d2 = 0, peak_torque = 0;
  std::size_t n_sat = 0, n = 0;

  void finish(SimResult& res) const {
    Metrics& m = res.metrics;
    res.steps = n;
    m.peak_torque = peak_torque;
    m.max_error = std::sqrt(max_ex2);
    m.max_settled_error = std::sqrt(max_settled2);
    m.final_error = std::sqrt(last_ex2);
    m.max_qdot_norm = std::sqrt(max_qd2);
    m.max_d_norm = std::sqrt(max_d2);
    if (n == 0) return;
    const double dn = static_cast<double>(n);
    m.rmse_x = std::sqrt(se_x / dn);
    m.rmse_y = std::sqrt(se_y / dn);
    m.rmse_z = std::sqrt(se_z / dn);
    m.rmse = std::sqrt(m.rmse_x * m.rmse_x + m.rmse_y * m.rmse_y + m.rmse_z * m.rmse_z);  // (34)
    m.rms_torque = std::sqrt(sum_tau2 / (3.0 * dn));
    m.chattering = n > 1 ? sum_dtau / (3.0 * (dn - 1.0)) : 0.0;
    m.saturated_fraction = static_cast<double>(n_sat) / dn;
  }
};

/// The feedforward torque of a reference sample (sim/feedforward.hpp), evaluated at the nominal geometry; at(j)
/// past the end gives the last sample's. Allocation-free; false when the reference is at a singularity.
class ReferenceFeedforward {
 public:
  ReferenceFeedforward(const DeltaModel& nominal, const Trajectory& traj, const Feedforward& ff)
      : nominal_(nominal), traj_(traj), ff_(ff), model_(ff.model ? *ff.model : FeedforwardModel::of(nominal)) {}
  bool at(std::size_t j, Vec3& out) {
    const TrajectorySample& r = traj_[std::min(j, traj_.size() - 1)];
    const KinStatus st = dynamics_terms(nominal_, r.q, r.qdot, terms_);
    if (st == KinStatus::unreachable || st == KinStatus::parallel_singular) return false;
    out = feedforward_torque(ff_.kind, model_, nominal_.gravity(), terms_, r.qdot, r.qddot);
    return true;
  }

 private:
  const DeltaModel& nominal_;
  const Trajectory& traj_;
  const Feedforward& ff_;
  const FeedforwardModel model_;
  DynamicsTerms terms_;
};

inline void fail_run(SimResult& res, SimStatus st, double t, std::string msg) {
  res.status = st;
  res.end_time = t;
  res.message = std::move(msg);
}

/// The status of a run whose plant evaluation failed with kinematic status `st`.
inline SimStatus plant_failure(KinStatus st) {
  return st == KinStatus::unreachable ? SimStatus::left_workspace : SimStatus::singular;
}

inline std::string feedforward_singular_message(double t) {
  return fmt::format("feedforward: the reference reached a singularity at t = {:.4f} s", t);
}
inline std::string plant_at_message(KinStatus st, double t) {
  return fmt::format("plant reached a {} at t = {:.4f} s", to_string(st), t);
}
inline std::string serial_message(double t) {
  return fmt::format("plant reached a serial singularity at t = {:.4f} s", t);
}
inline std::string diverged_message(double t, double qd2, double q_err) {
  return fmt::format("diverged at t = {:.4f} s (|qdot| = {:.3g} rad/s, max |q~| = {:.3g} rad)", t, std::sqrt(qd2),
                     q_err);
}
inline std::string plant_between_message(KinStatus st, double t, double T) {
  return fmt::format("plant reached a {} between t = {:.4f} s and {:.4f} s", to_string(st), t, t + T);
}

}  // namespace deltatune::detail
