// The helpers the report builders share (report_detail.hpp).
#include "report_detail.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <tuple>

namespace deltatune::report {

/// Column-name-safe prefix of a label: "NPD-SMC" stays, spaces and odd characters become '_'.
std::string col_prefix(const std::string& label) {
  std::string s;
  for (char c : label) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return s;
}

/// The curve with the most samples (the time base of a table), or nullptr.
const Trace* longest_trace(const std::vector<Curve>& curves) {
  const Trace* longest = nullptr;
  for (const auto& c : curves)
    if (!longest || c.trace->t.size() > longest->t.size()) longest = c.trace;
  return longest;
}

/// Wide time-series table: t_s, then for every curve every quantity (column "<label>_<suffix>"). Row i holds
/// sample i * stride of the longest trace; a shorter trace (a run that ended early) leaves empty fields.
/// Returns the column index of each (curve, quantity) through cols[c][q].
DataTable time_table(const std::vector<Curve>& curves, const std::vector<std::pair<std::string, Quantity>>& qs,
                     int stride, std::vector<std::vector<int>>& cols) {
  DataTable t;
  t.add_column("t_s");
  const Trace* longest = longest_trace(curves);
  cols.assign(curves.size(), {});
  for (std::size_t c = 0; c < curves.size(); ++c)
    for (const auto& q : qs) cols[c].push_back(t.add_column(col_prefix(curves[c].label) + "_" + q.first));
  const std::size_t n = longest ? longest->t.size() : 0;
  for (std::size_t j = 0; j < n; j += static_cast<std::size_t>(stride)) {
    std::vector<double> row{longest->t[j]};
    for (const auto& c : curves)
      for (const auto& q : qs) row.push_back(j < c.trace->t.size() ? q.second(*c.trace, j) : kNaN);
    t.rows.push_back(std::move(row));
  }
  return t;
}

/// Windowed table for fast-switching signals (torques, s): t_s (mean time of the window), then per curve and
/// quantity three columns "<label>_<q>_mean", "_min", "_max" over consecutive windows of w samples of the longest
/// trace. cols[c][q] is the mean column; min and max follow it.
DataTable window_table(const std::vector<Curve>& curves, const std::vector<std::pair<std::string, Quantity>>& qs, int w,
                       std::vector<std::vector<int>>& cols) {
  DataTable t;
  t.add_column("t_s");
  const Trace* longest = longest_trace(curves);
  cols.assign(curves.size(), {});
  for (std::size_t c = 0; c < curves.size(); ++c)
    for (const auto& q : qs) {
      const std::string p = col_prefix(curves[c].label) + "_" + q.first;
      cols[c].push_back(t.add_column(p + "_mean"));
      t.add_column(p + "_min");
      t.add_column(p + "_max");
    }
  const std::size_t n = longest ? longest->t.size() : 0;
  const std::size_t ws = static_cast<std::size_t>(std::max(1, w));
  for (std::size_t j0 = 0; j0 < n; j0 += ws) {
    const std::size_t j1 = std::min(n, j0 + ws);
    double tm = 0;
    for (std::size_t j = j0; j < j1; ++j) tm += longest->t[j];
    std::vector<double> row{tm / static_cast<double>(j1 - j0)};
    for (const auto& c : curves)
      for (const auto& q : qs) {
        const std::size_t e = std::min(j1, c.trace->t.size());
        if (e <= j0) {
          row.insert(row.end(), {kNaN, kNaN, kNaN});
          continue;
        }
        double sum = 0, lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (std::size_t j = j0; j < e; ++j) {
          const double v = q.second(*c.trace, j);
          sum += v;
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
        row.insert(row.end(), {sum / static_cast<double>(e - j0), lo, hi});
      }
    t.rows.push_back(std::move(row));
  }
  return t;
}

Series line(const std::string& title, const std::string& color, int x, int y, double width, int dash) {
  Series s;
  s.title = title;
  s.color = color;
  s.x = x;
  s.y = y;
  s.line_width = width;
  s.dash = dash;
  return s;
}

std::string axis_name(int a) { return std::string(1, "xyz"[a]); }

/// One figure per axis of the tracking error e = x_d - x [mm].
Figure error_figure(const std::vector<Curve>& curves, int axis, int stride, const std::string& where,
                    const std::string& name, const std::string& caption) {
  std::vector<std::vector<int>> cols;
  const std::string ax = axis_name(axis);
  Figure f;
  f.name = name;
  f.title = fmt::format("Tracking error in {}, {}", ax, where);
  f.caption = caption;
  f.data = time_table(
      curves,
      {{"e_" + ax + "_mm", [axis](const Trace& tr, std::size_t j) { return 1e3 * (tr.x_d[j][axis] - tr.x[j][axis]); }}},
      stride, cols);
  Panel p;
  p.xlabel = "t [s]";
  p.ylabel = fmt::format("e_{0} = {0}_d - {0} [mm]", ax);
  for (std::size_t c = 0; c < curves.size(); ++c)
    p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][0]));
  f.panels.push_back(p);
  f.height_px = 420;
  return f;
}

