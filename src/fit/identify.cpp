// The only translation unit of `fit` that includes Ceres (STYLE: only the fit adapter includes ceres/ceres.h).
#include <deltatune/fit/identify.hpp>
#include <deltatune/base/name_table.hpp>

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <fmt/format.h>
#include <memory>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr NameOf<RobustLoss> kRobustLossNames[] = {
    {RobustLoss::none, "none"}, {RobustLoss::huber, "huber"}, {RobustLoss::cauchy, "cauchy"}};
}  // namespace

const char* to_string(RobustLoss l) { return name_in(kRobustLossNames, l); }

RobustLoss parse_robust_loss(const std::string& n) {
  if (const RobustLoss* l = value_in(kRobustLossNames, n)) return *l;
  throw std::invalid_argument(
      fmt::format("unknown robust loss '{}': expected one of {}", n, names_in(kRobustLossNames, ", ", ", ")));
}

const char* to_string(SolveTermination t) {
  switch (t) {
    case SolveTermination::converged: return "converged";
    case SolveTermination::no_convergence: return "no_convergence";
    case SolveTermination::failure: return "failure";
  }
  return "?";
}

namespace {

// One scalar residual r = Y_row theta - y of the linear model. The Jacobian is the regressor row itself, so it is
// written out rather than differentiated: exact, and several times cheaper than automatic differentiation for the
// ~10^5 residuals of a minute-long log (`bench --fit` targets <= 5 s for a 60 s log).
class LinearResidual final : public ceres::CostFunction {
 public:
  LinearResidual(const double* row, int p, double y) : row_(row), p_(p), y_(y) {
    set_num_residuals(1);
    mutable_parameter_block_sizes()->push_back(p);
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const double* theta = parameters[0];
    double s = -y_;
    for (int j = 0; j < p_; ++j) s += row_[j] * theta[j];
    residuals[0] = s;
    if (jacobians && jacobians[0])
      for (int j = 0; j < p_; ++j) jacobians[0][j] = row_[j];
    return true;
  }

 private:
  const double* row_;
  int p_;
  double y_;
};

ceres::LossFunction* make_loss(RobustLoss l, double a) {
  switch (l) {
    case RobustLoss::none: return nullptr;
    case RobustLoss::huber: return new ceres::HuberLoss(a);
    case RobustLoss::cauchy: return new ceres::CauchyLoss(a);
  }
  return nullptr;
}

SolveTermination map_termination(ceres::TerminationType t) {
  switch (t) {
    case ceres::CONVERGENCE: return SolveTermination::converged;
    case ceres::NO_CONVERGENCE: return SolveTermination::no_convergence;
    default: return SolveTermination::failure;
  }
}

// The whole problem, built once: the residuals' loss sits behind a LossFunctionWrapper so the least-squares and
// robust solves (and the re-solves after holding a parameter) share one ceres::Problem of ~10^5 residual blocks.
class Solver {
 public:
  Solver(const Regressor& Y, const Eigen::VectorXd& y, const LinearFitOptions& o, double* theta)
      : o_(o), theta_(theta), p_(static_cast<int>(Y.cols())), problem_(problem_options()) {
    loss_ = new ceres::LossFunctionWrapper(nullptr, ceres::TAKE_OWNERSHIP);  // null inner loss = plain squares
    for (Eigen::Index r = 0; r < Y.rows(); ++r)
      problem_.AddResidualBlock(new LinearResidual(Y.row(r).data(), p_, y[r]), loss_, theta_);
    for (int j = 0; j < p_; ++j) {
      problem_.SetParameterLowerBound(theta_, j, o.lower[j]);
      problem_.SetParameterUpperBound(theta_, j, o.upper[j]);
    }
  }

  void set_loss(RobustLoss l, double a) { loss_->Reset(make_loss(l, a), ceres::TAKE_OWNERSHIP); }

  void hold(const std::vector<bool>& free) {
    std::vector<int> held;
    for (int j = 0; j < p_; ++j)
      if (!free[j]) held.push_back(j);
    problem_.SetManifold(theta_, held.empty() ? nullptr : new ceres::SubsetManifold(p_, held));
  }

