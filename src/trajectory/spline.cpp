#include <deltatune/trajectory/spline.hpp>

#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <deltatune/base/check.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace deltatune {

namespace {

// Moments M_i = p''(t_i) of the cubic spline: the tridiagonal continuity rows
// h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (d_i - d_{i-1}), d_i = (p_{i+1} - p_i) / h_i;
// at a not-a-knot end a continuous third derivative, h_1 M_0 - (h_0 + h_1) M_1 + h_0 M_2 = 0 (mirrored at the end);
// at a clamped end p'(t_0) = v_0: 2 h_0 M_0 + h_0 M_1 = 6 (d_0 - v_0), and h M_{n-2} + 2 h M_{n-1} = 6 (v_n - d_{n-2}).
std::vector<Vec3> spline_moments(const std::vector<double>& t, const std::vector<Vec3>& p, const SplineEnds& ends) {
  const int n = static_cast<int>(t.size());
  if (n < 4) throw std::invalid_argument("a cubic spline through samples needs at least 4 of them");
  std::vector<double> h(n - 1);
  for (int i = 0; i + 1 < n; ++i) h[i] = t[i + 1] - t[i];
  std::vector<Eigen::Triplet<double>> a;
  a.reserve(3 * n);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n, 3);
  if (ends.begin_slope) {
    a.emplace_back(0, 0, 2.0 * h[0]);
    a.emplace_back(0, 1, h[0]);
    rhs.row(0) = (6.0 * ((p[1] - p[0]) / h[0] - *ends.begin_slope)).transpose();
  } else {
    a.emplace_back(0, 0, h[1]);
    a.emplace_back(0, 1, -(h[0] + h[1]));
    a.emplace_back(0, 2, h[0]);
  }
  for (int i = 1; i + 1 < n; ++i) {
    a.emplace_back(i, i - 1, h[i - 1]);
    a.emplace_back(i, i, 2.0 * (h[i - 1] + h[i]));
    a.emplace_back(i, i + 1, h[i]);
    const Vec3 d = 6.0 * ((p[i + 1] - p[i]) / h[i] - (p[i] - p[i - 1]) / h[i - 1]);
    rhs.row(i) = d.transpose();
  }
  if (ends.end_slope) {
    a.emplace_back(n - 1, n - 2, h[n - 2]);
    a.emplace_back(n - 1, n - 1, 2.0 * h[n - 2]);
    rhs.row(n - 1) = (6.0 * (*ends.end_slope - (p[n - 1] - p[n - 2]) / h[n - 2])).transpose();
  } else {
    a.emplace_back(n - 1, n - 3, h[n - 2]);
    a.emplace_back(n - 1, n - 2, -(h[n - 3] + h[n - 2]));
    a.emplace_back(n - 1, n - 1, h[n - 3]);
  }
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(a.begin(), a.end());
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(A);
  if (lu.info() != Eigen::Success)
    throw std::invalid_argument("the spline system is singular (repeated sample times?)");
  const Eigen::MatrixXd m = lu.solve(rhs);
  std::vector<Vec3> out(n);
  for (int i = 0; i < n; ++i) out[i] = m.row(i).transpose();
  return out;
}

void check_times(const std::vector<double>& t) {
  for (std::size_t i = 1; i < t.size(); ++i)
    if (!(t[i] > t[i - 1])) throw std::invalid_argument("sample times must increase strictly");
}

}  // namespace

// Accelerations at the knots from the velocities: the derivative of the not-a-knot spline through them (4 or more
// samples), of the parabola through them (3), of the line (2).
std::vector<Vec3> SampledPath::knot_accelerations(const std::vector<double>& t, const std::vector<Vec3>& v) {
  const std::size_t n = t.size();
  std::vector<Vec3> a(n);
  if (n >= 4) {
    const SampledPath vs = cubic(t, v);
    Vec3 value, curvature;  // of the velocity spline: v itself, and its second derivative (unused)
    for (std::size_t i = 0; i < n; ++i) vs.eval(t[i], value, a[i], curvature);
  } else if (n == 3) {
    // Lagrange parabola through (t_k, v_k): derivative at each knot.
    const double h0 = t[1] - t[0], h1 = t[2] - t[1];
    const Vec3 d0 = (v[1] - v[0]) / h0, d1 = (v[2] - v[1]) / h1, c = (d1 - d0) / (h0 + h1);
    a[0] = d0 - c * h0;
    a[1] = d0 + c * h0;
    a[2] = d1 + c * h1;
  } else {
    a.assign(n, (v[1] - v[0]) / (t[1] - t[0]));
  }
  return a;
}

double SampledPath::end_speed_resolution(const std::vector<double>& t, const std::vector<Vec3>& p, bool at_end,
                                         double r) {
  const std::size_t n = t.size();
  DELTATUNE_DEMAND(n >= 2 && p.size() == n, "end_speed_resolution: at least 2 samples, one position each");
  const auto at = [&](std::size_t k) { return at_end ? n - 1 - k : k; };  // k-th sample from the end in question
  const double h = std::abs(t[at(1)] - t[at(0)]);
  if (n < 5) return r / h;
  // Divided differences p[t_k..t_{k+j}] of the five end samples, in place.
  std::array<Vec3, 5> d;
  std::array<double, 5> tk;
  for (std::size_t k = 0; k < 5; ++k) {
    d[k] = p[at(k)];
    tk[k] = t[at(k)];
  }
  for (std::size_t j = 1; j < 5; ++j)
    for (std::size_t k = 4; k >= j; --k) d[k] = (d[k] - d[k - 1]) / (tk[k] - tk[k - j]);
  const double fourth = 24.0 * h * h * h * h * d[4].norm();
  return (r + 0.5 * fourth) / h;
}

