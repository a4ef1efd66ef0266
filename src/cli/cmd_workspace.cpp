// `workspace`: where the plate of a problem's robot can go, and how well conditioned J is there: the axis range,
// the reach per height, and a condition map of one slice with the trajectory drawn on it.
#include <fmt/format.h>

#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/workspace_report.hpp>
#include <deltatune/sim/workspace_job.hpp>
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

int run_workspace(const WorkspaceArgs& a) {
  WorkspaceJobOptions o;
  o.z = a.z;
  o.step = a.step;
  o.level_step = a.level_step;
  std::string why;
  if (!o.IsValid(&why)) throw InputError(option_error(why));
  const ProblemSetup setup(load_problem(a.problem));
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "workspace");
  const WorkspaceJobResult r = run_workspace_job(setup, o);
  const std::string text = report::workspace_text(r, setup.problem.name, a.problem, a.step, a.z.has_value());
  if (a.json) {
    const TrajectoryExtent& te = r.trajectory;
    const json j = workspace_json(setup.problem.name, r.max_condition, r.axis, r.levels, r.z, r.slice, r.at_z,
                                  {te.z_lo, te.z_hi, te.radius, te.max_cond});
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{}", text);
  }
  if (report_dir.empty()) return 0;
  report::WorkspaceInput in;
  in.command_line = command_text(
      {"deltatune workspace", a.problem, a.z ? fmt::format("--z {}", *a.z) : "", "--report " + report_dir});
  in.problem_name = setup.problem.name;
  in.problem_file = a.problem;
  in.max_condition = r.max_condition;
  in.axis = r.axis;
  in.levels = r.levels;
  in.slice = r.slice;
  in.trajectory = &setup.trajectory;
  in.console_text = text;
  write_cli_report(report::workspace_report(in), report_dir, a.json);
  return 0;
}

const bool registered = register_command(50, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<WorkspaceArgs>();
  auto* c = app.add_subcommand("workspace",
                               "Where the plate can go and cond J there: axis range, reach per height, a slice map");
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
