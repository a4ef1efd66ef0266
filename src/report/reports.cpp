#include <deltatune/report/reports.hpp>

#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/tables.hpp>

#include "figure_helpers.hpp"

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>

namespace deltatune::report {

namespace {

constexpr const char* kBeforeColor = "#7f7f7f";  // start gains in the tune report (the tuned law keeps its colour)

std::string axis_name(int a) { return std::string(1, "xyz"[a]); }

/// One figure per axis of the tracking error e = x_d - x [mm].
Figure error_figure(const std::vector<Curve>& curves, int axis, int stride, const std::string& where, const std::string& name,
                    const std::string& caption) {
  std::vector<std::vector<int>> cols;
  const std::string ax = axis_name(axis);
  Figure f;
  f.name = name;
  f.title = fmt::format("Tracking error in {}, {}", ax, where);
  f.caption = caption;
  f.data = time_table(curves, {{"e_" + ax + "_mm", [axis](const Trace& tr, std::size_t j) { return 1e3 * (tr.x_d[j][axis] - tr.x[j][axis]); }}},
                      stride, cols);
  Panel p;
  p.xlabel = "t [s]";
  p.ylabel = fmt::format("e_{0} = {0}_d - {0} [mm]", ax);
  for (std::size_t c = 0; c < curves.size(); ++c) p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][0]));
  f.panels.push_back(p);
  f.height_px = 420;
  return f;
}

/// Three stacked panels (joints 1-3) of a fast-switching joint quantity: per curve a light min-max band over each
/// window and the window mean as a line.
Figure envelope_figure(const std::string& name, const std::string& title, const std::string& caption, const std::vector<Curve>& curves,
                       const std::string& symbol, const std::string& unit, const std::string& unit_tag,
                       const std::function<const Vec3&(const Trace&, std::size_t)>& get, int w) {
  std::vector<std::pair<std::string, Quantity>> qs;
  for (int j = 0; j < 3; ++j)
    qs.push_back({fmt::format("{}{}_{}", symbol, j + 1, unit_tag), [get, j](const Trace& tr, std::size_t i) { return get(tr, i)[j]; }});
  std::vector<std::vector<int>> cols;
  Figure f;
  f.name = name;
  f.title = title;
  f.caption = caption;
  f.data = window_table(curves, qs, w, cols);
  for (int j = 0; j < 3; ++j) {
    Panel p;
    p.title = fmt::format("joint {}", j + 1);
    p.xlabel = "t [s]";
    p.ylabel = fmt::format("{}_{} [{}]", symbol, j + 1, unit);
    for (std::size_t c = 0; c < curves.size(); ++c) {
      Series band = line("", curves[c].color, 0, cols[c][j] + 1);
      band.style = SeriesStyle::band;
      band.y2 = cols[c][j] + 2;
      p.series.push_back(band);
    }
    for (std::size_t c = 0; c < curves.size(); ++c) p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][j], 1.5));
    f.panels.push_back(p);
  }
  return f;
}

std::string window_text(int w, double period) {
  return fmt::format("Each curve is the mean over consecutive {} ms windows ({} control samples); the light band around it spans "
                     "the minimum to the maximum in the window, so switching (chattering) shows as a wide band. The raw "
                     "samples are in trace.csv of `deltatune simulate --out DIR`.",
                     w * period * 1e3, w);
}

std::string trajectory_text(const ProblemSetup& s) {
  return fmt::format("Trajectory {:.3f} s, path {:.3f} m, peak speed {:.2f} m/s, a_max {} m/s^2; control period {} ms, {} x {} "
                     "sub-steps.",
                     s.trajectory.duration(), s.trajectory.path_length(), s.trajectory.peak_speed(), s.problem.trajectory.a_max,
                     s.problem.sim.period * 1e3, to_string(s.problem.sim.integrator), s.problem.sim.substeps);
}

std::string ordinal(int k) {
  const int t = k % 100;
  const char* suf = (t >= 11 && t <= 13) ? "th" : k % 10 == 1 ? "st" : k % 10 == 2 ? "nd" : k % 10 == 3 ? "rd" : "th";
  return fmt::format("{}{}", k, suf);
}

