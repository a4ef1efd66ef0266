#include <deltatune/report/tables.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace deltatune::report {

std::string sim_status_text(const SimResult& r) {
  return r.status == SimStatus::ok ? std::string("ok") : fmt::format("{} ({})", to_string(r.status), r.message);
}

TextTable metrics_table(const std::vector<ControllerRun>& runs) {
  // Widths and separators reproduce the console layout that `compare` has always printed.
  TextTable t;
  t.name = "metrics";
  t.caption =
      "Tracking metrics (34)-(35) of the end-effector position, peak torque and chattering (mean |delta tau| per step)";
  t.columns = {{"", 9, true, "", "run"},
               {"RMSE_x [mm]", 12, false, " ", "rmse_x_mm"},
               {"RMSE_y [mm]", 12, false, " ", "rmse_y_mm"},
               {"RMSE_z [mm]", 12, false, " ", "rmse_z_mm"},
               {"RMSE [mm]", 12, false, " ", "rmse_mm"},
               {"max err [mm]", 12, false, " ", "max_error_mm"},
               {"peak [N m]", 11, false, " ", "peak_torque_Nm"},
               {"chat [N m]", 10, false, " ", "chattering_Nm"},
               {"status", 0, true, "  "}};
  auto mm = [](double v) { return fmt::format("{:.4f}", 1e3 * v); };
  for (const auto& r : runs) {
    const Metrics& m = r.result.metrics;
    t.rows.push_back({r.label, mm(m.rmse_x), mm(m.rmse_y), mm(m.rmse_z), mm(m.rmse), mm(m.max_error),
                      fmt::format("{:.3f}", m.peak_torque), fmt::format("{:.4f}", m.chattering),
                      sim_status_text(r.result)});
  }
  return t;
}

std::string saturation_warning(const Metrics& m) {
  constexpr double kSaturationWarning = 0.05;
  if (!(m.saturated_fraction > kSaturationWarning)) return {};
  return fmt::format("{:.1f} % of the control steps have a joint at the torque limit", 100.0 * m.saturated_fraction);
}

std::string metrics_line(const Metrics& m) {
  return fmt::format(
      "RMS torque {:.3f} N m, saturated {:.1f}% of steps, max ||qdot|| {:.3f} rad/s, max ||d|| {:.3f} N m",
      m.rms_torque, 100.0 * m.saturated_fraction, m.max_qdot_norm, m.max_d_norm);
}

TextTable tune_scenario_table(const TuneSummary& s) {
  TextTable t;
  t.name = "tune_scenarios";
  t.caption = "Per scenario: tracking RMSE with the start gains (before) and the tuned gains (after); sampled (Monte "
              "Carlo) scenarios as their median, 99th percentile and worst value of each column";
  t.columns = {{"scenario", 18, true, ""},
               {"RMSE before [mm]", 16, false, " ", "rmse_before_mm"},
               {"RMSE after [mm]", 15, false, " ", "rmse_after_mm"},
               {"peak after [N m]", 16, false, " ", "peak_torque_after_Nm"},
               {"chat after [N m]", 16, false, " ", "chattering_after_Nm"},
               {"status after", 0, true, "  "}};
  auto mm = [](double v) { return fmt::format("{:.4f}", 1e3 * v); };
  std::vector<double> before, after, peak, chat;
  std::size_t sampled_ok = 0;
  for (std::size_t i = 0; i < s.best_result.scenarios.size(); ++i) {
    const auto& af = s.best_result.scenarios[i];
    const auto* bf = i < s.start_result.scenarios.size() ? &s.start_result.scenarios[i] : nullptr;
    if (af.sampled) {
      if (bf) before.push_back(bf->metrics.rmse);
      after.push_back(af.metrics.rmse);
      peak.push_back(af.metrics.peak_torque);
      chat.push_back(af.metrics.chattering);
      sampled_ok += af.status == SimStatus::ok ? 1 : 0;
      continue;
    }
    t.rows.push_back({af.scenario, bf ? mm(bf->metrics.rmse) : std::string("-"), mm(af.metrics.rmse),
                      fmt::format("{:.3f}", af.metrics.peak_torque), fmt::format("{:.4f}", af.metrics.chattering),
                      to_string(af.status)});
  }
  if (!after.empty()) {
    const std::size_t n = after.size();
    for (const auto& [label, q] : {std::pair<const char*, double>{"median", 0.5}, {"p99", 0.99}, {"worst", 1.0}})
      t.rows.push_back({fmt::format("mc x{} {}", n, label),
                        before.empty() ? std::string("-") : mm(rank_quantile(before, q)), mm(rank_quantile(after, q)),
                        fmt::format("{:.3f}", rank_quantile(peak, q)), fmt::format("{:.4f}", rank_quantile(chat, q)),
                        fmt::format("{} of {} ok", sampled_ok, n)});
  }
  return t;
}

