// Periodic disturbance components of a fit (periodic.hpp).
#include "periodic.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <unsupported/Eigen/FFT>
#include <algorithm>
#include <cmath>
#include <complex>
#include <fmt/format.h>

namespace deltatune::fit_detail {

namespace {

// Least-squares residual of y on the columns of X (column-pivoting QR: robust to poorly scaled columns).
Eigen::VectorXd ls_residual(const Eigen::MatrixXd& X, const Eigen::VectorXd& y) {
  return y - X * X.colPivHouseholderQr().solve(y);
}

// What adding a component at f to the design X (whose least-squares residual is r) explains, by Frisch-Waugh-Lovell:
// with S the component's six columns, K = S^T (I - P_X) S and c = S^T r, the residual sum of squares drops by
// c^T K^-1 c. separability = the smallest eigenvalue of K v = lambda S^T S v (1 - the largest squared canonical
// correlation between S and X): near 0 when the component lies in the span of the motion's regressors.
struct Candidate {
  double explained = 0, separability = 0;
};
Candidate evaluate_component(double f, const std::vector<RowRef>& rows, const std::vector<double>& t,
                             const Eigen::MatrixXd& Xs, const Eigen::LDLT<Eigen::MatrixXd>& XtX,
                             const Eigen::VectorXd& r) {
  const double w = 2.0 * M_PI * f;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(6, Xs.cols());
  Eigen::Matrix<double, 6, 6> D = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> c = Eigen::Matrix<double, 6, 1>::Zero();
  for (std::size_t n = 0; n < rows.size(); ++n) {
    const double sn = std::sin(w * t[rows[n].k]), cs = std::cos(w * t[rows[n].k]);
    const int a = 2 * rows[n].i;
    const Eigen::Index row = static_cast<Eigen::Index>(n);
    B.row(a) += sn * Xs.row(row);
    B.row(a + 1) += cs * Xs.row(row);
    D(a, a) += sn * sn;
    D(a, a + 1) += sn * cs;
    D(a + 1, a + 1) += cs * cs;
    c[a] += sn * r[row];
    c[a + 1] += cs * r[row];
  }
  for (int a = 0; a < 6; a += 2) D(a + 1, a) = D(a, a + 1);
  const Eigen::Matrix<double, 6, 6> K = D - B * XtX.solve(B.transpose());
  Candidate out;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> ges(K, D, Eigen::EigenvaluesOnly);
  if (ges.info() != Eigen::Success) return out;
  out.separability = ges.eigenvalues()[0];
  if (!(out.separability > 0)) return out;
  out.explained = c.dot(K.ldlt().solve(c));
  return out;
}

}  // namespace

// The six columns of one periodic component at f [Hz]: sin and cos of 2 pi f t on joint i's rows (columns 2 i and
// 2 i + 1), zero on the other joints' rows.
void periodic_columns(double f, const std::vector<RowRef>& rows, const std::vector<double>& t, Regressor& Y,
                      Eigen::Index col) {
  const double w = 2.0 * M_PI * f;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const Eigen::Index row = static_cast<Eigen::Index>(r);
    for (int c = 0; c < 6; ++c) Y(row, col + c) = 0.0;
    Y(row, col + 2 * rows[r].i) = std::sin(w * t[rows[r].k]);
    Y(row, col + 2 * rows[r].i + 1) = std::cos(w * t[rows[r].k]);
  }
}