SampledPath SampledPath::cubic(std::vector<double> t, std::vector<Vec3> p, const SplineEnds& ends) {
  if (t.size() != p.size()) throw std::invalid_argument("one position per sample time expected");
  check_times(t);
  SampledPath s;
  s.m_ = spline_moments(t, p, ends);
  s.t_ = std::move(t);
  s.p_ = std::move(p);
  return s;
}

SampledPath SampledPath::quintic(std::vector<double> t, std::vector<Vec3> p, std::vector<Vec3> v, std::vector<Vec3> a) {
  if (t.size() != p.size() || t.size() != v.size() || (!a.empty() && a.size() != t.size()))
    throw std::invalid_argument("one position, velocity (and acceleration) per sample time expected");
  if (t.size() < 2) throw std::invalid_argument("a path needs at least 2 samples");
  check_times(t);
  if (a.empty()) a = knot_accelerations(t, v);
  SampledPath s;
  s.t_ = std::move(t);
  s.p_ = std::move(p);
  s.v_ = std::move(v);
  s.a_ = std::move(a);
  s.quintic_ = true;
  return s;
}

std::size_t SampledPath::interval(double t) const {
  const auto it = std::upper_bound(t_.begin(), t_.end(), t);
  const std::ptrdiff_t i = (it - t_.begin()) - 1;
  return static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(i, 0, static_cast<std::ptrdiff_t>(t_.size()) - 2));
}

void SampledPath::eval(double t, Vec3& p, Vec3& v, Vec3& a) const {
  t = std::clamp(t, t_.front(), t_.back());
  const std::size_t i = interval(t);
  const double h = t_[i + 1] - t_[i];
  if (!quintic_) {
    // The cubic on [t_i, t_{i+1}] in terms of its end values and moments, with A = (t_{i+1} - t) / h, B = 1 - A.
    const double A = (t_[i + 1] - t) / h, B = 1.0 - A;
    p = A * p_[i] + B * p_[i + 1] + ((A * A * A - A) * m_[i] + (B * B * B - B) * m_[i + 1]) * (h * h / 6.0);
    v = (p_[i + 1] - p_[i]) / h - (3.0 * A * A - 1.0) / 6.0 * h * m_[i] + (3.0 * B * B - 1.0) / 6.0 * h * m_[i + 1];
    a = A * m_[i] + B * m_[i + 1];
    return;
  }
  // Quintic Hermite basis in u = (t - t_i) / h: H0, H1, H2 weigh p_i, h v_i, h^2 a_i; H5, H4, H3 the same at t_{i+1}.
  const double u = (t - t_[i]) / h, u2 = u * u, u3 = u2 * u, u4 = u3 * u, u5 = u4 * u;
  const double H0 = 1 - 10 * u3 + 15 * u4 - 6 * u5, H1 = u - 6 * u3 + 8 * u4 - 3 * u5,
               H2 = 0.5 * (u2 - 3 * u3 + 3 * u4 - u5);
  const double H3 = 0.5 * (u3 - 2 * u4 + u5), H4 = -4 * u3 + 7 * u4 - 3 * u5, H5 = 1 - H0;
  const double D0 = -30 * u2 + 60 * u3 - 30 * u4, D1 = 1 - 18 * u2 + 32 * u3 - 15 * u4,
               D2 = 0.5 * (2 * u - 9 * u2 + 12 * u3 - 5 * u4);
  const double D3 = 0.5 * (3 * u2 - 8 * u3 + 5 * u4), D4 = -12 * u2 + 28 * u3 - 15 * u4, D5 = -D0;
  const double S0 = -60 * u + 180 * u2 - 120 * u3, S1 = -36 * u + 96 * u2 - 60 * u3,
               S2 = 0.5 * (2 - 18 * u + 36 * u2 - 20 * u3);
  const double S3 = 0.5 * (6 * u - 24 * u2 + 20 * u3), S4 = -24 * u + 84 * u2 - 60 * u3, S5 = -S0;
  const Vec3 &p0 = p_[i], &p1 = p_[i + 1];
  const Vec3 hv0 = h * v_[i], hv1 = h * v_[i + 1], ha0 = h * h * a_[i], ha1 = h * h * a_[i + 1];
  p = H0 * p0 + H1 * hv0 + H2 * ha0 + H3 * ha1 + H4 * hv1 + H5 * p1;
  v = (D0 * p0 + D1 * hv0 + D2 * ha0 + D3 * ha1 + D4 * hv1 + D5 * p1) / h;
  a = (S0 * p0 + S1 * hv0 + S2 * ha0 + S3 * ha1 + S4 * hv1 + S5 * p1) / (h * h);
}

}  // namespace deltatune
