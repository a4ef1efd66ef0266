#include <deltatune/robot/workspace.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace deltatune {

double workspace_condition(const DeltaModel& model, const Vec3& x) {
  const double inf = std::numeric_limits<double>::infinity();
  Vec3 q;
  if (inverse_kinematics(model, x, q) != KinStatus::ok) return inf;
  DeltaData d;
  if (compute_kinematics(model, d, q, Vec3::Zero()) != KinStatus::ok) return inf;
  const double c = condition_number(d.J);
  return std::isfinite(c) ? c : inf;
}

namespace {

double horizontal_reach(const DeltaModel& m) { return m.R() - m.r() + m.L_A() + m.L_B(); }

// The largest r in [0, r_max] with ok(r') for all r' <= r along a ray, assuming ok(0): march in steps of `step`
// to the first failure, then bisect that step to `resolution`.
template <class Ok>
double ray_radius(Ok ok, double r_max, double step, double resolution) {
  double good = 0.0;
  for (double r = step; r <= r_max + 1e-12; r += step) {
    if (!ok(r)) {
      double lo = good, hi = r;
      while (hi - lo > resolution) {
        const double mid = 0.5 * (lo + hi);
        (ok(mid) ? lo : hi) = mid;
      }
      return lo;
    }
    good = r;
  }
  return good;
}

}  // namespace

WorkspaceSlice workspace_slice(const DeltaModel& model, double z, double step, double max_condition,
                               double half_width) {
  WorkspaceSlice s;
  s.z = z;
  s.step = step;
  s.half_width = half_width > 0.0 ? half_width : horizontal_reach(model);
  s.n = static_cast<int>(std::floor(2.0 * s.half_width / step + 1e-9)) + 1;
  s.cond.assign(static_cast<std::size_t>(s.n) * static_cast<std::size_t>(s.n), 0.0);
  const double cell = step * step;
  for (int iy = 0; iy < s.n; ++iy)
    for (int ix = 0; ix < s.n; ++ix) {
      const double c = workspace_condition(model, Vec3(s.x(ix), s.x(iy), z));
      s.cond[static_cast<std::size_t>(iy) * static_cast<std::size_t>(s.n) + static_cast<std::size_t>(ix)] = c;
      if (std::isfinite(c)) s.reachable_area += cell;
      if (c <= max_condition) s.good_area += cell;
    }
  return s;
}

WorkspaceLevel workspace_level(const DeltaModel& model, double z, double max_condition, int directions,
                               double resolution) {
  WorkspaceLevel l;
  l.z = z;
  l.axis_condition = workspace_condition(model, Vec3(0, 0, z));
  if (!std::isfinite(l.axis_condition)) return l;
  const double r_max = horizontal_reach(model), step = 2e-3;
  l.reach_radius = l.good_radius = r_max;
  for (int k = 0; k < directions; ++k) {
    const double phi = 2.0 * M_PI * k / directions;
    const Vec3 u(std::cos(phi), std::sin(phi), 0.0);
    auto at = [&](double r) { return workspace_condition(model, Vec3(0, 0, z) + r * u); };
    l.reach_radius =
        std::min(l.reach_radius, ray_radius([&](double r) { return std::isfinite(at(r)); }, r_max, step, resolution));
    if (l.axis_condition <= max_condition)
      l.good_radius = std::min(l.good_radius,
                               ray_radius([&](double r) { return at(r) <= max_condition; }, r_max, step, resolution));
  }
  if (!(l.axis_condition <= max_condition)) l.good_radius = 0.0;
  return l;
}

WorkspaceAxis workspace_axis(const DeltaModel& model, double max_condition, double dz, double resolution) {
  WorkspaceAxis a;
  const double z_lo = -(model.L_A() + model.L_B()) - 0.01;
  // Scan from the lowest conceivable height up to the base plane; refine each end of the two ranges by bisection.
  auto refine = [&](double lo, double hi, auto ok_at_hi) {  // ok changes between lo and hi
    while (hi - lo > resolution) {
      const double mid = 0.5 * (lo + hi);
      (ok_at_hi(mid) ? hi : lo) = mid;
    }
    return hi;
  };
  auto reach = [&](double z) { return std::isfinite(workspace_condition(model, Vec3(0, 0, z))); };
  auto good = [&](double z) { return workspace_condition(model, Vec3(0, 0, z)) <= max_condition; };
  bool prev_r = reach(z_lo), prev_g = good(z_lo);
  for (double z = z_lo + dz; z <= 0.0; z += dz) {
    const bool r = reach(z), g = good(z);
    if (r && !prev_r && a.reach_lo > a.reach_hi) a.reach_lo = refine(z - dz, z, reach);
    if (!r && prev_r) a.reach_hi = refine(z - dz, z, [&](double zz) { return !reach(zz); }) - resolution;
    if (g && !prev_g && a.good_lo > a.good_hi) a.good_lo = refine(z - dz, z, good);
    if (!g && prev_g) a.good_hi = refine(z - dz, z, [&](double zz) { return !good(zz); }) - resolution;
    prev_r = r;
    prev_g = g;
  }
  return a;
}

}  // namespace deltatune
