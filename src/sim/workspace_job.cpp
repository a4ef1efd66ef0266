#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <deltatune/sim/workspace_job.hpp>
#include <stdexcept>

namespace deltatune {

bool WorkspaceJobOptions::IsValid(std::string* why) const {
  std::string m;
  if (!(step >= 5e-4 && step <= 0.1))
    m = fmt::format("step {}: expected a grid step in [0.0005, 0.1] m", step);
  else if (!(level_step >= 1e-3 && level_step <= 0.2))
    m = fmt::format("level_step {}: expected a height step in [0.001, 0.2] m", level_step);
  else if (z && !(std::isfinite(*z) && *z < 0.0))
    m = fmt::format("z {}: expected a height below the base, < 0 m", *z);
  if (why && !m.empty()) *why = m;
  return m.empty();
}

TrajectoryExtent extent_of(const Trajectory& tr) {
  TrajectoryExtent e{1e9, -1e9, 0, 0, tr.max_condition_seen()};
  for (const TrajectorySample& s : tr.samples()) {
    e.z_lo = std::min(e.z_lo, s.x.z());
    e.z_hi = std::max(e.z_hi, s.x.z());
    e.z_mean += s.x.z() / static_cast<double>(tr.size());
    e.radius = std::max(e.radius, std::hypot(s.x.x(), s.x.y()));
  }
  return e;
}

WorkspaceJobResult run_workspace_job(const ProblemSetup& setup, const WorkspaceJobOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("workspace job options: " + why);
  WorkspaceJobResult r;
  const double kmax = setup.problem.trajectory.max_condition;
  const DeltaModel& model = setup.model;
  r.max_condition = kmax;
  r.trajectory = extent_of(setup.trajectory);
  r.z = o.z.value_or(r.trajectory.z_mean);
  r.axis = workspace_axis(model, kmax);
  if (r.axis.reach_lo <= r.axis.reach_hi) {
    for (double zz = std::ceil(r.axis.reach_lo / o.level_step) * o.level_step; zz <= r.axis.reach_hi + 1e-12;
         zz += o.level_step)
      r.levels.push_back(workspace_level(model, zz, kmax));
  }
  r.at_z = workspace_level(model, r.z, kmax);
  r.slice = workspace_slice(model, r.z, o.step, kmax);
  return r;
}

}  // namespace deltatune
