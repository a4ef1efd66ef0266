// `deltatune export GAINS --format ros2|json|header`: a gains file for a robot's controller, SI joint side, with
// where it came from and, given the problem (--problem), the certify job's verdict (the one `certify` prints) and the
// sampled-data margins.
#include <fmt/format.h>

#include <deltatune/base/escape.hpp>
#include <deltatune/control/realtime.hpp>
#include <deltatune/io/export_ros2.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/effective_law.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/report/verdict_lines.hpp>
#include <deltatune/theorem/certify.hpp>
#include <deltatune/verdict/verdict.hpp>
#include <optional>
#include <regex>

#include "cli_common.hpp"

namespace deltatune {

namespace {

struct ExportArgs {
  std::string gains, format, name, out, problem, ros2_type, joints;
  std::optional<double> ld;  // none: the gains file's recorded l_d, as certify takes it
  bool require_certified = false;  // a verdict that does not hold exits 1
};

/// What the export says of the gains: where they came from and, with --problem, the loop they were checked for
/// and the certify job's result on it, with certify's defaults (the l_d: --ld, else the one the gains file records,
/// else none and (15) is not checked): `certify PROBLEM --gains GAINS` gives the same verdict.
ExportProvenance provenance_of(const ExportArgs& a, const GainsFile& gf, ControllerType type) {
  ExportProvenance p;
  p.source = a.gains;
  p.note = gf.note;
  std::smatch m;
  if (std::regex_search(gf.note, m, std::regex("seed (\\d+)"))) p.seed = m[1];
  if (a.problem.empty()) return p;
  const ProblemSetup setup(load_problem(a.problem));
  const Scenario& nominal = setup.problem.scenarios.front();
  p.problem = setup.problem.name;
  p.problem_file = a.problem;
  p.period = setup.problem.sim.period;
  p.delay_steps = setup.problem.plant.delay_steps;
  p.delay_kind = to_string(setup.problem.plant.delay_kind);
  p.torque_limit = nominal.plant.torque_limit;
  CertifyOptions o;
  o.controller = type;
  if (a.ld) o.l_d = GivenBound{*a.ld, "--ld"};
  VerdictOptions vo;
  vo.certify = o;
  p.verdict = judge(setup, gf, vo);
  p.effective_law = effective_law(setup, type, gf.si, gf.feedforward);
  return p;
}

// One line each: what the export carries, for the comments of the YAML and the header (raw text here: each
// writer makes them comment text of its own language, as the note, the paths and the problem name are input).
std::vector<std::string> provenance_lines(const ExportProvenance& p, ControllerType type) {
  std::vector<std::string> l;
  l.push_back(fmt::format("source: {} ({} gains, SI joint side: rad, rad/s, N m)", p.source, display_name(type)));
  if (!p.note.empty()) l.push_back("note: " + p.note);
  if (!p.problem) {
    l.push_back("certificate: not checked at export (give --problem to include the verdict and the margins)");
    return l;
  }
  l.push_back(fmt::format("problem: {} ({}); loop: period {} s, delay {} tick(s) ({}), torque limit {} N m", *p.problem,
                          *p.problem_file, p.period, p.delay_steps, p.delay_kind, p.torque_limit));
  const CertifyResult& r = p.verdict->certify;
  const Certificate& c = r.certificate;
  const auto& q = c.inequalities;
  if (r.bounds.l_d)
    l.push_back(
        fmt::format("certificate (15)-(17): {} with l_d {:.4g} N m ({}): margins {:+.4g} {}, {:+.4g} {}, {:+.4g} {}",
                    c.holds ? "holds" : "FAILS", r.bounds.l_d->value, r.bounds.l_d->source, q[0].margin, q[0].unit,
                    q[1].margin, q[1].unit, q[2].margin, q[2].unit));
  else
    l.push_back(
        fmt::format("certificate (15)-(17): NOT CHECKED: l_d unknown (give --ld; the gains file records none): "
                    "margins (16) {:+.4g} {}, (17) {:+.4g} {}",
                    q[1].margin, q[1].unit, q[2].margin, q[2].unit));
  if (const auto& m = c.margins)
    l.push_back(fmt::format(
        "sampled-data margins: worst PM {:.1f} deg, GM {:.2f} dB, M_s {:.3f}, delay margin {:.2f} periods: {}",
        m->worst_pm_deg, m->worst_gm_db, m->worst_ms, m->worst_delay_margin_periods,
        m->holds ? "targets met" : "targets NOT met"));
  for (const std::string& v : report::verdict_lines(*p.verdict)) l.push_back("verdict: " + v);
  for (const std::string& e : effective_law_lines(*p.effective_law)) l.push_back(e);
  return l;
}

// The shortest text that reads back to v exactly, always with a '.' before any exponent ("3.4", "1.0e-05", "2.0"):
// YAML 1.1 parsers (ROS 2's among them) read "1e-05" as a string, and a C++ literal reads both ways.
std::string num(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".ni") != std::string::npos) return s;  // has a '.', or is inf / nan
  const auto e = s.find('e');
  return e == std::string::npos ? s + ".0" : s.insert(e, ".0");
}
std::string header_text(const std::string& name, const GainsFile& gf, ControllerType type, const ExportProvenance& p) {
  std::string s = "// Generated by deltatune export: do not edit. SI joint side (rad, rad/s, N m).\n";
  for (const auto& l : p.lines) s += "// " + cpp_comment(l) + "\n";
  s += fmt::format("#pragma once\n\nnamespace {} {{\n\n", name);
  s += fmt::format("inline constexpr const char* kController = \"{}\";\n", to_string(type));
  s += fmt::format("inline constexpr bool kSwitchingSat = {};  // sat(s / phi) when true, sgn(s) when false\n",
                   gf.si.switching == Switching::sat ? "true" : "false");
  for (int i = 0; i < 12; ++i)
    s += fmt::format("inline constexpr double {} = {};  // {}\n", kGainNames[i], num(gain_value(gf.si, i)),
                     kGainUnits[i]);
  s += fmt::format("inline constexpr double phi = {};  // rad/s, the boundary layer\n", num(gf.si.phi));
  if (p.problem) {
    s += fmt::format("inline constexpr double kPeriod = {};  // s\n", num(p.period));
    s += fmt::format("inline constexpr int kDelaySteps = {};  // ticks\n", p.delay_steps);
    s += fmt::format("inline constexpr double kTorqueLimit = {};  // N m, joint side\n", num(p.torque_limit));
    s += fmt::format(
        "inline constexpr bool kCertified = {};  // (15)-(17) and the margin targets on the problem above\n",
        p.verdict->verdict.holds ? "true" : "false");
  }
  s += fmt::format("\n}}  // namespace {}\n", name);
  return s;
}

