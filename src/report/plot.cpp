#include <deltatune/report/plot.hpp>

#include <deltatune/base/escape.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace deltatune::report {

// ---------------------------------------------------------------------------------------------------------------
// DataTable

int DataTable::add_column(const std::string& name) {
  columns.push_back(name);
  return static_cast<int>(columns.size()) - 1;
}

int DataTable::column(const std::string& name) const {
  for (std::size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == name) return static_cast<int>(i);
  std::string list;
  for (const auto& c : columns) list += (list.empty() ? "" : ", ") + c;
  throw std::invalid_argument(fmt::format("no column '{}' in the table: expected one of {}", name, list));
}

std::string DataTable::to_csv() const {
  std::string s;
  // The header stays one line (printable_label) whatever the names: the scripts skip exactly one line of it.
  for (std::size_t i = 0; i < columns.size(); ++i) s += (i ? "," : "") + csv_field(printable_label(columns[i]));
  s += '\n';
  s.reserve(s.size() + rows.size() * columns.size() * 14);
  for (const auto& r : rows) {
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (i) s += ',';
      if (std::isfinite(r[i])) s += fmt::format("{:.9g}", r[i]);  // NaN/inf: empty field = a missing point
    }
    s += '\n';
  }
  return s;
}

// ---------------------------------------------------------------------------------------------------------------
// Validation and the gnuplot script

namespace {

bool valid_name(const std::string& n) {
  if (n.empty() || n.size() > 80) return false;
  for (char c : n)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_')) return false;
  return true;
}

/// Every text of a script (titles, labels, file names, colours) as a gnuplot string that expands nothing.
std::string q(const std::string& s) { return gnuplot_string(s); }

std::string num(double v) { return fmt::format("{:.9g}", v); }

const char* dash_type(int d) { return d == 1 ? "dt 2" : d == 2 ? "dt 3" : "dt 1"; }

std::string series_clause(const Figure& f, const Series& s, bool three_d, bool first) {
  std::string src = first ? q(f.name + ".csv") : std::string("''");
  if (s.style == SeriesStyle::heatmap)
    return fmt::format("{} skip 1 using {}:{}:{} with points pt 5 ps {} lc palette {}", src, s.x + 1, s.y + 1, s.z + 1,
                       s.point_size, s.title.empty() ? std::string("notitle") : "title " + q(s.title));
  std::string use = three_d ? fmt::format("{}:{}:{}", s.x + 1, s.y + 1, s.z + 1)
                  : s.style == SeriesStyle::band ? fmt::format("{}:{}:{}", s.x + 1, s.y + 1, s.y2 + 1)
                                                 : fmt::format("{}:{}", s.x + 1, s.y + 1);
  std::string with;
  switch (s.style) {
    case SeriesStyle::lines: with = fmt::format("lines lw {} {}", s.line_width, dash_type(s.dash)); break;
    case SeriesStyle::steps: with = fmt::format("steps lw {} {}", s.line_width, dash_type(s.dash)); break;
    case SeriesStyle::points: with = fmt::format("points pt 7 ps {}", s.point_size); break;
    case SeriesStyle::boxes: with = "boxes"; break;
    case SeriesStyle::band: with = "filledcurves fs transparent solid 0.2 noborder"; break;
    case SeriesStyle::heatmap: break;  // returned above
  }
  return fmt::format("{} skip 1 using {} with {} lc rgb {} {}", src, use, with, q(s.color),
                     s.title.empty() ? std::string("notitle") : "title " + q(s.title));
}

// Each mark: its segment as an arrow without head, its point and text as a label (texts as gnuplot strings).
std::string marks_script(const std::vector<Mark>& marks) {
  std::string s;
  for (const Mark& m : marks) {
    if (m.segment)
      s += fmt::format("set arrow from {}, {} to {}, {} nohead lw 2 lc rgb {} front\n", num(m.x0), num(m.y0), num(m.x),
                       num(m.y), q(m.color));
    // gnuplot writes a label's first line at its position and the others below: a block of n lines is raised n - 1.
    const std::string offset = m.text_left || m.text_lines > 1
                                   ? fmt::format("{}offset {}, {}", m.text_left ? "right " : "", m.text_left ? -1 : 1,
                                                 num(0.6 + std::max(0, m.text_lines - 1)))
                                   : "offset 1, 0.6";
    s += fmt::format("set label {} at {}, {} point pt 7 ps 1 lc rgb {} {} tc rgb {} front\n", q(m.text), num(m.x),
                     num(m.y), q(m.color), offset, q(m.color));
  }
  return s;
}

}  // namespace