/// The envelope window for n samples at the control period: 6 ms (short enough to follow a smooth torque, long
/// enough to summarise switching), longer when needed to keep at most 400 windows, and always an even number of
/// samples: discrete-time chattering typically alternates sign every control step (period 2 samples), and an even
/// window averages it out exactly instead of aliasing it into a zigzag.
int envelope_window(std::size_t n, double period) {
  int w = std::max({2, static_cast<int>(std::lround(0.006 / period)), static_cast<int>((n + 399) / 400)});
  return w + (w % 2);
}

/// Three stacked panels (joints 1-3) of a fast-switching joint quantity: per curve a light min-max band over each
/// window and the window mean as a line.
Figure envelope_figure(const std::string& name, const std::string& title, const std::string& caption,
                       const std::vector<Curve>& curves, const std::string& symbol, const std::string& unit,
                       const std::string& unit_tag, const std::function<const Vec3&(const Trace&, std::size_t)>& get,
                       int w, double limit) {
  std::vector<std::pair<std::string, Quantity>> qs;
  for (int j = 0; j < 3; ++j)
    qs.push_back({fmt::format("{}{}_{}", symbol, j + 1, unit_tag),
                  [get, j](const Trace& tr, std::size_t i) { return get(tr, i)[j]; }});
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
      // The band's edges as thin lines: two overlapping bands stay apart, and the per-step chattering's reach
      // (the window's min and max) reads off the axis.
      for (int e = 1; e <= 2; ++e) p.series.push_back(line("", curves[c].color, 0, cols[c][j] + e, 0.5));
    }
    std::vector<int> shown;
    for (std::size_t c = 0; c < curves.size(); ++c) {
      p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][j], 1.2));
      shown.insert(shown.end(), {cols[c][j] + 1, cols[c][j] + 2});
    }
    p.key = "outside right top";
    if (limit > 0 && std::isfinite(limit)) {
      p.lines = limit_lines(limit, "torque limit", unit);
      std::tie(p.y_min, p.y_max) = padded_range(f.data, shown, {limit, -limit});
    }
    f.panels.push_back(p);
  }
  return f;
}

std::vector<RefLine> limit_lines(double limit, const std::string& what, const std::string& unit) {
  RefLine hi{fmt::format("{} +-{:.4g} {}", what, limit, unit), kBoundColor, limit, false, 1};
  RefLine lo{"", kBoundColor, -limit, false, 1};
  return {hi, lo};
}