std::string stride_text(int stride, double period) {
  return stride == 1 ? fmt::format("Curves show every control sample ({} ms).", period * 1e3)
                     : fmt::format("Curves show every {} control sample ({} ms apart; the metrics use every sample).",
                                   ordinal(stride), stride * period * 1e3);
}

}  // namespace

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

Document tune_report(const TuneReportInput& in) {
  if (!in.setup || !in.config || !in.summary || !in.bounds || !in.certificate)
    throw std::invalid_argument("tune_report: setup, config, summary, bounds and certificate are required");
  const ProblemSetup& setup = *in.setup;
  const TuneConfig& cfg = *in.config;
  const TuneSummary& s = *in.summary;

  const Scenario& sc = cfg.scenarios.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(cfg.scenarios.front());
  SimOptions so = setup.problem.sim;
  so.record_trace = true;
  const SimResult before = simulate(setup.model, setup.trajectory, cfg.controller, cfg.start, sc, so);
  const SimResult after = simulate(setup.model, setup.trajectory, cfg.controller, s.best, sc, so);
  const std::string law = display_name(cfg.controller);
  const std::string where = fmt::format("{}, {}", setup.problem.name, law);

  Document doc;
  doc.title = fmt::format("deltatune tune: {} for {}", law, setup.problem.name);
  doc.command = in.command_line;

  Section& run = doc.add_section("Tuning run");
  run.list({fmt::format("Problem {} ({}), controller {}, config {}", setup.problem.name, setup.problem.path, law, in.config_path),
            fmt::format("Seed {}, {} thread(s), {} evaluations in {:.2f} s, termination: {}", s.seed, s.threads, s.evaluations,
                        s.wall_s, to_string(s.termination)),
            s.message,
            fmt::format("Bounds: beta_2 {:.4g} kg m^2, K_c {:.4g} kg m^2/rad, K_G {:.4g} N m, V_m {:.4g} rad/s, mu {:.4g} N m s/rad "
                        "({}); l_d {:.4g} N m ({})",
                        in.bounds->beta_2.value, in.bounds->K_c.value, in.bounds->K_G.value, in.bounds->V_m.value,
                        in.bounds->mu.value, in.bounds->mu.source, s.best_result.l_d_used, s.l_d_source),
            s.feasible ? (in.gains_written.empty() ? std::string("A feasible gain set was found.")
                                                   : "Tuned gains written to " + in.gains_written)
                       : "No feasible gain set found; tightest: " + s.tightest});
  if (s.margins) {
    const MarginAnalysis& m = *s.margins;
    run.list({fmt::format("Sampled-data margins of the result (T {:.3g} ms, delay {} periods, J in [{:.4g}, {:.4g}] kg m^2, "
                          "worst case over the gain box): PM {:.1f} deg, GM {:.2f} dB, M_s {:.3f}, delay margin {:.2f} periods, "
                          "stable at delay {} + {}: {}. Targets PM >= {:.0f} deg, GM >= {:.1f} dB, M_s <= {:.2g}: {}.",
                          1e3 * m.loop.period, m.loop.delay, m.J_lo, m.J_hi, m.worst_pm_deg, m.worst_gm_db, m.worst_ms,
                          m.worst_delay_margin_periods, m.loop.delay, m.targets.extra_delay,
                          m.worst_spectral_radius_extra < 1.0 ? "yes" : "no", m.targets.pm_deg, m.targets.gm_db, m.targets.ms,
                          cfg.margins ? (m.holds ? "met" : "missed") : "not enforced (constraints.margins: off)"),
              fmt::format("{} of {} evaluations were not simulated: their margins failed by far.", s.skipped, s.evaluations)});
    if (cfg.feedforward.kind != FeedforwardKind::none)
      run.paragraph("Feedforward under the tuned feedback (every candidate was simulated with it; it does not change the "
                    "margins): " + cfg.feedforward.describe() + ".");
    run.figure(nyquist_figure(m, "tune_nyquist", fmt::format("Nyquist curve of the tuned {} loop at its binding case, {}", law,
                                                             setup.problem.name)));
    // The nonlinear check beside it: the tuned gains with each scenario's delay raised one period at a time.
    std::vector<Scenario> tuned;
    for (const auto& r : s.best_result.scenarios) tuned.push_back(setup.problem.scenario(r.scenario));
    const int upto = std::min(15, m.loop.delay + std::max(m.targets.extra_delay,
                                                          static_cast<int>(std::ceil(m.worst_delay_margin_periods))) + 1);
    run.figure(delay_sweep_figure(delay_sweep(setup.model, setup.trajectory, cfg.controller, s.best, tuned, setup.problem.sim, m, upto),
                                  "tune_delay_sweep", fmt::format("Delay sweep of the tuned {} gains, {}", law, setup.problem.name)));
  }

  if (!in.rounds.empty()) {
    Section& cg = doc.add_section("Counterexample-guided rounds");
    cg.table(falsify_rounds_table(in.rounds));
    std::vector<std::string> points;
    for (const FalsifyRound& r : in.rounds)
      if (r.feasible)
        points.push_back(fmt::format("Round {}: lowest rho {:+.4f} at {}{}", r.round, r.worst_rho, r.point,
                                     r.note.empty() ? "" : ". " + r.note));
    cg.list(points);
  }

  Section& res = doc.add_section("Results");
  res.table(tune_scenario_table(s));
  {
    TextTable g;
    g.name = "tune_gains";
    g.caption = "Gains, SI joint side: the start point and the result";
    g.columns = {{"gain", 8, true, ""}, {"start", 12}, {"tuned", 12}, {"range", 0, true, "  "}};
    for (int i = 0; i <= kPhiIndex; ++i) {
      std::string range = "fixed";
      for (const FreeGain& fg : cfg.free)
        if (fg.index == i) range = fmt::format("[{:.4g}, {:.4g}] {}", fg.lo, fg.hi, fg.log_scale ? "log" : "linear");
      g.rows.push_back({tunable_name(i), fmt::format("{:.5g}", gain_value(cfg.start, i)), fmt::format("{:.5g}", gain_value(s.best, i)),
                        range});
    }
    res.table(g);
  }
  res.table(certificate_lines_table(*in.certificate));
  if (in.evidence && in.bounds->l_d)
    res.paragraph(fmt::format(
        "Assumption 1 (max ||qdot|| {:.4g} <= V_m {:.4g} rad/s): {}; Assumption 2 (max ||d|| {:.4g} <= l_d {:.4g} N m): {}",
        in.evidence->max_qdot_norm, in.bounds->V_m.value, in.evidence->assumption_1 ? "holds" : "FAILS", in.evidence->max_d_norm,
        in.bounds->l_d->value, in.evidence->assumption_2.value_or(false) ? "holds" : "FAILS"));

  Section& prog = doc.add_section("Search progress");
  {
    Figure f;
    f.name = "tune_cost";
    f.title = fmt::format("Tuning cost against evaluations, {}", where);
    f.caption = "objective of every evaluation (feasible and infeasible points) and the best feasible cost so far; log scale";
    DataTable& t = f.data;
    t.columns = {"eval", "cost_m", "feasible", "cost_feasible_m", "cost_infeasible_m", "best_feasible_m"};
    double best = kNaN;
    for (const Evaluation& e : s.history) {
      const bool ok = e.feasible && std::isfinite(e.cost);
      if (ok && (!std::isfinite(best) || e.cost < best)) best = e.cost;
      t.rows.push_back({static_cast<double>(e.index), e.cost, e.feasible ? 1.0 : 0.0, ok ? e.cost : kNaN, ok ? kNaN : e.cost, best});
    }
    Panel p;
    p.xlabel = "evaluation [-]";
    p.ylabel = "cost J [m]";
    p.logscale_y = true;
    Series inf = line("infeasible evaluation", "#bbbbbb", 0, 4);
    inf.style = SeriesStyle::points;
    Series fe = line("feasible evaluation", "#1f77b4", 0, 3);
    fe.style = SeriesStyle::points;
    Series b = line("best feasible so far", series_color(law), 0, 5, 2.0);
    b.style = SeriesStyle::steps;
    p.series = {inf, fe, b};
    f.panels.push_back(p);
    f.height_px = 440;
    prog.figure(f);
  }
  if (!s.constraint_names.empty()) {
    Figure f;
    f.name = "tune_constraints";
    f.title = fmt::format("Constraint margins against evaluations, {}", where);
    f.caption = "scaled margin -c of each constraint (c <= 0 is feasible, so points above the zero line satisfy it); "
                "(15)-(17) are scaled by |lhs| + |rhs|; pm, gm, ms by their targets, stability and extra_delay are "
                "1 - spectral radius (configs/README.md)";
    DataTable& t = f.data;
    t.add_column("eval");
    for (const auto& nme : s.constraint_names) t.add_column("margin_" + nme);
    for (const Evaluation& e : s.history) {
      std::vector<double> row{static_cast<double>(e.index)};
      for (std::size_t i = 0; i < s.constraint_names.size(); ++i) row.push_back(i < e.constraints.size() ? -e.constraints[i] : kNaN);
      t.rows.push_back(std::move(row));
    }
    Panel p;
    p.xlabel = "evaluation [-]";
    p.ylabel = "scaled margin -c [-] (> 0 holds)";
    p.key = "outside right top";
    for (std::size_t i = 0; i < s.constraint_names.size(); ++i) {
      // Distinct colours per constraint (these are not controllers, so the controller palette does not apply).
      static const char* const cc[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
                                       "#17becf", "#bcbd22", "#d62728", "#7f7f7f", "#aec7e8", "#ffbb78"};
      Series sr = line(s.constraint_names[i], cc[i % 12], 0, static_cast<int>(i) + 1);
      sr.style = SeriesStyle::points;
      p.series.push_back(sr);
    }
    RefLine z;
    z.title = "0 (boundary)";
    z.value = 0;
    p.lines.push_back(z);
    f.panels.push_back(p);
    f.height_px = 440;
    prog.figure(f);
  }

  Section& ba = doc.add_section("Before and after");
  std::vector<Curve> curves{{"before (start gains)", kBeforeColor, &*before.trace}, {"after (tuned gains)", series_color(law), &*after.trace}};
  std::size_t n = std::max(before.trace->t.size(), after.trace->t.size());
  const int k = in.stride > 0 ? in.stride : auto_stride(n);
  ba.paragraph(fmt::format("Scenario {}: tracking error with the start gains ({}, RMSE {:.4e} m, {}) and the tuned gains (RMSE "
                           "{:.4e} m, {}). {}",
                           sc.name, cfg.start_source, before.metrics.rmse, sim_status_text(before), after.metrics.rmse,
                           sim_status_text(after), stride_text(k, setup.problem.sim.period)));
  {
    std::vector<std::vector<int>> cols;
    Figure f;
    f.name = "tune_error";
    f.title = fmt::format("Tracking error before and after tuning, {}, scenario {}", where, sc.name);
    f.caption = "e = x_d - x per axis in mm against time, start gains and tuned gains";
    std::vector<std::pair<std::string, Quantity>> qs;
    for (int a = 0; a < 3; ++a)
      qs.push_back({"e_" + axis_name(a) + "_mm", [a](const Trace& tr, std::size_t i) { return 1e3 * (tr.x_d[i][a] - tr.x[i][a]); }});
    f.data = time_table(curves, qs, k, cols);
    for (int a = 0; a < 3; ++a) {
      Panel p;
      p.title = "axis " + axis_name(a);
      p.xlabel = "t [s]";
      p.ylabel = fmt::format("e_{} [mm]", axis_name(a));
      for (std::size_t c = 0; c < curves.size(); ++c) p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][a]));
      f.panels.push_back(p);
    }
    ba.figure(f);
  }
  doc.add_section("Files").list(
      {"index.html and report.md: this report (the same content).",
       "tune_scenarios.csv, tune_gains.csv, certificate.csv: the tables above.",
       "tune_cost.csv and tune_constraints.csv: one row per evaluation (the tuning history).",
       "NAME.png, NAME.csv, NAME.gp per figure: the image, its numbers and the gnuplot script that draws it."});
  return doc;
}