bool is_valid(const Figure& f, std::string* error) {
  auto fail = [&](const std::string& m) {
    if (error) *error = fmt::format("figure '{}': {}", f.name, m);
    return false;
  };
  if (!valid_name(f.name)) return fail("name must be 1-80 letters, digits, '-' or '_'");
  if (f.panels.empty()) return fail("no panel");
  if (f.width_px < 100 || f.width_px > 4000 || f.height_px < 0 || f.height_px > 4000)
    return fail(fmt::format("size {} x {} px out of range", f.width_px, f.height_px));
  const int nc = static_cast<int>(f.data.columns.size());
  for (std::size_t r = 0; r < f.data.rows.size(); ++r)
    if (static_cast<int>(f.data.rows[r].size()) != nc)
      return fail(fmt::format("row {} has {} values, the header {} columns", r, f.data.rows[r].size(), nc));
  for (const auto& p : f.panels) {
    if (p.series.empty()) return fail(fmt::format("panel '{}' has no series", p.title));
    for (const auto& m : p.marks)
      if (!(std::isfinite(m.x) && std::isfinite(m.y) && std::isfinite(m.x0) && std::isfinite(m.y0)))
        return fail(fmt::format("mark '{}' is not at a finite point", m.text));
    for (const auto& s : p.series) {
      const bool ok = s.x >= 0 && s.x < nc && s.y >= 0 && s.y < nc && (!p.three_d || (s.z >= 0 && s.z < nc)) &&
                      (s.style != SeriesStyle::band || (s.y2 >= 0 && s.y2 < nc && !p.three_d)) &&
                      (s.style != SeriesStyle::heatmap || (s.z >= 0 && s.z < nc && !p.three_d));
      if (!ok) return fail(fmt::format("series '{}' uses a column outside the {} columns", s.title, nc));
    }
  }
  return true;
}

