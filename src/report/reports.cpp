#include <deltatune/report/reports.hpp>

#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/tables.hpp>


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

namespace {

/// One curve per run (its trace, its law's colour); n is the longest trace's sample count.
std::vector<Curve> run_curves(const RunReportInput& in, std::size_t& n) {
  n = 0;
  std::vector<Curve> curves;
  std::vector<std::string> used;
  for (std::size_t i = 0; i < in.runs.size(); ++i) {
    const auto& r = in.runs[i];
    if (!r.result.trace)
      throw std::invalid_argument(fmt::format("run_report: run '{}' has no trace (record_trace off)", r.label));
    n = std::max(n, r.result.trace->t.size());
    // The law's colour for the first set of each law, then the palette's others (two NPD-SMC sets: green, brown).
    std::string c = series_color(display_name(r.type));
    if (std::find(used.begin(), used.end(), c) != used.end()) c = series_color(r.label, static_cast<int>(i));
    used.push_back(c);
    curves.push_back({r.label, c, &*r.result.trace});
  }
  return curves;
}

void runs_section(Document& doc, const RunReportInput& in, const ProblemSetup& setup) {
  Section& runs = doc.add_section("Runs");
  runs.paragraph(fmt::format("Problem {} ({}), scenario {}. {}", setup.problem.name, setup.problem.path, in.scenario,
                             trajectory_text(setup)));
  std::vector<std::string> items;
  for (std::size_t i = 0; i < in.runs.size(); ++i) {
    const auto& r = in.runs[i];
    items.push_back(fmt::format("{}: controller {}, gains {}; {} control steps, {:.3f} s", r.label, to_string(r.type),
                                r.gains_path, r.result.steps, r.result.end_time));
    if (i < in.verdicts.size() && !in.verdicts[i].empty())
      items.push_back(fmt::format("{} verdict: {}", r.label, in.verdicts[i]));
  }
  items.insert(items.end(), in.notes.begin(), in.notes.end());
  runs.list(items);
}

void results_section(Document& doc, const RunReportInput& in) {
  Section& res = doc.add_section("Results");
  res.table(metrics_table(in.runs));
  std::vector<std::string> lines;
  if (in.runs.size() == 1) lines.push_back(metrics_line(in.runs.front().result.metrics));
  lines.insert(lines.end(), in.result_lines.begin(), in.result_lines.end());
  for (const auto& l : lines) res.paragraph(l);
}

void error_section(Document& doc, const std::vector<Curve>& curves, int k, const std::string& where, double period) {
  Section& err = doc.add_section("Tracking error");
  err.paragraph(
      "Cartesian tracking error e = x_d - x of the end effector, one figure per axis as in the paper's Figs. 3-5 "
      "(case 1) and 9-11 (case 2). " +
      stride_text(k, period));
  for (int a = 0; a < 3; ++a)
    err.figure(error_figure(curves, a, k, where, "error_" + axis_name(a),
                            fmt::format("e_{} in mm against time, one curve per controller", axis_name(a))));
}

void torque_section(Document& doc, const RunReportInput& in, const ProblemSetup& setup,
                    const std::vector<Curve>& curves, int w, const std::string& where) {
  Section& tq = doc.add_section("Joint torques");
  tq.paragraph(
      fmt::format("Joint-side torques tau_i (after the gearbox), as in the paper's Figs. 6-8; the plant saturates at "
                  "+-{} N m. {}",
                  setup.problem.scenario(in.scenario).plant.loop.torque_limit, window_text(w, setup.problem.period())));
  tq.figure(envelope_figure(
      "torques", "Joint torques, " + where,
      "tau_1, tau_2, tau_3 in N m against time, one colour per controller: window mean (line) and min-max (band)",
      curves, "tau", "N m", "Nm", [](const Trace& tr, std::size_t i) -> const Vec3& { return tr.tau[i]; }, w,
      setup.problem.scenario(in.scenario).plant.loop.torque_limit));
}

/// The desired path's columns first ("desired_x_mm", ...), then each run's actual position; ca[c] holds run c's
/// x, y, z column indices.
std::pair<Figure, std::vector<std::vector<int>>> path_figure(const std::vector<Curve>& curves, int k,
                                                             const std::string& name) {
  const Trace* longest = curves.empty() ? nullptr : longest_trace(curves);
  std::vector<std::pair<std::string, Quantity>> qs, qd;
  for (int a = 0; a < 3; ++a) {
    qs.push_back({axis_name(a) + "_mm", [a](const Trace& tr, std::size_t i) { return 1e3 * tr.x[i][a]; }});
    qd.push_back({axis_name(a) + "_mm", [a](const Trace& tr, std::size_t i) { return 1e3 * tr.x_d[i][a]; }});
  }
  std::vector<std::vector<int>> cd, ca;
  DataTable t = time_table({{"desired", kDesiredColor, longest}}, qd, k, cd);
  DataTable ta = time_table(curves, qs, k, ca);
  for (std::size_t c = 1; c < ta.columns.size(); ++c) t.columns.push_back(ta.columns[c]);
  for (std::size_t r = 0; r < t.rows.size(); ++r)
    t.rows[r].insert(t.rows[r].end(), ta.rows[r].begin() + 1, ta.rows[r].end());
  for (auto& v : ca)
    for (int& i : v) i += 3;
  Figure f;
  f.name = name;
  f.data = std::move(t);
  return {std::move(f), ca};
}

Figure path_3d_figure(const std::vector<Curve>& curves, int k, const std::string& where) {
  auto [f, ca] = path_figure(curves, k, "path_3d");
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
  return f;
}

// The path in the plane of its two widest axes (path_plane): the x-z plane for a path in a vertical plane, x-y for a
// circle at constant z. The figure's name says the plane: path_xy, path_xz or path_yz.
Figure path_plane_figure(const std::vector<Curve>& curves, int k, const std::string& where) {
  const Trace* longest = longest_trace(curves);
  const auto [a, b] = longest ? path_plane(*longest) : std::pair{0, 2};
  const std::string an = axis_name(a), bn = axis_name(b);
  auto [f, ca] = path_figure(curves, k, "path_" + an + bn);
  f.title = fmt::format("End-effector path in the {}-{} plane, {}", an, bn, where);
  f.caption = fmt::format("{} against {} in mm, equal scales, desired and actual (the plane in which the desired path "
                          "spreads most)", bn, an);
  Panel p;
  p.equal_scale = true;
  p.xlabel = an + " [mm]";
  p.ylabel = bn + " [mm]";
  for (std::size_t c = 0; c < curves.size(); ++c)
    p.series.push_back(line(curves[c].label + " (actual)", curves[c].color, ca[c][a], ca[c][b], 1.5));
  p.series.push_back(line("desired", kDesiredColor, 1 + a, 1 + b, 1.5, 1));
  p.key = "outside right top";
  f.panels.push_back(p);
  f.height_px = 460;
  return f;
}

void path_section(Document& doc, const RunReportInput& in, const std::vector<Curve>& curves, int k,
                  const std::string& where) {
  Section& ps = doc.add_section("Path");
  double worst = 0;
  for (const auto& r : in.runs) worst = std::max(worst, r.result.metrics.max_error);
  ps.paragraph(
      fmt::format("Desired path x_d (black, dashed) and the actual end-effector path x of each controller (largest "
                  "error {:.3f} mm).{}",
                  1e3 * worst,
                  worst < 1e-3 ? " The errors are below a millimetre, so the curves lie on top of each other at this "
                                 "scale: the error figures above show the difference."
                               : ""));
  ps.figure(path_3d_figure(curves, k, where));
  ps.figure(path_plane_figure(curves, k, where));
}

void sliding_section(Document& doc, const std::vector<Curve>& curves, int w, const std::string& where, double period) {
  Section& ss = doc.add_section("Sliding variable");
  ss.paragraph(
      "s = q~' + lambda q~ per joint (the argument of the switching term of (10)), with each controller's own "
      "lambda. " +
      window_text(w, period));
  ss.figure(envelope_figure(
      "sliding", "Sliding variable s, " + where,
      "s_1, s_2, s_3 in rad/s against time, one colour per controller: window mean (line) and min-max (band)", curves,
      "s", "rad/s", "radps", [](const Trace& tr, std::size_t i) -> const Vec3& { return tr.s[i]; }, w));
}

}  // namespace