std::pair<double, double> padded_range(const DataTable& t, const std::vector<int>& cols,
                                       const std::vector<double>& also) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  auto take = [&](double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  };
  for (const auto& r : t.rows)
    for (int c : cols)
      if (c >= 0 && c < static_cast<int>(r.size())) take(r[static_cast<std::size_t>(c)]);
  for (double v : also) take(v);
  if (!(lo <= hi)) return {0.0, 0.0};
  const double pad = 0.08 * std::max(hi - lo, 1e-9 + 1e-3 * std::max(std::abs(lo), std::abs(hi)));
  return {lo - pad, hi + pad};
}

std::string window_text(int w, double period) {
  return fmt::format(
      "Each curve is the mean over consecutive {:.4g} ms windows ({} control samples); the light band around it spans "
      "the minimum to the maximum in the window, so switching (chattering) shows as a wide band. The raw "
      "samples are in trace.csv of `deltatune simulate --out DIR`.",
      w * period * 1e3, w);
}

std::string trajectory_text(const ProblemSetup& s) {
  // A tabulated path (trajectory.file) is not planned under a_max: report its own measured peak instead.
  std::string accel;
  if (s.trajectory.tabulated()) {
    double peak = 0;
    for (const auto& smp : s.trajectory.samples()) peak = std::max(peak, smp.xddot.norm());
    accel = fmt::format("measured peak acceleration {:.3g} m/s^2 (a sampled path: a_max does not apply)", peak);
  } else {
    accel = fmt::format("a_max {:.4g} m/s^2", s.problem.trajectory.a_max);
  }
  return fmt::format(
      "Trajectory {:.3f} s, path {:.3f} m, peak speed {:.2f} m/s, {}; control period {:.4g} ms, {} x {} sub-steps.",
      s.trajectory.duration(), s.trajectory.path_length(), s.trajectory.peak_speed(), accel, s.problem.period() * 1e3,
      to_string(s.problem.sim.integrator), s.problem.sim.substeps);
}

std::string ordinal(int k) {
  const int t = k % 100;
  const char* suf = (t >= 11 && t <= 13) ? "th" : k % 10 == 1 ? "st" : k % 10 == 2 ? "nd" : k % 10 == 3 ? "rd" : "th";
  return fmt::format("{}{}", k, suf);
}

std::string stride_text(int stride, double period) {
  return stride == 1
             ? fmt::format("Curves show every control sample ({:.4g} ms).", period * 1e3)
             : fmt::format("Curves show every {} control sample ({:.4g} ms apart; the metrics use every sample).",
                           ordinal(stride), stride * period * 1e3);
}

std::string scenario_color(std::size_t k) {
  static const char* const c[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b",
                                  "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  return c[k % 9];
}

std::vector<std::string> scenario_colors(const Problem& problem, const std::vector<std::string>& names) {
  std::vector<std::string> out;
  std::size_t extra = problem.scenarios.size();
  for (const auto& n : names) {
    std::size_t k = extra;
    for (std::size_t i = 0; i < problem.scenarios.size(); ++i)
      if (problem.scenarios[i].name == n) k = i;
    if (k == extra) ++extra;
    out.push_back(scenario_color(k));
  }
  return out;
}

std::vector<std::string> sweep_colors(const Problem& problem, const DelaySweep& sweep) {
  std::vector<std::string> names;
  for (const auto& s : sweep.scenarios) names.push_back(s.scenario);
  return scenario_colors(problem, names);
}

std::pair<int, int> path_plane(const Trace& tr) {
  double span[3] = {0, 0, 0};
  for (int a = 0; a < 3; ++a) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const Vec3& p : tr.x_d) {
      lo = std::min(lo, p[a]);
      hi = std::max(hi, p[a]);
    }
    span[a] = tr.x_d.empty() ? 0.0 : hi - lo;
  }
  // Drop the axis of least spread (ties: keep x-z, the paper's view, by dropping y first).
  int drop = 1;
  for (int a : {0, 2})
    if (span[a] < span[drop]) drop = a;
  return drop == 0 ? std::pair{1, 2} : drop == 1 ? std::pair{0, 2} : std::pair{0, 1};
}

}  // namespace deltatune::report
