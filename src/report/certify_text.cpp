// The text `certify` and `bounds` print (report/certify_text.hpp).
#include <deltatune/report/certify_text.hpp>

#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <fmt/format.h>

#include <cmath>
#include <string>
#include <vector>

namespace deltatune::report {

namespace {

std::string qtext(const Vec3& q) { return fmt::format("({:.4f}, {:.4f}, {:.4f}) rad", q[0], q[1], q[2]); }

std::string region_text(const TheoremBounds& b) {
  if (b.region == Region::tube)
    return fmt::format("tube around q_d(t), margin {} rad (inf-norm); joints span {} to {}", num(b.tube_margin),
                       qtext(b.region_lo), qtext(b.region_hi));
  return fmt::format("joint box region.box from {} to {}", qtext(b.box->lo), qtext(b.box->hi));
}

void print_bounds(std::string& out, const TheoremBounds& b, std::optional<double> alpha, double alpha_t,
                  std::optional<double> lambda) {
  out += fmt::format("Region: {}\n", region_text(b));
  out += fmt::format(
      "Bounds (SI, joint side). Safety factor {} multiplies every upper bound and divides beta_1; not alpha_traj.\n",
      num(b.safety));
  out += fmt::format("  {:<10} {:>13}  {:<11} {:<10} {:>6}  {}\n", "bound", "value", "unit", "source", "safety",
             "where found / how");
  for_each_bound(b, [&out](const char* name, const BoundEstimate* e) {
    if (!e) {
      out += fmt::format("  {:<10} {:>13}  {:<11} {:<10} {:>6}  not estimable from the model: {}\n", name, "unknown",
                         "N m", "-", "-", kUnknownLdHint);
      return;
    }
    std::string where;
    if (e->has_argmax) {
      where = fmt::format("q = {}", qtext(e->argmax_q));
      if (e->argmax_t >= 0) where += fmt::format(", t = {:.3f} s", e->argmax_t);
    }
    out += fmt::format("  {:<10} {:>13}  {:<11} {:<10} {:>6}  {}\n", name, num(e->value), e->unit, e->source,
                       num(e->safety, 3), where);
    out += fmt::format("  {:<10} {:>13}  {}{}\n", "", "", e->method,
               e->samples > 0 ? fmt::format(" [{} evaluations]", e->samples) : "");
  });
  if (alpha)
    out += fmt::format(
        "  {:<10} {:>13}  {:<11} {:<10} {:>6}  max ||qddot_d + lambda qdot_d|| over the trajectory samples, "
        "lambda = {} 1/s, t = {:.3f} s\n",
        "alpha_traj", num(*alpha), "rad/s^2", "estimated", "1", num(*lambda), alpha_t);
  else
    out += fmt::format("  {:<10} {:>13}  {:<11} {:<10} {:>6}  depends on lambda: give --gains FILE or --lambda VALUE\n",
               "alpha_traj", "n/a", "rad/s^2", "-", "-");
  for (const auto& n : b.notes) out += fmt::format("  note: {}\n", n);
}

void print_gains(std::string& out, const Gains& g, const GainsFile& gf, ControllerType type, const Gains& tg) {
  out += fmt::format(
      "Gains {} (controller {}, file units position {} / velocity {} / torque {}), converted to SI joint side:\n",
      gf.path, to_string(type), gf.units.position, gf.units.velocity, gf.units.torque);
  for (int i = 0; i < 12; ++i)
    out += fmt::format("  {:<8} {:>12} {:<26}{}", kGainNames[i], num(gain_value(g, i)), kGainUnits[i],
                       i % 3 == 2 ? "\n" : "");
  out += fmt::format("  switching {}{}\n", to_string(g.switching),
             g.switching == Switching::sat ? fmt::format(", boundary layer phi = {} rad/s", num(g.phi)) : "");
  if (type != ControllerType::npdsmc)
    out += fmt::format(
        "  The theorem is stated for NPD-SMC; for {} it sees K_pmin = K_pmax = {} N m/rad, K_dmin = K_dmax = {} N m "
        "s/rad, "
        "H = {} N m.\n",
        to_string(type), num(tg.K_pmin), num(tg.K_dmin), num(tg.H));
}

void print_inequality(std::string& out, const InequalityCheck& c) {
  out += fmt::format("({}) {}    [{}]\n", c.id, c.expression, c.unit);
  out += fmt::format("     left   {:<20} {:>14}\n", c.lhs_name, num(c.lhs));
  bool first = true;
  for (const auto& [name, v] : c.terms) {
    out += fmt::format("     {:<6} {:<20} {:>14}\n", first ? "right" : "", name, num(v));
    first = false;
  }
  out += fmt::format("     {:<6} {:<20} {:>14}{}\n", "", "= right side", num(c.rhs),
             c.checkable ? "" : "   (without l_d: unknown)");
  const char* verdict = c.holds ? "HOLDS" : (c.checkable ? "FAILS" : "NOT CHECKABLE");
  out += fmt::format("     margin {} {} ({:+.3g} % of the right side)   {}\n", num(c.margin), c.unit,
                     100.0 * c.relative_margin, verdict);
  if (!c.holds) {
    if (!c.suggestion.empty()) out += fmt::format("     fix:   {}\n", c.suggestion);
    for (std::size_t i = 1; i < c.changes.size(); ++i) {
      const GainChange& g = c.changes[i];
      out += fmt::format("     or:    {} {} {} {} (now {} {}){}{}\n", g.gain, g.relation, num(g.threshold), g.unit,
                 num(g.current), g.unit, g.valid_alone ? "" : " [not valid alone]",
                 g.note.empty() ? "" : "; " + g.note);
    }
  }
}

void print_samples(std::string& out, const SampleStatistics& st, const Problem& pb) {
  out += fmt::format(
      "Sampled plants (monte_carlo: count {}, seed {}): {} of {} {}: {:.2f} %, 95 % Wilson interval [{:.2f}, {:.2f}] "
      "%; "
      "RMSE median {} mm, 99th percentile {} mm, worst {} mm\n",
      pb.monte_carlo.count, pb.monte_carlo.seed, st.meeting, st.runs.size(),
      st.has_spec ? "meet the problem's spec" : "finish (the problem has no spec)", 100.0 * st.fraction,
      100.0 * st.ci_lo, 100.0 * st.ci_hi, num(1e3 * rmse_quantile(st, 0.5), 4), num(1e3 * rmse_quantile(st, 0.99), 4),
      num(1e3 * rmse_quantile(st, 1.0), 4));
}

void print_evidence(std::string& out, const SimulationEvidence& ev, const TheoremBounds& b, const Problem& pb) {
  const SimOptions& so = pb.sim;
  out += fmt::format(
      "Simulation evidence: {} scenario(s), {:.3g} ms control period, {} x {} sub-steps; d(t) from (3) exactly, V from "
      "(18), Vdot by central differences\n",
      ev.scenarios.size(), 1e3 * pb.period(), to_string(so.integrator), so.substeps);
  const std::string ld = b.l_d ? num(b.l_d->value, 4) : std::string("?");
  out += fmt::format("  {:<18} {:<9} {:>15} {:>4} {:>11} {:>4} {:>9} {:>10} {:>10} {:>12} {:>13} {:>14}\n", "scenario",
             "status", "max|qdot| rad/s", "A1", "max|d| N m", "A2", "Vdot>0 %", "RMSE mm", "final mm", "RMS|q~| rad",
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
    out +=
        fmt::format("  {:<18} {:<9} {:>15} {:>4} {:>11} {:>4} {:>9} {:>10} {:>10} {:>12} {:>13} {:>14}\n", s.scenario,
                    to_string(s.status), num(s.max_qdot_norm, 4), s.assumption_1 ? "ok" : "FAIL", num(s.max_d_norm, 4),
                    s.assumption_2 ? (*s.assumption_2 ? "ok" : "FAIL") : "?", num(100.0 * s.vdot_positive_fraction, 3),
                    num(1e3 * s.rmse_m, 3), num(1e3 * s.final_error_m, 3), num(s.rms_joint_error_rad, 3),
                    num(s.final_joint_error_rad, 3), num(s.max_q_tilde_inf, 3) + (s.inside_region ? "" : "*"));
    if (s.status != SimStatus::ok) out += fmt::format("  {:<18} {}\n", "", s.message);
  }
  if (sampled > 0)
    out += fmt::format(
        "  {} sampled (Monte Carlo) scenarios: {} finished with Assumption 1{} holding; the largest RMSE {} mm on {} "
        "(each one is in --json)\n",
        sampled, sampled_held, b.l_d ? " and 2" : "", num(1e3 * worst_sampled->rmse_m, 3), worst_sampled->scenario);
  out += fmt::format("  Assumption 1 (||qdot|| <= V_m = {} rad/s, {}): max {} rad/s on {} -> {}\n", num(b.V_m.value, 4),
             b.V_m.source, num(ev.max_qdot_norm, 4), ev.max_qdot_scenario, ev.assumption_1 ? "holds" : "VIOLATED");
  out += fmt::format("  Assumption 2 (||d|| <= l_d = {} N m{}): max {} N m on {} -> {}\n", ld,
             b.l_d ? ", " + b.l_d->source : std::string(", unknown"), num(ev.max_d_norm, 4), ev.max_d_scenario,
             ev.assumption_2 ? (*ev.assumption_2 ? "holds" : "VIOLATED") : "not checkable (l_d unknown)");
  if (!ev.all_finished)
    out += fmt::format("  At least one run did not finish (see status): the motion itself failed.\n");
  if (!ev.inside_region)
    out += fmt::format(
        "  * q left the region the bounds were estimated over ({}): the bounds do not cover the whole motion.\n",
        b.region == Region::tube ? fmt::format("tracking error above the tube margin {} rad", num(b.tube_margin))
                                 : std::string("outside region.box"));
}

// A margin figure: +-inf means "no such crossing below the Nyquist frequency".
std::string mnum(double v, int prec = 4) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return num(v, prec);
}

std::string loop_text(const LoopOptions& l) {
  return fmt::format("T = {:.3g} ms, delay {} period(s) ({} kind), velocity {}", 1e3 * l.period, l.delay_steps,
                     to_string(l.delay_kind),
                     l.backward_difference() ? "by backward difference (encoder)" : "measured");
}

void print_margins(std::string& out, const MarginAnalysis& m) {
  const MarginTargets& t = m.targets;
  out += fmt::format("Sampled-data margins of the linearised loop: {}; J in [{}, {}] kg m^2 (beta_1, beta_2)\n",
             loop_text(m.loop), num(m.J_lo, 4), num(m.J_hi, 4));
  out += fmt::format(
      "  incremental gains: k_p in [{}, {}] N m/rad (operating point {}), k_d in [{}, {}] N m s/rad (operating "
      "point {}){}\n",
      num(m.kp_lo, 4), num(m.kp_hi, 4), num(m.kp_op, 4), num(m.kd_lo, 4), num(m.kd_hi, 4), num(m.kd_op, 4),
      m.relay ? "; sgn: H has no linear slope (relay, chattering predicted below)" : "");
  out += fmt::format("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", "loop",
                     "J kg m^2", "k_p", "k_d", "GM dB", "PM deg", "w_c rad/s", "DM ms", "DM per.", "M_s", "disk", "rho",
                     "rho+" + std::to_string(t.extra_delay));
  auto row = [&](const std::string& name, const LoopMargins& l) {
    out += fmt::format("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", name,
                       num(l.J, 4), num(l.k_p, 4), num(l.k_d, 4), mnum(l.gm_db, 3), num(l.pm_deg, 3), num(l.wc, 4),
                       num(1e3 * l.delay_margin_s, 3), num(l.delay_margin_periods, 3), num(l.ms, 3),
                       mnum(l.disk_alpha, 3), num(l.spectral_radius, 4), num(l.spectral_radius_extra, 4));
  };
  for (const LoopMargins& l : m.operating_point) row("operating", l);
  row("binding", m.where);
  out +=
      fmt::format("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", "worst of box",
                  "", "", "", mnum(m.worst_gm_db, 3), num(m.worst_pm_deg, 3), num(m.worst_wc, 4),
                  num(1e3 * m.worst_delay_margin_s, 3), num(m.worst_delay_margin_periods, 3), num(m.worst_ms, 3),
                  mnum(m.worst_disk_alpha, 3), num(m.worst_spectral_radius, 4), num(m.worst_spectral_radius_extra, 4));
  out += fmt::format(
      "  (worst of box: each figure's worst over the J x k_p x k_d box, its corners and a grid; binding: the loop of "
      "the figure with the least margin, {})\n",
      m.binding);
  if (std::isfinite(m.where.disk_alpha) && m.where.disk_alpha < 2)
    out += fmt::format("  disk margin {} at the binding loop: gains x[{}, {}] or phase +-{} deg together, guaranteed\n",
               num(m.where.disk_alpha, 3), num(m.where.disk_gain_lo, 3), num(m.where.disk_gain_hi, 3),
               num(m.where.disk_phase_deg, 3));
  if (m.chatter) {
    if (m.chatter->predicted)
      out += fmt::format(
          "  sgn chattering predicted (describing function 4H/(pi a), J = {} kg m^2): {} Hz, |s| amplitude {} rad/s, "
          "|q~| {} rad, relay torque chattering index {} N m per step\n",
          num(std::sqrt(m.J_lo * m.J_hi), 4), num(m.chatter->frequency_hz, 4), num(m.chatter->amplitude_s, 3),
          num(m.chatter->amplitude_q, 3), num(m.chatter->torque_index, 3));
    else
      out += fmt::format(
          "  sgn chattering: the relay loop never reaches -180 deg below the Nyquist frequency (no limit cycle "
          "predicted)\n");
  }
  out += fmt::format("  targets: PM >= {} deg, GM >= {} dB, M_s <= {}, stable at delay {} + {}: {}\n", num(t.pm_deg),
             num(t.gm_db), num(t.ms), m.loop.delay_steps, t.extra_delay, m.holds ? "MET" : "MISSED");
  for (const auto& f : m.failures) out += fmt::format("    missed: {}\n", f);
}

void print_delay_sweep(std::string& out, const DelaySweep& sw, const MarginAnalysis& m) {
  out += fmt::format(
      "Delay sweep (nonlinear simulation, each scenario's delay raised one period at a time; an event is RMSE "
      "doubled, a step at the torque limit, or a run that does not finish):\n");
  out += fmt::format(
      "  predicted first unstable delay {} periods (worst-case delay margin {} periods beyond {}); required: no "
      "event up to delay {}\n",
      sw.predicted_first_unstable, num(m.worst_delay_margin_periods, 3), m.loop.delay_steps, sw.required_delay);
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
    out += fmt::format("  {:<18} {}  -> {}\n", s.scenario, curve,
               s.first_event_delay < 0 ? std::string("no event")
                                       : fmt::format("{} at delay {}", s.event, s.first_event_delay));
  }
  if (sampled > 0)
    out += fmt::format(
        "  {} sampled (Monte Carlo) scenarios: {} with an event at or below delay {} (each one is in --json)\n",
        sampled, sampled_events, sw.required_delay);
  out += fmt::format("  -> {}\n", sw.holds ? "every scenario holds up to the required delay"
                                   : "FAILS: an event at or below the required delay");
}