Document run_report(const RunReportInput& in) {
  if (!in.setup) throw std::invalid_argument("run_report: no problem setup");
  const ProblemSetup& setup = *in.setup;
  std::size_t n = 0;
  const std::vector<Curve> curves = run_curves(in, n);
  const int k = in.stride > 0 ? in.stride : auto_stride(n);
  const std::string where = fmt::format("{}, scenario {}", setup.problem.name, in.scenario);
  const double period = setup.problem.period();
  const int w = envelope_window(n, period);

  Document doc;
  doc.title = fmt::format("deltatune {}: {}", in.command, where);
  doc.command = in.command_line;
  if (in.command == "simulate")  // the warning simulate prints for its one run
    for (const auto& r : in.runs)
      if (r.result.status == SimStatus::ok && !saturation_warning(r.result.metrics).empty())
        doc.warnings.push_back(saturation_warning(r.result.metrics));
  runs_section(doc, in, setup);
  results_section(doc, in);
  error_section(doc, curves, k, where, period);
  torque_section(doc, in, setup, curves, w, where);
  path_section(doc, in, curves, k, where);
  sliding_section(doc, curves, w, where, period);
  doc.add_section("Files").list(
      {"index.html and report.md: this report (the same content).", "metrics.csv: the table above.",
       "NAME.png, NAME.csv, NAME.gp per figure: the image, the numbers behind it (first column t_s, then one column "
       "per "
       "controller and quantity, with units in the names: mm, N m, rad/s) and the gnuplot script that draws it "
       "(run `gnuplot NAME.gp` in this folder)."});
  return doc;
}