std::string gnuplot_script(const Figure& f) {
  const int n = static_cast<int>(f.panels.size());
  const int h = f.height_px > 0 ? f.height_px : 480 + 280 * (n - 1);
  std::string s;
  // The comments carry the title and column names as one line each (gnuplot_comment): raw, a line break or a
  // final backslash in them would start or splice in a command.
  s += fmt::format("# deltatune figure '{}': {}\n", f.name, gnuplot_comment(f.title));
  s += fmt::format("# Data: {}.csv, columns (1-based): ", f.name);
  for (std::size_t i = 0; i < f.data.columns.size(); ++i)
    s += fmt::format("{}{}={}", i ? ", " : "", i + 1, gnuplot_comment(f.data.columns[i]));
  s += fmt::format("\n# Redraw in this folder: gnuplot {}.gp  (writes {}.png)\n", f.name, f.name);
  s += fmt::format("if (!exists('outfile')) outfile = {}\n", q(f.name + ".png"));
  s += fmt::format(
      "if (strstrt(GPVAL_TERMINALS, \"pngcairo\") > 0) {{\n"
      "  set terminal pngcairo size {},{} noenhanced font \"Sans,10\"\n"
      "}} else {{\n"
      "  set terminal png size {},{} noenhanced\n"
      "}}\n",
      f.width_px, h, f.width_px, h);
  s += "set output outfile\nset datafile separator comma\nset style fill solid 0.55 border -1\n";
  if (n > 1) s += fmt::format("set multiplot layout {},1 title {}\n", n, q(f.title));
  for (const auto& p : f.panels) {
    s += "\n";
    s += fmt::format("set title {}\n", q(n > 1 ? p.title : (p.title.empty() ? f.title : f.title + "\n" + p.title)));
    s += "unset arrow\nunset logscale\nset size noratio\nset xtics autofreq\nset grid\nunset bmargin\n";
    s += p.box_width > 0 ? fmt::format("set boxwidth {} absolute\n", num(p.box_width))
                         : std::string("set boxwidth 0.6 relative\n");
    // Two-line text tics (bar charts) need the x label moved down below them.
    s += fmt::format("set xlabel {}{}\nset ylabel {}\n", q(p.xlabel), p.xtics.empty() ? "" : " offset 0,-1.2",
                     q(p.ylabel));
    s += fmt::format("set key {} box opaque samplen 2\n", p.key);
    if (p.logscale_y) s += "set logscale y\n";
    if (p.logscale_x) s += "set logscale x\n";
    const bool heat =
        std::any_of(p.series.begin(), p.series.end(), [](const Series& x) { return x.style == SeriesStyle::heatmap; });
    if (heat) {
      s += fmt::format("set palette rgbformulae 33,13,10\nset colorbox\nset cblabel {}\n", q(p.cblabel));
      s += p.cb_min < p.cb_max ? fmt::format("set cbrange [{}:{}]\n", num(p.cb_min), num(p.cb_max))
                               : std::string("set autoscale cb\n");
    } else {
      s += "unset colorbox\n";
    }
    s += p.y_min < p.y_max ? fmt::format("set yrange [{}:{}]\n", num(p.y_min), num(p.y_max))
                           : std::string("set autoscale y\n");
    if (!p.xtics.empty()) {
      s += "set xtics (";
      for (std::size_t i = 0; i < p.xtics.size(); ++i)
        s += fmt::format("{}{} {}", i ? ", " : "", q(p.xtics[i].second), num(p.xtics[i].first));
      s += ")\nset xrange [" + num(p.xtics.front().first - 0.7) + ":" + num(p.xtics.back().first + 0.7) + "]\n";
      s += "set bmargin 6\n";  // room for two-line tic labels and the x label
    } else if (p.x_min < p.x_max) {
      s += fmt::format("set xrange [{}:{}]\n", num(p.x_min), num(p.x_max));
    } else {
      s += "set autoscale x\n";
    }
    if (p.x_integer && p.xtics.empty()) {
      // A tic every k >= 1 units (about ten tics when the range is fixed), labelled without decimals.
      const double span = p.x_min < p.x_max ? p.x_max - p.x_min : 10.0;
      s += fmt::format("set xtics {}\nset mxtics 1\nset format x \"%.0f\"\n", std::max(1.0, std::ceil(span / 10.0)));
    } else {
      s += "set format x \"% h\"\n";
    }
    if (p.three_d) {
      s += fmt::format("set zlabel {} rotate parallel\n", q(p.zlabel));
      s += "set view 62, 32\nset ticslevel 0\n";
      // Equal scales on x, y and z: a path's true shape (a stretched z axis makes a flat path look steep).
      if (p.equal_scale) s += "set view equal xyz\n";
      s += "splot ";
      for (std::size_t i = 0; i < p.series.size(); ++i)
        s += (i ? ", \\\n      " : "") + series_clause(f, p.series[i], true, i == 0);
      s += "\n";
      continue;
    }
    if (p.equal_scale) s += "set size ratio -1\n";
    for (const auto& l : p.lines)
      if (l.vertical)
        s += fmt::format("set arrow from {}, graph 0 to {}, graph 1 nohead lw 1.5 {} lc rgb {}\n", num(l.value),
                         num(l.value), dash_type(l.dash), q(l.color));
    s += marks_script(p.marks);
    s += "plot ";
    for (std::size_t i = 0; i < p.series.size(); ++i)
      s += (i ? ", \\\n     " : "") + series_clause(f, p.series[i], false, i == 0);
    for (const auto& l : p.lines) {
      // A horizontal line is a constant function; a vertical one is the arrow above plus a legend-only entry.
      s += fmt::format(", \\\n     {} with lines lw 1.5 {} lc rgb {} title {}", l.vertical ? "NaN" : num(l.value),
                       dash_type(l.dash), q(l.color), q(l.title));
    }
    s += "\n";
    if (!p.marks.empty()) s += "unset label\n";  // the next panel starts without this one's labels
  }
  if (n > 1) s += "unset multiplot\n";
  s += "set output\n";
  return s;
}

