// The only translation unit of `fit` that includes Ceres (STYLE: only the fit adapter includes ceres/ceres.h).
#include <deltatune/fit/identify.hpp>

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <memory>
#include <stdexcept>

namespace deltatune {

const char* to_string(RobustLoss l) {
  switch (l) {
    case RobustLoss::none: return "none";
    case RobustLoss::huber: return "huber";
    case RobustLoss::cauchy: return "cauchy";
  }
  return "?";
}

RobustLoss parse_robust_loss(const std::string& n) {
  if (n == "none") return RobustLoss::none;
  if (n == "huber") return RobustLoss::huber;
  if (n == "cauchy") return RobustLoss::cauchy;
  throw std::invalid_argument(fmt::format("unknown robust loss '{}': expected one of none, huber, cauchy", n));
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

// One scalar residual r = Y_row theta - y of the linear model. Templated so Ceres differentiates it (STYLE); the
// parameter count is a template argument.
template <int P>
struct LinearResidual {
  const double* row;
  double y;
  template <typename T>
  bool operator()(const T* theta, T* r) const {
    T s = T(-y);
    for (int j = 0; j < P; ++j) s += row[j] * theta[j];
    r[0] = s;
    return true;
  }
};

constexpr int kMaxParams = 9;  // the fit's parameter vector (I_b, m_nt, k_b, 3 viscous, 3 Coulomb)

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

struct SolveOut {
  ceres::Solver::Summary summary;
  bool cov_ok = false;
  Eigen::MatrixXd cov;
};

SolveOut solve_once(const Regressor& Y, const Eigen::VectorXd& y, const LinearFitOptions& o, RobustLoss loss,
                    double a, double* theta, bool with_covariance) {
  const int p = static_cast<int>(Y.cols());
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  // One loss object shared by every residual: the problem owns it once (ownership of shared losses is by pointer).
  ceres::LossFunction* lf = make_loss(loss, a);
  for (Eigen::Index r = 0; r < Y.rows(); ++r) {
    auto* cf = new ceres::AutoDiffCostFunction<LinearResidual<kMaxParams>, 1, kMaxParams>(
        new LinearResidual<kMaxParams>{Y.row(r).data(), y[r]});
    problem.AddResidualBlock(cf, lf, theta);
  }
  std::vector<int> held;
  for (int j = 0; j < p; ++j) {
    if (!o.free[j]) {
      held.push_back(j);
      continue;
    }
    problem.SetParameterLowerBound(theta, j, o.lower[j]);
    problem.SetParameterUpperBound(theta, j, o.upper[j]);
  }
  if (!held.empty()) problem.SetManifold(theta, new ceres::SubsetManifold(p, held));

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;  // p <= 9 columns: QR of the (rows x 9) Jacobian is cheap and stable
  so.max_num_iterations = o.max_iterations;
  so.num_threads = 1;                      // the machine is shared; a 60 s log solves in well under a second
  so.logging_type = ceres::SILENT;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  SolveOut out;
  ceres::Solve(so, &problem, &out.summary);
  if (with_covariance && out.summary.IsSolutionUsable()) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;  // reports rank deficiency instead of failing obscurely
    co.num_threads = 1;
    co.null_space_rank = 0;                // a rank-deficient Jacobian is a failure, not a pseudo-inverse
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks{{theta, theta}};
    if (cov.Compute(blocks, &problem)) {
      out.cov.resize(p, p);
      // Row-major p x p block, in the ambient space (held coordinates get zero rows and columns).
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(p, p);
      out.cov_ok = cov.GetCovarianceBlock(theta, theta, c.data());
      out.cov = c;
    }
  }
  return out;
}

}  // namespace

LinearFitResult solve_linear_robust(const Regressor& Y, const Eigen::VectorXd& y, const LinearFitOptions& o) {
  const int p = static_cast<int>(Y.cols());
  if (p != kMaxParams) throw std::invalid_argument(fmt::format("solve_linear_robust: {} columns, expected {}", p, kMaxParams));
  if (Y.rows() != y.size() || static_cast<int>(o.free.size()) != p || o.theta0.size() != p || o.lower.size() != p ||
      o.upper.size() != p)
    throw std::invalid_argument("solve_linear_robust: inconsistent sizes");
  LinearFitResult res;
  res.theta = o.theta0;
  res.std_error.assign(p, std::nullopt);
  res.at_bound.assign(p, false);
  int p_free = 0;
  for (int j = 0; j < p; ++j) {
    p_free += o.free[j] ? 1 : 0;
    if (o.free[j]) res.theta[j] = std::clamp(res.theta[j], o.lower[j], o.upper[j]);
  }
  if (p_free == 0 || Y.rows() <= p_free) {
    res.termination = SolveTermination::failure;
    res.message = p_free == 0 ? "no free parameter" : fmt::format("{} residuals for {} parameters", Y.rows(), p_free);
    return res;
  }

  // 1) Least squares: the start of the robust solve and the residual scale for the automatic loss scale.
  const bool robust = o.loss != RobustLoss::none;
  SolveOut ls = solve_once(Y, y, o, RobustLoss::none, 1.0, res.theta.data(), !robust);
  res.iterations = static_cast<int>(ls.summary.iterations.size());
  SolveOut fin = std::move(ls);
  if (robust && fin.summary.IsSolutionUsable()) {
    double a = o.loss_scale;
    if (!(a > 0)) {
      // MAD scale sigma = 1.4826 median |r - median r| (consistent for Gaussian noise); Huber's k = 1.345 sigma.
      Eigen::VectorXd r = Y * res.theta - y;
      std::vector<double> v(r.data(), r.data() + r.size());
      auto median = [](std::vector<double>& w) {
        std::nth_element(w.begin(), w.begin() + w.size() / 2, w.end());
        return w[w.size() / 2];
      };
      const double med = median(v);
      for (auto& x : v) x = std::abs(x - med);
      const double mad = 1.4826 * median(v);
      a = 1.345 * mad;
      if (!(a > 0)) a = 1e-12 + 1.345 * std::sqrt(r.squaredNorm() / static_cast<double>(r.size()));
    }
    res.loss_scale = a;
    fin = solve_once(Y, y, o, o.loss, a, res.theta.data(), true);
    res.iterations += static_cast<int>(fin.summary.iterations.size());
  }
  res.termination = map_termination(fin.summary.termination_type);
  res.message = fin.summary.message;
  res.cost = fin.summary.final_cost;
  res.residual = Y * res.theta - y;
  res.rms_residual = std::sqrt(res.residual.squaredNorm() / static_cast<double>(res.residual.size()));
  res.sigma2 = 2.0 * res.cost / static_cast<double>(Y.rows() - p_free);
  res.covariance_ok = fin.cov_ok;
  for (int j = 0; j < p; ++j) {
    if (!o.free[j]) continue;
    const double span = std::max(1.0, std::abs(o.upper[j] - o.lower[j]));
    res.at_bound[j] = std::abs(res.theta[j] - o.lower[j]) <= 1e-10 * span || std::abs(res.theta[j] - o.upper[j]) <= 1e-10 * span;
    if (fin.cov_ok) {
      const double var = res.sigma2 * fin.cov(j, j);
      if (std::isfinite(var) && var >= 0) res.std_error[j] = std::sqrt(var);
    }
  }
  if (!fin.cov_ok && res.termination != SolveTermination::failure)
    res.message += "; covariance not computable (rank-deficient Jacobian at the solution)";
  return res;
}

}  // namespace deltatune