  ceres::Solver::Summary solve() {
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;  // a few tens of columns at most: QR of the Jacobian is cheap and stable
    so.max_num_iterations = o_.max_iterations;
    so.num_threads = 1;                       // the machine is shared; a 60 s log solves in about a second
    so.logging_type = ceres::SILENT;
    so.function_tolerance = 1e-12;
    so.parameter_tolerance = 1e-12;
    so.gradient_tolerance = 1e-14;
    // The residuals are linear in theta: a Gauss-Newton step is exact for least squares, so the trust region starts
    // wide open (LM then needs one step for LS and a few for the robust loss, instead of growing the region).
    so.initial_trust_region_radius = 1e12;
    ceres::Solver::Summary sum;
    ceres::Solve(so, &problem_, &sum);
    return sum;
  }

  // sigma-free covariance (J^T J)^-1 in the ambient space; false when rank deficient.
  bool covariance(Eigen::MatrixXd& cov) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;  // reports rank deficiency instead of failing obscurely
    co.num_threads = 1;
    co.null_space_rank = 0;                // a rank-deficient Jacobian is a failure, not a pseudo-inverse
    ceres::Covariance c(co);
    std::vector<std::pair<const double*, const double*>> blocks{{theta_, theta_}};
    if (!c.Compute(blocks, &problem_)) return false;
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(p_, p_);
    if (!c.GetCovarianceBlock(theta_, theta_, m.data())) return false;
    cov = m;
    return true;
  }

 private:
  static ceres::Problem::Options problem_options() {
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::TAKE_OWNERSHIP;  // one shared wrapper, deleted once
    po.disable_all_safety_checks = true;                 // sizes are fixed by construction above
    return po;
  }
  const LinearFitOptions& o_;
  double* theta_;
  int p_;
  ceres::Problem problem_;
  ceres::LossFunctionWrapper* loss_ = nullptr;
};

double mad_scale(const Eigen::VectorXd& r) {
  // MAD scale sigma = 1.4826 median |r - median r| (consistent for Gaussian noise).
  std::vector<double> v(r.data(), r.data() + r.size());
  auto median = [](std::vector<double>& w) {
    std::nth_element(w.begin(), w.begin() + w.size() / 2, w.end());
    return w[w.size() / 2];
  };
  const double med = median(v);
  for (auto& x : v) x = std::abs(x - med);
  return 1.4826 * median(v);
}

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

