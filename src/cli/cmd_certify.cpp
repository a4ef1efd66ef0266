// `certify`: a gain set checked against the theorem (15)-(17) on a problem (docs/design.md §8, §11). Parsing,
// the certify job (theorem/certify.hpp), printing and exit codes only.
//
// Exit codes: 0 the verdict holds, 1 it fails (an inequality, a margin, with --simulate an assumption or the spec),
// 2 bad input.
// The --json schema is documented in include/deltatune/theorem/certificate.hpp.
#include <fmt/format.h>

#include <cmath>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/report/verdict_lines.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certify.hpp>
#include <deltatune/verdict/verdict.hpp>
#include <memory>

#include "cli_common.hpp"
#include "report_option.hpp"
#include "theorem_cli.hpp"

namespace deltatune {
namespace {

void print_gains(const Gains& g, const GainsFile& gf, ControllerType type, const Gains& tg) {
  fmt::print(
      "Gains {} (controller {}, file units position {} / velocity {} / torque {}), converted to SI joint side:\n",
      gf.path, to_string(type), gf.units.position, gf.units.velocity, gf.units.torque);
  for (int i = 0; i < 12; ++i)
    fmt::print("  {:<8} {:>12} {:<26}{}", kGainNames[i], num(gain_value(g, i)), kGainUnits[i], i % 3 == 2 ? "\n" : "");
  fmt::print("  switching {}{}\n", to_string(g.switching),
             g.switching == Switching::sat ? fmt::format(", boundary layer phi = {} rad/s", num(g.phi)) : "");
  if (type != ControllerType::npdsmc)
    fmt::print(
        "  The theorem is stated for NPD-SMC; for {} it sees K_pmin = K_pmax = {} N m/rad, K_dmin = K_dmax = {} N m "
        "s/rad, "
        "H = {} N m.\n",
        to_string(type), num(tg.K_pmin), num(tg.K_dmin), num(tg.H));
}

void print_inequality(const InequalityCheck& c) {
  fmt::print("({}) {}    [{}]\n", c.id, c.expression, c.unit);
  fmt::print("     left   {:<20} {:>14}\n", c.lhs_name, num(c.lhs));
  bool first = true;
  for (const auto& [name, v] : c.terms) {
    fmt::print("     {:<6} {:<20} {:>14}\n", first ? "right" : "", name, num(v));
    first = false;
  }
  fmt::print("     {:<6} {:<20} {:>14}{}\n", "", "= right side", num(c.rhs),
             c.checkable ? "" : "   (without l_d: unknown)");
  const char* verdict = c.holds ? "HOLDS" : (c.checkable ? "FAILS" : "NOT CHECKABLE");
  fmt::print("     margin {} {} ({:+.3g} % of the right side)   {}\n", num(c.margin), c.unit, 100.0 * c.relative_margin,
             verdict);
  if (!c.holds) {
    if (!c.suggestion.empty()) fmt::print("     fix:   {}\n", c.suggestion);
    for (std::size_t i = 1; i < c.changes.size(); ++i) {
      const GainChange& g = c.changes[i];
      fmt::print("     or:    {} {} {} {} (now {} {}){}{}\n", g.gain, g.relation, num(g.threshold), g.unit,
                 num(g.current), g.unit, g.valid_alone ? "" : " [not valid alone]",
                 g.note.empty() ? "" : "; " + g.note);
    }
  }
}

void print_samples(const SampleStatistics& st, const Problem& pb) {
  fmt::print(
      "Sampled plants (monte_carlo: count {}, seed {}): {} of {} {}: {:.2f} %, 95 % Wilson interval [{:.2f}, {:.2f}] "
      "%; "
      "RMSE median {} m, 99th percentile {} m, worst {} m\n",
      pb.monte_carlo.count, pb.monte_carlo.seed, st.meeting, st.runs.size(),
      st.has_spec ? "meet the problem's spec" : "finish (the problem has no spec)", 100.0 * st.fraction,
      100.0 * st.ci_lo, 100.0 * st.ci_hi, num(rmse_quantile(st, 0.5), 4), num(rmse_quantile(st, 0.99), 4),
      num(rmse_quantile(st, 1.0), 4));
}

void print_evidence(const SimulationEvidence& ev, const TheoremBounds& b, const SimOptions& so) {
  fmt::print(
      "Simulation evidence: {} scenario(s), {:.3g} ms control period, {} x {} sub-steps; d(t) from (3) exactly, V from "
      "(18), Vdot by central differences\n",
      ev.scenarios.size(), 1e3 * so.period, to_string(so.integrator), so.substeps);
  const std::string ld = b.l_d ? num(b.l_d->value, 4) : std::string("?");
  fmt::print("  {:<18} {:<9} {:>15} {:>4} {:>11} {:>4} {:>9} {:>10} {:>10} {:>12} {:>13} {:>14}\n", "scenario",
             "status", "max|qdot| rad/s", "A1", "max|d| N m", "A2", "Vdot>0 %", "RMSE m", "final m", "RMS|q~| rad",
             "final|q~| rad", "max|q~|inf rad");
  std::size_t sampled = 0, sampled_held = 0;
  const ScenarioEvidence* worst_sampled = nullptr;
  for (const auto& s : ev.scenarios) {
    if (s.sampled) {  // Monte Carlo scenarios: one summary line below (every one is in --json)
      ++sampled;
      sampled_held += s.holds() || (!s.assumption_2 && s.status == SimStatus::ok && s.assumption_1) ? 1 : 0;
      if (!worst_sampled || s.rmse_m > worst_sampled->rmse_m || s.status != SimStatus::ok) worst_sampled = &s;
      continue;
    }
    fmt::print("  {:<18} {:<9} {:>15} {:>4} {:>11} {:>4} {:>9} {:>10} {:>10} {:>12} {:>13} {:>14}\n", s.scenario,
               to_string(s.status), num(s.max_qdot_norm, 4), s.assumption_1 ? "ok" : "FAIL", num(s.max_d_norm, 4),
               s.assumption_2 ? (*s.assumption_2 ? "ok" : "FAIL") : "?", num(100.0 * s.vdot_positive_fraction, 3),
               num(s.rmse_m, 3), num(s.final_error_m, 3), num(s.rms_joint_error_rad, 3),
               num(s.final_joint_error_rad, 3), num(s.max_q_tilde_inf, 3) + (s.inside_region ? "" : "*"));
    if (s.status != SimStatus::ok) fmt::print("  {:<18} {}\n", "", s.message);
  }
  if (sampled > 0)
    fmt::print(
        "  {} sampled (Monte Carlo) scenarios: {} finished with Assumption 1{} holding; the largest RMSE {} m on {} "
        "(each one is in --json)\n",
        sampled, sampled_held, b.l_d ? " and 2" : "", num(worst_sampled->rmse_m, 3), worst_sampled->scenario);
  fmt::print("  Assumption 1 (||qdot|| <= V_m = {} rad/s, {}): max {} rad/s on {} -> {}\n", num(b.V_m.value, 4),
             b.V_m.source, num(ev.max_qdot_norm, 4), ev.max_qdot_scenario, ev.assumption_1 ? "holds" : "VIOLATED");
  fmt::print("  Assumption 2 (||d|| <= l_d = {} N m{}): max {} N m on {} -> {}\n", ld,
             b.l_d ? ", " + b.l_d->source : std::string(", unknown"), num(ev.max_d_norm, 4), ev.max_d_scenario,
             ev.assumption_2 ? (*ev.assumption_2 ? "holds" : "VIOLATED") : "not checkable (l_d unknown)");
  if (!ev.all_finished) fmt::print("  At least one run did not finish (see status): the motion itself failed.\n");
  if (!ev.inside_region)
    fmt::print("  * q left the region the bounds were estimated over ({}): the bounds do not cover the whole motion.\n",
               b.region == Region::tube ? fmt::format("tracking error above the tube margin {} rad", num(b.tube_margin))
                                        : std::string("outside region.box"));
}

// A margin figure: +-inf means "no such crossing below the Nyquist frequency".
std::string mnum(double v, int prec = 4) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return num(v, prec);
}

std::string loop_text(const SampledLoop& l, DelayKind kind) {
  return fmt::format("T = {:.3g} ms, delay {} period(s) ({} kind), velocity {}", 1e3 * l.period, l.delay,
                     to_string(kind), l.backward_difference ? "by backward difference (encoder)" : "measured");
}

void print_margins(const MarginAnalysis& m, DelayKind kind) {
  const MarginTargets& t = m.targets;
  fmt::print("Sampled-data margins of the linearised loop: {}; J in [{}, {}] kg m^2 (beta_1, beta_2)\n",
             loop_text(m.loop, kind), num(m.J_lo, 4), num(m.J_hi, 4));
  fmt::print(
      "  incremental gains: k_p in [{}, {}] N m/rad (operating point {}), k_d in [{}, {}] N m s/rad (operating "
      "point {}){}\n",
      num(m.kp_lo, 4), num(m.kp_hi, 4), num(m.kp_op, 4), num(m.kd_lo, 4), num(m.kd_hi, 4), num(m.kd_op, 4),
      m.relay ? "; sgn: H has no linear slope (relay, chattering predicted below)" : "");
  fmt::print("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", "loop", "J kg m^2",
             "k_p", "k_d", "GM dB", "PM deg", "w_c rad/s", "DM ms", "DM per.", "M_s", "disk", "rho",
             "rho+" + std::to_string(t.extra_delay));
  auto row = [&](const std::string& name, const LoopMargins& l) {
    fmt::print("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", name, num(l.J, 4),
               num(l.k_p, 4), num(l.k_d, 4), mnum(l.gm_db, 3), num(l.pm_deg, 3), num(l.wc, 4),
               num(1e3 * l.delay_margin_s, 3), num(l.delay_margin_periods, 3), num(l.ms, 3), mnum(l.disk_alpha, 3),
               num(l.spectral_radius, 4), num(l.spectral_radius_extra, 4));
  };
  for (const LoopMargins& l : m.operating_point) row("operating", l);
  row("binding", m.where);
  fmt::print("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", "worst of box", "",
             "", "", mnum(m.worst_gm_db, 3), num(m.worst_pm_deg, 3), num(m.worst_wc, 4),
             num(1e3 * m.worst_delay_margin_s, 3), num(m.worst_delay_margin_periods, 3), num(m.worst_ms, 3),
             mnum(m.worst_disk_alpha, 3), num(m.worst_spectral_radius, 4), num(m.worst_spectral_radius_extra, 4));
  fmt::print(
      "  (worst of box: each figure's worst over the J x k_p x k_d box, its corners and a grid; binding: the loop of "
      "the figure with the least margin, {})\n",
      m.binding);
  if (std::isfinite(m.where.disk_alpha) && m.where.disk_alpha < 2)
    fmt::print("  disk margin {} at the binding loop: gains x[{}, {}] or phase +-{} deg together, guaranteed\n",
               num(m.where.disk_alpha, 3), num(m.where.disk_gain_lo, 3), num(m.where.disk_gain_hi, 3),
               num(m.where.disk_phase_deg, 3));
  if (m.chatter) {
    if (m.chatter->predicted)
      fmt::print(
          "  sgn chattering predicted (describing function 4H/(pi a), J = {} kg m^2): {} Hz, |s| amplitude {} rad/s, "
          "|q~| {} rad, relay torque chattering index {} N m per step\n",
          num(std::sqrt(m.J_lo * m.J_hi), 4), num(m.chatter->frequency_hz, 4), num(m.chatter->amplitude_s, 3),
          num(m.chatter->amplitude_q, 3), num(m.chatter->torque_index, 3));
    else
      fmt::print(
          "  sgn chattering: the relay loop never reaches -180 deg below the Nyquist frequency (no limit cycle "
          "predicted)\n");
  }
  fmt::print("  targets: PM >= {} deg, GM >= {} dB, M_s <= {}, stable at delay {} + {}: {}\n", num(t.pm_deg),
             num(t.gm_db), num(t.ms), m.loop.delay, t.extra_delay, m.holds ? "MET" : "MISSED");
  for (const auto& f : m.failures) fmt::print("    missed: {}\n", f);
}

void print_delay_sweep(const DelaySweep& sw, const MarginAnalysis& m) {
  fmt::print(
      "Delay sweep (nonlinear simulation, each scenario's delay raised one period at a time; an event is RMSE "
      "doubled, a step at the torque limit, or a run that does not finish):\n");
  fmt::print(
      "  predicted first unstable delay {} periods (worst-case delay margin {} periods beyond {}); required: no "
      "event up to delay {}\n",
      sw.predicted_first_unstable, num(m.worst_delay_margin_periods, 3), m.loop.delay, sw.required_delay);
  std::size_t sampled = 0, sampled_events = 0;
  for (const auto& s : sw.scenarios) {
    if (s.sampled) {
      ++sampled;
      sampled_events += s.first_event_delay >= 0 && s.first_event_delay <= sw.required_delay ? 1 : 0;
      continue;
    }
    std::string curve;
    for (std::size_t i = 0; i < s.delays.size(); ++i)
      curve +=
          fmt::format("{}d={}: {} mm", i ? ", " : "", s.delays[i],
                      s.status[i] == SimStatus::ok ? num(1e3 * s.rmse[i], 3) : std::string(to_string(s.status[i])));
    fmt::print("  {:<18} {}  -> {}\n", s.scenario, curve,
               s.first_event_delay < 0 ? std::string("no event")
                                       : fmt::format("{} at delay {}", s.event, s.first_event_delay));
  }
  if (sampled > 0)
    fmt::print("  {} sampled (Monte Carlo) scenarios: {} with an event at or below delay {} (each one is in --json)\n",
               sampled, sampled_events, sw.required_delay);
  fmt::print("  -> {}\n", sw.holds ? "every scenario holds up to the required delay"
                                   : "FAILS: an event at or below the required delay");
}

/// The console certificate: gains, bounds, each inequality, the summary, margins, evidence, verdict and notes.
void print_certificate(const VerdictResult& v, const ProblemSetup& setup, const TheoremArgs& a, const GainsFile& gf) {
  const CertifyResult& r = v.certify;
  const Certificate& cert = r.certificate;
  fmt::print("Certificate of the NPD-SMC stability theorem (15)-(17) for problem {} ({})\n", setup.problem.name,
             a.problem);
  fmt::print("Trajectory {:.3f} s, {} samples at {:.3g} ms\n\n", setup.trajectory.duration(), setup.trajectory.size(),
             1e3 * setup.trajectory.period());
  print_gains(gf.si, gf, r.controller, r.theorem_gains);
  fmt::print("\n");
  print_bounds(r.bounds, cert.alpha_traj, r.alpha_t, r.theorem_gains.lambda);
  fmt::print("l_d source: {}\n", r.l_d_text);
  fmt::print("\n");
  Certificate in_file_units = cert;  // the fixes in the gains file's own units (the JSON keeps SI)
  express_changes_in(in_file_units, gf.units);
  for (const auto& c : in_file_units.inequalities) print_inequality(c);
  fmt::print("\nSummary of (15)-(17):\n{}", report::certify_inequalities_table(cert).to_text());
  if (cert.margins) {
    fmt::print("\n");
    print_margins(*cert.margins, setup.problem.plant.delay_kind);
  }
  if (cert.assumptions) {
    fmt::print("\n");
    print_evidence(*cert.assumptions, r.bounds, setup.problem.sim);
  }
  if (r.samples) print_samples(*r.samples, setup.problem);
  if (cert.delay_sweep) {
    fmt::print("\n");
    print_delay_sweep(*cert.delay_sweep, *cert.margins);
  }
  fmt::print("\nVerdict, part by part:\n");
  const std::vector<std::string> lines = report::verdict_lines(v);
  for (std::size_t i = 0; i + 1 < lines.size(); ++i) fmt::print("  {}\n", lines[i]);
  fmt::print("{}\n", lines.back());
  fmt::print("Notes:\n");
  for (const auto& n : r.notes) fmt::print("  - {}\n", n);
}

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
    print_certificate(v, setup, a, gf);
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
