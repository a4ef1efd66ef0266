// `margins`: the sampled-data margins of a gain set on a problem's loop (docs/design.md §11), with the worst loop
// of each margin and, with --report, the Bode, sensitivity and Nyquist figures. Parsing, calling the margins job
// (theorem/margins_job.hpp), printing and exit codes only.
//
// Exit codes: 0 every target met, 1 a target missed (or the loop unstable), 2 bad input, 4 a report not written.
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/json_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/margins_report.hpp>
#include <deltatune/theorem/margins_job.hpp>

#include <cmath>
#include <fmt/format.h>
#include <memory>
#include <optional>
#include <stdexcept>

#include "cli_common.hpp"
#include "report_option.hpp"

namespace deltatune {
namespace {

struct MarginsArgs {
  std::string problem, gains, controller, bounds;
  MarginTargets targets;  // --pm, --gm, --ms, --extra-delay
  bool json = false;
  ReportFlag report;
};

std::string mnum(double v, int prec) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{:.{}g}", v, prec);
}

void print_margins(const MarginsArgs& a, const ProblemSetup& setup, ControllerType type, const MarginsJobResult& r) {
  const MarginAnalysis& m = r.analysis;
  const MarginTargets& t = m.targets;
  fmt::print("Sampled-data margins for problem {} ({}), gains {} ({})\n", setup.problem.name, a.problem, a.gains,
             to_string(type));
  fmt::print("Loop: T = {:.3g} ms, delay {} period(s), velocity {}; J in [{:.4g}, {:.4g}] kg m^2 (beta_1, beta_2)\n",
             1e3 * r.loop.period, r.loop.delay_steps,
             r.loop.backward_difference() ? "by backward difference (encoder)" : "measured",
             r.beta_1, r.beta_2);
  fmt::print("Incremental gains: k_p in [{:.4g}, {:.4g}] N m/rad (operating point {:.4g}), k_d in [{:.4g}, {:.4g}] N m "
             "s/rad (operating point {:.4g}){}\n",
             m.kp_lo, m.kp_hi, m.kp_op, m.kd_lo, m.kd_hi, m.kd_op,
             m.relay ? "; sgn: H has no linear slope (relay)" : "");
  fmt::print("\n{}", report::margins_loops_table(r).to_text());
  fmt::print("\nWorst over the box: PM {} deg at {} rad/s, GM {} dB, M_s {}, delay margin {} ms = {} periods, spectral "
             "radius {} (with {} more period(s): {})\n",
             mnum(m.worst_pm_deg, 4), mnum(m.worst_wc, 4), mnum(m.worst_gm_db, 4), mnum(m.worst_ms, 4),
             mnum(1e3 * m.worst_delay_margin_s, 4), mnum(m.worst_delay_margin_periods, 4),
             mnum(m.worst_spectral_radius, 5), t.extra_delay, mnum(m.worst_spectral_radius_extra, 5));
  fmt::print("Targets: PM >= {:g} deg, GM >= {:g} dB, M_s <= {:g}, stable at delay {} + {}: {}\n", t.pm_deg, t.gm_db,
             t.ms, r.loop.delay_steps, t.extra_delay, m.holds ? "MET" : "MISSED");
  for (const auto& f : m.failures) fmt::print("  missed: {}\n", f);
  if (r.steps.n > 0) {
    fmt::print("\n");
    for (const std::string& line : report::step_response_lines(r.steps)) fmt::print("{}\n", line);
  }
}

int run_margins(const MarginsArgs& a) {
  check_margin_options(a.targets);
  ProblemSetup setup(load_problem(a.problem));
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "margins");
  const double rg = setup.problem.robot.gear_ratio;
  GainsFile gf = load_gains(a.gains, rg);
  const ControllerType type = !a.controller.empty() ? parse_controller_option(a.controller)
                                                    : gf.controller.value_or(ControllerType::npdsmc);
  gf = load_gains_for(a.gains, rg, type);
  std::optional<BoundsFile> bf;
  if (!a.bounds.empty()) bf = load_bounds(a.bounds);
  MarginsJobOptions o;
  o.type = type;
  o.si = gf.si;
  o.targets = a.targets;
  o.bounds_file = bf ? &*bf : nullptr;
  MarginsJobResult r;
  try {
    r = run_margins_job(setup, o);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("{}: {}", setup.problem.path, e.what()));
  }
  if (a.json) {
    fmt::print("{}", json_text(margins_command_json({setup.problem.name, a.problem, a.gains, type}, r)));
  } else {
    print_margins(a, setup, type, r);
  }
  if (!report_dir.empty()) {
    report::MarginsReportInput in;
    in.command_line = command_text({"deltatune margins", a.problem, "--gains " + a.gains,
                                    a.controller.empty() ? "" : "--controller " + a.controller,
                                    a.bounds.empty() ? "" : "--bounds " + a.bounds,
                                    fmt::format("--pm {:g} --gm {:g} --ms {:g} --extra-delay {}", a.targets.pm_deg,
                                                a.targets.gm_db, a.targets.ms, a.targets.extra_delay),
                                    "--report " + report_dir});
    in.problem_name = setup.problem.name;
    in.gains_path = a.gains;
    in.controller = type;
    in.result = &r;
    write_cli_report(report::margins_report(in), report_dir, a.json);
  }
  return r.analysis.holds ? 0 : 1;
}

const bool registered = register_command(32, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<MarginsArgs>();
  auto* c = app.add_subcommand("margins",
                               "Sampled-data margins of a gain set (PM, GM, M_s, delay margin) with the worst loop of "
                               "each; --report draws Bode, |S| and Nyquist; exit 0 met, 1 missed");
  c->add_option("problem", a->problem, "Problem file (YAML)")->required();
  c->add_option("--gains", a->gains, "Gains file (YAML, any units: block)")->required();
  c->add_option("--controller", a->controller, "npdsmc | pdsmc | npd | pd (default: the gains file's controller)");
  c->add_option("--bounds", a->bounds, "Bounds file (from `fit` or `bounds --out`): its beta_1, beta_2 override the "
                                       "estimates");
  c->add_option("--pm", a->targets.pm_deg, "Phase margin target [deg]")->capture_default_str();
  c->add_option("--gm", a->targets.gm_db, "Gain margin target [dB]")->capture_default_str();
  c->add_option("--ms", a->targets.ms, "Peak sensitivity target [-]")->capture_default_str();
  c->add_option("--extra-delay", a->targets.extra_delay, "Periods of delay beyond the plant's that must stay stable")
      ->capture_default_str();
  c->add_flag("--json", a->json, "Print JSON (schema deltatune-margins/1)");
  add_report_option(c, a->report);
  cmds.push_back({c, [a] { return run_margins(*a); }});
});

}  // namespace
}  // namespace deltatune
