#pragma once
// Consistency of a log's torques with the problem's nominal model, before anything is identified from them.
//
// The nominal model predicts each joint's torque from the log's own motion,
//   tau_pred(t) = M(q) qddot + C(q, qdot) qdot + G(q)      (q, qdot, qddot from the filters; tau filtered alike),
// and a log whose torques are right resembles it joint by joint: friction, payload and disturbances move the
// values by tens of percent but not their sign or their joint. Two wiring mistakes survive every range check and
// give confidently wrong parameters, so they are refused:
//   - a joint's torque sign flipped (a motor wired the other way): its torque anti-correlates with the prediction;
//   - the q and tau columns in different joint orders: a permutation of the tau columns fits clearly better.
// Thresholds, from the test plant of tests/test_fit.cpp (problems/fit-excitation.yaml: payload 30 g, per-joint
// friction, a 0.2 N m sine; noise-free and with a 4096-count encoder), which asserts these separations:
//   similarity per joint     right logs 0.88 .. 0.92          a flipped joint -0.88 .. -0.92    threshold 0
//   best residual / logged   right logs 1 (as logged is best)  a transposition 0.22 .. 0.25     threshold 0.5
// Both thresholds sit at about the geometric middle, with a factor 2 or more to either side.

#include <deltatune/fit/log.hpp>
#include <deltatune/robot/delta_model.hpp>

#include <array>
#include <vector>

namespace deltatune {

struct LogCheckOptions {
  /// A joint whose cosine similarity sum_k tau_i tau_pred_i / (||tau_i|| ||tau_pred_i||) is below this is refused as
  /// sign-flipped [-], in [-1, 1]. Gravity makes both series mostly one-signed, so a right joint is near +1 and a
  /// flipped one near -1; 0 is the midpoint, far from both (measured values above).
  double min_similarity = 0.0;
  /// The tau columns are refused as permuted when another joint order's relative residual
  /// sum ||tau_P - tau_pred||^2 / sum ||tau||^2 is below this share of the residual as logged [-], in (0, 1).
  double max_permuted_share = 0.5;
};

/// What the checks measured.
struct LogConsistency {
  Vec3 similarity = Vec3::Zero();   ///< per joint, cosine similarity of tau_i and tau_pred_i [-]
  double residual_as_logged = 0;    ///< sum ||tau - tau_pred||^2 / sum ||tau||^2 [-]
  /// The joint order and signs (of 6 x 8) that fit the prediction best: joint i's torque is best_sign[i] times
  /// column tau{best_order[i] + 1}.
  std::array<int, 3> best_order{0, 1, 2};
  Vec3 best_sign = Vec3::Ones();
  double residual_best = 0;         ///< the relative residual in that order and with those signs [-]
};

/// Measures the log against the model (q, qdot, qddot, tau: the filtered signals, one entry per sample, SI joint
/// side; tau non-empty). Throws InputError naming the log file, its header line and the tau column when a joint's
/// torque sign is flipped or the joints are permuted, with the fix.
LogConsistency check_log_consistency(const LogData& log, const DeltaModel& model, const std::vector<Vec3>& q,
                                     const std::vector<Vec3>& qdot, const std::vector<Vec3>& qddot,
                                     const std::vector<Vec3>& tau, const LogCheckOptions& options = {});

/// Measures only (no refusal), for tests and threshold studies.
LogConsistency measure_log_consistency(const DeltaModel& model, const std::vector<Vec3>& q,
                                       const std::vector<Vec3>& qdot, const std::vector<Vec3>& qddot,
                                       const std::vector<Vec3>& tau);

}  // namespace deltatune