// ---------------------------------------------------------------------------------------------------------------
// tune

TextTable falsify_rounds_table(const std::vector<FalsifyRound>& rounds) {
  TextTable t;
  t.name = "tune_falsify_rounds";
  t.caption =
      "Counterexample-guided rounds: tune, falsify the result over the problem's uncertainty set, add the worst "
      "case to the scenarios, tune again from the last gains";
  t.columns = {{"round", 5, false, "  ", "round"},
               {"nominal RMSE [mm]", 17, false, " ", "nominal_rmse_mm"},
               {"tune evals", 10, false, " ", "tune_evaluations"},
               {"falsify evals", 13, false, " ", "falsify_evaluations"},
               {"lowest rho", 10, false, " ", "lowest_rho"},
               {"clause", 22, true, "  "},
               {"scenario added", 0, true, "  "}};
  for (const FalsifyRound& r : rounds)
    t.rows.push_back({fmt::format("{}", r.round),
                      r.feasible ? fmt::format("{:.4f}", 1e3 * r.nominal_rmse) : "infeasible",
                      fmt::format("{}", r.tune_evaluations), fmt::format("{}", r.falsify_evaluations),
                      r.feasible ? fmt::format("{:+.4f}", r.worst_rho) : "-", r.feasible ? r.binding : "-",
                      r.added.empty() ? "(none)" : r.added});
  return t;
}

// ---------------------------------------------------------------------------------------------------------------
// certify

Figure sampled_cdf_figure(const SampleStatistics& st, const Spec& spec, const std::string& name,
                          const std::string& title) {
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
  f.caption =
      "Empirical distribution over the sampled plants: the share of plants at or below each value (a run that did "
      "not finish counts at its partial value).";
  f.data.columns = {"share", "rmse_mm", "peak_torque_Nm"};
  const double n = static_cast<double>(rmse.size());
  for (std::size_t i = 0; i < rmse.size(); ++i)
    f.data.rows.push_back({(static_cast<double>(i) + 1.0) / n, rmse[i], peak[i]});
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

}  // namespace deltatune::report
