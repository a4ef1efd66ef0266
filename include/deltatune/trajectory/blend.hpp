#pragma once
// Non-stop paths: a chain of lines whose corners are rounded by circular arcs of a given radius, and the
// time-optimal speed along any such path under a speed cap v_max and a bound a_max on the whole acceleration
// |xddot| = sqrt(sddot^2 + (kappa sdot^2)^2) (tangential and centripetal parts together).

#include <deltatune/robot/delta_model.hpp>

#include <stdexcept>
#include <string>
#include <vector>

namespace deltatune {

/// One piece of a chain: a line, or a circular arc tangent to the lines on either side.
struct ChainPart {
  bool arc = false;
  double s0 = 0, length = 0;           ///< arc length at the start [m], own length [m]
  Vec3 p0 = Vec3::Zero();              ///< line: start point
  Vec3 dir = Vec3::Zero();             ///< line: unit direction
  Vec3 centre = Vec3::Zero();          ///< arc: c + R (cos phi e1 + sin phi e2), phi = sigma / R
  Vec3 e1 = Vec3::Zero(), e2 = Vec3::Zero();
  double radius = 0;                   ///< arc: R [m]
  double curvature() const { return arc ? 1.0 / radius : 0.0; }
};

/// A corner that cannot be rounded: `corner` is the index of its waypoint.
struct BlendError : std::invalid_argument {
  BlendError(int corner_index, const std::string& what) : std::invalid_argument(what), corner(corner_index) {}
  int corner;
};

/// Lines through waypoints with each corner replaced by the arc of radius R tangent to both lines.
class BlendedChain {
 public:
  /// waypoints[0] is the start. Throws std::invalid_argument naming the corner (its waypoint index) when an arc
  /// does not fit (it needs R tan(theta/2) of each adjacent line, at most half of each) or the path reverses.
  BlendedChain(const std::vector<Vec3>& waypoints, double radius);
  double length() const { return length_; }
  const std::vector<ChainPart>& parts() const { return parts_; }
  /// Point and its first two derivatives with respect to arc length sigma (clamped to [0, length]).
  void geometry(double sigma, Vec3& x, Vec3& dx, Vec3& ddx) const;

 private:
  std::vector<ChainPart> parts_;
  double length_ = 0;
};

/// The fastest rest-to-rest motion along a path of known curvature: forward and backward passes in the phase
/// plane (u = sdot^2) on a grid of arc length, each cell at a constant tangential acceleration. Within a cell
/// |sddot| <= sqrt(a_max^2 - (kappa u)^2) at the cell's faster end, so |xddot| <= a_max everywhere.
class SpeedProfile {
 public:
  SpeedProfile() = default;
  /// max_cell: the longest grid cell [m].
  SpeedProfile(const BlendedChain& chain, double v_max, double a_max, double max_cell = 2e-4);
  double duration() const { return t_.empty() ? 0.0 : t_.back(); }
  /// Arc length, speed and tangential acceleration at time t (clamped to [0, duration]).
  void eval(double t, double& s, double& sd, double& sdd) const;

 private:
  std::vector<double> s_, v_, t_;  ///< at the grid nodes
};

}  // namespace deltatune
