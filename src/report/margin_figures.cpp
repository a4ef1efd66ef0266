#include <deltatune/report/margin_figures.hpp>

#include <cmath>
#include <fmt/format.h>
#include <limits>

namespace deltatune::report {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kColors[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"};
}  // namespace

Figure nyquist_figure(const MarginAnalysis& m, const std::string& name, const std::string& title) {
  Figure f;
  f.name = name;
  f.title = title;
  const LoopMargins& l = m.where;
  f.caption = fmt::format(
      "Nyquist curve of the binding loop (J = {:.4g} kg m^2, k_p = {:.4g} N m/rad, k_d = {:.4g} N m s/rad, delay {} "
      "period(s)): PM {:.1f} deg at w_c = {:.4g} rad/s, GM {:.2f} dB, M_s {:.3f}. It must pass outside the dashed circle "
      "|1 + L| = 1/{:.3g} around -1 (the M_s target) and to the right of -1.",
      l.J, l.k_p, l.k_d, m.loop.delay, l.pm_deg, l.wc, l.gm_db, l.ms, m.targets.ms);
  f.data.columns = {"re_L", "im_L", "unit_x", "unit_y", "ms_x", "ms_y", "minus1_x", "minus1_y"};
  const int n = 600;
  const double w_hi = M_PI / m.loop.period, w_lo = 1e-3 * w_hi;
  for (int i = 0; i <= n; ++i) {
    const double w = w_lo * std::pow(w_hi / w_lo, static_cast<double>(i) / n);
    const std::complex<double> L = loop_response(m.loop, l.J, l.k_p, l.k_d, w);
    const bool shown = std::abs(L) <= 4.0;
    const double th = 2.0 * M_PI * i / n, r = 1.0 / m.targets.ms;
    f.data.rows.push_back({shown ? L.real() : kNaN, shown ? L.imag() : kNaN, std::cos(th), std::sin(th), -1.0 + r * std::cos(th),
                           r * std::sin(th), i == 0 ? -1.0 : kNaN, i == 0 ? 0.0 : kNaN});
  }
  Panel p;
  p.xlabel = "Re L [-]";
  p.ylabel = "Im L [-]";
  p.equal_scale = true;
  p.key = "outside right top";
  Series curve{"L(exp(j w T)), 0 < w <= pi/T", "#1f77b4", 0, 1};
  curve.line_width = 1.8;
  Series unit{"unit circle", "#7f7f7f", 2, 3};
  unit.dash = 2;
  Series ms{fmt::format("|1 + L| = 1/{:.3g} (M_s target)", m.targets.ms), "#d62728", 4, 5};
  ms.dash = 1;
  Series minus1{"-1", "#000000", 6, 7};
  minus1.style = SeriesStyle::points;
  minus1.point_size = 1.5;
  p.series = {curve, unit, ms, minus1};
  f.panels.push_back(p);
  f.height_px = 560;
  return f;
}

Figure delay_sweep_figure(const DelaySweep& sw, const std::string& name, const std::string& title) {
  Figure f;
  f.name = name;
  f.title = title;
  f.caption = fmt::format(
      "Nonlinear simulation with each scenario's delay raised one period at a time until an event (RMSE doubled, a step at "
      "the torque limit, or a run that does not finish: plotted at its penalty of 1 m or more). Required: no event up to "
      "delay {}; the linear analysis predicts instability from delay {}.",
      sw.required_delay, sw.predicted_first_unstable);
  f.data.columns = {"delay_periods"};
  int d_max = 0;
  for (const auto& s : sw.scenarios)
    for (int d : s.delays) d_max = std::max(d_max, d);
  for (const auto& s : sw.scenarios) f.data.add_column(s.scenario + "_rmse_mm");
  for (int d = 0; d <= d_max; ++d) {
    std::vector<double> row{static_cast<double>(d)};
    for (const auto& s : sw.scenarios) {
      double v = kNaN;
      for (std::size_t i = 0; i < s.delays.size(); ++i)
        if (s.delays[i] == d) v = 1e3 * s.rmse[i];
      row.push_back(v);
    }
    f.data.rows.push_back(row);
  }
  Panel p;
  p.xlabel = "delay [control periods]";
  p.ylabel = "RMSE [mm]";
  p.logscale_y = true;
  p.key = "outside right top";
  for (std::size_t i = 0; i < sw.scenarios.size(); ++i) {
    Series s{sw.scenarios[i].scenario, kColors[i % 8], 0, static_cast<int>(i) + 1};
    s.style = SeriesStyle::lines;
    p.series.push_back(s);
  }
  RefLine req{fmt::format("required: delay {}", sw.required_delay), "#2ca02c", static_cast<double>(sw.required_delay), true, 1};
  RefLine pred{fmt::format("predicted unstable: delay {}", sw.predicted_first_unstable), "#d62728",
               static_cast<double>(sw.predicted_first_unstable), true, 2};
  p.lines = {req, pred};
  f.panels.push_back(p);
  f.height_px = 460;
  return f;
}

}  // namespace deltatune::report
