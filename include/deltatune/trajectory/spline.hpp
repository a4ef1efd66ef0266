#pragma once
// C2-continuous interpolants of sampled 3-vectors (positions with their first two derivatives), for paths
// given as samples (a planner's CSV): any sample times, strictly increasing.

#include <deltatune/robot/delta_model.hpp>

#include <vector>

namespace deltatune {

class SampledPath {
 public:
  /// Not-a-knot cubic spline through (t_i, p_i): C2, exact for cubic polynomials. Needs at least 4 samples.
  static SampledPath cubic(std::vector<double> t, std::vector<Vec3> p);
  /// Quintic Hermite through positions, velocities and accelerations: C2, each sample reproduced exactly.
  /// Without accelerations (a empty) they are knot_accelerations(t, v). At least 2 samples.
  static SampledPath quintic(std::vector<double> t, std::vector<Vec3> p, std::vector<Vec3> v, std::vector<Vec3> a);

  /// Position and its first two time derivatives at t, clamped to [t_begin, t_end].
  void eval(double t, Vec3& p, Vec3& v, Vec3& a) const;
  /// The derivative at each knot of the not-a-knot spline through v (4 or more samples), of the parabola (3), of
  /// the line (2).
  static std::vector<Vec3> knot_accelerations(const std::vector<double>& t, const std::vector<Vec3>& v);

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
