#include <deltatune/report/workspace_report.hpp>

#include <cmath>
#include <fmt/format.h>
#include <limits>

namespace deltatune::report {

namespace {
std::string cond_text(double c) { return std::isfinite(c) ? fmt::format("{:.3g}", c) : std::string("unreachable"); }
}  // namespace

TextTable workspace_levels_table(const std::vector<WorkspaceLevel>& levels, double max_condition) {
  TextTable t;
  t.name = "workspace-levels";
  t.caption = fmt::format(
      "Per height: cond J at the axis point, and the radius of the largest disc around the axis that is "
      "reachable, and that keeps cond J <= {:g} (72 directions, 0.1 mm)",
      max_condition);
  t.columns = {{"z [m]", 9, false, "  ", "z_m"},
               {"cond J on axis", 15, false, " ", "axis_condition"},
               {"reach radius [m]", 17, false, " ", "reach_radius_m"},
               {fmt::format("cond<={:g} radius [m]", max_condition), 20, false, " ", "good_radius_m"}};
  for (const WorkspaceLevel& l : levels)
    t.rows.push_back({fmt::format("{:.3f}", l.z), cond_text(l.axis_condition), fmt::format("{:.4f}", l.reach_radius),
                      fmt::format("{:.4f}", l.good_radius)});
  return t;
}

namespace {

Figure slice_figure(const WorkspaceInput& in) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const WorkspaceSlice& s = in.slice;
  Figure f;
  f.name = "workspace-slice";
  f.title = fmt::format("cond J at z = {:.3f} m (blank: unreachable)", s.z);
  f.caption = fmt::format(
      "The 2-norm condition number of J on a {:.1f} mm grid at height z = {:.3f} m, clipped at {:g} "
      "(trajectory.max_condition, the feasibility limit); the trajectory's x, y in black.",
      1e3 * s.step, s.z, 2 * in.max_condition);
  const int cx = f.data.add_column("x_m"), cy = f.data.add_column("y_m"), cc = f.data.add_column("cond_J");
  const int tx = f.data.add_column("trajectory_x_m"), ty = f.data.add_column("trajectory_y_m");
  for (int iy = 0; iy < s.n; ++iy)
    for (int ix = 0; ix < s.n; ++ix) {
      const double c =
          s.cond[static_cast<std::size_t>(iy) * static_cast<std::size_t>(s.n) + static_cast<std::size_t>(ix)];
      if (!std::isfinite(c)) continue;
      f.data.rows.push_back({s.x(ix), s.x(iy), std::min(c, 2 * in.max_condition), nan, nan});
    }
  if (in.trajectory)
    for (const TrajectorySample& p : in.trajectory->samples()) f.data.rows.push_back({nan, nan, nan, p.x.x(), p.x.y()});
  Panel p;
  p.xlabel = "x [m]";
  p.ylabel = "y [m]";
  p.cblabel = "cond J [-]";
  p.cb_min = 1.0;
  p.cb_max = 2 * in.max_condition;
  p.equal_scale = true;
  Series heat{"", "#000000", cx, cy, cc};
  heat.style = SeriesStyle::heatmap;
  heat.point_size = std::clamp(0.9 * 300.0 / std::max(1, s.n), 0.15, 2.0);
  p.series.push_back(heat);
  if (in.trajectory)
    p.series.push_back(Series{"trajectory (x, y)", "#000000", tx, ty, -1, -1, SeriesStyle::lines, 2.0});
  f.panels.push_back(p);
  f.width_px = 820;
  f.height_px = 720;
  return f;
}

Figure levels_figure(const WorkspaceInput& in) {
  Figure f;
  f.name = "workspace-levels";
  f.title = "How far the plate can go from the axis, per height";
  f.caption = fmt::format(
      "Radius of the largest centred disc that is reachable, and that keeps cond J <= {:g}; dashed: the "
      "trajectory's lowest and highest z.",
      in.max_condition);
  const int z = f.data.add_column("z_m"), r = f.data.add_column("reach_radius_m"),
            g = f.data.add_column("good_radius_m");
  for (const WorkspaceLevel& l : in.levels) f.data.rows.push_back({l.z, l.reach_radius, l.good_radius});
  Panel p;
  p.xlabel = "z [m]";
  p.ylabel = "radius [m]";
  p.series.push_back(Series{"reachable", "#1f77b4", z, r, -1, -1, SeriesStyle::lines, 2.0});
  p.series.push_back(
      Series{fmt::format("cond J <= {:g}", in.max_condition), "#d62728", z, g, -1, -1, SeriesStyle::lines, 2.0});
  if (in.trajectory && in.trajectory->size() > 0) {
    double lo = 1e9, hi = -1e9;
    for (const TrajectorySample& s : in.trajectory->samples()) {
      lo = std::min(lo, s.x.z());
      hi = std::max(hi, s.x.z());
    }
    p.lines.push_back(RefLine{"trajectory z range", "#555555", lo, true, 1});
    p.lines.push_back(RefLine{"", "#555555", hi, true, 1});
  }
  f.panels.push_back(p);
  return f;
}

}  // namespace

Document workspace_report(const WorkspaceInput& in) {
  Document d;
  d.title = fmt::format("Workspace of the robot of {}", in.problem_name);
  d.command = in.command_line;
  Section& s = d.add_section("Result");
  s.pre(in.console_text);
  s.figure(slice_figure(in));
  s.figure(levels_figure(in));
  s.table(workspace_levels_table(in.levels, in.max_condition));
  return d;
}

std::string workspace_text(const WorkspaceJobResult& r, const std::string& problem_name,
                           const std::string& problem_file, double step, bool z_given) {
  const double kmax = r.max_condition;
  const WorkspaceAxis& axis = r.axis;
  std::string text = fmt::format("Workspace of the robot of {} ({}): elbow-out inverse kinematics, cond J (2-norm) <= "
                                 "{:g} (trajectory.max_condition)\n", problem_name, problem_file, kmax);
  if (axis.reach_lo <= axis.reach_hi)
    text += fmt::format("On the axis (x = y = 0): reachable for z in [{:.4f}, {:.4f}] m; cond J <= {:g} for z in "
                        "[{:.4f}, {:.4f}] m\n", axis.reach_lo, axis.reach_hi, kmax, axis.good_lo, axis.good_hi);
  else
    text += "On the axis (x = y = 0): no reachable height\n";
  text += workspace_levels_table(r.levels, kmax).to_text();
  text += fmt::format("Slice z = {:.4f} m ({}): reachable {:.4f} m^2, cond J <= {:g} on {:.4f} m^2 (grid {:.1f} mm); "
                      "every point within {:.4f} m of the axis is reachable, within {:.4f} m has cond J <= {:g}\n",
                      r.z, z_given ? "--z" : "the trajectory's mean height", r.slice.reachable_area, kmax,
                      r.slice.good_area, 1e3 * step, r.at_z.reach_radius, r.at_z.good_radius, kmax);
  const TrajectoryExtent& te = r.trajectory;
  text += fmt::format("Trajectory: z from {:.4f} to {:.4f} m, at most {:.4f} m from the axis, max cond J {:.3g} along "
                      "it\n", te.z_lo, te.z_hi, te.radius, te.max_cond);
  return text;
}

}  // namespace deltatune::report
