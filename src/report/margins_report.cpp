#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/margins_report.hpp>

#include <cmath>
#include <fmt/format.h>

#include <sstream>
#include <stdexcept>

namespace deltatune::report {

namespace {

// A margin figure: +-inf is "no such crossing below the Nyquist frequency".
std::string cell(double v, int prec) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  if (!std::isfinite(v)) return "(non-finite)";
  return fmt::format("{:.{}g}", v, prec);
}

std::string role_text(const std::string& role) {
  if (role == "unstable") return "unstable";
  if (role == "delay_margin") return "worst DM";
  if (role == "ms") return "worst M_s";
  if (role == "pm") return "worst PM";
  if (role == "gm") return "worst GM";
  return role;
}

// A time [ms] or "-" when the response did not settle within the horizon.
std::string settle_ms(const StepSummary& s) { return s.settled ? fmt::format("{:.3g}", 1e3 * s.settling_time_s) : "-"; }

}  // namespace

TextTable step_responses_table(const StepResponses& s) {
  TextTable t;
  t.name = "margins_step_responses";
  t.caption = fmt::format("Step responses over {:.4g} ms: the linear loops and the nonlinear simulation (joint {})",
                          1e3 * s.period * s.n, s.reference.joint + 1);
  t.columns = {{"loop", 12, true, "  "},
               {"step final", 11, false, " ", "step_final"},
               {"overshoot %", 12, false, " ", "step_overshoot_pct"},
               {"settles ms", 11, false, " ", "step_settling_ms"},
               {"dist. final mrad/N m", 21, false, " ", "disturbance_final_mrad_per_Nm"},
               {"peak mrad/N m", 14, false, " ", "disturbance_peak_mrad_per_Nm"},
               {"overshoot %", 12, false, " ", "disturbance_overshoot_pct"},
               {"settles ms", 11, false, " ", "disturbance_settling_ms"}};
  auto row = [&](const std::string& name, const StepSummary& r, const StepSummary& d) {
    t.rows.push_back({name, cell(r.final_value, 4), fmt::format("{:.1f}", r.overshoot_pct), settle_ms(r),
                      cell(1e3 * d.final_value, 4), cell(1e3 * d.peak, 4), fmt::format("{:.1f}", d.overshoot_pct),
                      settle_ms(d)});
  };
  for (const LoopStepResponses& l : s.loops) {
    if (l.loop.stable()) row(l.role, l.reference.summary, l.disturbance.summary);
    else t.rows.push_back({l.role, "unstable", "-", "-", "-", "-", "-", "-"});
  }
  if (s.at_rest.ok) row("at rest", s.at_rest.reference.summary, s.at_rest.disturbance.summary);
  row("nonlinear", s.reference.response.summary, s.disturbance.response.summary);
  return t;
}

std::vector<std::string> step_response_lines(const StepResponses& s) {
  std::vector<std::string> out{fmt::format(
      "Step responses (linear loops and the simulator's joint {}: a {:.3g} mrad reference step, a {:.3g} N m input "
      "disturbance; 2 % settling):",
      s.reference.joint + 1, 1e3 * s.reference.size, s.disturbance.size)};
  std::istringstream table(step_responses_table(s).to_text());
  for (std::string line; std::getline(table, line);) out.push_back(line);
  for (const NonlinearStep* n : {&s.reference, &s.disturbance})
    if (n->status != SimStatus::ok)
      out.push_back(fmt::format("  the nonlinear {} run ended {}: {}", n == &s.reference ? "reference" : "disturbance",
                                to_string(n->status), n->message));
  return out;
}

std::string linearisation_note(ControllerType type, const Gains& g) {
  if (type == ControllerType::pd) return "The law is a PD: linear but for the torque limit.";
  std::string note;
  if (type == ControllerType::npd || type == ControllerType::npdsmc)
    note = fmt::format("K_p(e) and K_d(e') of (13)-(14) keep their slopes at zero only for |e| < delta_1 = {:.3g} rad "
                       "and |e'| < delta_2 = {:.3g} rad/s, or beyond while a clamp binds.",
                       g.delta_1, g.delta_2);
  if (type == ControllerType::npd) return note;
  if (!note.empty()) note += " ";
  if (g.switching == Switching::sat && g.phi > 0)
    return note + fmt::format("The sliding term H sat(s/phi) (H = {:.3g} N m) is linear, slopes lambda H/phi and H/phi "
                              "in k_p and k_d, only while |s| < phi = {:.3g} rad/s.",
                              g.H, g.phi);
  return note + fmt::format("The sliding term H sgn(s) (H = {:.3g} N m) has no linear slope: the linear loops leave it "
                            "out, and near zero it switches every period, so the nonlinear response differs there.",
                            g.H);
}

