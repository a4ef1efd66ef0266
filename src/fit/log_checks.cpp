#include <deltatune/fit/log_checks.hpp>
#include <deltatune/sim/problem.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace deltatune {

namespace {

// The nominal model's torque along the log.
std::vector<Vec3> predicted_torque(const DeltaModel& model, const std::vector<Vec3>& q, const std::vector<Vec3>& qdot,
                                   const std::vector<Vec3>& qddot) {
  std::vector<Vec3> p(q.size());
  DeltaData d;
  for (std::size_t k = 0; k < q.size(); ++k) {
    compute_dynamics(model, d, q[k], qdot[k]);
    p[k] = inverse_dynamics(d, qdot[k], qddot[k]);
  }
  return p;
}

// Relative residual of the logged torques taken in joint order P with signs S against the prediction.
double relative_residual(const std::vector<Vec3>& tau, const std::vector<Vec3>& pred, const std::array<int, 3>& P,
                         const Vec3& S) {
  double r = 0, n = 0;
  for (std::size_t k = 0; k < tau.size(); ++k)
    for (int i = 0; i < 3; ++i) {
      const double e = S[i] * tau[k][P[i]] - pred[k][i];
      r += e * e;
      n += tau[k][i] * tau[k][i];
    }
  return n > 0 ? r / n : 0.0;
}

std::string column_name(const LogData& log, int j) {
  const int c = log.columns.tau[j];
  return c >= 0 && static_cast<std::size_t>(c) < log.header.size() ? log.header[static_cast<std::size_t>(c)]
                                                                  : fmt::format("tau{}", j + 1);
}

void refuse_flipped(const LogData& log, const LogConsistency& c, int j, const LogCheckOptions& o) {
  throw InputError(fmt::format(
      "{}:{}:{}: joint {}'s torque {} runs against the nominal model's M qddot + C qdot + G (similarity {:.3f}, below "
      "{:.3g}; joints 1..3: {:.3f}, {:.3f}, {:.3f}): its sign is flipped, as with a motor wired the other way; negate "
      "{} in the log (or fix the drive's sign convention or wiring) so that positive torque drives q{} positive",
      log.path, log.header_line, log.columns.tau[j] + 1, j + 1, column_name(log, j), c.similarity[j], o.min_similarity,
      c.similarity[0], c.similarity[1], c.similarity[2], column_name(log, j), j + 1));
}

void refuse_permuted(const LogData& log, const LogConsistency& c, const LogCheckOptions& o) {
  std::string swaps, joints;
  for (int i = 0; i < 3; ++i)
    if (c.best_order[i] != i) {
      swaps += fmt::format("{}{} -> tau{}", swaps.empty() ? "" : ", ", column_name(log, c.best_order[i]), i + 1);
      joints += fmt::format("{}{}", joints.empty() ? "" : " and ", i + 1);
    }
  const int first =
      std::min({c.best_order[0] != 0 ? 0 : 3, c.best_order[1] != 1 ? 1 : 3, c.best_order[2] != 2 ? 2 : 3});
  throw InputError(fmt::format(
      "{}:{}:{}: the torques of joints {} match the nominal model far better with the tau columns reordered ({}: "
      "relative residual {:.3g} against {:.3g} as logged, below the {:.3g} share that counts as clearly better): the q "
      "and tau columns follow different joint numberings; rename the tau columns ({}) or the q columns so that both "
      "follow the robot's",
      log.path, log.header_line, log.columns.tau[first] + 1, joints, swaps, c.residual_best, c.residual_as_logged,
      o.max_permuted_share, swaps));
}

}  // namespace

LogConsistency measure_log_consistency(const DeltaModel& model, const std::vector<Vec3>& q,
                                       const std::vector<Vec3>& qdot, const std::vector<Vec3>& qddot,
                                       const std::vector<Vec3>& tau) {
  const std::vector<Vec3> pred = predicted_torque(model, q, qdot, qddot);
  LogConsistency c;
  for (int i = 0; i < 3; ++i) {
    double tp = 0, tt = 0, pp = 0;
    for (std::size_t k = 0; k < tau.size(); ++k)
      tp += tau[k][i] * pred[k][i], tt += tau[k][i] * tau[k][i], pp += pred[k][i] * pred[k][i];
    c.similarity[i] = tt > 0 && pp > 0 ? tp / std::sqrt(tt * pp) : 0.0;
  }
  // Every joint order and sign: 6 x 8 candidates, the log as written first.
  std::array<int, 3> P{0, 1, 2};
  c.residual_as_logged = c.residual_best = relative_residual(tau, pred, P, Vec3::Ones());
  do {
    for (int m = 0; m < 8; ++m) {
      const Vec3 S(m & 1 ? -1.0 : 1.0, m & 2 ? -1.0 : 1.0, m & 4 ? -1.0 : 1.0);
      const double r = relative_residual(tau, pred, P, S);
      if (r < c.residual_best) c.residual_best = r, c.best_order = P, c.best_sign = S;
    }
  } while (std::next_permutation(P.begin(), P.end()));
  return c;
}

LogConsistency check_log_consistency(const LogData& log, const DeltaModel& model, const std::vector<Vec3>& q,
                                     const std::vector<Vec3>& qdot, const std::vector<Vec3>& qddot,
                                     const std::vector<Vec3>& tau, const LogCheckOptions& o) {
  const LogConsistency c = measure_log_consistency(model, q, qdot, qddot, tau);
  // The order first: in a permuted log a joint may also look flipped, and reordering is then the fix.
  if (c.best_order != std::array<int, 3>{0, 1, 2} && c.residual_best < o.max_permuted_share * c.residual_as_logged)
    refuse_permuted(log, c, o);
  for (int j = 0; j < 3; ++j)
    if (c.similarity[j] < o.min_similarity ||
        (c.best_sign[j] < 0 && c.residual_best < o.max_permuted_share * c.residual_as_logged))
      refuse_flipped(log, c, j, o);
  return c;
}

}  // namespace deltatune
