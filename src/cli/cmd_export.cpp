// `deltatune export GAINS --format ros2|json|header`: a gains file for a robot's controller, SI joint side, with
// where it came from and, given the problem (--problem), the certificate's verdict and the sampled-data margins.
#include <deltatune/base/escape.hpp>
#include <deltatune/control/realtime.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/theorem/margins.hpp>

#include <fmt/format.h>
#include <optional>
#include <regex>

#include "cli_common.hpp"

namespace deltatune {

namespace {

struct ExportArgs {
  std::string gains, format, name, out, problem;
  std::optional<double> ld;  // none: simulated, as certify --simulate does
};

/// What the problem says of these gains: the loop they were certified for and the verdicts.
struct Provenance {
  std::string source, note, seed;  // the gains file, its note, the seed named in the note ("" when none)
  std::optional<std::string> problem, problem_file;
  double period = 0, torque_limit = 0, l_d = 0;
  int delay_steps = 0;
  std::string delay_kind, l_d_source;
  std::optional<Certificate> certificate;
  std::optional<MarginAnalysis> margins;
};

// The simulated l_d of certify --simulate: 1.2 x max ||d(t)|| of (3) over the problem's scenarios.
constexpr double kExportLdSafety = 1.2;

Provenance provenance_of(const ExportArgs& a, const GainsFile& gf, ControllerType type) {
  Provenance p;
  p.source = a.gains;
  p.note = gf.note;
  std::smatch m;
  if (std::regex_search(gf.note, m, std::regex("seed (\\d+)"))) p.seed = m[1];
  if (a.problem.empty()) return p;
  ProblemSetup setup(load_problem(a.problem));
  const Scenario& nominal = setup.problem.scenarios.front();
  p.problem = setup.problem.name;
  p.problem_file = a.problem;
  p.period = setup.problem.sim.period;
  p.delay_steps = setup.problem.plant.delay_steps;
  p.delay_kind = to_string(setup.problem.plant.delay_kind);
  p.torque_limit = nominal.plant.torque_limit;
  TheoremBounds b = estimate_bounds(setup.model, setup.trajectory, BoundsOptions{}, setup.problem.joint_box);
  BoundEstimate ld;
  ld.unit = "N m";
  if (a.ld) {
    ld.value = ld.raw = *a.ld;
    ld.source = "given";
  } else {
    SimOptions so = setup.problem.sim;
    so.feedforward = gf.feedforward;
    const SimulationEvidence ev = collect_evidence(setup.model, setup.trajectory, type, gf.si, setup.problem.scenarios, b, so);
    ld.value = ld.raw = kExportLdSafety * ev.max_d_norm;
    ld.source = "simulated";
  }
  b.l_d = ld;
  p.l_d = ld.value;
  p.l_d_source = ld.source;
  const Gains tg = theorem_gains(type, gf.si);
  p.certificate = check_theorem(tg, b, alpha_traj(setup.trajectory, tg.lambda));
  if (b.beta_1.value > 0 && b.beta_2.value >= b.beta_1.value)
    p.margins = analyse_margins(type, gf.si, b.beta_1.value, b.beta_2.value, sampled_loop_of(setup.problem.plant, p.period),
                                MarginTargets{}, MarginSearch{5});
  return p;
}

// One line each: what the export carries, for the comments of the YAML and the header (raw text here: each
// writer makes them comment text of its own language, as the note, the paths and the problem name are input).
std::vector<std::string> provenance_lines(const Provenance& p, ControllerType type) {
  std::vector<std::string> l;
  l.push_back(fmt::format("source: {} ({} gains, SI joint side: rad, rad/s, N m)", p.source, display_name(type)));
  if (!p.note.empty()) l.push_back("note: " + p.note);
  if (!p.problem) {
    l.push_back("certificate: not checked at export (give --problem to include the verdict and the margins)");
    return l;
  }
  l.push_back(fmt::format("problem: {} ({}); loop: period {} s, delay {} tick(s) ({}), torque limit {} N m", *p.problem,
                          *p.problem_file, p.period, p.delay_steps, p.delay_kind, p.torque_limit));
  const Certificate& c = *p.certificate;
  l.push_back(fmt::format("certificate (15)-(17): {} with l_d {:.4g} N m ({}): margins {:+.4g} {}, {:+.4g} {}, {:+.4g} {}",
                          c.holds ? "holds" : "FAILS", p.l_d, p.l_d_source, c.inequalities[0].margin, c.inequalities[0].unit,
                          c.inequalities[1].margin, c.inequalities[1].unit, c.inequalities[2].margin, c.inequalities[2].unit));
  if (p.margins)
    l.push_back(fmt::format("sampled-data margins: worst PM {:.1f} deg, GM {:.2f} dB, M_s {:.3f}, delay margin {:.2f} periods: {}",
                            p.margins->worst_pm_deg, p.margins->worst_gm_db, p.margins->worst_ms,
                            p.margins->worst_delay_margin_periods, p.margins->holds ? "targets met" : "targets NOT met"));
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
std::string ros2_yaml(const std::string& name, const GainsFile& gf, ControllerType type, const Provenance& p) {
  std::string s = "# deltatune export: ros2_control-style parameters\n";
  for (const auto& l : provenance_lines(p, type)) s += "# " + yaml_comment(l) + "\n";
  s += fmt::format("{}:\n  ros__parameters:\n", name);
  s += fmt::format("    controller: {}\n    switching: {}\n", to_string(type), gf.si.switching == Switching::sat ? "sat" : "sgn");
  s += "    gains:\n";
  for (int i = 0; i < 12; ++i) s += fmt::format("      {}: {}   # {}\n", kGainNames[i], num(gain_value(gf.si, i)), kGainUnits[i]);
  s += fmt::format("    boundary_layer: {}   # phi [rad/s]\n", num(gf.si.phi));
  s += fmt::format("    feedforward: {}\n", to_string(gf.feedforward.kind));
  if (p.problem) {
    s += fmt::format("    period: {}   # s\n    delay_steps: {}   # ticks\n    torque_limit: {}   # N m, joint side\n", num(p.period),
                     p.delay_steps, num(p.torque_limit));
    s += fmt::format("    certified: {}\n", p.certificate->holds && (!p.margins || p.margins->holds) ? "true" : "false");
  }
  s += "    provenance:\n";
  s += fmt::format("      source: {}\n      seed: {}\n      note: {}\n", yaml_quoted(p.source), yaml_quoted(p.seed),
                   yaml_quoted(p.note));
  return s;
}

std::string json_text(const GainsFile& gf, ControllerType type, const Provenance& p) {
  json g = json::object();
  for (int i = 0; i < 12; ++i) g[kGainNames[i]] = gain_value(gf.si, i);
  json j{{"format", "deltatune-gains/1"}, {"controller", to_string(type)},
         {"switching", gf.si.switching == Switching::sat ? "sat" : "sgn"}, {"units", "SI joint side (rad, rad/s, N m)"},
         {"gains", g}, {"boundary_layer", gf.si.phi}, {"feedforward", to_string(gf.feedforward.kind)}};
  json prov{{"source", p.source}, {"note", p.note}, {"seed", p.seed}, {"lines", provenance_lines(p, type)}};
  if (p.problem) {
    j["loop"] = {{"period_s", p.period}, {"delay_steps", p.delay_steps}, {"delay_kind", p.delay_kind}, {"torque_limit_Nm", p.torque_limit}};
    const Certificate& c = *p.certificate;
    prov["problem"] = *p.problem;
    prov["certificate"] = {{"holds", c.holds}, {"l_d", p.l_d}, {"l_d_source", p.l_d_source},
                           {"margins", {c.inequalities[0].margin, c.inequalities[1].margin, c.inequalities[2].margin}}};
    if (p.margins)
      prov["margins"] = {{"worst_pm_deg", p.margins->worst_pm_deg}, {"worst_gm_db", p.margins->worst_gm_db},
                         {"worst_ms", p.margins->worst_ms}, {"delay_margin_periods", p.margins->worst_delay_margin_periods},
                         {"holds", p.margins->holds}};
  }
  j["provenance"] = prov;
  // Invalid UTF-8 in the note or a path becomes U+FFFD (nlohmann's dump would throw on it).
  return j.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

std::string header_text(const std::string& name, const GainsFile& gf, ControllerType type, const Provenance& p) {
  std::string s = "// Generated by deltatune export: do not edit. SI joint side (rad, rad/s, N m).\n";
  for (const auto& l : provenance_lines(p, type)) s += "// " + cpp_comment(l) + "\n";
  s += fmt::format("#pragma once\n\nnamespace {} {{\n\n", name);
  s += fmt::format("inline constexpr const char* kController = \"{}\";\n", to_string(type));
  s += fmt::format("inline constexpr bool kSwitchingSat = {};  // sat(s / phi) when true, sgn(s) when false\n",
                   gf.si.switching == Switching::sat ? "true" : "false");
  for (int i = 0; i < 12; ++i) s += fmt::format("inline constexpr double {} = {};  // {}\n", kGainNames[i], num(gain_value(gf.si, i)), kGainUnits[i]);
  s += fmt::format("inline constexpr double phi = {};  // rad/s, the boundary layer\n", num(gf.si.phi));
  if (p.problem) {
    s += fmt::format("inline constexpr double kPeriod = {};  // s\n", num(p.period));
    s += fmt::format("inline constexpr int kDelaySteps = {};  // ticks\n", p.delay_steps);
    s += fmt::format("inline constexpr double kTorqueLimit = {};  // N m, joint side\n", num(p.torque_limit));
    s += fmt::format("inline constexpr bool kCertified = {};  // (15)-(17) and the margin targets on the problem above\n",
                     p.certificate->holds && (!p.margins || p.margins->holds) ? "true" : "false");
  }
  s += fmt::format("\n}}  // namespace {}\n", name);
  return s;
}

/// --controller-name names the ros2 node (a plain YAML key) and the C++ namespace: it must be both, checked as the
/// option is parsed.
std::string checked_controller_name(const std::string& v) {
  std::string why;
  if (!is_cpp_identifier(v, &why) || !is_yaml_plain_key(v, &why))
    throw InputError(fmt::format("--controller-name '{}': {} (the name is the ros2 node and the C++ namespace: letters, "
                                 "digits and '_', not a keyword)", printable_label(v), why));
  return v;
}

int run_export(const ExportArgs& a) {
  if (a.format != "ros2" && a.format != "json" && a.format != "header")
    throw InputError(fmt::format("--format {}: expected ros2, json or header", a.format));
  check_out_file(a.out, "--out", true);
  if (a.ld && !(*a.ld >= 0 && *a.ld <= 1e6)) throw InputError(fmt::format("--ld {}: expected 0 to 1e6 N m", *a.ld));
  if (a.ld && a.problem.empty()) throw InputError("--ld: needs --problem (the certificate is checked on a problem)");
  // Gains files in motor-side units need the problem's gear ratio.
  const double gear_ratio = a.problem.empty() ? 1.0 : load_problem(a.problem).robot.gear_ratio;
  const GainsFile first = load_gains(a.gains, gear_ratio);
  const GainUnits& u = first.units;
  if (a.problem.empty() && (u.position.rfind("motor", 0) == 0 || u.velocity.rfind("motor", 0) == 0 || u.torque.rfind("motor", 0) == 0))
    throw InputError(fmt::format("{}: units: motor-side units need the robot's gear ratio: give --problem", a.gains));
  const ControllerType type = first.controller.value_or(ControllerType::npdsmc);
  const GainsFile gf = load_gains_for(a.gains, gear_ratio, type);
  (void)RealtimeController(type, gf.si);  // the gains the robot's loop will be built from are valid
  const Provenance p = provenance_of(a, gf, type);
  const std::string text = a.format == "ros2" ? ros2_yaml(a.name, gf, type, p)
                           : a.format == "json" ? json_text(gf, type, p)
                                                : header_text(a.name, gf, type, p);
  if (a.out.empty() || a.out == "-") {
    fmt::print("{}", text);
  } else {
    write_file_atomic(a.out, text);
    fmt::print(stderr, "Wrote {} ({} format)\n", a.out, a.format);
  }
  return 0;
}

const bool registered = register_command(85, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<ExportArgs>();
  auto* e = app.add_subcommand("export", "Write a gains file for a robot's controller: ros2_control parameters, JSON or a C++ header");
  e->add_option("gains", a->gains, "Gains file")->required();
  e->add_option("--format", a->format, "ros2 | json | header")->required();
  a->name = "npdsmc_controller";
  e->add_option_function<std::string>("--controller-name", [a](const std::string& v) { a->name = checked_controller_name(v); },
                                      "The ros2 node / C++ namespace name (default: npdsmc_controller)");
  e->add_option("--out", a->out, "Output file (default, or -: standard output)");
  e->add_option("--problem", a->problem, "Problem file: adds the loop (period, delay, torque limit), the certificate and the margins");
  e->add_option("--ld", a->ld, "l_d [N m] for (15) with --problem (default: simulated, 1.2 x max ||d(t)||, as certify --simulate)");
  cmds.push_back({e, [a] { return run_export(*a); }});
});

}  // namespace

}  // namespace deltatune
