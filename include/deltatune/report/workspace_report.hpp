#pragma once
// The `workspace` command's tables and report: the heights and radii the plate can reach, the condition map of a
// slice with the trajectory drawn on it.

#include <deltatune/report/report.hpp>
#include <deltatune/robot/workspace.hpp>
#include <deltatune/sim/workspace_job.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <string>
#include <vector>

namespace deltatune::report {

struct WorkspaceInput {
  std::string command_line, problem_name, problem_file;
  double max_condition = 10;
  WorkspaceAxis axis;
  std::vector<WorkspaceLevel> levels;
  WorkspaceSlice slice;
  const Trajectory* trajectory = nullptr;  ///< drawn on the slice (its x, y) and marked on the levels (its z range)
  std::string console_text;                ///< the console output, shown in the report
};

/// One row per height: z, cond J on the axis, reach radius, radius with cond J <= max_condition.
TextTable workspace_levels_table(const std::vector<WorkspaceLevel>& levels, double max_condition);

Document workspace_report(const WorkspaceInput& in);

/// The console text of `workspace`: the axis range, the reach table, the slice and the trajectory's extent.
/// `z_given`: the slice's height came from --z (else the trajectory's mean height).
std::string workspace_text(const WorkspaceJobResult& r, const std::string& problem_name,
                           const std::string& problem_file, double step, bool z_given);

}  // namespace deltatune::report
