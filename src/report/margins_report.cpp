#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/margins_report.hpp>

#include <cmath>
#include <fmt/format.h>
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

}  // namespace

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
  return d;
}

}  // namespace deltatune::report