/// The console certificate: gains, bounds, each inequality, the summary, margins, evidence, verdict and notes.
void print_certificate(std::string& out, const VerdictResult& v, const ProblemSetup& setup,
                       const std::string& problem_file, const GainsFile& gf) {
  const CertifyResult& r = v.certify;
  const Certificate& cert = r.certificate;
  out += fmt::format("Certificate of the NPD-SMC stability theorem (15)-(17) for problem {} ({})\n", setup.problem.name,
             problem_file);
  out += fmt::format("Trajectory {:.3f} s, {} samples at {:.3g} ms\n\n", setup.trajectory.duration(),
                     setup.trajectory.size(), 1e3 * setup.trajectory.period());
  print_gains(out, gf.si, gf, r.controller, r.theorem_gains);
  out += fmt::format("\n");
  print_bounds(out, r.bounds, cert.alpha_traj, r.alpha_t, r.theorem_gains.lambda);
  out += fmt::format("l_d source: {}\n", r.l_d_text);
  out += fmt::format("\n");
  Certificate in_file_units = cert;  // the fixes in the gains file's own units (the JSON keeps SI)
  express_changes_in(in_file_units, gf.units);
  for (const auto& c : in_file_units.inequalities) print_inequality(out, c);
  out += fmt::format("\nSummary of (15)-(17):\n{}", certify_inequalities_table(cert).to_text());
  if (cert.margins) {
    out += fmt::format("\n");
    print_margins(out, *cert.margins);
  }
  if (cert.assumptions) {
    out += fmt::format("\n");
    print_evidence(out, *cert.assumptions, r.bounds, setup.problem);
  }
  if (r.samples) print_samples(out, *r.samples, setup.problem);
  if (cert.delay_sweep) {
    out += fmt::format("\n");
    print_delay_sweep(out, *cert.delay_sweep, *cert.margins);
  }
  out += fmt::format("\nVerdict, part by part:\n");
  const std::vector<std::string> lines = verdict_lines(v);
  for (std::size_t i = 0; i + 1 < lines.size(); ++i) out += fmt::format("  {}\n", lines[i]);
  out += fmt::format("{}\n", lines.back());
  out += fmt::format("Notes:\n");
  for (const auto& n : r.notes) out += fmt::format("  - {}\n", n);
}

}  // namespace

std::string num(double v, int prec) {
  if (!std::isfinite(v)) return "(non-finite)";
  return fmt::format("{:.{}g}", v, prec);
}

std::string bounds_text(const TheoremBounds& b, std::optional<double> alpha, double alpha_t,
                        std::optional<double> lambda) {
  std::string out;
  print_bounds(out, b, alpha, alpha_t, lambda);
  return out;
}

std::string certificate_text(const VerdictResult& v, const ProblemSetup& setup, const std::string& problem_file,
                             const GainsFile& gf) {
  std::string out;
  print_certificate(out, v, setup, problem_file, gf);
  return out;
}

}  // namespace deltatune::report