// ---------------------------------------------------------------------------------------------------------------
// certify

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

// ---------------------------------------------------------------------------------------------------------------
// fit

Document fit_report(const FitReportInput& in) {
  if (!in.summary) throw std::invalid_argument("fit_report: the summary is required");
  const FitSummary& s = *in.summary;
  const FitSeries& fs = s.series;
  const std::size_t N = fs.t.size();
  const std::string logname = std::filesystem::path(s.log_path).filename().string();

  Document doc;
  doc.title = fmt::format("deltatune fit: {} with {}", logname, in.problem_name);
  doc.command = in.command_line;
  Section& run = doc.add_section("Fit");
  run.list({fmt::format("Problem {} ({}); log {}: {} samples, {:.4g} s to {:.4g} s, period {:.4g} ms", in.problem_name, in.problem_file,
                        s.log_path, s.samples, s.t_start, s.t_end, 1e3 * s.period),
            fmt::format("Savitzky-Golay window {}, order {}; bounds with {} model; termination: {}", s.options.filter.window,
                        s.options.filter.order, to_string(s.options.reference), to_string(s.termination)),
            s.message,
            in.bounds_written.empty() ? std::string("No bounds file written.") : "Bounds file written: " + in.bounds_written});
  if (!in.console_text.empty()) doc.add_section("Console report").pre(in.console_text);

  Section& par = doc.add_section("Parameters and bounds");
  {
    TextTable t;
    t.name = "fit_parameters";
    t.caption = "Identified parameters of (R1): nominal value, estimate and standard error";
    t.columns = {{"parameter", 0, true, ""}, {"unit", 0, true, "  "}, {"nominal", 12}, {"value", 12}, {"std error", 12},
                 {"status", 0, true, "  "}, {"note", 0, true, "  "}};
    for (const auto& p : s.parameters)
      t.rows.push_back({p.name, p.unit, g6(p.nominal), g6(p.value), p.std_error ? g6(*p.std_error) : std::string("-"), to_string(p.status), p.note});
    par.table(t);
    TextTable bt;
    bt.name = "fit_bounds";
    bt.caption = "Bounds along the log (SI, joint side)";
    bt.columns = {{"bound", 0, true, ""}, {"value", 12}, {"unit", 0, true, "  "}, {"how", 0, true, "  "}};
    bt.rows.push_back({"mu", g6(s.mu.value), "N m s/rad", s.mu.note});
    bt.rows.push_back({"K_c", g6(s.K_c.value), "kg m^2/rad", s.K_c.note});
    bt.rows.push_back({"V_m", g6(s.V_m.value), "rad/s", s.V_m.note});
    if (s.l_d) bt.rows.push_back({"l_d", g6(s.l_d->value), "N m", s.l_d->note});
    if (s.l_d_quantile) bt.rows.push_back({fmt::format("l_d q{}", s.options.quantile), g6(*s.l_d_quantile), "N m", "quantile of ||d(t)|| (a statistic, not a bound)"});
    if (s.beta_1) bt.rows.push_back({"beta_1", g6(s.beta_1->value), "kg m^2", s.beta_1->note});
    if (s.beta_2) bt.rows.push_back({"beta_2", g6(s.beta_2->value), "kg m^2", s.beta_2->note});
    if (s.K_G) bt.rows.push_back({"K_G", g6(s.K_G->value), "N m", s.K_G->note});
    par.table(bt);
    if (!s.notes.empty()) par.list(s.notes);
  }

  const int k = auto_stride(N);
  if (!fs.tau_measured.empty()) {
    Section& ts = doc.add_section("Measured and model torque");
    ts.paragraph(fmt::format("Logged torque through the filter matched to the acceleration (what the identification fits) and the "
                             "identified model (R1) with friction and any modelled periodic disturbance, per joint. Residual RMS {:.4g} N m. {}",
                             s.residual_rms, stride_text(k * static_cast<int>(fs.stride), s.period)));
    Figure f;
    f.name = "fit_torque";
    f.title = "Measured and model torque, " + logname;
    f.caption = "tau_1, tau_2, tau_3 in N m against time: measured (filtered, black) and identified model (blue)";
    f.data.add_column("t_s");
    for (int j = 0; j < 3; ++j) {
      f.data.add_column(fmt::format("tau{}_measured_Nm", j + 1));
      f.data.add_column(fmt::format("tau{}_model_Nm", j + 1));
    }
    for (std::size_t i = 0; i < N; i += static_cast<std::size_t>(k)) {
      std::vector<double> r{fs.t[i]};
      for (int j = 0; j < 3; ++j) r.insert(r.end(), {fs.tau_measured[i][j], fs.tau_model[i][j]});
      f.data.rows.push_back(std::move(r));
    }
    for (int j = 0; j < 3; ++j) {
      Panel p;
      p.title = fmt::format("joint {}", j + 1);
      p.xlabel = "t [s]";
      p.ylabel = fmt::format("tau_{} [N m]", j + 1);
      p.series = {line("measured (filtered)", kDesiredColor, 0, 1 + 2 * j, 1.2), line("identified model", "#1f77b4", 0, 2 + 2 * j, 1.2, 1)};
      f.panels.push_back(p);
    }
    ts.figure(f);
  }
  if (!fs.d_norm.empty()) {
    Section& ds = doc.add_section("Lumped disturbance d(t)");
    const double dmax = *std::max_element(fs.d_norm.begin(), fs.d_norm.end());
    ds.paragraph(fmt::format("Histogram of ||d(t)|| over the {} samples of the log{}, d from (3) with the {} model; l_d is its maximum.", N,
                             fs.stride > 1 ? fmt::format(" (every {}th of its {}; l_d and its quantile use them all)", fs.stride, s.samples) : "",
                             to_string(s.options.reference)));
    const int bins = 40;
    const double top = std::max(dmax, s.l_d ? s.l_d->value : 0.0) * 1.05 + 1e-12;
    std::vector<double> count(bins, 0.0);
    for (double v : fs.d_norm) count[std::min(bins - 1, static_cast<int>(v / top * bins))] += 1;
    Figure f;
    f.name = "fit_d_histogram";
    f.title = "Histogram of ||d(t)|| along " + logname;
    f.caption = "samples per bin of the lumped disturbance norm, with l_d (max, red) and its quantile (dashed)";
    f.data.columns = {"bin_center_Nm", "samples", "bin_lo_Nm", "bin_hi_Nm"};
    for (int i = 0; i < bins; ++i)
      f.data.rows.push_back({(i + 0.5) * top / bins, count[i], i * top / bins, (i + 1) * top / bins});
    Panel p;
    p.xlabel = "||d|| [N m]";
    p.ylabel = "samples [-]";
    Series bx = line("||d(t)|| samples", "#1f77b4", 0, 1);
    bx.style = SeriesStyle::boxes;
    p.series.push_back(bx);
    if (s.l_d) {
      RefLine l;
      l.title = fmt::format("l_d = {:.4g} N m (max)", s.l_d->value);
      l.color = kBoundColor;
      l.value = s.l_d->value;
      l.vertical = true;
      l.dash = 0;
      p.lines.push_back(l);
    }
    if (s.l_d_quantile) {
      RefLine l;
      l.title = fmt::format("q{} = {:.4g} N m", s.options.quantile, *s.l_d_quantile);
      l.color = "#ff7f0e";
      l.value = *s.l_d_quantile;
      l.vertical = true;
      p.lines.push_back(l);
    }
    p.box_width = top / bins;  // bars of one bin width touch
    f.panels.push_back(p);
    f.height_px = 440;
    ds.figure(f);
  }
  {
    Section& cs = doc.add_section("Coriolis bound");
    cs.paragraph(fmt::format("||C(q, qdot)|| along the log with the {} model; mu is its maximum ({} N m s/rad).",
                             to_string(s.options.reference), g6(s.mu.value)));
    Figure f;
    f.name = "fit_c_norm";
    f.title = "||C(q, qdot)|| along " + logname;
    f.caption = "Coriolis matrix norm against time and the fitted mu";
    f.data.columns = {"t_s", "C_norm_Nms_per_rad", "qdot_norm_radps"};
    for (std::size_t i = 0; i < N; i += static_cast<std::size_t>(k)) f.data.rows.push_back({fs.t[i], fs.c_norm[i], fs.qdot_norm[i]});
    Panel p;
    p.xlabel = "t [s]";
    p.ylabel = "||C(q, qdot)|| [N m s/rad]";
    p.series.push_back(line("||C(q, qdot)||", "#1f77b4", 0, 1, 1.4));
    RefLine mu;
    mu.title = fmt::format("mu = {:.4g} N m s/rad", s.mu.value);
    mu.color = kBoundColor;
    mu.value = s.mu.value;
    p.lines.push_back(mu);
    f.panels.push_back(p);
    f.height_px = 420;
    cs.figure(f);
  }
  doc.add_section("Files").list({"index.html and report.md: this report (the same content).",
                                 "fit_parameters.csv, fit_bounds.csv: the tables.",
                                 "NAME.png, NAME.csv, NAME.gp per figure: the image, its numbers and the gnuplot script that draws it."});
  return doc;
}

}  // namespace deltatune::report
