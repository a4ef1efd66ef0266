// `simulate`: one closed-loop run of the foundation.
#include <fmt/format.h>

#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/sim/experiment.hpp>
#include <filesystem>
#include <memory>

#include "cli_common.hpp"
#include "report_option.hpp"

namespace fs = std::filesystem;
using namespace deltatune;

namespace {

int cmd_simulate(const std::string& problem_path, const std::string& gains_path_in, const std::string& controller,
                 const std::string& scenario_name, const std::string& out_dir, bool as_json,
                 const ReportFlag& report_flag) {
  ProblemSetup setup(load_problem(problem_path));
  const ControllerType type = parse_controller_option(controller);
  const std::string gains_path = gains_path_in.empty() ? default_gains_path(type) : gains_path_in;
  const GainsFile gf = load_gains_for(gains_path, setup.problem.robot.gear_ratio, type);
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  SimOptions opt = setup.problem.sim;
  const std::string report_dir = prepare_report_dir(report_flag, setup.problem.name, "simulate");
  opt.record_trace = !out_dir.empty() || !report_dir.empty();
  opt.feedforward = gf.feedforward;
  if (!out_dir.empty()) check_out_dir(out_dir);
  const SimResult res = simulate(setup.model, setup.trajectory, type, gf.si, sc, opt);

  const json summary = simulate_json({setup.problem.name, problem_path, gains_path, type}, sc, gf.si,
                                     gf.feedforward, opt, res, setup.trajectory.duration());
  if (!out_dir.empty()) {
    write_file_atomic((fs::path(out_dir) / "trace.csv").string(), trace_to_csv(*res.trace));
    write_file_atomic((fs::path(out_dir) / "summary.json").string(), summary.dump(2) + "\n");
  }
  if (as_json) {
    fmt::print("{}\n", summary.dump(2));
  } else {
    fmt::print("{}", report::simulate_text(setup, problem_path, {display_name(type), type, gains_path, gf.si, res,
                                                                 gf.feedforward}, sc, opt));
    if (!out_dir.empty()) fmt::print("Wrote {}/trace.csv and {}/summary.json\n", out_dir, out_dir);
  }
  if (!report_dir.empty()) {
    report::RunReportInput in;
    in.command = "simulate";
    in.command_line =
        command_text({"deltatune simulate", problem_path, gains_path_in.empty() ? "" : "--gains " + gains_path_in,
                      "--controller " + controller, scenario_name.empty() ? "" : "--scenario " + scenario_name,
                      "--report " + report_dir});
    in.setup = &setup;
    in.scenario = sc.name;
    in.runs.push_back({display_name(type), type, gains_path, gf.si, res, gf.feedforward});
    in.notes.push_back(fmt::format("Disturbance seed {}", sc.plant.disturbance.seed));
    in.notes.push_back("Feedforward: " + report::feedforward_line(gf.feedforward));
    write_cli_report(report::run_report(in), report_dir, as_json);
  }
  // A run that does not finish is a failed check (exit 1; its status is in summary.json); a run that finishes
  // with more than 5 % of its steps at the torque limit gets a warning on stderr (the report lists it too).
  if (res.status != SimStatus::ok) {
    fmt::print(stderr, "deltatune simulate: the run did not finish: {} ({})\n", to_string(res.status), res.message);
    return 1;
  }
  if (const std::string w = report::saturation_warning(res.metrics); !w.empty())
    fmt::print(stderr, "deltatune simulate: warning: {}\n", w);
  return 0;
}

struct SimArgs {
  std::string problem, gains, controller = "npdsmc", scenario, out;
  bool json = false;
  ReportFlag report;
};

const bool registered = register_command(10, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<SimArgs>();
  auto* sim = app.add_subcommand("simulate", "One closed-loop run: metrics, and trace.csv + summary.json with --out");
  sim->add_option("problem", a->problem, "Problem file (YAML)")->required();
  sim->add_option("--gains", a->gains, "Gains file (YAML); default: the paper's set for the controller");
  sim->add_option("--controller", a->controller, "npdsmc | npd | pdsmc | pd")->capture_default_str();
  sim->add_option("--scenario", a->scenario, "Scenario name from the problem (default: the first)");
  sim->add_option("--out", a->out, "Output folder for trace.csv and summary.json");
  sim->add_flag("--json", a->json, "Print the summary as JSON");
  add_report_option(sim, a->report);
  cmds.push_back({sim, [a] {
                    return cmd_simulate(a->problem, a->gains, a->controller, a->scenario, a->out, a->json, a->report);
                  }});
});

}  // namespace
