#pragma once
// A small plotting module: a figure is a table of numbers (written as NAME.csv), a description of what to
// draw from its columns (written as a gnuplot script NAME.gp) and, when gnuplot is available, NAME.png made by
// running that script. The script is self-contained and relocatable: `gnuplot NAME.gp` in the report folder
// redraws the PNG from the CSV beside it, so users can restyle a figure or re-plot the CSV in their own tools.
//
// gnuplot is an optional run-time dependency (Debian gnuplot-nox, installed by scripts/bootstrap). A missing
// gnuplot is a normal outcome (Gnuplot::found = false with the reason), never an exception: the report then
// carries the tables, CSVs and scripts and says that plots were skipped and why.
// The terminal is chosen inside the script: pngcairo when this gnuplot has it, else the libgd png terminal.

#include <string>
#include <utility>
#include <vector>

namespace deltatune::report {

/// The numbers behind one figure: a header of column names (with units, e.g. "t_s", "NPD_e_x_mm") and rows.
/// A NaN value is written as an empty CSV field (a missing point: a run that ended early, no feasible point yet).
struct DataTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;  ///< each row has columns.size() values

  /// Appends a column name and returns its 0-based index.
  int add_column(const std::string& name);
  /// 0-based index of a column; throws std::invalid_argument naming the column and listing the valid ones.
  int column(const std::string& name) const;
  /// CSV text: the header line, then one line per row, numbers with 9 significant digits.
  std::string to_csv() const;
};

/// band: the area between columns y and y2 (a min-max envelope), drawn lightly behind the lines.
/// heatmap: squares at (x, y) coloured by column z through the panel's palette (a map on a grid; empty z = blank).
enum class SeriesStyle { lines, points, steps, boxes, band, heatmap };

/// One curve of a panel: columns of the figure's table (0-based), a legend title and a colour.
struct Series {
  std::string title;          ///< legend entry; empty = no legend entry
  std::string color;          ///< "#rrggbb"
  int x = 0, y = 1, z = -1;   ///< column indices; z >= 0 only in a 3D panel or for a heatmap
  int y2 = -1;                ///< band only: the upper edge column (y is the lower edge)
  SeriesStyle style = SeriesStyle::lines;
  double line_width = 1.2;    ///< [gnuplot line width units]
  int dash = 0;               ///< 0 solid, 1 dashed, 2 dotted
  double point_size = 0.4;    ///< points style only
};

/// A reference value drawn across a panel (y = value, or x = value when vertical) with its own legend entry:
/// l_d, V_m, mu, the zero of a margin.
struct RefLine {
  std::string title;
  std::string color = "#000000";
  double value = 0;
  bool vertical = false;
  int dash = 1;
};

/// A labelled point in a panel's data coordinates (a crossover, a margin, a frequency on a Nyquist curve),
/// optionally with a segment drawn to it from (x0, y0) (the PM and GM bars of a Bode plot). No legend entry.
struct Mark {
  double x = 0, y = 0;
  std::string text;                ///< written beside the point
  std::string color = "#000000";
  bool segment = false;            ///< also a line from (x0, y0) to (x, y)
  double x0 = 0, y0 = 0;
  bool text_left = false;          ///< the text ends left of the point (right-aligned), else it starts right of it
  int text_lines = 1;              ///< lines of the text ('\n'): the block is raised to stand on the point
};

/// One plot area. Several panels of a figure are stacked vertically (gnuplot multiplot).
struct Panel {
  std::string title;                       ///< panel title (a single-panel figure uses the figure title instead)
  std::string xlabel, ylabel, zlabel;      ///< every label carries its unit, e.g. "t [s]"
  std::vector<Series> series;
  std::vector<RefLine> lines;
  std::vector<std::pair<double, std::string>> xtics;  ///< text labels at x positions (bar charts); empty = numeric
  std::vector<Mark> marks;
  bool logscale_y = false;
  bool logscale_x = false;
  bool three_d = false;                    ///< splot with x, y, z columns
  bool equal_scale = false;                ///< same scale on x and y (a path in a plane); 3D: on x, y and z
  bool x_integer = false;                  ///< integer x tics only (a count: delay periods), at least 1 apart
  std::string key = "top right";           ///< gnuplot `set key` position
  double box_width = 0;                    ///< boxes: width in x units (a histogram's bin); 0 = 0.6 of the spacing
  double y_min = 0, y_max = 0;             ///< fixed y range when y_min < y_max; else autoscaled
  double x_min = 0, x_max = 0;             ///< fixed x range when x_min < x_max (and no xtics); else autoscaled
  std::string cblabel;                     ///< heatmap: the colour bar's label, with its unit
  double cb_min = 0, cb_max = 0;           ///< heatmap: fixed colour range when cb_min < cb_max
};

struct Figure {
  std::string name;      ///< file stem (letters, digits, '-', '_'): NAME.csv, NAME.gp, NAME.png
  std::string title;     ///< figure title
  std::string caption;   ///< one or two sentences under the figure in the report
  DataTable data;
  std::vector<Panel> panels;  ///< at least one
  int width_px = 900;
  int height_px = 0;          ///< 0: 480 for one panel, 280 per panel beyond
};

/// Checks a figure before it is written: a valid name, at least one panel, every series' columns inside the
/// table, every row of the table's width. Returns false and fills *error naming the figure.
bool is_valid(const Figure& f, std::string* error);

/// The gnuplot script of a figure. It reads NAME.csv and writes to the gnuplot variable `outfile` when it is set
/// (gnuplot -e "outfile='x'" NAME.gp), else NAME.png.
std::string gnuplot_script(const Figure& f);

/// The gnuplot executable and whether it can be used.
struct Gnuplot {
  bool found = false;
  std::string path;     ///< absolute path of the executable when found
  std::string version;  ///< first line of `gnuplot --version`, e.g. "gnuplot 5.4 patchlevel 4"
  std::string reason;   ///< why not found, e.g. "gnuplot not found: no executable 'gnuplot' on PATH"
};

/// Looks for gnuplot: `name` with a '/' is a path, otherwise it is searched on PATH (as execvp would). Runs
/// `gnuplot --version` to make sure it starts.
Gnuplot find_gnuplot(const std::string& name = "gnuplot");

/// Result of drawing one figure.
struct PlotOutcome {
  bool made = false;
  std::string error;  ///< when not made: gnuplot's first error line, or why it was not run
};

/// Runs `gnuplot -e "outfile='NAME.png.part'" NAME.gp` inside dir (stdin from /dev/null, output captured), then
/// checks the PNG signature and renames NAME.png.part to NAME.png, so a failed plot never leaves a broken PNG.
PlotOutcome run_gnuplot(const Gnuplot& gp, const std::string& dir, const std::string& name);

/// PNG header check: the 8-byte signature and an IHDR chunk; sets width and height [px]. False when not a PNG.
bool read_png_size(const std::string& path, int* width, int* height);

/// Colours that identify a controller in every figure (by display name: "NPD", "PD-SMC", "NPD-SMC", "PD").
/// Unknown names get a fixed colour from the same palette, chosen by their position `fallback_index`.
std::string series_color(const std::string& label, int fallback_index = 0);
inline constexpr const char* kDesiredColor = "#000000";  ///< the desired trajectory / measured signal
inline constexpr const char* kBoundColor = "#d62728";    ///< a theorem bound (l_d, V_m, mu) drawn as a line

}  // namespace deltatune::report
