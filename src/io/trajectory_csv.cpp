#include <deltatune/base/text_file.hpp>
#include <deltatune/io/trajectory_csv.hpp>
#include <deltatune/io/problem_io.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fmt/format.h>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string_view>
#include <vector>

namespace deltatune {

namespace {

constexpr std::size_t kMaxLine = 65536;   // bytes per line
constexpr std::size_t kMaxRows = 2000000; // samples per file

std::string lower(std::string_view s) {
  std::string o(s);
  for (char& c : o) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return o;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Field separator of the header line: the first of tab, ';' or ',' that it contains (',' by default).
char separator_of(std::string_view header) {
  if (header.find('\t') != std::string_view::npos) return '\t';
  if (header.find(';') != std::string_view::npos) return ';';
  return ',';
}

std::vector<std::string_view> split(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t end = line.find(sep, start);
    out.push_back(trim(line.substr(start, end == std::string_view::npos ? std::string_view::npos : end - start)));
    if (end == std::string_view::npos) break;
    start = end + 1;
  }
  return out;
}

// Scale of a unit to SI for one kind of quantity; nullopt when unknown.
struct UnitTable {
  const char* kind;
  std::vector<std::pair<const char*, double>> units;
};
const UnitTable& table_for(char kind, bool joint) {
  constexpr double kDeg = M_PI / 180.0;
  static const UnitTable time{"t", {{"s", 1.0}, {"ms", 1e-3}}};
  static const UnitTable length{"x", {{"m", 1.0}, {"mm", 1e-3}, {"in", 0.0254}}};
  static const UnitTable angle{"q", {{"rad", 1.0}, {"deg", kDeg}}};
  static const UnitTable speed{"v", {{"m/s", 1.0}, {"mm/s", 1e-3}, {"in/s", 0.0254}}};
  static const UnitTable rate{"v", {{"rad/s", 1.0}, {"deg/s", kDeg}}};
  static const UnitTable accel{"a", {{"m/s^2", 1.0}, {"mm/s^2", 1e-3}, {"in/s^2", 0.0254}}};
  static const UnitTable angular_accel{"a", {{"rad/s^2", 1.0}, {"deg/s^2", kDeg}}};
  switch (kind) {
    case 't': return time;
    case 'p': return joint ? angle : length;
    case 'v': return joint ? rate : speed;
    default: return joint ? angular_accel : accel;
  }
}

std::string unit_list(const UnitTable& t) {
  std::string s;
  for (const auto& [n, f] : t.units) s += (s.empty() ? "" : ", ") + std::string(n);
  return s;
}

std::optional<double> unit_scale(const UnitTable& t, const std::string& unit) {
  for (const auto& [n, f] : t.units)
    if (unit == n) return f;
  return std::nullopt;
}

// The columns a space needs, in their order: kind (t, p, v, a) and name.
struct Column {
  char kind;
  int axis;  // 0..2, -1 for t
  std::string name;
};
std::vector<Column> columns_of(bool joint) {
  std::vector<Column> c{{'t', -1, "t"}};
  const std::array<std::string, 3> p =
      joint ? std::array<std::string, 3>{"q1", "q2", "q3"} : std::array<std::string, 3>{"x", "y", "z"};
  for (int i = 0; i < 3; ++i) c.push_back({'p', i, p[i]});
  for (int i = 0; i < 3; ++i) c.push_back({'v', i, joint ? "d" + p[i] : "v" + p[i]});
  for (int i = 0; i < 3; ++i) c.push_back({'a', i, joint ? "dd" + p[i] : "a" + p[i]});
  return c;
}

struct Units {
  std::map<char, double> scale{{'t', 1.0}, {'p', 1.0}, {'v', 1.0}, {'a', 1.0}};
  std::map<char, bool> given;  ///< stated in the units line
};

// "# units: t=ms, x=mm" (the part after '#'): sets units; false when the comment is not a units line.
bool parse_units_comment(std::string_view body, bool joint, const std::string& path, int line, Units& u) {
  body = trim(body);
  if (lower(body.substr(0, 6)) != "units:") return false;
  for (std::string_view item : split(body.substr(6), ',')) {
    if (item.empty()) continue;
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos)
      throw InputError(fmt::format("{}:{}: units: '{}': expected NAME=UNIT", path, line, item));
    const std::string name = lower(trim(item.substr(0, eq)));
    const std::string unit = lower(trim(item.substr(eq + 1)));
    const char kind = name == "t"                     ? 't'
                      : (name == (joint ? "q" : "x")) ? 'p'
                      : name == "v"                   ? 'v'
                      : name == "a"                   ? 'a'
                                                      : '?';
    if (kind == '?')
      throw InputError(
          fmt::format("{}:{}: units: unknown name '{}': expected t, {}, v or a", path, line, name, joint ? "q" : "x"));
    const UnitTable& tb = table_for(kind, joint);
    const auto f = unit_scale(tb, unit);
    if (!f)
      throw InputError(fmt::format("{}:{}: units: {}={}: expected one of {}", path, line, name, unit, unit_list(tb)));
    u.scale[kind] = *f;
    u.given[kind] = true;
  }
  return true;
}

// A header cell: `"name"`, `name[unit]` or `name (unit)`, case-insensitive.
std::pair<std::string, std::string> header_cell(std::string_view cell) {
  if (cell.size() >= 2 && (cell.front() == '"' || cell.front() == '\'') && cell.back() == cell.front())
    cell = trim(cell.substr(1, cell.size() - 2));
  for (const auto& [open, close] : {std::pair{'[', ']'}, std::pair{'(', ')'}}) {
    const std::size_t a = cell.find(open);
    if (a != std::string_view::npos && cell.back() == close)
      return {lower(trim(cell.substr(0, a))), lower(trim(cell.substr(a + 1, cell.size() - a - 2)))};
  }
  return {lower(cell), ""};
}

// To SI per column: the header cell's unit, else the units line's, else SI for t and positions, and for
// velocities (accelerations) the position unit per time unit (squared) of the file, as in fit's logs.
std::vector<double> column_scales(const std::vector<Column>& wanted, const std::vector<double>& header,
                                  const Units& u) {
  std::vector<double> sc(wanted.size());
  for (std::size_t w = 0; w < wanted.size(); ++w) {
    const char k = wanted[w].kind;
    if (header[w] > 0.0) sc[w] = header[w];
    else if (k == 't' || k == 'p' || u.given.count(k)) sc[w] = u.scale.at(k);
    else {
      const double pos = sc[1 + static_cast<std::size_t>(wanted[w].axis)], t = sc[0];
      sc[w] = k == 'v' ? pos / t : pos / (t * t);
    }
  }
  return sc;
}

double parse_number(std::string_view cell, const std::string& path, int line, const std::string& column) {
  if (cell.size() >= 2 && cell.front() == '"' && cell.back() == '"') cell = cell.substr(1, cell.size() - 2);
  if (!cell.empty() && cell.front() == '+') cell.remove_prefix(1);
  double v = 0;
  const auto [ptr, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  if (cell.empty() || ec != std::errc() || ptr != cell.data() + cell.size())
    throw InputError(fmt::format("{}:{}: column {}: expected a number, got '{}'", path, line, column, cell));
  if (!std::isfinite(v))
    throw InputError(fmt::format("{}:{}: column {}: expected a finite number, got '{}'", path, line, column, cell));
  return v;
}

// The step of a number as written, in its own unit: 10^(exponent - digits after the decimal mark); `-370.125` 0.001,
// `1.5e-3` 1e-4, `42` 1.
double written_step(std::string_view cell) {
  if (cell.size() >= 2 && cell.front() == '"' && cell.back() == '"') cell = cell.substr(1, cell.size() - 2);
  const std::size_t e = cell.find_first_of("eE");
  int exponent = 0;
  if (e != std::string_view::npos) {
    std::string_view x = cell.substr(e + 1);
    if (!x.empty() && x.front() == '+') x.remove_prefix(1);
    std::from_chars(x.data(), x.data() + x.size(), exponent);
  }
  const std::string_view mantissa = cell.substr(0, e);
  const std::size_t dot = mantissa.find_first_of(".,");
  const int decimals = dot == std::string_view::npos ? 0 : static_cast<int>(mantissa.size() - dot - 1);
  return std::pow(10.0, exponent - decimals);
}

// A row with more fields than the header in a ','-separated file, with digits on both sides of a comma: a decimal
// comma, which only ';' or tab separated files may use.
std::string decimal_comma_hint(std::string_view line, char sep, std::size_t fields, std::size_t n_fields) {
  if (sep != ',' || fields <= n_fields || line.find('.') != std::string_view::npos) return "";
  for (std::size_t i = 1; i + 1 < line.size(); ++i)
    if (line[i] == ',' && std::isdigit(static_cast<unsigned char>(line[i - 1])) &&
        std::isdigit(static_cast<unsigned char>(line[i + 1])))
      return " (a decimal comma? with ',' as the separator numbers need a decimal point, 0.25 not 0,25; or separate "
             "the "
             "fields with ';' or tabs)";
  return "";
}

// A Delta joint angle is within +-pi rad; a larger one was written in degrees (or motor side) without saying so.
// Refused with the line to add, never converted on a guess.
void check_joint_range(const TabulatedPath& tp, bool q_stated) {
  double worst = 0;
  std::size_t wk = 0;
  int wj = 0;
  for (std::size_t k = 0; k < tp.p.size(); ++k)
    for (int j = 0; j < 3; ++j)
      if (std::abs(tp.p[k][j]) > worst) worst = std::abs(tp.p[k][j]), wk = k, wj = j;
  if (worst <= M_PI) return;
  const double as_deg = worst * M_PI / 180.0;
  const std::string hint =
      !q_stated && as_deg <= M_PI
          ? fmt::format(
                "read in degrees it would be {:.4g} rad: if that is its unit, add the line '# units: q=deg' before "
                "the header (or write the header cell q{} [deg]; velocities and accelerations without a unit "
                "follow q)",
                as_deg, wj + 1)
          : std::string(
                "state the unit of q (# units: q=rad or q=deg); motor-side angles must be divided by the gear "
                "ratio r_g first");
  throw InputError(fmt::format("{}:{}: column q{}: |q| = {:.6g} rad is outside a joint angle's range |q| <= pi rad: {}",
                               tp.file, tp.lines[wk], wj + 1, worst, hint));
}

}  // namespace

TabulatedPath parse_trajectory_csv(const std::string& text, const std::string& path, const std::string& space) {
  if (space != "cartesian" && space != "joint")
    throw InputError(fmt::format("{}: trajectory.space: '{}': expected cartesian or joint", path, space));
  const bool joint = space == "joint";
  TabulatedPath tp;
  tp.file = path;
  tp.joint_space = joint;
  Units units;
  const std::vector<Column> wanted = columns_of(joint);
  std::vector<int> where(wanted.size(), -1);  // file column of each wanted column
  std::vector<double> header_scale(wanted.size(), 0.0);  // a unit in the header cell (0: none, the units line's)
  std::vector<double> col_scale;                         // to SI, per wanted column
  char sep = ',';
  bool have_header = false;
  std::size_t n_fields = 0;
  std::string_view rest(text);
  if (rest.substr(0, 3) == "\xEF\xBB\xBF") rest.remove_prefix(3);
  int line = 0;
  while (!rest.empty()) {
    ++line;
    const std::size_t nl = rest.find('\n');
    const std::string_view raw = rest.substr(0, nl);
    rest = nl == std::string_view::npos ? std::string_view{} : rest.substr(nl + 1);
    if (raw.size() > kMaxLine)
      throw InputError(fmt::format("{}:{}: line longer than {} bytes: expected a CSV line", path, line, kMaxLine));
    const std::string_view l = trim(raw);
    if (l.empty()) continue;
    if (l.front() == '#') {
      if (!have_header) parse_units_comment(l.substr(1), joint, path, line, units);
      continue;
    }
    if (!have_header) {
      sep = separator_of(l);
      const auto cells = split(l, sep);
      n_fields = cells.size();
      for (std::size_t c = 0; c < cells.size(); ++c) {
        const auto [name, unit] = header_cell(cells[c]);
        for (std::size_t w = 0; w < wanted.size(); ++w) {
          if (name != wanted[w].name) continue;
          if (where[w] >= 0) throw InputError(fmt::format("{}:{}: column {} appears twice", path, line, name));
          where[w] = static_cast<int>(c);
          if (unit.empty()) continue;
          const UnitTable& tb = table_for(wanted[w].kind, joint);
          const auto f = unit_scale(tb, unit);
          if (!f)
            throw InputError(
                fmt::format("{}:{}: column {}: unit '{}': expected one of {}", path, line, name, unit, unit_list(tb)));
          header_scale[w] = *f;
        }
      }
      std::string found;
      for (const auto& c : cells) found += (found.empty() ? "" : ", ") + std::string(c);
      for (std::size_t w = 0; w < 4; ++w)
        if (where[w] < 0)
          throw InputError(fmt::format(
              "{}:{}: missing column '{}': a {} trajectory needs {}, {}, {}, {}; the header has {}", path, line,
              wanted[w].name, space, wanted[0].name, wanted[1].name, wanted[2].name, wanted[3].name, found));
      // Velocities and accelerations come in threes, accelerations only with velocities.
      for (std::size_t group : {4u, 7u}) {
        const int got = (where[group] >= 0) + (where[group + 1] >= 0) + (where[group + 2] >= 0);
        if (got != 0 && got != 3)
          throw InputError(fmt::format("{}:{}: columns {}, {}, {}: give all three or none", path, line,
                                       wanted[group].name, wanted[group + 1].name, wanted[group + 2].name));
      }
      if (where[7] >= 0 && where[4] < 0)
        throw InputError(fmt::format("{}:{}: acceleration columns need the velocity columns too", path, line));
      col_scale = column_scales(wanted, header_scale, units);
      have_header = true;
      continue;
    }
    if (tp.t.size() >= kMaxRows) throw InputError(fmt::format("{}:{}: more than {} rows", path, line, kMaxRows));
    const auto cells = split(l, sep);
    if (cells.size() != n_fields)
      throw InputError(fmt::format("{}:{}: {} field(s): expected {} as in the header{}", path, line, cells.size(),
                                   n_fields, decimal_comma_hint(l, sep, cells.size(), n_fields)));
    std::array<double, 10> v{};
    for (std::size_t w = 0; w < wanted.size(); ++w)
      if (where[w] >= 0)
        v[w] = parse_number(cells[static_cast<std::size_t>(where[w])], path, line, wanted[w].name) *
               col_scale[w];
    for (std::size_t w = 1; w < 4; ++w) {
      const double step = written_step(cells[static_cast<std::size_t>(where[w])]) * col_scale[w];
      tp.resolution = tp.t.empty() && w == 1 ? step : std::min(tp.resolution, step);
    }
    if (!tp.t.empty() && !(v[0] > tp.t.back()))
      throw InputError(fmt::format(
          "{}:{}: column t: {} s does not come after the previous row's {} s: expected strictly increasing times", path,
          line, v[0], tp.t.back()));
    tp.t.push_back(v[0]);
    tp.p.emplace_back(v[1], v[2], v[3]);
    if (where[4] >= 0) tp.v.emplace_back(v[4], v[5], v[6]);
    if (where[7] >= 0) tp.a.emplace_back(v[7], v[8], v[9]);
    tp.lines.push_back(line);
  }
  if (!have_header)
    throw InputError(
        fmt::format("{}: no header line: expected {} columns", path, joint ? "t, q1, q2, q3" : "t, x, y, z"));
  if (tp.t.size() < (tp.v.empty() ? 4u : 2u))
    throw InputError(fmt::format("{}:{}: {} row(s): a trajectory needs at least {} rows{}", path, line, tp.t.size(),
                                 tp.v.empty() ? 4 : 2, tp.v.empty() ? " (2 with velocity columns)" : ""));
  if (joint)
    check_joint_range(tp, header_scale[1] > 0 || header_scale[2] > 0 || header_scale[3] > 0 || units.given.count('p'));
  return tp;
}

TabulatedPath read_trajectory_csv(const std::string& path, const std::string& space) {
  // A file larger than kMaxRows lines cannot be valid anyway: 512 MiB is far above that.
  const std::string text =
      read_text_file(path, kMaxLine, std::size_t{512} << 20, "a trajectory CSV, one sample per line");
  return parse_trajectory_csv(text, path, space);
}

}  // namespace deltatune
