// `workspace`: where the plate of a problem's robot can go, and how well conditioned J is there: the axis range,
// the reach per height, and a condition map of one slice with the trajectory drawn on it.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/workspace_report.hpp>
#include <deltatune/robot/workspace.hpp>
#include <deltatune/sim/experiment.hpp>

#include <cmath>
#include <fmt/format.h>
#include <memory>
#include <optional>

#include "cli_common.hpp"
#include "report_option.hpp"

namespace deltatune {
namespace {

struct WorkspaceArgs {
  std::string problem;
  std::optional<double> z;
  double step = 0.005;
  double level_step = 0.02;
  bool json = false;
  ReportFlag report;
};

struct TrajectoryExtent {
  double z_lo = 0, z_hi = 0, z_mean = 0, radius = 0, max_cond = 0;
};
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

int run_workspace(const WorkspaceArgs& a) {
  if (!(a.step >= 5e-4 && a.step <= 0.1)) throw InputError(fmt::format("--step {}: expected a grid step in [0.0005, 0.1] m", a.step));
  if (!(a.level_step >= 1e-3 && a.level_step <= 0.2))
    throw InputError(fmt::format("--level-step {}: expected a height step in [0.001, 0.2] m", a.level_step));
  if (a.z && !(std::isfinite(*a.z) && *a.z < 0.0)) throw InputError(fmt::format("--z {}: expected a height below the base, < 0 m", *a.z));
  const ProblemSetup setup(load_problem(a.problem));
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "workspace");
  const double kmax = setup.problem.trajectory.max_condition;
  const DeltaModel& model = setup.model;
  const TrajectoryExtent te = extent_of(setup.trajectory);
  const double z = a.z.value_or(te.z_mean);

  const WorkspaceAxis axis = workspace_axis(model, kmax);
  std::vector<WorkspaceLevel> levels;
  if (axis.reach_lo <= axis.reach_hi) {
    // Every level_step from the lowest reachable height up, and the slice's own height.
    for (double zz = std::ceil(axis.reach_lo / a.level_step) * a.level_step; zz <= axis.reach_hi + 1e-12; zz += a.level_step)
      levels.push_back(workspace_level(model, zz, kmax));
  }
  const WorkspaceLevel at_z = workspace_level(model, z, kmax);
  const WorkspaceSlice slice = workspace_slice(model, z, a.step, kmax);

  std::string text = fmt::format("Workspace of the robot of {} ({}): elbow-out inverse kinematics, cond J (2-norm) <= {:g} "
                                 "(trajectory.max_condition)\n",
                                 setup.problem.name, a.problem, kmax);
  if (axis.reach_lo <= axis.reach_hi)
    text += fmt::format("On the axis (x = y = 0): reachable for z in [{:.4f}, {:.4f}] m; cond J <= {:g} for z in [{:.4f}, {:.4f}] m\n",
                        axis.reach_lo, axis.reach_hi, kmax, axis.good_lo, axis.good_hi);
  else
    text += "On the axis (x = y = 0): no reachable height\n";
  text += report::workspace_levels_table(levels, kmax).to_text();
  text += fmt::format("Slice z = {:.4f} m ({}): reachable {:.4f} m^2, cond J <= {:g} on {:.4f} m^2 (grid {:.1f} mm); every point "
                      "within {:.4f} m of the axis is reachable, within {:.4f} m has cond J <= {:g}\n",
                      z, a.z ? "--z" : "the trajectory's mean height", slice.reachable_area, kmax, slice.good_area, 1e3 * a.step,
                      at_z.reach_radius, at_z.good_radius, kmax);
  text += fmt::format("Trajectory: z from {:.4f} to {:.4f} m, at most {:.4f} m from the axis, max cond J {:.3g} along it\n", te.z_lo,
                      te.z_hi, te.radius, te.max_cond);

  if (a.json) {
    const json j = workspace_json(setup.problem.name, kmax, axis, levels, z, slice, at_z,
                                  {te.z_lo, te.z_hi, te.radius, te.max_cond});
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{}", text);
  }
  if (!report_dir.empty()) {
    report::WorkspaceInput in;
    in.command_line = command_text({"deltatune workspace", a.problem, a.z ? fmt::format("--z {}", *a.z) : "", "--report " + report_dir});
    in.problem_name = setup.problem.name;
    in.problem_file = a.problem;
    in.max_condition = kmax;
    in.axis = axis;
    in.levels = levels;
    in.slice = slice;
    in.trajectory = &setup.trajectory;
    in.console_text = text;
    write_cli_report(report::workspace_report(in), report_dir, a.json);
  }
  return 0;
}

const bool registered = register_command(50, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<WorkspaceArgs>();
  auto* c = app.add_subcommand("workspace", "Where the plate can go and cond J there: axis range, reach per height, a slice map");
  c->add_option("problem", a->problem, "Problem file (YAML): its robot, max_condition and trajectory")->required();
  c->add_option("--z", a->z, "Height of the slice [m] (default: the trajectory's mean z)");
  c->add_option("--step", a->step, "Grid step of the slice [m]")->capture_default_str();
  c->add_option("--level-step", a->level_step, "Height step of the reach table [m]")->capture_default_str();
  c->add_flag("--json", a->json, "Print JSON (the slice's cond J grid included; null where unreachable)");
  add_report_option(c, a->report);
  cmds.push_back({c, [a] { return run_workspace(*a); }});
});

}  // namespace
}  // namespace deltatune
