#pragma once
// The `workspace` job: where the problem's robot can put the plate with cond J <= the problem's
// trajectory.max_condition (robot/workspace.hpp: the axis range, the reach per height, a slice map), beside where
// the problem's trajectory goes. No printing.

#include <deltatune/robot/workspace.hpp>
#include <deltatune/sim/experiment.hpp>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

struct WorkspaceJobOptions {
  std::optional<double> z;   ///< the slice's height [m], < 0; nullopt: the trajectory's mean height
  double step = 0.005;       ///< the slice's grid step [m], in [0.0005, 0.1]
  double level_step = 0.02;  ///< the reach table's height step [m], in [0.001, 0.2]
  /// *why starts with the key: "step 1: expected ...", "level_step ...", "z ...".
  bool IsValid(std::string* why) const;
};

/// Where the trajectory goes: its height range and mean, its largest distance from the axis, its largest cond J.
struct TrajectoryExtent {
  double z_lo = 0, z_hi = 0, z_mean = 0, radius = 0, max_cond = 0;
};
TrajectoryExtent extent_of(const Trajectory& tr);

struct WorkspaceJobResult {
  double max_condition = 0;  ///< the problem's trajectory.max_condition
  WorkspaceAxis axis;
  std::vector<WorkspaceLevel> levels;  ///< every level_step across the axis's reachable range
  double z = 0;                        ///< the slice's height
  WorkspaceLevel at_z;                 ///< the reach at the slice's height
  WorkspaceSlice slice;
  TrajectoryExtent trajectory;
};

/// Throws std::invalid_argument for invalid options.
WorkspaceJobResult run_workspace_job(const ProblemSetup& setup, const WorkspaceJobOptions& options);

}  // namespace deltatune