TextTable certificate_lines_table(const Certificate& c) {
  // Console layout: "  (15) H                    2.5 >       1.93   margin     +0.566 N m  holds"
  TextTable t;
  t.name = "certificate";
  t.caption = "Certificate of the result: the theorem's inequalities (15)-(17), lhs > rhs";
  t.show_header = false;
  t.columns = {{"inequality", 0, true, "  "},          {"left side", 16, true, " "},
               {"lhs", 10, false, " ", "lhs_si"},         {"rhs", 10, false, " > ", "rhs_si"},
               {"margin", 10, false, "   margin ", "margin_si"}, {"unit", 0, true, " "},
               {"verdict", 0, true, "  "}};
  for (const auto& q : c.inequalities)
    t.rows.push_back({"(" + q.id + ")", q.lhs_name, fmt::format("{:.4g}", q.lhs), fmt::format("{:.4g}", q.rhs),
                      fmt::format("{:+.4g}", q.margin), q.unit, q.holds ? "holds" : "FAILS"});
  return t;
}

std::string g6(double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string("(non-finite)"); }

TextTable certify_inequalities_table(const Certificate& cert) {
  TextTable t;
  t.name = "certify_inequalities";
  t.caption = "Each inequality with its two sides (SI, joint side) and the margin lhs - rhs";
  t.columns = {{"inequality", 10, true, "  "}, {"left side", 16, true, "  "},  {"lhs", 12, false, " ", "lhs_si"},
               {"rhs", 12, false, " ", "rhs_si"},  {"margin", 12, false, " ", "margin_si"}, {"unit", 13, true, "  "},
               {"margin/rhs [%]", 14, false, " ", "relative_margin_pct"}, {"verdict", 13, true, "  "},
               {"expression", 0, true, "  "}};
  for (const auto& q : cert.inequalities)
    t.rows.push_back({"(" + q.id + ")", q.lhs_name, g6(q.lhs), g6(q.rhs), g6(q.margin), q.unit,
                      fmt::format("{:+.3g}", 100.0 * q.relative_margin),
                      q.holds ? "HOLDS" : (q.checkable ? "FAILS" : "NOT CHECKABLE"), q.expression});
  return t;
}

TextTable certify_terms_table(const Certificate& cert) {
  TextTable terms;
  terms.name = "certify_terms";
  terms.caption = "Right-side terms, in the paper's order (their sum is rhs)";
  terms.columns = {{"inequality", 0, true, ""}, {"term", 0, true, "  "}, {"value", 12, false, " ", "value_si"}};
  for (const auto& q : cert.inequalities)
    for (const auto& [name, val] : q.terms) terms.rows.push_back({"(" + q.id + ")", name, g6(val)});
  return terms;
}

std::string feedforward_line(const Feedforward& ff) {
  if (!ff.enabled()) return "none (feedback (10) only)";
  return ff.describe() + fmt::format(", {} timing; tau = tau_ff + (10), saturated as a sum", to_string(ff.timing));
}

std::string simulate_text(const ProblemSetup& setup, const std::string& problem_file, const ControllerRun& run,
                          const Scenario& sc, const SimOptions& opt) {
  const Trajectory& tr = setup.trajectory;
  std::string s = fmt::format("Problem {} ({}), scenario {}, controller {}, gains {}\n", setup.problem.name,
                              problem_file, sc.name, display_name(run.type), run.gains_path);
  s += fmt::format(
      "Control period {} ms, {} x {} sub-steps, trajectory {:.3f} s, path {:.3f} m, peak speed {:.2f} m/s\n",
      sc.plant.loop.period * 1e3, to_string(opt.integrator), opt.substeps, tr.duration(), tr.path_length(),
      tr.peak_speed());
  s += fmt::format("Feedforward: {}\n", feedforward_line(run.feedforward));
  s += metrics_table({run}).to_text();
  s += metrics_line(run.result.metrics) + "\n";
  return s;
}

}  // namespace deltatune::report
