#include <deltatune/report/reports.hpp>

#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/sim/batch.hpp>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>

#include "report_detail.hpp"

namespace deltatune::report {

int auto_stride(std::size_t n, std::size_t max_points) {
  if (max_points == 0) max_points = 1;
  return static_cast<int>(std::max<std::size_t>(1, (n + max_points - 1) / max_points));
}

// ---------------------------------------------------------------------------------------------------------------
// simulate / compare

Document run_report(const RunReportInput& in) {
  if (!in.setup) throw std::invalid_argument("run_report: no problem setup");
  const ProblemSetup& setup = *in.setup;
  std::size_t n = 0;
  std::vector<Curve> curves;
  for (std::size_t i = 0; i < in.runs.size(); ++i) {
    const auto& r = in.runs[i];
    if (!r.result.trace) throw std::invalid_argument(fmt::format("run_report: run '{}' has no trace (record_trace off)", r.label));
    n = std::max(n, r.result.trace->t.size());
    curves.push_back({r.label, series_color(r.label, static_cast<int>(i)), &*r.result.trace});
  }
  const int k = in.stride > 0 ? in.stride : auto_stride(n);
  const std::string where = fmt::format("{}, scenario {}", setup.problem.name, in.scenario);

  Document doc;
  doc.title = fmt::format("deltatune {}: {}", in.command, where);
  doc.command = in.command_line;

  Section& runs = doc.add_section("Runs");
  runs.paragraph(fmt::format("Problem {} ({}), scenario {}. {}", setup.problem.name, setup.problem.path, in.scenario,
                             trajectory_text(setup)));
  std::vector<std::string> items;
  for (const auto& r : in.runs)
    items.push_back(fmt::format("{}: controller {}, gains {}; {} control steps, {:.3f} s", r.label, to_string(r.type), r.gains_path,
                                r.result.steps, r.result.end_time));
  items.insert(items.end(), in.notes.begin(), in.notes.end());
  runs.list(items);

  Section& res = doc.add_section("Results");
  res.table(metrics_table(in.runs));
  std::vector<std::string> lines;
  if (in.runs.size() == 1) lines.push_back(metrics_line(in.runs.front().result.metrics));
  lines.insert(lines.end(), in.result_lines.begin(), in.result_lines.end());
  for (const auto& l : lines) res.paragraph(l);

  Section& err = doc.add_section("Tracking error");
  err.paragraph("Cartesian tracking error e = x_d - x of the end effector, one figure per axis as in the paper's Figs. 3-5 "
                "(case 1) and 9-11 (case 2). " + stride_text(k, setup.problem.sim.period));
  for (int a = 0; a < 3; ++a)
    err.figure(error_figure(curves, a, k, where, "error_" + axis_name(a),
                            fmt::format("e_{} in mm against time, one curve per controller", axis_name(a))));

  const int w = envelope_window(n, setup.problem.sim.period);
  {
    Section& tq = doc.add_section("Joint torques");
    tq.paragraph(fmt::format("Joint-side torques tau_i (after the gearbox), as in the paper's Figs. 6-8; the plant saturates at "
                             "+-{} N m. {}",
                             setup.problem.scenario(in.scenario).plant.torque_limit, window_text(w, setup.problem.sim.period)));
    tq.figure(envelope_figure("torques", "Joint torques, " + where,
                              "tau_1, tau_2, tau_3 in N m against time, one colour per controller: window mean (line) and min-max (band)",
                              curves, "tau", "N m", "Nm", [](const Trace& tr, std::size_t i) -> const Vec3& { return tr.tau[i]; }, w));
  }

  {
    Section& ps = doc.add_section("Path");
    double worst = 0;
    for (const auto& r : in.runs) worst = std::max(worst, r.result.metrics.max_error);
    ps.paragraph(fmt::format("Desired path x_d (black, dashed) and the actual end-effector path x of each controller (largest "
                             "error {:.3f} mm).{}",
                             1e3 * worst,
                             worst < 1e-3 ? " The errors are below a millimetre, so the curves lie on top of each other at this "
                                            "scale: the error figures above show the difference."
                                          : ""));
    std::vector<Curve> with_desired;
    const Trace* longest = curves.empty() ? nullptr : curves.front().trace;
    for (const auto& c : curves)
      if (c.trace->t.size() > longest->t.size()) longest = c.trace;
    std::vector<std::pair<std::string, Quantity>> qs;
    for (int a = 0; a < 3; ++a)
      qs.push_back({axis_name(a) + "_mm", [a](const Trace& tr, std::size_t i) { return 1e3 * tr.x[i][a]; }});
    std::vector<std::pair<std::string, Quantity>> qd;
    for (int a = 0; a < 3; ++a)
      qd.push_back({axis_name(a) + "_mm", [a](const Trace& tr, std::size_t i) { return 1e3 * tr.x_d[i][a]; }});
    // Desired columns first ("desired_x_mm", ...), then each controller's actual position.
    auto make = [&](const std::string& name) {
      std::vector<std::vector<int>> cd, ca;
      DataTable t = time_table({{"desired", kDesiredColor, longest}}, qd, k, cd);
      DataTable ta = time_table(curves, qs, k, ca);
      for (std::size_t c = 1; c < ta.columns.size(); ++c) t.columns.push_back(ta.columns[c]);
      for (std::size_t r = 0; r < t.rows.size(); ++r) t.rows[r].insert(t.rows[r].end(), ta.rows[r].begin() + 1, ta.rows[r].end());
      for (auto& v : ca)
        for (int& i : v) i += 3;
      Figure f;
      f.name = name;
      f.data = std::move(t);
      return std::make_pair(std::move(f), ca);
    };
    {
      auto [f, ca] = make("path_3d");
      f.title = "End-effector path in 3D, " + where;
      f.caption = "x, y, z in mm (world frame, z up), desired and actual";
      Panel p;
      p.three_d = true;
      p.equal_scale = true;
      p.xlabel = "x [mm]";
      p.ylabel = "y [mm]";
      p.zlabel = "z [mm]";
      for (std::size_t c = 0; c < curves.size(); ++c) {
        Series s = line(curves[c].label + " (actual)", curves[c].color, ca[c][0], ca[c][1], 1.5);
        s.z = ca[c][2];
        p.series.push_back(s);
      }
      Series d = line("desired", kDesiredColor, 1, 2, 1.5, 1);
      d.z = 3;
      p.series.push_back(d);
      p.key = "top left";
      f.panels.push_back(p);
      f.height_px = 560;
      ps.figure(f);
    }
    {
      auto [f, ca] = make("path_xz");
      f.title = "End-effector path in the x-z plane, " + where;
      f.caption = "z against x in mm, equal scales, desired and actual";
      Panel p;
      p.equal_scale = true;
      p.xlabel = "x [mm]";
      p.ylabel = "z [mm]";
      for (std::size_t c = 0; c < curves.size(); ++c)
        p.series.push_back(line(curves[c].label + " (actual)", curves[c].color, ca[c][0], ca[c][2], 1.5));
      p.series.push_back(line("desired", kDesiredColor, 1, 3, 1.5, 1));
      p.key = "outside right top";
      f.panels.push_back(p);
      f.height_px = 460;
      ps.figure(f);
    }
  }

  {
    Section& ss = doc.add_section("Sliding variable");
    ss.paragraph("s = q~' + lambda q~ per joint (the argument of the switching term of (10)), with each controller's own lambda. " +
                 window_text(w, setup.problem.sim.period));
    ss.figure(envelope_figure("sliding", "Sliding variable s, " + where,
                              "s_1, s_2, s_3 in rad/s against time, one colour per controller: window mean (line) and min-max (band)",
                              curves, "s", "rad/s", "radps", [](const Trace& tr, std::size_t i) -> const Vec3& { return tr.s[i]; }, w));
  }

  doc.add_section("Files").list(
      {"index.html and report.md: this report (the same content).",
       "metrics.csv: the table above.",
       "NAME.png, NAME.csv, NAME.gp per figure: the image, the numbers behind it (first column t_s, then one column per "
       "controller and quantity, with units in the names: mm, N m, rad/s) and the gnuplot script that draws it "
       "(run `gnuplot NAME.gp` in this folder)."});
  return doc;
}

// ---------------------------------------------------------------------------------------------------------------
// tune

TextTable falsify_rounds_table(const std::vector<FalsifyRound>& rounds) {
  TextTable t;
  t.name = "tune_falsify_rounds";
  t.caption = "Counterexample-guided rounds: tune, falsify the result over the problem's uncertainty set, add the worst "
              "case to the scenarios, tune again from the last gains";
  t.columns = {{"round", 5, false, "  "}, {"nominal RMSE [mm]", 17}, {"tune evals", 10}, {"falsify evals", 13},
               {"lowest rho", 10}, {"clause", 22, true, "  "}, {"scenario added", 0, true, "  "}};
  for (const FalsifyRound& r : rounds)
    t.rows.push_back({fmt::format("{}", r.round), r.feasible ? fmt::format("{:.4f}", 1e3 * r.nominal_rmse) : "infeasible",
                      fmt::format("{}", r.tune_evaluations), fmt::format("{}", r.falsify_evaluations),
                      r.feasible ? fmt::format("{:+.4f}", r.worst_rho) : "-", r.feasible ? r.binding : "-",
                      r.added.empty() ? "(none)" : r.added});
  return t;
}

// ---------------------------------------------------------------------------------------------------------------
// certify

namespace {

/// Colours of scenarios (not controllers): a fixed order, so scenario k has one colour in every figure.
std::string scenario_color(std::size_t k) {
  static const char* const c[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  return c[k % 9];
}

}  // namespace

Figure sampled_cdf_figure(const SampleStatistics& st, const Spec& spec, const std::string& name, const std::string& title) {
  std::vector<double> rmse, peak;
  for (const SampledOutcome& o : st.runs) {
    rmse.push_back(1e3 * o.rmse);
    peak.push_back(o.peak_torque);
  }
  std::sort(rmse.begin(), rmse.end());
  std::sort(peak.begin(), peak.end());
  Figure f;
  f.name = name;
  f.title = title;
  f.caption = "Empirical distribution over the sampled plants: the share of plants at or below each value (a run that did "
              "not finish counts at its partial value).";
  f.data.columns = {"share", "rmse_mm", "peak_torque_Nm"};
  const double n = static_cast<double>(rmse.size());
  for (std::size_t i = 0; i < rmse.size(); ++i) f.data.rows.push_back({(static_cast<double>(i) + 1.0) / n, rmse[i], peak[i]});
  auto cdf_panel = [](const char* title, const char* xlabel, const char* curve, const char* color, int column) {
    Panel p;
    p.title = title;
    p.xlabel = xlabel;
    p.ylabel = "share of plants [-]";
    p.key = "bottom right";
    Series s = line(curve, color, column, 0);
    s.style = SeriesStyle::steps;
    p.series.push_back(s);
    return p;
  };
  Panel a = cdf_panel("RMSE (34)", "RMSE [mm]", "RMSE", "#1f77b4", 1);
  if (spec.rmse) {
    RefLine l;
    l.title = fmt::format("spec rmse {:.4g} mm", 1e3 * *spec.rmse);
    l.value = 1e3 * *spec.rmse;
    l.vertical = true;
    l.color = kBoundColor;
    a.lines.push_back(l);
  }
  f.panels = {a, cdf_panel("peak joint torque", "peak |tau| [N m]", "peak torque", "#d62728", 2)};
  f.height_px = 640;
  return f;
}

Document certify_report(const CertifyReportInput& in) {
  if (!in.setup || !in.certificate || !in.bounds) throw std::invalid_argument("certify_report: setup, certificate and bounds are required");
  const ProblemSetup& setup = *in.setup;
  const Certificate& cert = *in.certificate;
  const TheoremBounds& b = *in.bounds;
  const std::string law = display_name(in.controller);

  Document doc;
  doc.title = fmt::format("deltatune certify: {} gains {} for {}", law, in.gains_path, setup.problem.name);
  doc.command = in.command_line;

  Section& v = doc.add_section("Verdict");
  v.paragraph(in.verdict.empty() ? std::string(cert.overall_holds() ? "CERTIFIED" : "NOT CERTIFIED") : in.verdict);
  if (!in.notes.empty()) v.list(in.notes);

  Section& iq = doc.add_section("Inequalities (15)-(17)");
  {
    iq.table(certify_inequalities_table(cert));
    iq.table(certify_terms_table(cert));
    std::vector<std::string> fixes;
    for (const auto& q : cert.inequalities)
      if (!q.holds && !q.suggestion.empty()) fixes.push_back(fmt::format("({}) fix: {}", q.id, q.suggestion));
    if (!fixes.empty()) iq.list(fixes);
  }
  {
    // Scaled margin (lhs - rhs) / (|lhs| + |rhs|), in [-1, 1]: the same scaling as tune's constraints c15-c17 (with the
    // sign flipped), so one bar chart shows (16) at +99 % next to (15) at +20 % without one flattening the other.
    Figure f;
    f.name = "certify_margins";
    f.title = fmt::format("Margins of the theorem's inequalities, {} gains, {}", law, setup.problem.name);
    f.caption = "margin lhs - rhs of (15), (16), (17) scaled by |lhs| + |rhs| (as tune's constraints), in percent: above zero the "
                "inequality holds (green), below it fails (red); grey: (15) without l_d, whose margin is then the l_d budget";
    f.data.columns = {"index", "scaled_margin_pct", "holds_pct", "fails_pct", "unchecked_pct", "margin_si", "lhs_si", "rhs_si"};
    Panel p;
    bool any[3] = {false, false, false};
    for (std::size_t i = 0; i < cert.inequalities.size(); ++i) {
      const auto& q = cert.inequalities[i];
      const double den = std::abs(q.lhs) + std::abs(q.rhs);
      const double pct = den > 0 ? 100.0 * q.margin / den : 0.0;
      const int kind = q.holds ? 0 : (q.checkable ? 1 : 2);
      any[kind] = true;
      f.data.rows.push_back({static_cast<double>(i + 1), pct, kind == 0 ? pct : kNaN, kind == 1 ? pct : kNaN, kind == 2 ? pct : kNaN,
                             q.margin, q.lhs, q.rhs});
      p.xtics.push_back({static_cast<double>(i + 1), fmt::format("({})\n{:+.4g} {}", q.id, q.margin, q.unit)});
    }
    p.ylabel = "(lhs - rhs) / (|lhs| + |rhs|) [%]";
    p.y_min = -100;
    p.y_max = 100;
    const char* titles[3] = {"holds", "fails", "not checkable (l_d unknown)"};
    const char* colors[3] = {"#2ca02c", kBoundColor, "#999999"};
    for (int kind = 0; kind < 3; ++kind)
      if (any[kind]) {
        Series bar = line(titles[kind], colors[kind], 0, 2 + kind);
        bar.style = SeriesStyle::boxes;
        p.series.push_back(bar);
      }
    RefLine z;
    z.title = "0 (boundary)";
    p.lines.push_back(z);
    p.key = "outside right top";
    p.xlabel = "inequality and its margin lhs - rhs";
    f.panels.push_back(p);
    f.height_px = 460;
    iq.figure(f);
  }

  if (cert.margins) {
    const MarginAnalysis& m = *cert.margins;
    Section& ms = doc.add_section("Sampled-data margins");
    ms.paragraph(fmt::format(
        "Linearised loop at T = {:.3g} ms, delay {} period(s), J in [{:.4g}, {:.4g}] kg m^2, incremental gains k_p in [{:.4g}, "
        "{:.4g}] N m/rad and k_d in [{:.4g}, {:.4g}] N m s/rad. Worst over the box: GM {:.2f} dB, PM {:.1f} deg at {:.4g} rad/s, "
        "delay margin {:.2f} periods, M_s {:.3f}, disk margin {:.3f}, spectral radius {:.4f} (with {} more period(s): {:.4f}). "
        "Targets PM >= {:.3g} deg, GM >= {:.3g} dB, M_s <= {:.3g}: {}.",
        1e3 * m.loop.period, m.loop.delay, m.J_lo, m.J_hi, m.kp_lo, m.kp_hi, m.kd_lo, m.kd_hi, m.worst_gm_db, m.worst_pm_deg,
        m.worst_wc, m.worst_delay_margin_periods, m.worst_ms, m.worst_disk_alpha, m.worst_spectral_radius, m.targets.extra_delay,
        m.worst_spectral_radius_extra, m.targets.pm_deg, m.targets.gm_db, m.targets.ms, m.holds ? "met" : "missed"));
    if (!m.failures.empty()) ms.list(m.failures);
    ms.figure(nyquist_figure(m, "certify_nyquist", fmt::format("Nyquist curve of the binding loop, {} gains, {}", law,
                                                               setup.problem.name)));
    if (cert.delay_sweep)
      ms.figure(delay_sweep_figure(*cert.delay_sweep, "certify_delay_sweep",
                                   fmt::format("Delay sweep, {} gains, {}", law, setup.problem.name)));
  }

  Section& bs = doc.add_section("Bounds");
  {
    TextTable t;
    t.name = "certify_bounds";
    t.caption = "The theorem's constants over the region, as certify used them";
    t.columns = {{"bound", 0, true, ""}, {"value", 12}, {"unit", 0, true, "  "}, {"source", 0, true, "  "}, {"safety", 0, false, "  "},
                 {"how", 0, true, "  "}};
    for_each_bound(b, [&](const char* n, const BoundEstimate* e) {
      if (e) t.rows.push_back({n, g6(e->value), e->unit, e->source, fmt::format("{:.3g}", e->safety), e->method});
      else t.rows.push_back({n, "unknown", "N m", "-", "-", kUnknownLdHint});
    });
    t.rows.push_back({"alpha_traj", g6(cert.alpha_traj), "rad/s^2", "estimated", "1", "max ||qddot_d + lambda qdot_d|| over the trajectory"});
    bs.table(t);
  }

  if (cert.assumptions) {
    const SimulationEvidence& ev = *cert.assumptions;
    Section& es = doc.add_section("Simulation evidence");
    TextTable t;
    t.name = "certify_evidence";
    t.caption = "Assumptions 1 and 2 along every simulated scenario (d(t) from (3) exactly, V from (18))";
    t.columns = {{"scenario", 0, true, ""}, {"status", 0, true, "  "}, {"max ||qdot|| [rad/s]", 0}, {"A1", 0, true, "  "},
                 {"max ||d|| [N m]", 0}, {"A2", 0, true, "  "}, {"Vdot > 0 [%]", 0}, {"RMSE [m]", 0}, {"max ||q~||_inf [rad]", 0}};
    for (const auto& e : ev.scenarios)
      if (!e.sampled)  // the sampled (Monte Carlo) plants: the "Sampled plants" section
      t.rows.push_back({e.scenario, to_string(e.status), g6(e.max_qdot_norm), e.assumption_1 ? "ok" : "FAIL", g6(e.max_d_norm),
                        e.assumption_2 ? (*e.assumption_2 ? "ok" : "FAIL") : "?", fmt::format("{:.3g}", 100.0 * e.vdot_positive_fraction),
                        fmt::format("{:.3g}", e.rmse_m), fmt::format("{:.3g}", e.max_q_tilde_inf)});
    es.table(t);

    // The traces behind the evidence: the same runs as collect_evidence (deterministic, so the same numbers).
    SimOptions so = setup.problem.sim;
    so.record_trace = true;
    so.compute_disturbance = true;
    std::vector<SimResult> runs;
    std::vector<Curve> curves;
    std::vector<const Scenario*> named;
    for (const Scenario& sc : setup.problem.scenarios)
      if (!sc.sampled) named.push_back(&sc);
    runs = simulate_batch(setup.model, setup.trajectory, in.controller, in.gains_si, named, so);
    std::size_t n = 0;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      if (!runs[i].trace) continue;
      curves.push_back({named[i]->name, scenario_color(i), &*runs[i].trace});
      n = std::max(n, runs[i].trace->t.size());
    }
    const int w = envelope_window(n, so.period);
    es.paragraph(fmt::format("Assumption 1 asks ||qdot(t)|| <= V_m = {} rad/s along the motion and Assumption 2 ||d(t)|| <= l_d{}. "
                             "Both are shown as the maximum over consecutive {} ms windows (line, so no peak is skipped) with the "
                             "window's min-max band.",
                             g6(b.V_m.value), b.l_d ? " = " + g6(b.l_d->value) + " N m" : std::string(" (l_d unknown)"),
                             w * so.period * 1e3));
    // Both norms as window maxima (line) with the window's min-max band: the assumptions are about the maximum, and
    // a plotting stride could step over a peak (the joint speed ripples at the control rate under sgn switching).
    auto norm_figure = [&](const std::string& name, const std::string& title, const std::string& caption, const std::string& col,
                           const std::string& ylabel, const std::function<double(const Trace&, std::size_t)>& get,
                           const std::optional<RefLine>& bound) {
      std::vector<std::vector<int>> cols;
      Figure f;
      f.name = name;
      f.title = title;
      f.caption = caption;
      f.data = window_table(curves, {{col, get}}, w, cols);
      Panel p;
      p.xlabel = "t [s]";
      p.ylabel = ylabel;
      p.key = "outside right top";
      for (std::size_t c = 0; c < curves.size(); ++c) {
        Series band = line("", curves[c].color, 0, cols[c][0] + 1);
        band.style = SeriesStyle::band;
        band.y2 = cols[c][0] + 2;
        p.series.push_back(band);
      }
      for (std::size_t c = 0; c < curves.size(); ++c) p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][0] + 2, 1.3));
      if (bound) p.lines.push_back(*bound);
      f.panels.push_back(p);
      f.height_px = 440;
      return f;
    };
    RefLine vm;
    vm.title = fmt::format("V_m = {:.4g} rad/s", b.V_m.value);
    vm.color = kBoundColor;
    vm.value = b.V_m.value;
    es.figure(norm_figure("certify_qdot", fmt::format("Assumption 1: ||qdot(t)|| against V_m, {} gains, {}", law, setup.problem.name),
                          "joint speed norm per scenario (window max and min-max band) and the bound V_m", "qdot_norm_radps",
                          "||qdot|| [rad/s]", [](const Trace& tr, std::size_t i) { return tr.qdot[i].norm(); }, vm));
    std::optional<RefLine> ld;
    if (b.l_d) {
      ld = RefLine{};
      ld->title = fmt::format("l_d = {:.4g} N m", b.l_d->value);
      ld->color = kBoundColor;
      ld->value = b.l_d->value;
    }
    es.figure(norm_figure("certify_d", fmt::format("Assumption 2: ||d(t)|| against l_d, {} gains, {}", law, setup.problem.name),
                          b.l_d ? "lumped disturbance norm per scenario (window max and min-max band) and the bound l_d"
                                : "lumped disturbance norm per scenario (window max and min-max band); l_d is unknown, so no bound "
                                  "is drawn",
                          "d_norm_Nm", "||d|| [N m]", [](const Trace& tr, std::size_t i) { return tr.d[i].norm(); }, ld));
  }
  if (in.samples && !in.samples->runs.empty()) {
    const SampleStatistics& st = *in.samples;
    Section& ms = doc.add_section("Sampled plants (Monte Carlo)");
    ms.paragraph(fmt::format("{} of {} sampled plants ({}) {}: {:.2f} %, {:.0f} % Wilson interval [{:.2f}, {:.2f}] % (problem's "
                             "monte_carlo: count {}, seed {}).",
                             st.meeting, st.runs.size(), st.has_spec ? "simulated once each" : "no spec: counting finished runs",
                             st.has_spec ? "meet the problem's spec" : "finish", 100.0 * st.fraction, 100.0 * st.confidence,
                             100.0 * st.ci_lo, 100.0 * st.ci_hi, setup.problem.monte_carlo.count, setup.problem.monte_carlo.seed));
    ms.figure(sampled_cdf_figure(st, setup.problem.spec, "certify_sampled_cdf",
                                 fmt::format("RMSE and peak torque over {} sampled plants, {} gains, {}", st.runs.size(), law,
                                             setup.problem.name)));
  }
  doc.add_section("Files").list(
      {"index.html and report.md: this report (the same content).",
       "certify_inequalities.csv, certify_terms.csv, certify_bounds.csv (and certify_evidence.csv with --simulate): the tables.",
       "NAME.png, NAME.csv, NAME.gp per figure: the image, its numbers and the gnuplot script that draws it."});
  return doc;
}

// ---------------------------------------------------------------------------------------------------------------
// fit

}  // namespace deltatune::report
