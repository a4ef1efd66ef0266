// The report of `fit` (reports.hpp): the fit's numbers, tables and figures from its summary and series.
#include <deltatune/report/reports.hpp>

#include <deltatune/report/tables.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "report_detail.hpp"

namespace deltatune::report {

namespace {

// "Fit" and "Console report": the run.
void add_fit_section(Document& doc, const FitReportInput& in) {
  const FitSummary& s = *in.summary;
  Section& run = doc.add_section("Fit");
  run.list(
      {fmt::format("Problem {} ({}); log {}: {} samples, {:.4g} s to {:.4g} s, period {:.4g} ms", in.problem_name,
                   in.problem_file, s.log_path, s.samples, s.t_start, s.t_end, 1e3 * s.period),
       fmt::format("Savitzky-Golay window {}, order {}; bounds with {} model; termination: {}", s.options.filter.window,
                   s.options.filter.order, to_string(s.options.reference), to_string(s.termination)),
       s.message,
       in.bounds_written.empty() ? std::string("No bounds file written.")
                                 : "Bounds file written: " + in.bounds_written});
  if (!in.console_text.empty()) doc.add_section("Console report").pre(in.console_text);
}

// "Parameters and bounds": the identified parameters and the bounds along the log.
void add_parameters_section(Document& doc, const FitSummary& s) {
  Section& par = doc.add_section("Parameters and bounds");
  TextTable t;
  t.name = "fit_parameters";
  t.caption = "Identified parameters of (R1): nominal value, estimate and standard error";
  t.columns = {{"parameter", 0, true, ""},   {"unit", 0, true, "  "},
               {"nominal", 12, false, " ", "nominal_si"}, {"value", 12, false, " ", "value_si"},
               {"std error", 12, false, " ", "std_error_si"}, {"status", 0, true, "  "},
               {"note", 0, true, "  "}};
  for (const auto& p : s.parameters)
    t.rows.push_back({p.name, p.unit, g6(p.nominal), g6(p.value), p.std_error ? g6(*p.std_error) : std::string("-"),
                      to_string(p.status), p.note});
  par.table(t);
  TextTable bt;
  bt.name = "fit_bounds";
  bt.caption = "Bounds along the log (SI, joint side)";
  bt.columns = {{"bound", 0, true, ""}, {"value", 12, false, " ", "value_si"}, {"unit", 0, true, "  "},
                {"how", 0, true, "  "}};
  bt.rows.push_back({"mu", g6(s.mu.value), "N m s/rad", s.mu.note});
  bt.rows.push_back({"K_c", g6(s.K_c.value), "kg m^2/rad", s.K_c.note});
  bt.rows.push_back({"V_m", g6(s.V_m.value), "rad/s", s.V_m.note});
  if (s.l_d) bt.rows.push_back({"l_d", g6(s.l_d->value), "N m", s.l_d->note});
  if (s.l_d_quantile)
    bt.rows.push_back({fmt::format("l_d q{}", s.options.quantile), g6(*s.l_d_quantile), "N m",
                       "quantile of ||d(t)|| (a statistic, not a bound)"});
  if (s.beta_1) bt.rows.push_back({"beta_1", g6(s.beta_1->value), "kg m^2", s.beta_1->note});
  if (s.beta_2) bt.rows.push_back({"beta_2", g6(s.beta_2->value), "kg m^2", s.beta_2->note});
  if (s.K_G) bt.rows.push_back({"K_G", g6(s.K_G->value), "N m", s.K_G->note});
  par.table(bt);
  if (!s.notes.empty()) par.list(s.notes);
}

// "Measured and model torque" (a log with torques).
void add_torque_section(Document& doc, const FitReportInput& in) {
  const FitSummary& s = *in.summary;
  const FitSeries& fs = s.series;
  const std::size_t N = fs.t.size();
  const std::string logname = std::filesystem::path(s.log_path).filename().string();
  const int k = auto_stride(N);
  Section& ts = doc.add_section("Measured and model torque");
  ts.paragraph(
      fmt::format("Logged torque through the filter matched to the acceleration (what the identification fits) and the "
                  "identified model (R1) with friction and any modelled periodic disturbance, per joint. Residual RMS "
                  "{:.4g} N m. {}",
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
    p.series = {line("measured (filtered)", kDesiredColor, 0, 1 + 2 * j, 1.2),
                line("identified model", "#1f77b4", 0, 2 + 2 * j, 1.2, 1)};
    f.panels.push_back(p);
  }
  ts.figure(f);
}

// "Lumped disturbance d(t)": the histogram of ||d(t)|| with l_d and its quantile.
void add_disturbance_section(Document& doc, const FitReportInput& in) {
  const FitSummary& s = *in.summary;
  const FitSeries& fs = s.series;
  const std::size_t N = fs.t.size();
  const std::string logname = std::filesystem::path(s.log_path).filename().string();
  Section& ds = doc.add_section("Lumped disturbance d(t)");
  const double dmax = *std::max_element(fs.d_norm.begin(), fs.d_norm.end());
  ds.paragraph(fmt::format(
      "Histogram of ||d(t)|| over the {} samples of the log{}, d from (3) with the {} model; l_d is its maximum.", N,
      fs.stride > 1 ? fmt::format(" (every {}th of its {}; l_d and its quantile use them all)", fs.stride, s.samples)
                    : "",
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

// "Coriolis bound": ||C(q, qdot)|| along the log with mu.
void add_coriolis_section(Document& doc, const FitReportInput& in) {
  const FitSummary& s = *in.summary;
  const FitSeries& fs = s.series;
  const std::size_t N = fs.t.size();
  const std::string logname = std::filesystem::path(s.log_path).filename().string();
  const int k = auto_stride(N);
  Section& cs = doc.add_section("Coriolis bound");
  cs.paragraph(fmt::format("||C(q, qdot)|| along the log with the {} model; mu is its maximum ({} N m s/rad).",
                           to_string(s.options.reference), g6(s.mu.value)));
  Figure f;
  f.name = "fit_c_norm";
  f.title = "||C(q, qdot)|| along " + logname;
  f.caption = "Coriolis matrix norm against time and the fitted mu";
  f.data.columns = {"t_s", "C_norm_Nms_per_rad", "qdot_norm_radps"};
  for (std::size_t i = 0; i < N; i += static_cast<std::size_t>(k))
    f.data.rows.push_back({fs.t[i], fs.c_norm[i], fs.qdot_norm[i]});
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

}  // namespace

Document fit_report(const FitReportInput& in) {
  if (!in.summary) throw std::invalid_argument("fit_report: the summary is required");
  const FitSummary& s = *in.summary;
  Document doc;
  doc.title =
      fmt::format("deltatune fit: {} with {}", std::filesystem::path(s.log_path).filename().string(), in.problem_name);
  doc.command = in.command_line;
  doc.warnings = s.warnings;  // what `fit` printed on stderr, one line each
  add_fit_section(doc, in);
  add_parameters_section(doc, s);
  if (!s.series.tau_measured.empty()) add_torque_section(doc, in);
  if (!s.series.d_norm.empty()) add_disturbance_section(doc, in);
  add_coriolis_section(doc, in);
  doc.add_section("Files").list(
      {"index.html and report.md: this report (the same content).", "fit_parameters.csv, fit_bounds.csv: the tables.",
       "NAME.png, NAME.csv, NAME.gp per figure: the image, its numbers and the gnuplot script that draws it."});
  return doc;
}

}  // namespace deltatune::report
