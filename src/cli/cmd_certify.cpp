// `certify`: a gain set checked against the theorem (15)-(17) on a problem (docs/design.md §8, §11). Parsing,
// the certify job (theorem/certify.hpp), printing and exit codes only.
//
// Exit codes: 0 the verdict holds, 1 it fails (an inequality, a margin, with --simulate an assumption or the spec),
// 2 bad input.
// The --json schema is documented in include/deltatune/theorem/certificate.hpp.
#include <fmt/format.h>

#include <cmath>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/certify_text.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certify.hpp>
#include <deltatune/verdict/verdict.hpp>
#include <memory>

#include "cli_common.hpp"
#include "report_option.hpp"
#include "theorem_cli.hpp"

namespace deltatune {
namespace {

void write_certify_report(const VerdictResult& v, const ProblemSetup& setup, const TheoremArgs& a,
                          const std::string& report_dir) {
  const CertifyResult& r = v.certify;
  if (report_dir.empty()) return;
  report::CertifyReportInput in;
  in.command_line = command_text(
      {"deltatune certify", a.problem, "--gains " + a.gains, a.controller.empty() ? "" : "--controller " + a.controller,
       a.bounds.empty() ? "" : "--bounds " + a.bounds,
       a.ld_opt && a.ld_opt->count() ? fmt::format("--ld {}", a.ld) : "",
       a.vm_opt && a.vm_opt->count() ? fmt::format("--vm {}", a.vm) : "", a.simulate ? "--simulate" : "",
       a.falsify_budget > 0 ? fmt::format("--falsify-budget {}", a.falsify_budget) : "",
       a.margins == "off" ? "--margins off" : "", "--report " + report_dir});
  in.setup = &setup;
  in.gains_path = a.gains;
  in.result = &r;
  in.verdict = &v;
  write_cli_report(report::certify_report(in), report_dir, a.json);
}

int run_certify(const TheoremArgs& a) {
  check_out_file(a.out, "--out");
  if (a.falsify_budget < 0 || a.falsify_budget > kMaxFalsifyBudget)
    throw InputError(fmt::format("--falsify-budget {}: expected 0 to {} evaluations", a.falsify_budget,
                                 kMaxFalsifyBudget));
  if (a.falsify_budget > 0 && !a.simulate)
    throw InputError("--falsify-budget: needs --simulate (the search checks the spec part, which is simulated)");
  const ProblemSetup setup(load_problem(a.problem));
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "certify");
  const double rg = setup.problem.robot.gear_ratio;
  const GainsFile first = load_gains(a.gains, rg);
  const ControllerType type =
      !a.controller.empty() ? parse_controller_option(a.controller) : first.controller.value_or(ControllerType::npdsmc);
  const GainsFile gf = load_gains_for(a.gains, rg, type);
  CertifyOptions o = certify_options(a);
  o.controller = type;
  VerdictOptions vo;
  vo.certify = o;
  vo.falsify_budget = a.falsify_budget;
  vo.stop = &stop_requested();
  const VerdictResult v = judge(setup, gf, vo);
  const CertifyResult& r = v.certify;
  if (!cli_cluster().leader()) return 0;  // an MPI worker: rank 0 prints and writes
  const Json j = certificate_json(v, setup, a.problem, gf);
  if (!a.out.empty()) write_file_atomic(a.out, j.dump(2) + "\n");
  if (a.json) {
    fmt::print("{}\n", j.dump(2));
  } else {
    fmt::print("{}", report::certificate_text(v, setup, a.problem, gf));
    for (const std::string& l : effective_law_lines(*v.effective_law)) fmt::print("{}\n", l);
    for (const auto& l : theorem_advice_lines(*v.theorem_advice)) fmt::print("{}\n", l);
    for (const auto& l : margin_advice_lines(r.certificate.margins, v.margin_advice)) fmt::print("{}\n", l);
    if (!a.out.empty()) fmt::print("Wrote {} (JSON certificate)\n", a.out);
  }
  write_certify_report(v, setup, a, report_dir);
  return v.exit_code();
}

const bool registered = register_command(31, [](CLI::App& app, Commands& cmds) {
  auto ac = std::make_shared<TheoremArgs>();
  auto* cer = app.add_subcommand(
      "certify",
      "Check a gain set against the theorem (15)-(17); exit 0 holds, 1 fails, 2 bad input, 4 --out not written");
  add_theorem_options(cer, *ac);
  cer->add_option("--gains", ac->gains, "Gains file (YAML, any units: block)")->required();
  cer->add_option("--controller", ac->controller, "npdsmc | pdsmc | npd | pd (default: the gains file's controller)");
  cer->add_flag("--simulate", ac->simulate,
                "Simulate every scenario: Assumptions 1, 2 and Vdot of (18) along the run, the delay sweep, and the "
                "problem's spec on its named scenarios and Monte Carlo plants");
  cer->add_option("--falsify-budget", ac->falsify_budget,
                  "With --simulate: search the problem's uncertainty set for the spec's worst case with this many "
                  "simulations (0: not searched)")
      ->capture_default_str();
  cer->add_option("--margins", ac->margins, "on | off: the sampled-data margins are part of the verdict")
      ->capture_default_str();
  cer->add_option("--pm", ac->targets.pm_deg, "Phase margin target [deg]")->capture_default_str();
  cer->add_option("--gm", ac->targets.gm_db, "Gain margin target [dB]")->capture_default_str();
  cer->add_option("--ms", ac->targets.ms, "Peak sensitivity target [-]")->capture_default_str();
  cer->add_option("--extra-delay", ac->targets.extra_delay, "Periods of delay beyond the plant's that must stay stable")
      ->capture_default_str();
  cer->add_option("--out", ac->out, "Also write the JSON certificate to this file");
  add_report_option(cer, ac->report);
  cmds.push_back({cer, [ac] { return run_certify(*ac); }});
});

}  // namespace
}  // namespace deltatune
