#include <deltatune/report/margin_figures.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fmt/format.h>
#include <limits>

namespace deltatune::report {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kColors[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"};
}  // namespace

std::vector<double> figure_frequencies(const LoopOptions& loop, int n) {
  std::vector<double> w = log_frequencies(loop, 1e-3 * M_PI / loop.period, n);
  if (loop.backward_difference()) w.pop_back();
  return w;
}

std::vector<WorstLoop> distinct_loops(const std::vector<WorstLoop>& loops) {
  std::vector<WorstLoop> out;
  for (const WorstLoop& l : loops) {
    auto same = [&](const WorstLoop& o) {
      return o.loop.J == l.loop.J && o.loop.k_p == l.loop.k_p && o.loop.k_d == l.loop.k_d;
    };
    const auto it = std::find_if(out.begin(), out.end(), same);
    if (it == out.end()) out.push_back(l);
    else it->role += "+" + l.role;
  }
  return out;
}

namespace {

// A loop's first role as a column name: letters, digits and '_' ("worst M_s+worst PM" -> "worst_M_s"). The first
// roles of distinct_loops differ when the roles given did.
std::string role_column(const std::string& role) {
  std::string c = role.substr(0, role.find('+'));
  for (char& ch : c)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return c;
}

std::string loop_title(const WorstLoop& l) {
  return fmt::format("{}: J {:.4g}, k_p {:.4g}, k_d {:.4g}", l.role, l.loop.J, l.loop.k_p, l.loop.k_d);
}

std::string rad_s(double w) { return fmt::format("{:.4g} rad/s", w); }

// The view of a Nyquist figure: the points with |L| <= 4 of every curve, the unit circle and the M_s circle.
struct View {
  double x0 = -1.2, x1 = 1.2, y0 = -1.2, y1 = 1.2;
  void add(double x, double y) {
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
};

// The marks of a Nyquist figure: -1, the first curve's gain crossover, and the frequencies 1, 2 and 5 x 10^k in view
// (|L| <= 4) that lie at least `gap` from every mark before them.
std::vector<Mark> frequency_marks(const LoopOptions& lp, const LoopMargins& l, const std::vector<double>& w,
                                  double gap) {
  std::vector<Mark> marks{{-1.0, 0.0, "-1", "#000000"}};
  if (l.pm_deg > -180.0) {
    const std::complex<double> L = loop_response(lp, l.J, l.k_p, l.k_d, l.wc);
    marks.push_back({L.real(), L.imag(), "w_c " + rad_s(l.wc) + fmt::format(", PM {:.1f} deg", l.pm_deg), "#2ca02c"});
  }
  for (double d = std::pow(10.0, std::floor(std::log10(w.front()))); d <= w.back(); d *= 10.0)
    for (double f : {1.0, 2.0, 5.0}) {
      if (f * d < w.front() || f * d > w.back()) continue;
      const std::complex<double> L = loop_response(lp, l.J, l.k_p, l.k_d, f * d);
      const bool apart = std::all_of(marks.begin(), marks.end(),
                                     [&](const Mark& k) { return std::hypot(k.x - L.real(), k.y - L.imag()) >= gap; });
      if (std::abs(L) <= 4.0 && apart) marks.push_back({L.real(), L.imag(), rad_s(f * d), kColors[0]});
    }
  return marks;
}

}  // namespace

Figure nyquist_figure(const MarginAnalysis& m, const std::vector<WorstLoop>& loops, const std::string& name,
                      const std::string& title) {
  Figure f;
  f.name = name;
  f.title = title;
  const std::vector<double> w = figure_frequencies(m.loop);
  const int n = static_cast<int>(w.size());
  f.data.columns = {"omega_rad_s"};
  std::vector<FrequencyResponse> fr;
  for (const WorstLoop& l : loops) {
    fr.push_back(frequency_response(m.loop, l.loop.J, l.loop.k_p, l.loop.k_d, w));
    f.data.add_column(role_column(l.role) + "_re_L");
    f.data.add_column(role_column(l.role) + "_im_L");
  }
  for (const char* c : {"unit_circle_re", "unit_circle_im", "ms_circle_re", "ms_circle_im"}) f.data.add_column(c);
  const double r = 1.0 / m.targets.ms;
  View v;
  v.add(-1.0 - r, 0.0);
  for (int i = 0; i < n; ++i) {
    std::vector<double> row{w[i]};
    for (const FrequencyResponse& x : fr) {
      row.push_back(x.L[i].real());
      row.push_back(x.L[i].imag());
      if (std::abs(x.L[i]) <= 4.0) v.add(x.L[i].real(), x.L[i].imag());
    }
    const double th = 2.0 * M_PI * i / (n - 1);
    for (double c : {std::cos(th), std::sin(th), -1.0 + r * std::cos(th), r * std::sin(th)}) row.push_back(c);
    f.data.rows.push_back(row);
  }
  Panel p;
  p.xlabel = "Re L [-]";
  p.ylabel = "Im L [-]";
  p.equal_scale = true;
  p.key = "below";
  const double pad = 0.05 * std::max(v.x1 - v.x0, v.y1 - v.y0);
  p.x_min = v.x0 - pad, p.x_max = v.x1 + pad, p.y_min = v.y0 - pad, p.y_max = v.y1 + pad;
  for (std::size_t k = 0; k < loops.size(); ++k) {
    Series c{loop_title(loops[k]), kColors[k % 8], 1 + 2 * static_cast<int>(k), 2 + 2 * static_cast<int>(k)};
    c.line_width = k == 0 ? 2.0 : 1.2;
    p.series.push_back(c);
  }
  const int circles = 1 + 2 * static_cast<int>(loops.size());
  Series unit{"unit circle", "#7f7f7f", circles, circles + 1};
  unit.dash = 2;
  Series ms{fmt::format("|1 + L| = 1/{:.3g} (M_s target)", m.targets.ms), "#d62728", circles + 2, circles + 3};
  ms.dash = 1;
  p.series.push_back(unit);
  p.series.push_back(ms);
  const double gap = 0.06 * std::max(v.x1 - v.x0, v.y1 - v.y0);
  if (!loops.empty()) p.marks = frequency_marks(m.loop, loops.front().loop, w, gap);
  else p.marks = {Mark{-1.0, 0.0, "-1", "#000000"}};
  f.caption = fmt::format(
      "Nyquist curves L(exp(j w T)), 0 < w <= pi/T, delay {} period(s); the first ({}) has its frequencies marked. "
      "Each must pass outside the dashed circle |1 + L| = 1/{:.3g} around -1 (the M_s target) and to the right of "
      "-1; a curve that encircles -1 is unstable. Legend: J [kg m^2], k_p [N m/rad], k_d [N m s/rad].",
      m.loop.delay_steps, loops.empty() ? std::string("none") : loops.front().role, m.targets.ms);
  f.panels.push_back(p);
  f.height_px = 640;
  return f;
}

Figure nyquist_figure(const MarginAnalysis& m, const std::string& name, const std::string& title) {
  const LoopMargins& shown = loop_to_show(m);
  std::vector<WorstLoop> loops{{shown.stable() ? "binding " + m.binding : "least stable", shown}};
  if (!shown.stable()) loops.push_back({"binding " + m.binding, m.where});
  Figure f = nyquist_figure(m, distinct_loops(loops), name, title);
  const LoopMargins& l = shown;
  f.caption += fmt::format(
      " First loop: J = {:.4g} kg m^2, k_p = {:.4g} N m/rad, k_d = {:.4g} N m s/rad: PM {:.1f} deg at w_c = {:.4g} "
      "rad/s, GM {:.2f} dB, M_s {:.3f}, spectral radius {:.4f}.",
      l.J, l.k_p, l.k_d, l.pm_deg, l.wc, l.gm_db, l.ms, l.spectral_radius);
  return f;
}

Figure bode_figure(const MarginAnalysis& m, const LoopMargins& l, const std::string& name, const std::string& title) {
  Figure f;
  f.name = name;
  f.title = title;
  const FrequencyResponse fr = frequency_response(m.loop, l.J, l.k_p, l.k_d, figure_frequencies(m.loop));
  f.data.columns = {"omega_rad_s", "mag_db", "phase_deg", "re", "im"};
  for (std::size_t i = 0; i < fr.omega.size(); ++i)
    f.data.rows.push_back({fr.omega[i], fr.mag_db[i], fr.phase_deg[i], fr.L[i].real(), fr.L[i].imag()});
  Panel mag;
  mag.title = "|L(exp(j w T))|";
  mag.xlabel = "omega [rad/s]";
  mag.ylabel = "|L| [dB]";
  mag.logscale_x = true;
  mag.series = {Series{"|L|", kColors[0], 0, 1}};
  mag.lines = {RefLine{"0 dB", "#7f7f7f", 0.0, false, 2}};
  Panel ph = mag;
  ph.title = "angle of L(exp(j w T))";
  ph.ylabel = "angle L [deg]";
  ph.series = {Series{"angle L (unwrapped)", kColors[0], 0, 2}};
  ph.lines.clear();
  ph.key = "bottom left";
  if (l.pm_deg > -180.0) {
    // The phase at w_c on the unwrapped curve, and the -180 deg line (mod 360) the PM is measured from.
    const double a = std::arg(loop_response(m.loop, l.J, l.k_p, l.k_d, l.wc)) * 180.0 / M_PI;
    std::size_t k = 0;
    while (k + 1 < fr.omega.size() && fr.omega[k + 1] < l.wc) ++k;
    const double phase = a + 360.0 * std::round((fr.phase_deg[k] - a) / 360.0), ref = phase - l.pm_deg;
    ph.lines = {RefLine{fmt::format("{:.0f} deg", ref), "#7f7f7f", ref, false, 2},
                RefLine{"w_c " + rad_s(l.wc), "#2ca02c", l.wc, true, 1}};
    ph.marks.push_back({l.wc, phase, fmt::format("PM {:.1f} deg", l.pm_deg), "#2ca02c", true, l.wc, ref});
    mag.marks.push_back({l.wc, 0.0, "w_c " + rad_s(l.wc), "#2ca02c"});
  }
  if (std::isfinite(l.gm_db) && l.w_gm > 0) {
    const double at = -20.0 * std::log10(l.gm_factor);  // |L| at the phase crossover [dB]
    // The frequency is in the legend (the phase crossover's line): a label right of a point near pi/T is cut off.
    const std::string text = fmt::format("GM {:.2f} dB{}", l.gm_db, l.gm_factor < 1 ? " (decrease)" : "");
    mag.marks.push_back({l.w_gm, at, text, "#d62728", true, l.w_gm, 0.0});
    mag.lines.push_back(RefLine{"phase crossover " + rad_s(l.w_gm), "#d62728", l.w_gm, true, 1});
  }
  f.panels = {mag, ph};
  f.height_px = 760;
  f.caption = fmt::format(
      "Bode plot of the loop J = {:.4g} kg m^2, k_p = {:.4g} N m/rad, k_d = {:.4g} N m s/rad, T = {:.3g} ms, delay {} "
      "period(s): PM {:.1f} deg at w_c = {:.4g} rad/s (target >= {:.3g} deg), GM {} (target >= {:.3g} dB), spectral "
      "radius {:.4f}.",
      l.J, l.k_p, l.k_d, 1e3 * m.loop.period, m.loop.delay_steps, l.pm_deg, l.wc, m.targets.pm_deg,
      std::isfinite(l.gm_db) ? fmt::format("{:.2f} dB at {:.4g} rad/s", l.gm_db, l.w_gm) : std::string("infinite"),
      m.targets.gm_db, l.spectral_radius);
  return f;
}

Figure sensitivity_figure(const MarginAnalysis& m, const std::vector<WorstLoop>& loops, const std::string& name,
                          const std::string& title) {
  Figure f;
  f.name = name;
  f.title = title;
  const std::vector<double> w = figure_frequencies(m.loop);
  f.data.columns = {"omega_rad_s"};
  std::vector<FrequencyResponse> fr;
  for (const WorstLoop& l : loops) {
    fr.push_back(frequency_response(m.loop, l.loop.J, l.loop.k_p, l.loop.k_d, w));
    f.data.add_column(role_column(l.role) + "_S_db");
  }
  for (std::size_t i = 0; i < w.size(); ++i) {
    std::vector<double> row{w[i]};
    for (const FrequencyResponse& x : fr) row.push_back(x.sensitivity_db[i]);
    f.data.rows.push_back(row);
  }
  Panel p;
  p.xlabel = "omega [rad/s]";
  p.ylabel = "|S| = |1/(1 + L)| [dB]";
  p.logscale_x = true;
  p.key = "below";
  for (std::size_t k = 0; k < loops.size(); ++k) {
    Series c{loop_title(loops[k]), kColors[k % 8], 0, 1 + static_cast<int>(k)};
    c.line_width = k == 0 ? 2.0 : 1.2;
    p.series.push_back(c);
  }
  const double target_db = 20.0 * std::log10(m.targets.ms);
  const std::string target = fmt::format("M_s target {:.3g} ({:.2f} dB)", m.targets.ms, target_db);
  p.lines = {RefLine{target, "#d62728", target_db, false, 1}};
  if (!loops.empty()) {
    const LoopMargins& l = loops.front().loop;
    const std::string text = fmt::format("M_s {:.3f} at {}", l.ms, rad_s(l.w_ms));
    p.marks.push_back({l.w_ms, 20.0 * std::log10(l.ms), text, kColors[0]});
  }
  f.panels.push_back(p);
  f.height_px = 480;
  f.caption = fmt::format(
      "Sensitivity |S(exp(j w T))| in dB; its peak is M_s (target <= {:.3g}, {:.2f} dB): the first loop ({}) has "
      "M_s = {:.3f}. Legend: J [kg m^2], k_p [N m/rad], k_d [N m s/rad].",
      m.targets.ms, target_db, loops.empty() ? std::string("none") : loops.front().role,
      loops.empty() ? 0.0 : loops.front().loop.ms);
  return f;
}

Figure step_response_figure(const StepResponses& s, StepInput input, const std::string& name,
                            const std::string& title, const std::string& law_note) {
  const bool ref = input == StepInput::reference;
  const double scale = ref ? 1.0 : 1e3;  // disturbance: rad -> mrad per N m
  const std::string unit = ref ? "_q_per_step" : "_q_mrad_per_Nm";
  const NonlinearStep& nl = ref ? s.reference : s.disturbance;
  Figure f;
  f.name = name;
  f.title = title;
  f.data.columns = {"t_s", "t_ms"};
  std::vector<const StepResponse*> curves;
  for (const LoopStepResponses& l : s.loops) {
    curves.push_back(ref ? &l.reference : &l.disturbance);
    f.data.add_column(role_column(l.role) + unit);
  }
  const StepResponse* rest = !s.at_rest.ok ? nullptr : ref ? &s.at_rest.reference : &s.at_rest.disturbance;
  if (rest) f.data.add_column("at_rest" + unit);
  f.data.add_column(fmt::format("nonlinear_joint{}{}", nl.joint + 1, unit));
  for (int k = 0; k < s.n; ++k) {
    const double t = s.period * k;
    std::vector<double> row{t, 1e3 * t};
    for (const StepResponse* c : curves) row.push_back(scale * c->y[k]);
    if (rest) row.push_back(scale * rest->y[k]);
    row.push_back(k < static_cast<int>(nl.response.y.size()) ? scale * nl.response.y[k] : kNaN);
    f.data.rows.push_back(row);
  }
  Panel p;
  p.xlabel = "t [ms]";
  p.ylabel = ref ? "q / q_step [-]" : "q per N m [mrad/(N m)]";
  // Inside, low on the right: a stable response has settled at its final value (high) there; below the plot the
  // key's box crossed the x label.
  p.key = "right bottom";
  p.x_min = 0;
  p.x_max = 1e3 * s.period * std::max(1, s.n - 1);
  for (std::size_t k = 0; k < s.loops.size(); ++k) {
    const WorstLoop w{s.loops[k].role, s.loops[k].loop};
    Series c{"linear " + loop_title(w), kColors[k % 8], 1, 2 + static_cast<int>(k)};
    c.line_width = k == 0 ? 2.0 : 1.2;
    if (!s.loops[k].loop.stable()) c.line_width = 0.8;
    p.series.push_back(c);
  }
  const int after = 2 + static_cast<int>(s.loops.size());  // the columns after the loops': at rest, nonlinear
  if (rest) {
    const Vec3& J = s.at_rest.inertia;
    Series c{fmt::format("linear, the Delta at rest: modes J {:.4g}, {:.4g}, {:.4g}", J[0], J[1], J[2]), "#7f7f7f", 1,
             after};
    c.line_width = 3.0;
    p.series.push_back(c);
  }
  const std::string size = ref ? fmt::format("{:.3g} mrad", 1e3 * nl.size) : fmt::format("{:.3g} N m", nl.size);
  Series n{fmt::format("nonlinear simulation, joint {}, {} step{}", nl.joint + 1, size,
                       nl.status == SimStatus::ok ? "" : std::string(" (") + to_string(nl.status) + ")"),
           "#000000", 1, after + (rest ? 1 : 0)};
  n.dash = 1;
  n.line_width = 1.6;
  p.series.push_back(n);
  // An unstable loop grows without bound: the view is that of the stable loops and the simulation.
  double lo = 0, hi = 0;
  bool unstable = false;
  for (std::size_t k = 0; k <= curves.size(); ++k) {
    const bool sim = k == curves.size();
    if (!sim && !s.loops[k].loop.stable()) unstable = true;
    if (!sim && !s.loops[k].loop.stable()) continue;
    for (double y : sim ? nl.response.y : curves[k]->y)
      if (std::isfinite(y)) lo = std::min(lo, scale * y), hi = std::max(hi, scale * y);
  }
  if (unstable && hi > lo) {
    p.y_min = lo - 0.1 * (hi - lo);
    p.y_max = hi + 0.1 * (hi - lo);
  }
  std::size_t first = 0;  // the first stable loop: its final value and settling time are drawn
  while (first < s.loops.size() && !s.loops[first].loop.stable()) ++first;
  if (first < curves.size()) {
    const StepResponse* c = curves[first];
    const StepSummary& m = c->summary;
    p.lines = {RefLine{fmt::format("final value {:.4g}", scale * m.final_value), "#7f7f7f", scale * m.final_value,
                       false, 2}};
    if (m.settled) {
      const double ts = m.settling_time_s;
      const double yt = scale * c->y[static_cast<std::size_t>(std::lround(ts / s.period))];
      p.marks.push_back({1e3 * ts, yt, fmt::format("settles {:.3g} ms (2 %)", 1e3 * ts), kColors[first % 8]});
    }
  }
  f.panels.push_back(p);
  f.height_px = 600;
  f.caption = fmt::format(
      "{} of the linearised sampled loop (T = {:.3g} ms, the margins' k_p and k_d at each loop) beside the nonlinear "
      "simulation: the Delta at rest on the trajectory's first point, gravity fed forward, {} on joint {} (the "
      "unperturbed run subtracted). The Delta's joints couple (M(q) is not diagonal): the linear loops bracket its "
      "inertia by J in [beta_1, beta_2], and the grey curve is the robot linearised at rest, the sum over the modes "
      "of M(q_0) with the operating point's k_p and k_d, which the simulation follows where the law is linear.{} {} "
      "Legend: J [kg m^2], k_p [N m/rad], k_d [N m s/rad].",
      ref ? "Reference step response q / q_step" : "Response to a step torque at the plant input, q per N m",
      1e3 * s.period, ref ? "an initial error of " + size : "a step torque of " + size, nl.joint + 1,
      unstable ? " An unstable loop grows out of the view, which holds the stable loops and the simulation." : "",
      law_note);
  return f;
}

namespace {

// One scenario's first event in a delay sweep figure.
struct SweepEvent {
  double rmse_mm;
  std::string scenario, event;
};

// The events at one delay: a dot at each, and one label standing on the highest that stacks their lines
// "scenario: event" (the event alone when there is one), so that labels at one delay never overlap. In the right
// half of the frame the label ends left of its point, inside the frame.
void add_event_marks(Panel& p, int d, bool right_half, std::vector<SweepEvent> events) {
  if (events.empty()) return;
  std::stable_sort(events.begin(), events.end(), [](const auto& a, const auto& b) { return a.rmse_mm > b.rmse_mm; });
  std::string text = events.size() == 1 ? events[0].event : "";
  for (std::size_t i = 0; events.size() > 1 && i < events.size(); ++i)
    text += (i ? "\n" : "") + events[i].scenario + ": " + events[i].event;
  for (std::size_t i = 0; i < events.size(); ++i) {
    Mark m{static_cast<double>(d), events[i].rmse_mm, i == 0 ? text : std::string(), kColors[3]};
    m.text_left = right_half;
    m.text_lines = i == 0 ? static_cast<int>(events.size()) : 1;
    p.marks.push_back(m);
  }
}

}  // namespace

Figure delay_sweep_figure(const DelaySweep& sw, const std::string& name, const std::string& title,
                          const std::vector<std::string>& colors) {
  Figure f;
  f.name = name;
  f.title = title;
  f.caption = fmt::format(
      "Nonlinear simulation with each scenario's delay raised one period at a time until an event (RMSE doubled, a "
      "step at "
      "the torque limit, or a run that does not finish: plotted at its penalty of 1 m or more), marked with a dot and "
      "its name. Required: no event up to delay {}; the linear analysis predicts instability from delay {}.",
      sw.required_delay, sw.predicted_first_unstable);
  f.data.columns = {"delay_periods"};
  int d_max = std::max(sw.required_delay, sw.predicted_first_unstable);
  for (const auto& s : sw.scenarios)
    for (int d : s.delays) d_max = std::max(d_max, d);
  for (const auto& s : sw.scenarios) f.data.add_column(s.scenario + "_rmse_mm");
  Panel p;
  for (int d = 0; d <= d_max; ++d) {
    std::vector<double> row{static_cast<double>(d)};
    std::vector<SweepEvent> events;
    for (const auto& s : sw.scenarios) {
      double v = kNaN;
      for (std::size_t i = 0; i < s.delays.size(); ++i)
        if (s.delays[i] == d) v = 1e3 * s.rmse[i];
      row.push_back(v);
      if (d == s.first_event_delay && std::isfinite(v) && v > 0)
        events.push_back({v, s.scenario, s.event.empty() ? std::string("event") : s.event});
    }
    f.data.rows.push_back(row);
    add_event_marks(p, d, 2 * d > d_max, events);
  }
  p.xlabel = "delay [control periods]";
  p.ylabel = "RMSE [mm]";
  p.logscale_y = true;
  p.x_integer = true;
  p.x_min = -0.5;  // the lines at delay 0 and at d_max stay inside the frame
  p.x_max = d_max + 0.5;
  p.key = "outside right top";
  for (std::size_t i = 0; i < sw.scenarios.size(); ++i) {
    Series s{sw.scenarios[i].scenario, i < colors.size() ? colors[i] : kColors[i % 8], 0, static_cast<int>(i) + 1};
    s.style = SeriesStyle::lines;
    p.series.push_back(s);
    Series pts = s;
    pts.title.clear();
    pts.style = SeriesStyle::points;
    pts.point_size = 0.8;
    p.series.push_back(pts);
  }
  RefLine req{fmt::format("required: delay {}", sw.required_delay), "#2ca02c", static_cast<double>(sw.required_delay),
              true, 1};
  RefLine pred{fmt::format("predicted unstable: delay {}", sw.predicted_first_unstable), "#d62728",
               static_cast<double>(sw.predicted_first_unstable), true, 2};
  p.lines = {req};
  if (sw.predicted_first_unstable >= 0) p.lines.push_back(pred);
  f.panels.push_back(p);
  f.height_px = 460;
  return f;
}

}  // namespace deltatune::report
