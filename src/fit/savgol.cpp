#include <deltatune/fit/savgol.hpp>

#include <Eigen/Dense>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

bool SavGolSpec::IsValid(std::string* error, int max_deriv) const {
  auto fail = [&](std::string msg) {
    if (error) *error = std::move(msg);
    return false;
  };
  if (window < 3 || window % 2 == 0)
    return fail(fmt::format("window = {}: expected an odd number of samples >= 3", window));
  // Order 8 keeps the normal equations well conditioned with the scaled abscissa used below.
  if (order < 1 || order > 8) return fail(fmt::format("order = {}: expected a polynomial order in 1..8", order));
  if (order < max_deriv)
    return fail(
        fmt::format("order = {}: the {}-th derivative needs a polynomial order >= {}", order, max_deriv, max_deriv));
  if (window < order + 2)
    return fail(fmt::format("window = {}: expected >= order + 2 = {} samples so that the fit is over-determined",
                            window, order + 2));
  return true;
}

std::vector<double> savgol_weights(const SavGolSpec& spec, int deriv, int x0) {
  std::string err;
  if (!spec.IsValid(&err, deriv)) throw std::invalid_argument("Savitzky-Golay " + err);
  const int n = spec.window, m = n / 2, p = spec.order;
  if (x0 < -m || x0 > m)
    throw std::invalid_argument(fmt::format("Savitzky-Golay: x0 = {} outside the window [-{}, {}]", x0, m, m));
  // Abscissa scaled to [-1, 1] (z = x / m) for conditioning; d^k/dx^k = m^-k d^k/dz^k.
  Eigen::MatrixXd V(n, p + 1);
  for (int i = 0; i < n; ++i) {
    const double z = static_cast<double>(i - m) / m;
    double zp = 1.0;
    for (int j = 0; j <= p; ++j, zp *= z) V(i, j) = zp;
  }
  // Least-squares coefficients a = V^+ y; the k-th derivative at z0 is sum_j a_j j!/(j-k)! z0^(j-k).
  const Eigen::MatrixXd pinv = V.colPivHouseholderQr().solve(Eigen::MatrixXd::Identity(n, n));
  const double z0 = static_cast<double>(x0) / m;
  Eigen::VectorXd e = Eigen::VectorXd::Zero(p + 1);
  for (int j = deriv; j <= p; ++j) {
    double f = 1.0;
    for (int r = 0; r < deriv; ++r) f *= (j - r);
    e[j] = f * std::pow(z0, j - deriv);
  }
  const Eigen::VectorXd w = pinv.transpose() * e / std::pow(static_cast<double>(m), deriv);
  return std::vector<double>(w.data(), w.data() + n);
}

std::vector<double> savgol_filter(const std::vector<double>& y, const SavGolSpec& spec, int deriv, double period_s) {
  const int n = spec.window, m = n / 2;
  const std::size_t N = y.size();
  if (N < static_cast<std::size_t>(n))
    throw std::invalid_argument(fmt::format("Savitzky-Golay: {} samples, fewer than the window of {}", N, n));
  if (!(period_s > 0))
    throw std::invalid_argument(fmt::format("Savitzky-Golay: period = {} s: expected > 0", period_s));
  const double scale = 1.0 / std::pow(period_s, deriv);
  std::vector<double> out(N);
  const std::vector<double> wc = savgol_weights(spec, deriv, 0);
  for (std::size_t i = m; i + m < N; ++i) {
    double s = 0;
    const double* yy = &y[i - m];
    for (int j = 0; j < n; ++j) s += wc[j] * yy[j];
    out[i] = s * scale;
  }
  // Ends: the first / last full window, evaluated off-centre.
  for (int i = 0; i < m && static_cast<std::size_t>(i) < N; ++i) {
    const std::vector<double> wl = savgol_weights(spec, deriv, i - m);
    const std::vector<double> wr = savgol_weights(spec, deriv, m - i);
    double sl = 0, sr = 0;
    for (int j = 0; j < n; ++j) {
      sl += wl[j] * y[j];
      sr += wr[j] * y[N - n + j];
    }
    out[i] = sl * scale;
    out[N - 1 - i] = sr * scale;
  }
  return out;
}

std::vector<double> savgol_accel_kernel(const SavGolSpec& spec, int x0) {
  const std::vector<double> w = savgol_weights(spec, 2, x0);
  const int n = spec.window;
  // w_j = K_j - 2 K_(j-1) + K_(j-2), K_j = 0 outside 0..n-3: forward substitution.
  std::vector<double> K(n - 2);
  for (int j = 0; j < n - 2; ++j) K[j] = w[j] + (j >= 1 ? 2.0 * K[j - 1] : 0.0) - (j >= 2 ? K[j - 2] : 0.0);
  return K;
}

std::vector<double> savgol_matched_input(const std::vector<double>& u, const SavGolSpec& spec, InputHold hold) {
  const int n = spec.window, m = n / 2;
  const std::size_t N = u.size();
  if (N < static_cast<std::size_t>(n))
    throw std::invalid_argument(fmt::format("Savitzky-Golay: {} samples, fewer than the window of {}", N, n));
  // ubar_(i+1) = (u_i + u_(i+1)) / 2 for a hold, u_(i+1) for samples; the window's second differences are centred
  // on its samples 1..n-2.
  auto apply = [&](const std::vector<double>& K, std::size_t first) {
    double s = 0;
    for (int i = 0; i < n - 2; ++i) {
      const double ub = hold == InputHold::zoh ? 0.5 * (u[first + i] + u[first + i + 1]) : u[first + i + 1];
      s += K[i] * ub;
    }
    return s;
  };
  std::vector<double> out(N);
  const std::vector<double> Kc = savgol_accel_kernel(spec, 0);
  for (std::size_t i = m; i + m < N; ++i) out[i] = apply(Kc, i - m);
  for (int i = 0; i < m; ++i) {
    out[i] = apply(savgol_accel_kernel(spec, i - m), 0);
    out[N - 1 - i] = apply(savgol_accel_kernel(spec, m - i), N - n);
  }
  return out;
}

}  // namespace deltatune
