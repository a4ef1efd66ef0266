#include <deltatune/trajectory/blend.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>

namespace deltatune {

BlendedChain::BlendedChain(const std::vector<Vec3>& waypoints, double radius) {
  if (!(radius > 0.0)) throw std::invalid_argument("blend radius: expected a length > 0 m");
  // Lines between consecutive distinct waypoints (a repeated point adds nothing).
  std::vector<Vec3> pts;
  std::vector<int> index;  // waypoint index of each kept point
  for (std::size_t i = 0; i < waypoints.size(); ++i)
    if (pts.empty() || (waypoints[i] - pts.back()).norm() > 1e-12) {
      pts.push_back(waypoints[i]);
      index.push_back(static_cast<int>(i));
    }
  if (pts.size() < 2) return;  // no motion
  const std::size_t n_lines = pts.size() - 1;
  std::vector<Vec3> u(n_lines);
  std::vector<double> len(n_lines);
  for (std::size_t i = 0; i < n_lines; ++i) {
    len[i] = (pts[i + 1] - pts[i]).norm();
    u[i] = (pts[i + 1] - pts[i]) / len[i];
  }
  // d[k]: how far before and after corner k (point k) the arc starts and ends, R tan(theta/2).
  std::vector<double> d(pts.size(), 0.0), theta(pts.size(), 0.0);
  for (std::size_t k = 1; k + 1 < pts.size(); ++k) {
    theta[k] = std::acos(std::clamp(u[k - 1].dot(u[k]), -1.0, 1.0));
    if (theta[k] < 1e-9) continue;  // straight on
    if (theta[k] > M_PI - 1e-6)
      throw BlendError(index[k],
                       "the path reverses there: a corner of 180 deg cannot be rounded (give the segment a dwell)");
    d[k] = radius * std::tan(0.5 * theta[k]);
  }
  for (std::size_t k = 1; k + 1 < pts.size(); ++k) {
    const double room = 0.5 * std::min(len[k - 1], len[k]);
    if (d[k] > room * (1.0 + 1e-12))
      throw BlendError(index[k],
                       fmt::format("an arc of radius {:.4g} m turning {:.1f} deg needs {:.4g} m of each adjacent line, "
                                   "and the shorter has {:.4g} m (half its length): use a radius of at most {:.4g} m",
                                   radius, theta[k] * 180.0 / M_PI, d[k], room, room / std::tan(0.5 * theta[k])));
  }
  double s = 0.0;
  for (std::size_t i = 0; i < n_lines; ++i) {
    ChainPart line;
    line.p0 = pts[i] + d[i] * u[i];
    line.dir = u[i];
    line.s0 = s;
    line.length = len[i] - d[i] - d[i + 1];
    if (line.length > 0.0) {
      parts_.push_back(line);
      s += line.length;
    }
    const std::size_t k = i + 1;
    if (k + 1 < pts.size() && d[k] > 0.0) {
      // The arc tangent to line i at T1 = p_k - d u_i and to line k at p_k + d u_k; centre T1 + R n, n the unit
      // normal to u_i towards u_k. phi = 0 at T1, tangent u_i there; phi = theta at the end, tangent u_k.
      ChainPart arc;
      arc.arc = true;
      arc.radius = radius;
      const Vec3 n = (u[k] - u[k].dot(u[i]) * u[i]).normalized();
      const Vec3 t1 = pts[k] - d[k] * u[i];
      arc.centre = t1 + radius * n;
      arc.e1 = -n;
      arc.e2 = u[i];
      arc.s0 = s;
      arc.length = radius * theta[k];
      parts_.push_back(arc);
      s += arc.length;
    }
  }
  length_ = s;
}

void BlendedChain::geometry(double sigma, Vec3& x, Vec3& dx, Vec3& ddx) const {
  if (parts_.empty()) {
    x.setZero(); dx.setZero(); ddx.setZero();
    return;
  }
  sigma = std::clamp(sigma, 0.0, length_);
  const auto it =
      std::upper_bound(parts_.begin(), parts_.end(), sigma, [](double s, const ChainPart& p) { return s < p.s0; });
  const ChainPart& p = *std::prev(it == parts_.begin() ? std::next(it) : it);
  const double local = std::clamp(sigma - p.s0, 0.0, p.length);
  if (!p.arc) {
    x = p.p0 + local * p.dir;
    dx = p.dir;
    ddx.setZero();
    return;
  }
  const double phi = local / p.radius, c = std::cos(phi), s = std::sin(phi);
  x = p.centre + p.radius * (c * p.e1 + s * p.e2);
  dx = -s * p.e1 + c * p.e2;
  ddx = -(c * p.e1 + s * p.e2) / p.radius;
}

namespace {

// The larger u' = sdot^2 after one cell of length ds accelerating from u, with the whole acceleration bounded
// at the faster end: (u' - u) / (2 ds) = sqrt(a^2 - (kappa u')^2), i.e.
// (1 + 4 ds^2 kappa^2) u'^2 - 2 u u' + u^2 - 4 ds^2 a^2 = 0.
double accelerate(double u, double ds, double kappa, double a) {
  const double c = 4.0 * ds * ds * kappa * kappa, q = 4.0 * ds * ds * a * a;
  const double disc = std::max(0.0, u * u - (1.0 + c) * (u * u - q));
  return (u + std::sqrt(disc)) / (1.0 + c);
}

}  // namespace

SpeedProfile::SpeedProfile(const BlendedChain& chain, double v_max, double a_max, double max_cell) {
  if (!(v_max > 0.0) || !(a_max > 0.0) || !(max_cell > 0.0))
    throw std::invalid_argument("speed profile: expected v_max, a_max > 0");
  // Grid: every part cut into equal cells no longer than max_cell; a node at every part boundary.
  std::vector<double> kappa_cell, ulim;
  s_.push_back(0.0);
  ulim.push_back(0.0);
  const double inf = std::numeric_limits<double>::infinity();
  auto speed_cap = [&](double kappa) { return std::min(v_max * v_max, kappa > 0.0 ? a_max / kappa : inf); };
  const auto& parts = chain.parts();
  for (std::size_t j = 0; j < parts.size(); ++j) {
    const ChainPart& p = parts[j];
    const auto cells = static_cast<std::size_t>(std::max(1.0, std::ceil(p.length / max_cell)));
    const double k = p.curvature();
    ulim.back() = std::min(ulim.back(), speed_cap(k));  // the node shared with the previous part
    for (std::size_t c = 1; c <= cells; ++c) {
      s_.push_back(p.s0 + p.length * static_cast<double>(c) / static_cast<double>(cells));
      kappa_cell.push_back(k);
      ulim.push_back(speed_cap(k));
    }
  }
  if (s_.size() < 2) return;
  ulim.front() = 0.0;  // rest to rest
  ulim.back() = 0.0;
  const std::size_t n = s_.size();
  std::vector<double> u(n);
  u[0] = 0.0;
  for (std::size_t i = 0; i + 1 < n; ++i)
    u[i + 1] = std::min(ulim[i + 1], accelerate(u[i], s_[i + 1] - s_[i], kappa_cell[i], a_max));
  for (std::size_t i = n - 1; i-- > 0;)
    u[i] = std::min(u[i], accelerate(u[i + 1], s_[i + 1] - s_[i], kappa_cell[i], a_max));
  v_.resize(n);
  t_.resize(n);
  for (std::size_t i = 0; i < n; ++i) v_[i] = std::sqrt(std::max(0.0, u[i]));
  t_[0] = 0.0;
  for (std::size_t i = 0; i + 1 < n; ++i) t_[i + 1] = t_[i] + 2.0 * (s_[i + 1] - s_[i]) / (v_[i] + v_[i + 1]);
}

void SpeedProfile::eval(double t, double& s, double& sd, double& sdd) const {
  if (t_.size() < 2 || t <= 0.0) {
    s = 0.0; sd = 0.0; sdd = 0.0;
    return;
  }
  if (t >= t_.back()) {
    s = s_.back(); sd = 0.0; sdd = 0.0;
    return;
  }
  const auto it = std::upper_bound(t_.begin(), t_.end(), t);
  const std::size_t i = static_cast<std::size_t>(it - t_.begin()) - 1;
  const double tau = t - t_[i], ds = s_[i + 1] - s_[i];
  const double acc = (v_[i + 1] * v_[i + 1] - v_[i] * v_[i]) / (2.0 * ds);
  s = s_[i] + v_[i] * tau + 0.5 * acc * tau * tau;
  sd = v_[i] + acc * tau;
  sdd = acc;
}

}  // namespace deltatune