TextTable margins_loops_table(const MarginsJobResult& r) {
  const MarginAnalysis& a = r.analysis;
  TextTable t;
  t.name = "margins_loops";
  t.caption = "The operating point at both inertia extremes and the worst loop of each margin over the gain box";
  t.columns = {{"loop", 12, true, "  "},
               {"J kg m^2", 10, false, " ", "J_kgm2"},
               {"k_p N m/rad", 12, false, " ", "kp_Nm_per_rad"},
               {"k_d N m s/rad", 14, false, " ", "kd_Nms_per_rad"},
               {"PM deg", 8, false, " ", "pm_deg"},
               {"w_c rad/s", 10, false, " ", "wc_rad_s"},
               {"GM dB", 8, false, " ", "gm_db"},
               {"w_GM rad/s", 11, false, " ", "w_gm_rad_s"},
               {"M_s", 7, false, " ", "ms"},
               {"DM ms", 8, false, " ", "delay_margin_ms"},
               {"DM periods", 11, false, " ", "delay_margin_periods"},
               {"rho", 8, false, " ", "spectral_radius"},
               {fmt::format("rho+{}", a.targets.extra_delay), 8, false, " ",
                fmt::format("spectral_radius_delay_plus_{}", a.targets.extra_delay)}};
  auto row = [&](const std::string& name, const LoopMargins& l) {
    t.rows.push_back({name, cell(l.J, 4), cell(l.k_p, 4), cell(l.k_d, 4), cell(l.pm_deg, 3), cell(l.wc, 4),
                      cell(l.gm_db, 3), cell(l.w_gm, 4), cell(l.ms, 3), cell(1e3 * l.delay_margin_s, 3),
                      cell(l.delay_margin_periods, 3), cell(l.spectral_radius, 4), cell(l.spectral_radius_extra, 4)});
  };
  for (std::size_t i = 0; i < a.operating_point.size(); ++i)
    row(a.operating_point.size() > 1 ? (i == 0 ? "operating lo" : "operating hi") : "operating", a.operating_point[i]);
  for (const WorstLoop& w : r.worst) row(role_text(w.role), w.loop);
  return t;
}

namespace {

void step_section(Document& d, const StepResponses& s, const std::string& problem) {
  Section& sec = d.add_section("Step responses");
  sec.paragraph(fmt::format(
      "The linearised loops' responses to a reference step and to a step torque at the plant input, simulated as the "
      "sampled loop's recursion (ZOH, delay line, the margins' velocity measurement), beside the simulator's with the "
      "nonlinear law: joint {} of the Delta at rest on the trajectory's first point, an initial error of {:.3g} mrad "
      "(k_p q_step = 10 % of the torque limit) and a step torque of {:.3g} N m (10 % of the limit).",
      s.reference.joint + 1, 1e3 * s.reference.size, s.disturbance.size));
  sec.table(step_responses_table(s));
  const std::string note = linearisation_note(s.type, s.si);
  sec.figure(step_response_figure(s, StepInput::reference, "margins_step",
                                  fmt::format("Reference step response, {}", problem), note));
  sec.figure(step_response_figure(s, StepInput::disturbance, "margins_disturbance",
                                  fmt::format("Input-disturbance step response, {}", problem), note));
}

}  // namespace

Document margins_report(const MarginsReportInput& in) {
  if (!in.result) throw std::invalid_argument("margins report: no result");
  const MarginsJobResult& r = *in.result;
  const MarginAnalysis& a = r.analysis;
  const MarginTargets& t = a.targets;
  Document d;
  d.title = fmt::format("deltatune margins: {}", in.problem_name);
  d.command = in.command_line;
  Section& v = d.add_section("Margins");
  v.paragraph(fmt::format(
      "Gains {} ({}) on the linearised sampled loop: T = {:.3g} ms, delay {} period(s), velocity {}; J in [{:.4g}, "
      "{:.4g}] kg m^2, k_p in [{:.4g}, {:.4g}] N m/rad, k_d in [{:.4g}, {:.4g}] N m s/rad. Worst over the box: PM "
      "{:.1f} deg (target >= {:.3g}), GM {} dB (target >= {:.3g}), M_s {:.3f} (target <= {:.3g}), delay margin {:.2f} "
      "periods, spectral radius {:.4f} (with {} more period(s): {:.4f}): {}.",
      in.gains_path, to_string(in.controller), 1e3 * r.loop.period, r.loop.delay_steps,
      r.loop.backward_difference() ? "by backward difference" : "measured", a.J_lo, a.J_hi, a.kp_lo, a.kp_hi, a.kd_lo,
      a.kd_hi, a.worst_pm_deg, t.pm_deg, cell(a.worst_gm_db, 4), t.gm_db, a.worst_ms, t.ms,
      a.worst_delay_margin_periods, a.worst_spectral_radius, t.extra_delay, a.worst_spectral_radius_extra,
      a.holds ? "targets met" : "targets missed"));
  if (!a.failures.empty()) v.list(a.failures);
  v.table(margins_loops_table(r));

  const LoopMargins& shown = loop_to_show(a);
  const std::string shown_role = shown.stable() ? "binding " + a.binding : "unstable";
  Section& f = d.add_section("Frequency response");
  f.paragraph(fmt::format("The figures draw the {} loop first (J = {:.4g} kg m^2, k_p = {:.4g} N m/rad, k_d = {:.4g} "
                          "N m s/rad){}.",
                          shown_role, shown.J, shown.k_p, shown.k_d,
                          shown.stable() ? "" : ": it is unstable, which tells more than the figure that binds"));
  f.figure(bode_figure(a, shown, "margins_bode",
                       fmt::format("Bode plot of the {} loop, {}", shown_role, in.problem_name)));
  f.figure(sensitivity_figure(a, distinct_loops({{shown_role, shown}, {"worst M_s", a.worst_ms_loop}}),
                              "margins_sensitivity", fmt::format("Sensitivity, {}", in.problem_name)));
  std::vector<WorstLoop> loops{{shown_role, shown}};
  for (std::size_t i = 0; i < a.operating_point.size(); ++i)
    loops.push_back({i == 0 ? "operating lo" : "operating hi", a.operating_point[i]});
  for (const WorstLoop& w : r.worst) loops.push_back({role_text(w.role), w.loop});
  f.figure(nyquist_figure(a, distinct_loops(loops), "margins_nyquist",
                          fmt::format("Nyquist curves, {}", in.problem_name)));
  if (r.steps.n > 0) step_section(d, r.steps, in.problem_name);
  return d;
}

}  // namespace deltatune::report
