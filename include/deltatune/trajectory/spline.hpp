#pragma once
// C2-continuous interpolants of sampled 3-vectors (positions with their first two derivatives), for paths
// given as samples (a planner's CSV): any sample times, strictly increasing.

#include <deltatune/robot/delta_model.hpp>

#include <optional>
#include <vector>

namespace deltatune {

/// End conditions of a cubic spline: at each end, not-a-knot (nullopt: a continuous third derivative across the
/// second knot) or clamped to the given first derivative p'(t).
struct SplineEnds {
  std::optional<Vec3> begin_slope, end_slope;
};

class SampledPath {
 public:
  /// Cubic spline through (t_i, p_i) with the given end conditions (not-a-knot by default): C2, exact for cubic
  /// polynomials (clamped: for those with that end slope). Needs at least 4 samples.
  static SampledPath cubic(std::vector<double> t, std::vector<Vec3> p, const SplineEnds& ends = {});
  /// Quintic Hermite through positions, velocities and accelerations: C2, each sample reproduced exactly.
  /// Without accelerations (a empty) they are knot_accelerations(t, v). At least 2 samples.
  static SampledPath quintic(std::vector<double> t, std::vector<Vec3> p, std::vector<Vec3> v, std::vector<Vec3> a);

  /// Position and its first two time derivatives at t, clamped to [t_begin, t_end].
  void eval(double t, Vec3& p, Vec3& v, Vec3& a) const;
  /// The derivative at each knot of the not-a-knot spline through v (4 or more samples), of the parabola (3), of
  /// the line (2).
  static std::vector<Vec3> knot_accelerations(const std::vector<double>& t, const std::vector<Vec3>& v);

  /// The speed below which the samples cannot tell an end slope from zero: (r + |Δ⁴p| / 2) / h at the first
  /// (at_end false) or last samples, h the end interval, r the positions' resolution (their written step; 0 for
  /// exact values), Δ⁴p = 24 h⁴ p[t_0..t_4] the fourth difference of the five end samples (none with fewer):
  /// twice the end-slope error |Δ⁴p| / (4h) of a cubic through the four end samples (the not-a-knot end).
  static double end_speed_resolution(const std::vector<double>& t, const std::vector<Vec3>& p, bool at_end, double r);

  double t_begin() const { return t_.front(); }
  double t_end() const { return t_.back(); }
  std::size_t size() const { return t_.size(); }

 private:
  std::size_t interval(double t) const;  ///< i with t_i <= t < t_{i+1}, clamped to [0, n - 2]
  std::vector<double> t_;
  std::vector<Vec3> p_;
  std::vector<Vec3> m_;     ///< cubic: second derivatives at the knots (the moments)
  std::vector<Vec3> v_, a_; ///< quintic: velocities and accelerations at the knots
  bool quintic_ = false;
};

}  // namespace deltatune
