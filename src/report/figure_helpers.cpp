#include "figure_helpers.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>

namespace deltatune::report {

namespace {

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

}  // namespace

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

int envelope_window(std::size_t n, double period) {
  int w = std::max({2, static_cast<int>(std::lround(0.006 / period)), static_cast<int>((n + 399) / 400)});
  return w + (w % 2);
}

std::string scenario_color(std::size_t k) {
  static const char* const c[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b",
                                  "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};
  return c[k % 9];
}

}  // namespace deltatune::report
