// `deltatune export GAINS --format ros2|json|header`: a gains file for a robot's controller, SI joint side, with
// where it came from and, given the problem (--problem), the certify job's verdict (the one `certify` prints) and the
// sampled-data margins.
#include <fmt/format.h>

#include <deltatune/base/escape.hpp>
#include <deltatune/io/export_job.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/theorem/advice.hpp>
#include <deltatune/verdict/verdict.hpp>
#include <optional>

#include "cli_common.hpp"

namespace deltatune {

namespace {

struct ExportArgs {
  std::string gains, format, name, out, problem, ros2_type, joints;
  std::optional<double> ld;  // none: the gains file's recorded l_d, as certify takes it
  bool require_certified = false;  // a verdict that does not hold exits 1
};

int run_export(const ExportArgs& a) {
  ExportOptions o;
  o.format = a.format;
  o.name = a.name;
  o.ros2_type = a.ros2_type;
  o.joints = a.joints;
  o.ld = a.ld;
  if (std::string why; !o.IsValid(!a.problem.empty(), &why)) throw InputError(why);
  check_out_file(a.out, "--out", true);
  if (a.require_certified && a.problem.empty())
    throw InputError("--require-certified: needs --problem (the verdict is on a problem)");
  std::optional<ProblemSetup> setup;
  if (!a.problem.empty()) setup.emplace(load_problem(a.problem));
  // Gains files in motor-side units need the problem's gear ratio.
  const double gear_ratio = setup ? setup->problem.robot.gear_ratio : 1.0;
  const ControllerType type = load_gains(a.gains, gear_ratio).controller.value_or(ControllerType::npdsmc);
  const ExportResult r = run_export_job(load_gains_for(a.gains, gear_ratio, type), setup ? &*setup : nullptr, o);
  if (const auto& v = r.provenance.verdict) {  // on stderr: standard output may be the exported file
    fmt::print(stderr, "Verdict on {} ({}):\n", printable_label(a.problem),
               r.certified() ? "certified" : "not certified");
    for (const std::string& line : verdict_lines(*v)) fmt::print(stderr, "  {}\n", printable_label(line));
    if (!r.certified()) {  // what would make it hold, as certify prints it
      if (v->theorem_advice)
        for (const std::string& line : theorem_advice_lines(*v->theorem_advice))
          fmt::print(stderr, "{}\n", printable_label(line));
      for (const std::string& line : margin_advice_lines(v->certify.certificate.margins, v->margin_advice))
        fmt::print(stderr, "{}\n", printable_label(line));
    }
  }
  if (a.out.empty() || a.out == "-") {
    fmt::print("{}", r.text);
  } else {
    write_file_atomic(a.out, r.text);
    fmt::print(stderr, "Wrote {} ({} format)\n", a.out, a.format);
  }
  return a.require_certified && !r.certified() ? 1 : 0;
}

const bool registered = register_command(85, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<ExportArgs>();
  auto* e = app.add_subcommand(
      "export", "Write a gains file for a robot's controller: ros2_control parameters, JSON or a C++ header");
  e->add_option("gains", a->gains, "Gains file")->required();
  e->add_option("--format", a->format, "ros2 | json | header")->required();
  a->name = "npdsmc_controller";
  e->add_option("--controller-name", a->name, "The ros2 node / C++ namespace name (default: npdsmc_controller)");
  e->add_option("--out", a->out, "Output file (default, or -: standard output)");
  e->add_option("--problem", a->problem,
                "Problem file: adds the loop (period, delay, torque limit), the certificate and the margins");
  e->add_option("--ld", a->ld,
                "l_d [N m] for (15) with --problem (default: the l_d the gains file records, as certify takes it)");
  e->add_option("--controller-type", a->ros2_type,
                "ros2: the controller's pluginlib class (default: deltatune_controllers/<Law>Controller)");
  e->add_option("--joints", a->joints,
                "ros2: the 3 joint names, joint 1 first: a,b,c (default: the problem's robot.joint_names)");
  e->add_flag("--require-certified", a->require_certified,
              "With --problem: exit 1 when the verdict does not hold (the file is still written)");
  cmds.push_back({e, [a] { return run_export(*a); }});
});

}  // namespace

}  // namespace deltatune