/// --controller-name names the ros2 node (a plain YAML key) and the C++ namespace: it must be both, checked as the
/// option is parsed.
std::string checked_controller_name(const std::string& v) {
  std::string why;
  if (!is_cpp_identifier(v, &why) || !is_yaml_plain_key(v, &why))
    throw InputError(
        fmt::format("--controller-name '{}': {} (the name is the ros2 node and the C++ namespace: letters, "
                    "digits and '_', not a keyword)",
                    printable_label(v), why));
  return v;
}

int run_export(const ExportArgs& a) {
  if (a.format != "ros2" && a.format != "json" && a.format != "header")
    throw InputError(fmt::format("--format {}: expected ros2, json or header", a.format));
  check_out_file(a.out, "--out", true);
  if (a.format != "ros2" && (!a.joints.empty() || !a.ros2_type.empty()))
    throw InputError(fmt::format("--joints and --controller-type: for --format ros2 only, not {}", a.format));
  if (a.ld && !(*a.ld >= 0 && *a.ld <= 1e6)) throw InputError(fmt::format("--ld {}: expected 0 to 1e6 N m", *a.ld));
  if (a.ld && a.problem.empty()) throw InputError("--ld: needs --problem (the certificate is checked on a problem)");
  if (a.require_certified && a.problem.empty())
    throw InputError("--require-certified: needs --problem (the verdict is on a problem)");
  // Gains files in motor-side units need the problem's gear ratio.
  const double gear_ratio = a.problem.empty() ? 1.0 : load_problem(a.problem).robot.gear_ratio;
  const GainsFile first = load_gains(a.gains, gear_ratio);
  const GainUnits& u = first.units;
  if (a.problem.empty() &&
      (u.position.rfind("motor", 0) == 0 || u.velocity.rfind("motor", 0) == 0 || u.torque.rfind("motor", 0) == 0))
    throw InputError(fmt::format("{}: units: motor-side units need the robot's gear ratio: give --problem", a.gains));
  const ControllerType type = first.controller.value_or(ControllerType::npdsmc);
  const GainsFile gf = load_gains_for(a.gains, gear_ratio, type);
  (void)RealtimeController(type, gf.si);  // the gains the robot's loop will be built from are valid
  ExportProvenance p = provenance_of(a, gf, type);
  p.lines = provenance_lines(p, type);
  const std::string text =
      a.format == "ros2"   ? ros2_parameters_yaml(ros2_names(a.name, a.ros2_type, a.joints, a.problem), gf, type, p)
      : a.format == "json" ? export_json_text(gf, type, p)
                           : header_text(a.name, gf, type, p);
  if (p.verdict) {  // on stderr: standard output may be the exported file
    fmt::print(stderr, "Verdict on {} ({}):\n", printable_label(a.problem),
               p.verdict->verdict.holds ? "certified" : "not certified");
    for (const std::string& v : report::verdict_lines(*p.verdict)) fmt::print(stderr, "  {}\n", printable_label(v));
  }
  if (a.out.empty() || a.out == "-") {
    fmt::print("{}", text);
  } else {
    write_file_atomic(a.out, text);
    fmt::print(stderr, "Wrote {} ({} format)\n", a.out, a.format);
  }
  return a.require_certified && !p.verdict->verdict.holds ? 1 : 0;
}

const bool registered = register_command(85, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<ExportArgs>();
  auto* e = app.add_subcommand(
      "export", "Write a gains file for a robot's controller: ros2_control parameters, JSON or a C++ header");
  e->add_option("gains", a->gains, "Gains file")->required();
  e->add_option("--format", a->format, "ros2 | json | header")->required();
  a->name = "npdsmc_controller";
  e->add_option_function<std::string>(
      "--controller-name", [a](const std::string& v) { a->name = checked_controller_name(v); },
      "The ros2 node / C++ namespace name (default: npdsmc_controller)");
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
