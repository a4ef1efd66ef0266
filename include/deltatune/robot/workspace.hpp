#pragma once
// The workspace of a Delta robot: where the plate can go (inverse kinematics, elbow-out branch, not singular)
// and how well conditioned the Jacobian is there (cond J, the 2-norm condition number the trajectory check uses).

#include <deltatune/robot/delta_model.hpp>

#include <vector>

namespace deltatune {

/// cond J at a plate position; +inf when unreachable or singular.
double workspace_condition(const DeltaModel& model, const Vec3& x);

/// A horizontal slice z = const on a square grid centred on the axis.
struct WorkspaceSlice {
  double z = 0, step = 0, half_width = 0;  ///< [m]
  int n = 0;                               ///< points per side: x_i = -half_width + i step, i < n
  std::vector<double> cond;                ///< n x n, row-major in y then x (index iy n + ix); +inf: not reachable
  double x(int i) const { return -half_width + step * i; }
  double reachable_area = 0;               ///< [m^2] grid cells reachable
  double good_area = 0;                    ///< [m^2] grid cells with cond J <= max_condition
};

/// The slice at height z with the given grid step [m]; half_width by default the robot's horizontal reach
/// R - r + L_A + L_B.
WorkspaceSlice workspace_slice(const DeltaModel& model, double z, double step, double max_condition,
                               double half_width = 0);

/// At one height: how far from the axis the plate can go in every horizontal direction (the radius of the
/// largest centred disc), reachable at all and with cond J <= max_condition; 0 when the axis point itself is not.
struct WorkspaceLevel {
  double z = 0;                 ///< [m]
  double axis_condition = 0;    ///< cond J at (0, 0, z); +inf when unreachable
  double reach_radius = 0;      ///< [m]
  double good_radius = 0;       ///< [m]
};

/// Radii by rays in `directions` directions, each resolved to `resolution` [m] by bisection.
WorkspaceLevel workspace_level(const DeltaModel& model, double z, double max_condition, int directions = 72,
                               double resolution = 1e-4);

/// The heights z (a scan of the axis in steps of dz, refined to `resolution`) where the axis point is reachable
/// and where its cond J <= max_condition: [lo, hi] each, lo > hi when empty.
struct WorkspaceAxis {
  double reach_lo = 1, reach_hi = 0, good_lo = 1, good_hi = 0;  ///< [m]
};
WorkspaceAxis workspace_axis(const DeltaModel& model, double max_condition, double dz = 1e-3, double resolution = 1e-5);

}  // namespace deltatune