LinearFitResult solve_linear_robust(const Regressor& Y, const Eigen::VectorXd& y, const LinearFitOptions& o) {
  const int p = static_cast<int>(Y.cols());
  if (p < 1 || Y.rows() != y.size() || static_cast<int>(o.free.size()) != p || o.theta0.size() != p ||
      o.lower.size() != p || o.upper.size() != p || (!o.nuisance.empty() && static_cast<int>(o.nuisance.size()) != p))
    throw std::invalid_argument("solve_linear_robust: inconsistent sizes");
  LinearFitResult res;
  res.theta = o.theta0;
  res.std_error.assign(p, std::nullopt);
  res.at_bound.assign(p, false);
  res.held_reason.assign(p, std::string());
  std::vector<bool> free = o.free;
  auto n_free = [&] { return static_cast<int>(std::count(free.begin(), free.end(), true)); };
  if (n_free() == 0 || Y.rows() <= n_free()) {
    res.termination = SolveTermination::failure;
    res.message =
        n_free() == 0 ? "no free parameter" : fmt::format("{} residuals for {} parameters", Y.rows(), n_free());
    return res;
  }
  for (int j = 0; j < p; ++j) res.theta[j] = std::clamp(res.theta[j], o.lower[j], o.upper[j]);

  auto t0 = Clock::now();
  Solver solver(Y, y, o, res.theta.data());
  res.time_setup = seconds_since(t0);
  const bool robust = o.loss != RobustLoss::none;
  ceres::Solver::Summary sum;
  Eigen::MatrixXd cov;
  bool cov_ok = false;
  while (true) {
    solver.hold(free);
    for (int j = 0; j < p; ++j)
      if (!free[j]) res.theta[j] = o.theta0[j];
    // 1) Least squares: the start of the robust solve and the residual scale for the automatic loss scale.
    t0 = Clock::now();
    solver.set_loss(RobustLoss::none, 1.0);
    sum = solver.solve();
    res.iterations += static_cast<int>(sum.iterations.size());
    if (robust && sum.IsSolutionUsable()) {
      double a = o.loss_scale;
      if (!(a > 0)) {
        const Eigen::VectorXd r = Y * res.theta - y;
        a = 1.345 * mad_scale(r);  // Huber's k = 1.345 sigma: 95% efficiency under Gaussian noise
        if (!(a > 0)) a = 1e-12 + 1.345 * std::sqrt(r.squaredNorm() / static_cast<double>(r.size()));
      }
      res.loss_scale = a;
      solver.set_loss(o.loss, a);
      sum = solver.solve();
      res.iterations += static_cast<int>(sum.iterations.size());
    }
    res.time_solve += seconds_since(t0);
    if (!sum.IsSolutionUsable()) break;
    t0 = Clock::now();
    cov_ok = solver.covariance(cov);
    res.time_covariance += seconds_since(t0);
    if (!cov_ok || !(o.max_relative_se > 0)) break;
    // 2) Hold the free parameter with the largest relative standard error above the limit, and solve again.
    const double sigma2 = 2.0 * sum.final_cost / static_cast<double>(Y.rows() - n_free());
    int worst = -1;
    double worst_rel = o.max_relative_se;
    for (int j = 0; j < p; ++j) {
      if (!free[j] || (!o.nuisance.empty() && o.nuisance[j])) continue;
      const double se = std::sqrt(std::max(0.0, sigma2 * cov(j, j)));
      // An estimate of exactly 0 sits on its bound: its relative error is unbounded, it is the worst.
      const double rel =
          std::abs(res.theta[j]) > 0 ? se / std::abs(res.theta[j]) : std::numeric_limits<double>::infinity();
      if (rel > worst_rel) worst_rel = rel, worst = j;
    }
    if (worst < 0) break;
    const double se = std::sqrt(std::max(0.0, sigma2 * cov(worst, worst)));
    res.held_reason[worst] =
        std::isfinite(worst_rel)
            ? fmt::format("relative standard error {:.0f}% (estimate {:.3g} +- {:.2g}) is above {:.0f}%",
                          100 * worst_rel, res.theta[worst], se, 100 * o.max_relative_se)
            : fmt::format("estimate {:.3g} +- {:.2g} on its bound: not distinguishable from it", res.theta[worst], se);
    free[worst] = false;
    if (n_free() == 0) {
      res.free = free;
      res.termination = SolveTermination::failure;
      res.message = "every parameter was held: the log excites none of them";
      res.theta = o.theta0;
      return res;
    }
  }
  res.free = free;
  res.termination = map_termination(sum.termination_type);
  res.message = sum.message;
  res.cost = sum.final_cost;
  res.residual = Y * res.theta - y;
  res.rms_residual = std::sqrt(res.residual.squaredNorm() / static_cast<double>(res.residual.size()));
  res.sigma2 = 2.0 * res.cost / static_cast<double>(Y.rows() - n_free());
  res.covariance_ok = cov_ok;
  for (int j = 0; j < p; ++j) {
    if (!free[j]) continue;
    const double span = std::max(1.0, std::abs(o.upper[j] - o.lower[j]));
    res.at_bound[j] =
        std::abs(res.theta[j] - o.lower[j]) <= 1e-10 * span || std::abs(res.theta[j] - o.upper[j]) <= 1e-10 * span;
    if (cov_ok) {
      const double var = res.sigma2 * cov(j, j);
      if (std::isfinite(var) && var >= 0) res.std_error[j] = std::sqrt(var);
    }
  }
  if (!cov_ok && res.termination != SolveTermination::failure)
    res.message += "; covariance not computable (rank-deficient Jacobian at the solution)";
  return res;
}

}  // namespace deltatune
