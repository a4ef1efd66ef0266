#pragma once
// Robust bounded linear least squares with standard errors: the Ceres adapter behind `fit` (docs/design.md §10).
// This header does not include Ceres; only src/fit/identify.cpp does (STYLE: wrap third-party result codes).
//
// Problem: minimise  sum_r rho( (Y_r theta - y_r)^2 )  subject to  lo <= theta <= hi,
// with Y (rows x p) a regressor, rho a robust loss (Huber or Cauchy with scale a, or none), and some entries of
// theta held at given values. Standard errors: Cov = sigma^2 (J^T J)^-1 from ceres::Covariance at the solution
// (J the robustified Jacobian), with the residual variance sigma^2 = 2 cost / (rows - p_free).

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

enum class RobustLoss { none, huber, cauchy };
const char* to_string(RobustLoss l);
/// Parses "none", "huber", "cauchy"; throws std::invalid_argument listing the valid names.
RobustLoss parse_robust_loss(const std::string& name);

/// Our own termination codes (the adapter maps Ceres' onto these).
enum class SolveTermination { converged, no_convergence, failure };
const char* to_string(SolveTermination t);

/// Row-major so that each residual's regressor row is contiguous.
using Regressor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct LinearFitOptions {
  std::vector<bool> free;            ///< per parameter: estimate (true) or hold at theta0 (false); size p
  Eigen::VectorXd theta0;            ///< start and held values
  Eigen::VectorXd lower, upper;      ///< bounds (apply to free parameters)
  RobustLoss loss = RobustLoss::huber;
  double loss_scale = 0.0;           ///< a [unit of y], > 0; 0 = automatic: 1.345 x the MAD scale of the
                                     ///< least-squares residuals (Huber's 95%-efficiency constant)
  int max_iterations = 100;          ///< Levenberg-Marquardt iterations per solve, >= 1
  /// > 0: after each solve, the free parameter with the largest SE / |value| above this is held at theta0 and the
  /// problem re-solved, until none is above (so no estimate is given a precision the data do not support).
  /// 0 = no such holding.
  double max_relative_se = 0.0;
  /// Per parameter (size p, or empty = none): a nuisance parameter (for example a disturbance's sine amplitude,
  /// whose true value may be near 0) is never held for its relative standard error.
  std::vector<bool> nuisance;
};

struct LinearFitResult {
  SolveTermination termination = SolveTermination::failure;
  std::string message;                          ///< human-readable reason / Ceres' message
  Eigen::VectorXd theta;                        ///< solution (held entries = theta0)
  std::vector<std::optional<double>> std_error; ///< per parameter; nullopt when held or not computable
  std::vector<bool> at_bound;                   ///< free parameter ended on a bound
  std::vector<bool> free;                       ///< free at the end (options.free minus the held ones)
  std::vector<std::string> held_reason;         ///< non-empty for parameters held by max_relative_se
  bool covariance_ok = false;
  double cost = 0;                              ///< final robustified cost, 1/2 sum rho [unit of y ^2]
  double sigma2 = 0;                            ///< 2 cost / (rows - p_free)
  double loss_scale = 0;                        ///< the scale actually used
  double rms_residual = 0;                      ///< sqrt(mean r^2) at the solution, unrobustified
  int iterations = 0;                           ///< total LM iterations over both solves
  Eigen::VectorXd residual;                     ///< Y theta - y at the solution
  double time_setup = 0, time_solve = 0, time_covariance = 0;  ///< wall clock [s]
};

/// Solves the problem above. A least-squares solve (no loss) runs first, to fix the automatic loss scale and to
/// start the robust solve. Never throws for numerical trouble: termination says what happened. Throws
/// std::invalid_argument for inconsistent sizes (free, theta0, lower, upper and nuisance must have Y.cols() entries).
LinearFitResult solve_linear_robust(const Regressor& Y, const Eigen::VectorXd& y, const LinearFitOptions& options);

}  // namespace deltatune
