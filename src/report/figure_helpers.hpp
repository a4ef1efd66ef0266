#pragma once
// What the report documents share to draw traced runs: curves, the time-series and windowed tables behind their
// figures, the line series, the envelope window and the scenarios' colours (private to src/report).

#include <cstddef>
#include <deltatune/report/plot.hpp>
#include <deltatune/sim/simulator.hpp>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace deltatune::report {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A value of one traced run at control sample j.
using Quantity = std::function<double(const Trace&, std::size_t j)>;

struct Curve {
  std::string label;  ///< legend title and column prefix
  std::string color;
  const Trace* trace;
};

/// Wide time-series table: t_s, then for every curve every quantity (column "<label>_<suffix>"). Row i holds
/// sample i * stride of the longest trace; a shorter trace (a run that ended early) leaves empty fields.
/// Returns the column index of each (curve, quantity) through cols[c][q].
DataTable time_table(const std::vector<Curve>& curves, const std::vector<std::pair<std::string, Quantity>>& qs,
                     int stride, std::vector<std::vector<int>>& cols);

/// Windowed table for fast-switching signals (torques, s): t_s (mean time of the window), then per curve and
/// quantity three columns "<label>_<q>_mean", "_min", "_max" over consecutive windows of w samples of the longest
/// trace. cols[c][q] is the mean column; min and max follow it.
DataTable window_table(const std::vector<Curve>& curves, const std::vector<std::pair<std::string, Quantity>>& qs, int w,
                       std::vector<std::vector<int>>& cols);

/// A line series of columns x and y.
Series line(const std::string& title, const std::string& color, int x, int y, double width = 1.2, int dash = 0);

/// The envelope window for n samples at the control period: 6 ms (short enough to follow a smooth torque, long
/// enough to summarise switching), longer when needed to keep at most 400 windows, and always an even number of
/// samples: discrete-time chattering typically alternates sign every control step (period 2 samples), and an even
/// window averages it out exactly instead of aliasing it into a zigzag.
int envelope_window(std::size_t n, double period);

/// Colours of scenarios (not controllers): a fixed order, so scenario k has one colour in every figure.
std::string scenario_color(std::size_t k);

}  // namespace deltatune::report