// Automatic detection (FitOptions::periodic): the periodogram of the residual (per joint, zero-padded 8x, summed over
// the joints) gives a peak; its frequency is refined by maximising the explained sum of squares (golden section over
// one padded bin each side); the component is kept if it explains periodic_min_share of the residual and is
// separable from the motion. Repeats with the new residual, excluding the band around components already kept.
PeriodicSearch detect_periodic(const Regressor& Y, const Eigen::VectorXd& y, const std::vector<bool>& free,
                               const std::vector<RowRef>& rows, const std::vector<double>& t, std::size_t N, double h,
                               double f_max, const FitOptions& opt) {
  PeriodicSearch out;
  const double T = t.back() - t.front();
  // At least four periods in the log: over fewer, a sinusoid of almost any frequency fits part of a residual that is
  // not periodic at all (measured on the paper's 0.69 s path, where a 2 Hz sine gave spurious 2.8 and 6.3 Hz terms).
  const double f_min = 4.0 / T;
  if (!(f_max > f_min)) return out;
  std::vector<int> F;
  for (int j = 0; j < static_cast<int>(free.size()); ++j)
    if (free[j]) F.push_back(j);
  const Eigen::Index R = Y.rows();
  // Design X: free physical columns, then each kept component's six, all scaled to unit norm.
  Eigen::MatrixXd X(R, static_cast<Eigen::Index>(F.size()));
  for (std::size_t a = 0; a < F.size(); ++a) X.col(static_cast<Eigen::Index>(a)) = Y.col(F[a]);
  std::size_t npad = 1;
  while (npad < 8 * N) npad <<= 1;
  Eigen::FFT<double> fft;
  std::vector<double> series(npad);
  std::vector<std::complex<double>> spectrum;
  const double ss_start = ls_residual(X, y).squaredNorm();
  for (int m = 0; m < opt.max_periodic; ++m) {
    for (Eigen::Index c = 0; c < X.cols(); ++c) X.col(c) /= std::max(X.col(c).norm(), 1e-300);
    const Eigen::VectorXd r = ls_residual(X, y);
    const double ss = r.squaredNorm();
    if (!(ss > 0)) break;
    std::vector<double> power(npad / 2 + 1, 0.0);
    for (int i = 0; i < 3; ++i) {
      std::fill(series.begin(), series.end(), 0.0);
      for (std::size_t n = 0; n < rows.size(); ++n)
        if (rows[n].i == i) series[rows[n].k] = r[static_cast<Eigen::Index>(n)];
      fft.fwd(spectrum, series);
      for (std::size_t b = 0; b < power.size(); ++b) power[b] += std::norm(spectrum[b]);
    }
    const double df = 1.0 / (static_cast<double>(npad) * h);
    std::size_t best = 0;
    for (std::size_t b = 1; b < power.size(); ++b) {
      const double f = static_cast<double>(b) * df;
      if (f < f_min || f > f_max) continue;
      bool near_kept = false;
      for (double g : out.frequencies) near_kept = near_kept || std::abs(f - g) < 2.0 / T;
      if (!near_kept && (best == 0 || power[b] > power[best])) best = b;
    }
    if (best == 0) break;
    const Eigen::LDLT<Eigen::MatrixXd> XtX(X.transpose() * X);
    auto score = [&](double f) { return evaluate_component(f, rows, t, X, XtX, r).explained; };
    double lo = std::max(f_min, (static_cast<double>(best) - 1.0) * df),
           hi = std::min(f_max, (static_cast<double>(best) + 1.0) * df);
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo), s1 = score(x1), s2 = score(x2);
    for (int it = 0; it < 40 && hi - lo > 1e-6 * df; ++it) {
      if (s1 < s2) lo = x1, x1 = x2, s1 = s2, x2 = lo + g * (hi - lo), s2 = score(x2);
      else hi = x2, x2 = x1, s2 = s1, x1 = hi - g * (hi - lo), s1 = score(x1);
    }
    const double f = 0.5 * (lo + hi);
    const Candidate cand = evaluate_component(f, rows, t, X, XtX, r);
    const double share = cand.explained / ss;
    if (cand.separability < 1e-2) {
      out.notes.push_back(fmt::format(
          "A periodic residual component at {:.4g} Hz cannot be told apart from the motion's own regressors (largest "
          "canonical correlation {:.4f}): it is not modelled, and if it is an external disturbance it biases the "
          "parameters.",
          f, std::sqrt(std::max(0.0, 1.0 - cand.separability))));
      break;
    }
    if (share < opt.periodic_min_share) break;  // the largest peak left is not a dominant periodic component
    out.frequencies.push_back(f);
    out.shares.push_back(cand.explained / ss_start);
    Regressor S(R, 6);
    periodic_columns(f, rows, t, S, 0);
    X.conservativeResize(Eigen::NoChange, X.cols() + 6);
    X.rightCols(6) = S;
  }
  return out;
}

}  // namespace deltatune::fit_detail
