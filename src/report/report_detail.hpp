#pragma once
// What the report builders (reports.cpp, tune_report.cpp, fit_report.cpp) share: traced curves, the tables and
// figures built from them, and a few texts. Private to src/report/.

#include <deltatune/report/plot.hpp>
#include <deltatune/report/report.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/margins.hpp>

#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace deltatune::report {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// The start gains in the tune report (the tuned law keeps its colour).
inline constexpr const char* kBeforeColor = "#7f7f7f";

/// A value of one traced run at control sample j.
using Quantity = std::function<double(const Trace&, std::size_t j)>;

struct Curve {
  std::string label;   ///< legend title and column prefix
  std::string color;
  const Trace* trace;
};

/// Column-name-safe prefix of a label: "NPD-SMC" stays, spaces and odd characters become '_'.
std::string col_prefix(const std::string& label);

/// The curve with the most samples (the time base of a table), or nullptr.
const Trace* longest_trace(const std::vector<Curve>& curves);

/// Wide time-series table: t_s, then for every curve every quantity (column "<label>_<suffix>"). Row i holds
/// sample i * stride of the longest trace; a shorter trace (a run that ended early) leaves empty fields.
/// Returns the column index of each (curve, quantity) through cols[c][q].
DataTable time_table(const std::vector<Curve>& curves, const std::vector<std::pair<std::string, Quantity>>& qs,
                     int stride, std::vector<std::vector<int>>& cols);

/// Windowed table for fast-switching signals (torques, s): t_s (mean time of the window), then per curve and
/// quantity three columns "<label>_<q>_mean", "_min", "_max" over consecutive windows of w samples of the longest
/// trace. cols[c][q] is the mean column; min and max follow it.
DataTable window_table(const std::vector<Curve>& curves, const std::vector<std::pair<std::string, Quantity>>& qs,
                       int w, std::vector<std::vector<int>>& cols);

/// A line series of columns x and y.
Series line(const std::string& title, const std::string& color, int x, int y, double width = 1.2, int dash = 0);

/// "x", "y" or "z".
std::string axis_name(int a);

/// One figure per axis of the tracking error e = x_d - x [mm].
Figure error_figure(const std::vector<Curve>& curves, int axis, int stride, const std::string& where,
                    const std::string& name, const std::string& caption);

/// The envelope window for n samples at the control period: 6 ms (short enough to follow a smooth torque, long
/// enough to summarise switching), longer when needed to keep at most 400 windows, and always an even number of
/// samples: discrete-time chattering typically alternates sign every control step (period 2 samples), and an even
/// window averages it out exactly instead of aliasing it into a zigzag.
int envelope_window(std::size_t n, double period);

/// Three stacked panels (joints 1-3) of a fast-switching joint quantity: per curve a light min-max band over each
/// window and the window mean as a line. limit > 0 draws +-limit (the torque limit) in every panel and keeps it in
/// the y range; the legend sits outside the plot, so it hides no data.
Figure envelope_figure(const std::string& name, const std::string& title, const std::string& caption,
                       const std::vector<Curve>& curves, const std::string& symbol, const std::string& unit,
                       const std::string& unit_tag, const std::function<const Vec3&(const Trace&, std::size_t)>& get,
                       int w, double limit = 0);

/// The reference lines +limit and -limit (one legend entry, "torque limit +-L N m"), in the bound colour.
std::vector<RefLine> limit_lines(double limit, const std::string& what, const std::string& unit);

/// A y range [lo, hi] holding every finite value of the given columns and the values `also` (a bound drawn as a
/// line), with 8 % headroom, so no line sits on the border. lo = hi = 0 when there is nothing finite.
std::pair<double, double> padded_range(const DataTable& t, const std::vector<int>& cols,
                                       const std::vector<double>& also);

/// What an envelope figure's curves show.
std::string window_text(int w, double period);
/// The trajectory and the loop's timing in one sentence.
std::string trajectory_text(const ProblemSetup& s);
/// "1st", "2nd", "3rd", "4th", ...
std::string ordinal(int k);
/// Which control samples the curves show.
std::string stride_text(int stride, double period);

/// The colour of the k-th scenario of a report (one per scenario, the same in every figure).
std::string scenario_color(std::size_t k);
/// Colours by scenario name: scenario k of the problem gets scenario_color(k), so every figure of a report (evidence
/// traces, delay sweep) draws one scenario in one colour. A name not in the problem gets the next free colour.
std::vector<std::string> scenario_colors(const Problem& problem, const std::vector<std::string>& names);

/// scenario_colors of a delay sweep's scenarios.
std::vector<std::string> sweep_colors(const Problem& problem, const DelaySweep& sweep);

/// The two axes (0 x, 1 y, 2 z) along which the points spread most, in increasing order: the plane a path lies in
/// (a circle at constant z gives x-y).
std::pair<int, int> path_plane(const Trace& tr);

}  // namespace deltatune::report