// ---------------------------------------------------------------------------------------------------------------
// Running gnuplot

namespace {

struct ProcessResult {
  bool started = false;
  int exit_code = -1;  ///< 128 + signal when killed
  std::string output;  ///< stdout and stderr merged
};

/// fork + execv with stdin from /dev/null and stdout+stderr into one pipe. The child only calls async-signal-safe
/// functions (safe after fork in a multi-threaded process). Everything it needs is prepared before the fork.
ProcessResult run_process(const std::vector<std::string>& args, const std::string& cwd) {
  ProcessResult r;
  std::vector<std::string> a = args;
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  int fds[2];
  if (::pipe(fds) != 0) return r;
  const int devnull = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    if (devnull >= 0) ::close(devnull);
    return r;
  }
  if (pid == 0) {
    if (devnull >= 0) ::dup2(devnull, STDIN_FILENO);
    ::dup2(fds[1], STDOUT_FILENO);
    ::dup2(fds[1], STDERR_FILENO);
    ::close(fds[0]);
    ::close(fds[1]);
    if (!cwd.empty() && ::chdir(cwd.c_str()) != 0) ::_exit(126);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(fds[1]);
  if (devnull >= 0) ::close(devnull);
  char buf[4096];
  for (;;) {
    const ssize_t k = ::read(fds[0], buf, sizeof buf);
    if (k > 0) {
      if (r.output.size() < 65536) r.output.append(buf, static_cast<std::size_t>(k));
    } else if (k == 0 || errno != EINTR) {
      break;
    }
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  r.started = true;
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  else if (WIFSIGNALED(status)) r.exit_code = 128 + WTERMSIG(status);
  if (r.exit_code == 127 && r.output.empty()) r.started = false;  // execv failed
  return r;
}

bool is_executable_file(const std::string& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(p.c_str(), X_OK) == 0;
}

std::string first_line(const std::string& s) {
  const auto e = s.find('\n');
  return s.substr(0, e);
}

/// The most telling line of gnuplot's output: the first one mentioning an error, else the last non-empty line.
std::string error_line(const std::string& out) {
  std::string last;
  std::size_t start = 0;
  while (start < out.size()) {
    auto e = out.find('\n', start);
    if (e == std::string::npos) e = out.size();
    std::string line = out.substr(start, e - start);
    start = e + 1;
    if (line.find_first_not_of(" \t\r^") == std::string::npos) continue;
    if (line.find("rror") != std::string::npos) return line;
    last = line;
  }
  return last;
}

}  // namespace

Gnuplot find_gnuplot(const std::string& name) {
  Gnuplot g;
  if (name.empty()) {
    g.reason = "gnuplot not found: no gnuplot executable named";
    return g;
  }
  if (name.find('/') != std::string::npos) {
    if (!is_executable_file(name)) {
      g.reason = fmt::format("gnuplot not found: '{}' is not an executable file", name);
      return g;
    }
    g.path = fs::absolute(name).string();
  } else {
    const char* env = std::getenv("PATH");
    const std::string path = env ? env : "/usr/local/bin:/usr/bin:/bin";  // execvp's default when PATH is unset
    std::size_t start = 0;
    while (start <= path.size()) {
      auto e = path.find(':', start);
      if (e == std::string::npos) e = path.size();
      const std::string dir = e > start ? path.substr(start, e - start) : std::string(".");
      const std::string cand = (fs::path(dir) / name).string();
      if (is_executable_file(cand)) {
        g.path = fs::absolute(cand).string();
        break;
      }
      start = e + 1;
    }
    if (g.path.empty()) {
      g.reason = fmt::format(
          "gnuplot not found: no executable '{}' on PATH (install Debian's gnuplot-nox, see scripts/bootstrap)", name);
      return g;
    }
  }
  const ProcessResult r = run_process({g.path, "--version"}, "");
  if (!r.started || r.exit_code != 0) {
    g.reason = fmt::format("gnuplot at {} does not start (`--version` exit code {}{})", g.path, r.exit_code,
                           r.output.empty() ? "" : ": " + first_line(r.output));
    return g;
  }
  g.version = first_line(r.output);
  g.found = true;
  return g;
}

bool read_png_size(const std::string& path, int* width, int* height) {
  std::ifstream in(path, std::ios::binary);
  unsigned char h[24];
  if (!in.read(reinterpret_cast<char*>(h), sizeof h)) return false;
  static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (std::memcmp(h, sig, 8) != 0 || std::memcmp(h + 12, "IHDR", 4) != 0) return false;
  auto be32 = [](const unsigned char* p) {
    return static_cast<long>((static_cast<unsigned long>(p[0]) << 24) | (p[1] << 16) | (p[2] << 8) | p[3]);
  };
  if (width) *width = static_cast<int>(be32(h + 16));
  if (height) *height = static_cast<int>(be32(h + 20));
  return true;
}

PlotOutcome run_gnuplot(const Gnuplot& gp, const std::string& dir, const std::string& name) {
  PlotOutcome o;
  if (!gp.found) {
    o.error = gp.reason;
    return o;
  }
  if (!valid_name(name)) {
    o.error = fmt::format("invalid figure name '{}'", name);
    return o;
  }
  const fs::path part = fs::path(dir) / (name + ".png.part");
  const fs::path png = fs::path(dir) / (name + ".png");
  std::error_code ec;
  fs::remove(part, ec);
  const ProcessResult r = run_process({gp.path, "-e", fmt::format("outfile='{}.png.part'", name), name + ".gp"}, dir);
  int w = 0, h = 0;
  if (!r.started) o.error = fmt::format("could not run {}", gp.path);
  else if (r.exit_code != 0)
    o.error = fmt::format("gnuplot exit code {}: {}", r.exit_code, error_line(r.output));
  else if (!read_png_size(part.string(), &w, &h))
    o.error = fmt::format("gnuplot wrote no valid PNG{}", r.output.empty() ? "" : ": " + error_line(r.output));
  if (!o.error.empty()) {
    fs::remove(part, ec);
    return o;
  }
  fs::rename(part, png, ec);
  if (ec) {
    o.error = fmt::format("cannot rename {} to {}: {}", part.string(), png.string(), ec.message());
    fs::remove(part, ec);
    return o;
  }
  o.made = true;
  return o;
}

std::string series_color(const std::string& label, int fallback_index) {
  // One colour per controller, the same in every figure of every report (a colour-blind-safe qualitative
  // palette, Tableau 10 order). Red is kept for theorem bounds (kBoundColor).
  if (label == "NPD") return "#1f77b4";
  if (label == "PD-SMC") return "#ff7f0e";
  if (label == "NPD-SMC") return "#2ca02c";
  if (label == "PD") return "#9467bd";
  static const char* const extra[] = {"#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#1f77b4", "#ff7f0e"};
  const int n = static_cast<int>(sizeof extra / sizeof extra[0]);
  return extra[((fallback_index % n) + n) % n];
}

}  // namespace deltatune::report
