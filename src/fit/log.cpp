#include <deltatune/fit/log.hpp>
#include <deltatune/base/text_file.hpp>
#include <deltatune/sim/problem.hpp>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fmt/format.h>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace deltatune {

namespace {

constexpr double kDeg = M_PI / 180.0;  // exact definition of the degree

std::string lower(std::string_view s) {
  std::string o(s);
  for (char& c : o) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return o;
}

// Unit names are matched without regard to case and spacing ("N m", "N·m", "nm" are all N m).
std::string unit_key(std::string_view s) {
  std::string o;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c == ' ' || c == '*' || c == '.') continue;
    if (c == 0xC2 && i + 1 < s.size() && static_cast<unsigned char>(s[i + 1]) == 0xB7) {  // U+00B7 middle dot
      ++i;
      continue;
    }
    o += static_cast<char>(std::tolower(c));
  }
  return o;
}

// The factor to SI of a time unit (s, ms, us, ns), 0 if unknown; canonical name in *name.
double time_scale(std::string_view u, std::string* name) {
  const std::string k = unit_key(u);
  if (k == "s" || k == "sec") return *name = "s", 1.0;
  if (k == "ms") return *name = "ms", 1e-3;
  // Micro: "us", or U+00B5 MICRO SIGN / U+03BC GREEK SMALL LETTER MU in UTF-8.
  if (k == "us" || k == "\xC2\xB5s" || k == "\xCE\xBCs") return *name = "us", 1e-6;
  if (k == "ns") return *name = "ns", 1e-9;
  return 0.0;
}

// The factor to SI joint side of an angle unit, 0 if unknown (q_joint = q_motor / r_g).
double angle_scale(std::string_view u, double rg, std::string* name) {
  const std::string k = unit_key(u);
  if (k == "rad") return *name = "rad", 1.0;
  if (k == "deg") return *name = "deg", kDeg;
  if (k == "motor_rad") return *name = "motor_rad", 1.0 / rg;
  if (k == "motor_deg") return *name = "motor_deg", kDeg / rg;
  return 0.0;
}

// The factor to SI joint side of a torque unit, 0 if unknown (docs/design.md §3: tau_joint = r_g tau_motor).
double torque_scale(std::string_view u, double rg, std::string* name) {
  const std::string k = unit_key(u);
  if (k == "nm") return *name = "Nm", 1.0;
  if (k == "motor_nm") return *name = "motor_Nm", rg;
  return 0.0;
}

// The factor to SI joint side of an angular speed "ANGLE/TIME" (rad/s, deg/s, rad/ms ...), 0 if unknown.
double speed_scale(std::string_view u, double rg, std::string* name) {
  const std::size_t slash = u.find('/');
  if (slash == std::string_view::npos) return 0.0;
  std::string a, t;
  const double sa = angle_scale(u.substr(0, slash), rg, &a), st = time_scale(u.substr(slash + 1), &t);
  if (sa == 0 || st == 0) return 0.0;
  *name = a + "/" + t;
  return sa / st;
}

}  // namespace

LogUnits LogUnits::from_names(const std::string& t, const std::string& q, const std::string& tau, double rg,
                              const std::string& dq) {
  LogUnits u;
  if ((u.t_scale = time_scale(t, &u.t)) == 0)
    throw std::invalid_argument(fmt::format("unknown unit '{}' for t: expected s, ms, us or ns", t));
  if ((u.q_scale = angle_scale(q, rg, &u.q)) == 0)
    throw std::invalid_argument(fmt::format("unknown unit '{}' for q: expected rad, deg, motor_rad or motor_deg", q));
  if ((u.tau_scale = torque_scale(tau, rg, &u.tau)) == 0)
    throw std::invalid_argument(fmt::format("unknown unit '{}' for tau: expected Nm or motor_Nm", tau));
  if (dq.empty()) {
    // dq is the derivative of the logged q with respect to the logged t: the log's angle unit per its time unit.
    u.dq = u.q + "/" + u.t;
    u.dq_scale = u.q_scale / u.t_scale;
  } else if ((u.dq_scale = speed_scale(dq, rg, &u.dq)) == 0) {
    throw std::invalid_argument(fmt::format(
        "unknown unit '{}' for dq: expected ANGLE/TIME with ANGLE rad, deg, motor_rad or motor_deg and TIME "
        "s, ms, us or ns (for example rad/s)",
        dq));
  }
  return u;
}

std::string LogUnits::suspect_speed_unit(double factor, double rg) const {
  return closest_unit(dq_scale / factor, rg, 's');
}

std::string LogUnits::suspect_torque_unit(double factor, double rg) const {
  return closest_unit(tau_scale / factor, rg, 't');
}

std::string LogUnits::closest_unit(double scale, double rg, char kind) {
  std::vector<std::string> names;
  if (kind == 't') names = {"Nm", "motor_Nm"};
  else
    for (const char* a : {"rad", "deg", "motor_rad", "motor_deg"})
      for (const char* t : {"s", "ms", "us", "ns"}) names.push_back(fmt::format("{}/{}", a, t));
  std::string best;
  double best_err = std::log(1.25);  // within 25%: a unit mix-up is a factor 12, 57.3 or 1000, not a modelling error
  for (const auto& n : names) {
    std::string c;
    const double s = kind == 't' ? torque_scale(n, rg, &c) : speed_scale(n, rg, &c);
    const double e = std::abs(std::log(s / scale));
    if (scale > 0 && e < best_err) best_err = e, best = c;
  }
  return best;
}

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// A units statement of one quantity, with where it was made (for messages).
struct UnitClaim {
  std::string unit;
  int line = 0, col = 0;     // file line and 1-based column (character on a units line, cell in the header)
  std::string where;         // "the units line" or "header column 'q1 [deg]'"
};
struct UnitClaims {
  UnitClaim t, q, tau, dq;
  UnitClaim* get(const std::string& key) {
    return key == "t" ? &t : key == "q" ? &q : key == "tau" ? &tau : key == "dq" ? &dq : nullptr;
  }
};

// Checks one quantity's unit, throwing InputError at its position.
void check_unit(const std::string& key, const UnitClaim& c, const std::string& path, double rg) {
  if (c.unit.empty()) return;
  try {
    (void)LogUnits::from_names(key == "t" ? c.unit : "s", key == "q" ? c.unit : "rad", key == "tau" ? c.unit : "Nm", rg,
                               key == "dq" ? c.unit : "");
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("{}:{}:{}: {}{}", path, c.line, c.col, c.where == "the units line" ? "units: " : "",
                                 e.what()));
  }
}

// Parses "# units: q=deg, tau=motor_Nm" (the part after '#'). Returns false if the comment is not a units line.
bool parse_units_line(std::string_view line, const std::string& path, int lineno, double rg, UnitClaims& out) {
  // Column numbers below are 1-based character positions in the original line.
  std::size_t pos = line.find_first_not_of(" \t#");
  if (pos == std::string_view::npos) return false;
  std::string_view rest = line.substr(pos);
  if (rest.size() < 6 || lower(rest.substr(0, 6)) != "units:") return false;
  pos += 6;
  while (pos < line.size()) {
    const std::size_t start = line.find_first_not_of(" \t,\r", pos);
    if (start == std::string_view::npos) break;
    std::size_t end = line.find_first_of(",", start);
    if (end == std::string_view::npos) end = line.size();
    const std::string_view tok = trim(line.substr(start, end - start));
    const std::size_t eq = tok.find('=');
    if (eq == std::string_view::npos)
      throw InputError(fmt::format("{}:{}:{}: units: expected key=unit (for example q=deg, tau=motor_Nm), got '{}'",
                                   path, lineno, start + 1, tok));
    const std::string key = lower(trim(tok.substr(0, eq)));
    const std::string val(trim(tok.substr(eq + 1)));
    const std::size_t vcol = line.find(val, start + eq + 1) + 1;
    UnitClaim* c = out.get(key);
    if (!c)
      throw InputError(fmt::format("{}:{}:{}: units: unknown quantity '{}': expected t, q, tau or dq (qd follows q)",
                                   path, lineno, start + 1, key));
    *c = {val, lineno, static_cast<int>(vcol), "the units line"};
    pos = end + 1;
  }
  // Validate each quantity separately so that the error points at the offending token.
  for (const char* k : {"t", "q", "tau", "dq"}) check_unit(k, *out.get(k), path, rg);
  return true;
}

// Splits a line into cells on sep; a cell may be quoted ("q1 [rad]"), its quotes removed. Cells are trimmed.
void split_cells(std::string_view line, char sep, const std::string& path, int lineno,
                 std::vector<std::string_view>& cells) {
  cells.clear();
  std::size_t s = 0;
  while (true) {
    std::size_t c = s;
    while (c < line.size() && (line[c] == ' ' || line[c] == '\t') && line[c] != sep) ++c;
    if (c < line.size() && line[c] == '"') {
      const std::size_t close = line.find('"', c + 1);
      if (close == std::string_view::npos)
        throw InputError(fmt::format("{}:{}:{}: a quote opened here is not closed: expected \"...\" around a cell",
                                     path, lineno, c + 1));
      std::size_t after = close + 1;
      while (after < line.size() && line[after] != sep &&
             (line[after] == ' ' || line[after] == '\t' || line[after] == '\r'))
        ++after;
      if (after < line.size() && line[after] != sep)
        throw InputError(fmt::format("{}:{}:{}: text after a closing quote: expected the separator '{}'", path, lineno,
                                     after + 1, sep == '\t' ? std::string("tab") : std::string(1, sep)));
      cells.push_back(line.substr(c + 1, close - c - 1));
      if (after >= line.size()) break;
      s = after + 1;
      continue;
    }
    const std::size_t e = line.find(sep, s);
    cells.push_back(trim(line.substr(s, e == std::string_view::npos ? std::string_view::npos : e - s)));
    if (e == std::string_view::npos) break;
    s = e + 1;
  }
}

// The separator of the header line: whichever of ',', ';', tab occurs most often outside quotes (',' if none).
char detect_separator(std::string_view header) {
  std::size_t n[3] = {0, 0, 0};
  bool quoted = false;
  for (char c : header) {
    if (c == '"') quoted = !quoted;
    else if (!quoted) n[0] += c == ',', n[1] += c == ';', n[2] += c == '\t';
  }
  if (n[1] > n[0] && n[1] >= n[2]) return ';';
  if (n[2] > n[0] && n[2] > n[1]) return '\t';
  return ',';
}

// A header cell "name", "name[unit]", "name [unit]" or "name (unit)": the name and the unit ("" if none).
void split_header_cell(std::string_view cell, std::string& name, std::string& unit) {
  cell = trim(cell);
  unit.clear();
  for (const auto& [open, close] : {std::pair{'[', ']'}, std::pair{'(', ')'}}) {
    if (cell.empty() || cell.back() != close) continue;
    const std::size_t o = cell.rfind(open);
    if (o == std::string_view::npos || o == 0) continue;
    unit = std::string(trim(cell.substr(o + 1, cell.size() - o - 2)));
    cell = trim(cell.substr(0, o));
    break;
  }
  name = std::string(cell);
}

using ColumnMap = LogColumns;

std::string header_list(const std::vector<std::string>& h) {
  std::string s;
  for (const auto& c : h) s += (s.empty() ? "" : ", ") + c;
  return s;
}

// Column index of a name (case-insensitive) among the header's names, -1 if absent; two matches are an error.
int find_col(const std::vector<std::string>& names, const std::vector<std::string>& header, const std::string& name,
             const std::string& path, int lineno) {
  int found = -1;
  for (std::size_t i = 0; i < names.size(); ++i)
    if (lower(names[i]) == name) {
      if (found >= 0)
        throw InputError(fmt::format("{}:{}:{}: column '{}' appears twice ('{}' in column {} and '{}' in column {}): "
                                     "expected each name once",
                                     path, lineno, i + 1, name, header[found], found + 1, header[i], i + 1));
      found = static_cast<int>(i);
    }
  return found;
}

// Maps the required and optional columns, throwing InputError with the columns found when one is missing.
ColumnMap map_columns(const std::vector<std::string>& names, const std::vector<std::string>& header,
                      const std::string& path, int lineno) {
  ColumnMap m;
  auto need = [&](const std::string& name) {
    const int i = find_col(names, header, name, path, lineno);
    if (i < 0)
      throw InputError(
          fmt::format("{}:{}: missing required column '{}': the header has {} column{}: {} (expected t, "
                      "q1, q2, q3, and tau1..tau3 for l_d and identification; names are case-insensitive)",
                      path, lineno, name, header.size(), header.size() == 1 ? "" : "s", header_list(header)));
    return i;
  };
  m.t = need("t");
  for (int j = 0; j < 3; ++j) m.q[j] = need(fmt::format("q{}", j + 1));
  // Optional triples: all three or none.
  auto triple = [&](const char* stem, std::array<int, 3>& idx) {
    int found = 0;
    for (int j = 0; j < 3; ++j)
      found += (idx[j] = find_col(names, header, fmt::format("{}{}", stem, j + 1), path, lineno)) >= 0;
    if (found != 0 && found != 3)
      for (int j = 0; j < 3; ++j)
        if (idx[j] < 0)
          throw InputError(
              fmt::format("{}:{}: missing column '{}{}': {}1..{}3 come as a set of three (the header has: {})", path,
                          lineno, stem, j + 1, stem, stem, header_list(header)));
  };
  triple("tau", m.tau);
  triple("dq", m.dq);
  triple("qd", m.qd);
  return m;
}

// Adds a statement of a quantity's unit: it must agree with an earlier one (header cells of a triple, the units
// line), compared by canonical name.
void merge_claim(const std::string& key, UnitClaim& have, const UnitClaim& c, const std::string& path, double rg) {
  if (have.unit.empty()) {
    have = c;
    return;
  }
  const auto canon = [&](const std::string& u) {
    std::string n;
    (void)(key == "t"     ? time_scale(u, &n)
           : key == "q"   ? angle_scale(u, rg, &n)
           : key == "tau" ? torque_scale(u, rg, &n)
                          : speed_scale(u, rg, &n));
    return n;
  };
  const std::string a = canon(have.unit), b = canon(c.unit);
  if (a != b)
    throw InputError(fmt::format("{}:{}:{}: {} says {}, {} (line {}) says {}: expected one unit per quantity", path,
                                 c.line, c.col, c.where, b, have.where, have.line, a));
}

// Units given in the header cells ("q1 [deg]"): one unit per quantity, the same over a triple, agreeing with a units
// line; qd follows q.
void header_units(const ColumnMap& m, const std::vector<std::string>& units, const std::vector<std::string>& header,
                  const std::string& path, int lineno, double rg, UnitClaims& claims) {
  auto claim = [&](const std::string& key, int col) {
    if (col < 0 || units[col].empty()) return;
    UnitClaim c{units[col], lineno, col + 1, fmt::format("header column '{}'", header[col])};
    check_unit(key, c, path, rg);
    merge_claim(key, *claims.get(key), c, path, rg);
  };
  claim("t", m.t);
  for (int j = 0; j < 3; ++j) claim("q", m.q[j]);
  for (int j = 0; j < 3; ++j) claim("q", m.qd[j]);
  for (int j = 0; j < 3; ++j) claim("tau", m.tau[j]);
  for (int j = 0; j < 3; ++j) claim("dq", m.dq[j]);
}

// Reads a number from a cell: an optional '+', a decimal comma when the separator is not ',', finite.
double cell_number(std::string_view c, char sep, const std::string& path, int lineno, int col,
                   const std::string& name) {
  const std::string_view raw = c;
  if (!c.empty() && c.front() == '+') c.remove_prefix(1);
  char buf[64];
  if (sep != ',' && c.size() < sizeof(buf) && std::count(c.begin(), c.end(), ',') == 1 &&
      c.find('.') == std::string_view::npos) {
    std::copy(c.begin(), c.end(), buf);
    *std::find(buf, buf + c.size(), ',') = '.';
    c = std::string_view(buf, c.size());
  }
  double v = 0;
  const auto r = std::from_chars(c.data(), c.data() + c.size(), v);
  if (c.empty() || r.ec != std::errc() || r.ptr != c.data() + c.size())
    throw InputError(fmt::format("{}:{}:{}: {} = '{}': expected a number", path, lineno, col + 1, name, raw));
  if (!std::isfinite(v))
    throw InputError(fmt::format("{}:{}:{}: {} = '{}': expected a finite number (NaN and Inf are not allowed)", path,
                                 lineno, col + 1, name, raw));
  return v;
}

// Iterates over the lines of a text held in memory or of a stream read in blocks (a file is never held whole: a
// 1 GiB log costs its samples, not its text), enforcing the line-length limit and refusing NUL bytes.
class LineReader {
 public:
  LineReader(const std::string& text, const std::string& path, std::size_t max_len)
      : path_(path), max_(max_len), data_(text), bytes_hint_(text.size()) {
    check_start();
  }
  /// max_bytes: a longer stream is refused; size_hint: its expected length [bytes] (0: unknown), for reserve_hint.
  LineReader(std::istream& in, const std::string& path, std::size_t max_len, std::size_t max_bytes,
             std::size_t size_hint)
      : path_(path), max_(max_len), in_(&in), max_bytes_(max_bytes), bytes_hint_(size_hint) {
    fill();
    check_start();
  }
  // The next line without its line break; false at the end.
  bool next(std::string_view& line) {
    std::size_t e = data_.find('\n', p_);
    while (e == std::string_view::npos && fill()) e = data_.find('\n', p_);
    if (p_ > data_.size() || (p_ == data_.size() && lineno_ > 0)) return false;
    if (e == std::string_view::npos) e = data_.size();
    ++lineno_;
    if (e - p_ > max_) throw too_long();
    line = data_.substr(p_, e - p_);
    const std::size_t nul = line.find('\0');
    if (nul != std::string_view::npos)
      throw InputError(
          fmt::format("{}:{}:{}: a NUL byte (a binary file?): expected a CSV text log", path_, lineno_, nul + 1));
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    consumed_ += e + 1 - p_;
    p_ = e + 1;
    return true;
  }
  int lineno() const { return lineno_; }
  /// The number of lines like the ones read so far that the whole input holds (0 when its size is unknown).
  std::size_t lines_expected() const {
    return consumed_ > 0 && bytes_hint_ > 0
               ? static_cast<std::size_t>(static_cast<double>(lineno_) * bytes_hint_ / consumed_)
               : 0;
  }

 private:
  void check_start() {
    if (data_.size() >= 2 && ((data_[0] == '\xFF' && data_[1] == '\xFE') || (data_[0] == '\xFE' && data_[1] == '\xFF')))
      throw InputError(fmt::format("{}:1:1: the file is UTF-16 encoded: expected a UTF-8 or ASCII text log", path_));
    if (data_.compare(0, 3, "\xEF\xBB\xBF") == 0) p_ = 3;  // UTF-8 byte order mark
  }
  InputError too_long() const {
    return InputError(
        fmt::format("{}:{}: the line is longer than {} bytes (a binary file, or no line breaks?): expected "
                    "a CSV text log, one sample per line",
                    path_, lineno_, max_));
  }
  // Appends the next block of the stream to the unread part; false at its end (or for a text in memory).
  bool fill() {
    if (!in_ || !*in_) return false;
    // Only the line being looked for is kept: a line already longer than the limit is refused before reading on.
    if (data_.size() - std::min(p_, data_.size()) > max_) {
      ++lineno_;
      throw too_long();
    }
    const std::size_t drop = std::min(p_, buf_.size());
    buf_.erase(0, drop);
    p_ -= drop;
    const std::size_t old = buf_.size(), block = std::size_t(1) << 20;
    buf_.resize(old + block);
    in_->read(&buf_[old], static_cast<std::streamsize>(block));
    const auto n = static_cast<std::size_t>(in_->gcount());
    buf_.resize(old + n);
    data_ = buf_;
    if (in_->bad()) throw InputError(fmt::format("{}: read error", path_));
    read_ += n;
    if (read_ > max_bytes_)
      throw InputError(
          fmt::format("{}: the file is larger than {} MiB: expected a CSV text log, one sample per line, of at "
                      "most that size",
                      path_, max_bytes_ >> 20));
    return n > 0;
  }

  const std::string& path_;
  std::size_t max_;
  std::istream* in_ = nullptr;
  std::string buf_;          // the stream's unread bytes
  std::string_view data_;    // the text, or buf_
  std::size_t p_ = 0, max_bytes_ = 0, read_ = 0, consumed_ = 0, bytes_hint_ = 0;
  int lineno_ = 0;
};

// The triple of a row at the given columns, scaled to SI joint side and range-checked (limit 0: no check).
Vec3 row_vec(const std::vector<std::string_view>& cells, const std::array<int, 3>& idx, double scale, double limit,
             const char* what, const char* unit, const std::string& hint, char sep, const LogData& log, int lineno,
             Vec3* raw) {
  Vec3 v;
  for (int j = 0; j < 3; ++j) {
    const double x = cell_number(cells[idx[j]], sep, log.path, lineno, idx[j], log.header[idx[j]]);
    if (raw) (*raw)[j] = x;
    v[j] = scale * x;
    if (limit > 0 && std::abs(v[j]) > limit)
      throw InputError(
          fmt::format("{}:{}:{}: {} = {} {} (SI joint side) is outside the physical range |{}| <= {} {}: {}", log.path,
                      lineno, idx[j] + 1, log.header[idx[j]], v[j], unit, what, limit, unit, hint));
  }
  return v;
}

// Candidate units of a quantity (kind 'q' angle, 't' torque, 'd' speed), most plausible first: a motor-side angle
// before degrees (a motor encoder with r_g is the usual source of an out-of-range angle), and for speeds q's angle
// unit and t's time unit before the others.
std::vector<std::string> candidate_units(char kind, const LogUnits& u) {
  std::vector<std::string> alts;
  if (kind == 'q') return {"motor_rad", "deg", "motor_deg", "rad"};
  if (kind == 't') return {"Nm", "motor_Nm"};
  for (const char* a : {"rad", "deg", "motor_rad", "motor_deg"})
    for (const char* t : {"s", "ms", "us", "ns"}) alts.push_back(fmt::format("{}/{}", a, t));
  const auto rank = [&](const std::string& n) {
    const std::size_t slash = n.find('/');
    return (n.compare(0, slash, u.q) == 0 ? 0 : 2) + (n.compare(slash + 1, std::string::npos, u.t) == 0 ? 0 : 1);
  };
  std::stable_sort(alts.begin(), alts.end(),
                   [&](const std::string& a, const std::string& b) { return rank(a) < rank(b); });
  return alts;
}

// The smallest largest-value a reading may give and still be a log a fit can use: a joint that never leaves
// +-0.05 rad (3 deg) of horizontal, or never moves faster than 0.3 rad/s (FitOptions::min_speed, below which no
// sample is identified), is not an experiment; such a reading is not offered as the unit.
double min_plausible(char kind) { return kind == 'q' ? 0.05 : kind == 'd' ? 0.3 : 0.0; }

// What a range error suggests: every unit that would bring the log's largest value into range (and not make the
// motion implausibly small), with the exact line to add, and when several do, how to tell them apart; else the
// units line in general. first_raw: the quantity's value on the first data row as written (NaN: not known).
std::string range_hint(double value_si, double limit, const LogUnits& u, char kind, double rg,
                       double first_raw = std::nan("")) {
  const std::string generic = "check the units (# units: ... or NAME [UNIT] in the header)";
  const double cur = kind == 'q' ? u.q_scale : kind == 't' ? u.tau_scale : u.dq_scale;
  const std::string& cur_name = kind == 'q' ? u.q : kind == 't' ? u.tau : u.dq;
  const char* key = kind == 'q' ? "q" : kind == 't' ? "tau" : "dq";
  const char* si = kind == 'q' ? "rad" : kind == 't' ? "N m" : "rad/s";
  std::vector<std::pair<std::string, double>> fit;  // unit, its largest |value| [SI]
  std::vector<double> scales;
  for (const auto& a : candidate_units(kind, u)) {
    std::string n;
    const double s = kind == 'q'   ? angle_scale(a, rg, &n)
                     : kind == 't' ? torque_scale(a, rg, &n)
                                   : speed_scale(a, rg, &n);
    const double v = std::abs(value_si / cur * s);
    if (n == cur_name || v > limit || v < min_plausible(kind)) continue;
    fit.emplace_back(n, v);
    scales.push_back(s);
  }
  if (fit.empty()) return generic;
  const std::string cell = fmt::format("{}1", key);
  const std::string dq_note = kind == 'd' && u.dq_default
                                  ? fmt::format("; without a dq unit, dq is read in the log's {}", u.dq)
                                  : kind == 'q' ? std::string("; qd, and dq without a unit, follow q") : std::string();
  if (fit.size() == 1)
    return fmt::format("read as {0} it would be in range: if that is its unit, state {1}={0} (add the line "
                       "'# units: {1}={0}' before the header, or write the header cell {2} [{0}]; the largest |{1}| is "
                       "then {3:.4g} {4}){5}",
                       fit[0].first, key, cell, fit[0].second, si, dq_note);
  if (fit.size() > 3) fit.resize(3);
  std::string names, values, states, picks;
  for (std::size_t i = 0; i < fit.size(); ++i) {
    const char* sep = i == 0 ? "" : i + 1 == fit.size() ? " or " : ", ";
    names += sep + fit[i].first;
    values += fmt::format("{}{:.4g}", sep, fit[i].second);
    states += fmt::format("{}'# units: {}={}'", sep, key, fit[i].first);
    picks += fmt::format("{}{}={}", sep, key, fit[i].first);
  }
  std::string tell;
  if (kind == 'q' && std::isfinite(first_raw)) {
    std::string reads;
    for (std::size_t i = 0; i < fit.size(); ++i)
      reads += fmt::format("{}{:.4g} rad as {}", i == 0 ? "" : i + 1 == fit.size() ? " or " : ", ",
                           first_raw * scales[i], fit[i].first);
    tell =
        fmt::format("the first sample's {} = {:.6g} is {}: compare it with the robot's joint angle when the log began",
                    cell, first_raw, reads);
  } else if (kind == 'd') {
    tell = "the right one makes dq the derivative of q (fit reports that factor, expected 1)";
  } else {
    tell = "compare a pose of the log with the robot's";
  }
  return fmt::format("read as {} it would be in range (the largest |{}| {} {}): the range alone cannot tell which, so "
                     "state {} with one of the lines {} before the header (or the header cell {} [UNIT]); to tell "
                     "them apart, {}{}",
                     names, key, values, si, picks, states, cell, tell, dq_note);
}

// The sampling of a log: median period, largest relative deviation from it, and where.
void measure_sampling(LogData& log) {
  std::vector<double> dt(log.t.size() - 1);
  for (std::size_t k = 1; k < log.t.size(); ++k) dt[k - 1] = log.t[k] - log.t[k - 1];
  std::vector<double> sorted = dt;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  log.period = sorted[sorted.size() / 2];
  log.jitter = 0;
  log.jitter_line = 0;
  for (std::size_t k = 0; k < dt.size(); ++k) {
    const double j = std::abs(dt[k] - log.period) / log.period;
    if (j > log.jitter) {
      log.jitter = j;
      log.jitter_line = log.line[k + 1];
    }
  }
}

// A row with more cells than the header, in a ','-separated file whose cells look like the halves of numbers
// ("0,25" for 0.25): a decimal comma, which only ';' or tab separated files may use.
std::string decimal_comma_hint(std::string_view line, char sep, std::size_t cells, std::size_t ncols) {
  if (sep != ',' || cells <= ncols) return "";
  for (std::size_t i = 1; i + 1 < line.size(); ++i)
    if (line[i] == ',' && std::isdigit(static_cast<unsigned char>(line[i - 1])) &&
        std::isdigit(static_cast<unsigned char>(line[i + 1])) && line.find('.') == std::string_view::npos)
      return " (a decimal comma? with ',' as the separator numbers need a decimal point, 0.25 not 0,25; or separate "
             "the "
             "cells with ';' or tabs, then decimal commas are read)";
  return "";
}

// A time column without a unit must have a servo log's sample period: outside [min_period, max_period] read as
// seconds it is in ms, us or ns (ROS's %time is ns since the epoch), or not a servo log. Never guessed: the message
// names the units that fit and the line to add.
void check_period(const LogData& log, const LogReadOptions& opt, bool t_stated) {
  const double lo = opt.min_period, hi = opt.max_period;
  if (t_stated || (log.period >= lo && log.period <= hi) || !(hi > 0)) return;
  const double raw = log.period / log.units.t_scale;
  std::vector<std::pair<std::string, double>> fit;  // unit, period in it [s]
  for (const char* u : {"s", "ms", "us", "ns"}) {
    std::string n;
    const double p = raw * time_scale(u, &n);
    if (p >= lo && p <= hi) fit.emplace_back(n, p);
  }
  const std::string where = fmt::format(
      "{}:{}:{}: t has no unit, and read as seconds its median sample period is {:.6g} s, "
      "outside the [{:.3g} ms, {:.3g} ms] of a servo log",
      log.path, log.header_line, log.columns.t + 1, log.period, lo * 1e3, hi * 1e3);
  const std::string cell = log.header[static_cast<std::size_t>(log.columns.t)];
  // A unitless dq is q's unit per t's unit, so stating t changes how dq is read.
  const std::string dq_note =
      log.qdot && log.units.dq_default
          ? "; dq1..dq3 without a unit are then read per that unit: add dq=rad/s to the line if "
            "they are per second"
          : "";
  if (fit.empty())
    throw InputError(
        fmt::format("{}: state its unit (s, ms, us or ns) with the line '# units: t=UNIT' before the header, "
                    "or the header cell {} [UNIT]; no unit gives a period in that range",
                    where, cell));
  if (fit.size() == 1)
    throw InputError(fmt::format("{}: read in {} it is {:.6g} ms ({:.6g} Hz), so t looks like {}: add the line "
                                 "'# units: t={}' before the header, or write the header cell {} [{}]{}",
                                 where, fit[0].first, fit[0].second * 1e3, 1.0 / fit[0].second, fit[0].first,
                                 fit[0].first, cell, fit[0].first, dq_note));
  std::string alts, lines;
  for (std::size_t i = 0; i < fit.size(); ++i) {
    const char* sep = i == 0 ? "" : i + 1 == fit.size() ? " or " : ", ";
    alts += fmt::format("{}in {} {:.6g} ms ({:.4g} s of log)", sep, fit[i].first, fit[i].second * 1e3,
                        log.duration() * fit[i].second / log.period);
    lines += fmt::format("{}'# units: t={}'", sep, fit[i].first);
  }
  throw InputError(
      fmt::format("{}: the period is {}: tell them apart by the controller's sample rate or the "
                  "experiment's duration, and add the line {} before the header (or the header cell {} [UNIT]){}",
                  where, alts, lines, cell, dq_note));
}

// The sample and joint of a series' largest |value| (s[k][j] for k < n).
template <class Series>
std::pair<std::size_t, int> largest(const Series& s, std::size_t n) {
  std::pair<std::size_t, int> at{0, 0};
  double best = -1;
  for (std::size_t k = 0; k < n; ++k)
    for (int j = 0; j < 3; ++j)
      if (std::abs(s[k][j]) > best) best = std::abs(s[k][j]), at = {k, j};
  return at;
}

// The physical range of one quantity over the whole log (limit 0: no check), so that the hint sees the largest
// value rather than the first row out of range.
template <class Series>
void check_range(const LogData& log, const Series& s, const std::array<int, 3>& cols, double limit, char kind,
                 const char* what, const char* unit, double rg, double first_raw) {
  if (!(limit > 0) || log.size() == 0) return;
  const auto [k, j] = largest(s, log.size());
  const double v = s[k][j];
  if (std::abs(v) <= limit) return;
  throw InputError(fmt::format("{}:{}:{}: {} = {} {} (SI joint side) is outside the physical range |{}| <= {} {}: {}",
                               log.path, log.line[k], cols[j] + 1, log.header[static_cast<std::size_t>(cols[j])], v,
                               unit, what, limit, unit,
                               range_hint(std::abs(v), limit, log.units, kind, rg, first_raw)));
}

// Every range check, in the order in which units depend on each other: q (qd and a unitless dq follow it), tau, dq.
void check_ranges(const LogData& log, const LogReadOptions& opt) {
  const double rg = opt.gear_ratio;
  check_range(log, log.q, log.columns.q, opt.max_abs_q, 'q', "q", "rad", rg, log.q[0][0] / log.units.q_scale);
  if (log.q_desired)
    check_range(log, *log.q_desired, log.columns.qd, opt.max_abs_q, 'q', "qd", "rad", rg, std::nan(""));
  if (log.tau) check_range(log, *log.tau, log.columns.tau, opt.max_abs_tau, 't', "tau", "N m", rg, std::nan(""));
  if (log.qdot) check_range(log, *log.qdot, log.columns.dq, opt.max_abs_qdot, 'd', "dq", "rad/s", rg, std::nan(""));
}

// Warns when angles labelled in degrees all lie within +-pi: radians mislabelled (the fit would read a motion 57 times
// smaller than the robot's).
void check_degree_label(LogData& log, double max_raw_q) {
  if (log.units.q != "deg" && log.units.q != "motor_deg") return;
  if (!(max_raw_q > 0) || max_raw_q > M_PI) return;
  const std::string suspect = log.units.q == "deg" ? "rad" : "motor_rad";
  log.warnings.push_back(
      fmt::format("{}: q1..q3 are labelled {} but every value is within +-pi (largest |q| = {:.4g}): they look like {} "
                  "(read as {}, "
                  "the largest joint angle is {:.3g} rad, a motion too small for a fit)",
                  log.path, log.units.q, max_raw_q, suspect, log.units.q, max_raw_q * log.units.q_scale));
}

// The units of the log from what the header and the units line state (SI joint side where nothing is stated). A
// units line after the header (before the data) must agree with the header's units as well.
LogUnits combine_units(const UnitClaims& c, int units_line, int header_line, double rg) {
  LogUnits u = LogUnits::from_names(c.t.unit.empty() ? "s" : c.t.unit, c.q.unit.empty() ? "rad" : c.q.unit,
                                    c.tau.unit.empty() ? "Nm" : c.tau.unit, rg, c.dq.unit);
  u.dq_default = c.dq.unit.empty();
  u.line = units_line;
  u.from_header = c.t.line == header_line || c.q.line == header_line || c.tau.line == header_line ||
                  c.dq.line == header_line;
  return u;
}

// Reserves the sample vectors for the rows the input is expected to hold, so that they do not grow by doubling (a
// 1 GiB log would briefly need twice its samples' memory); an estimate from the first rows' length, 5% over.
void reserve_rows(const LineReader& lines, LogData& log, std::vector<Vec3>& tau, std::vector<Vec3>& dq,
                  std::vector<Vec3>& qd, bool have_tau, bool have_dq, bool have_qd) {
  const std::size_t n = lines.lines_expected() + lines.lines_expected() / 20 + 16;
  log.t.reserve(n);
  log.q.reserve(n);
  log.line.reserve(n);
  if (have_tau) tau.reserve(n);
  if (have_dq) dq.reserve(n);
  if (have_qd) qd.reserve(n);
}

// A log far from a uniform period: the filters assume one (the jitter measured by measure_sampling).
void check_jitter(const LogData& log, const std::string& path, int t_column, double max_jitter) {
  if (!(log.jitter > max_jitter)) return;
  const std::size_t k =
      static_cast<std::size_t>(std::find(log.line.begin(), log.line.end(), log.jitter_line) - log.line.begin());
  throw InputError(
      fmt::format("{}:{}:{}: sample period {:.6g} s against the median {:.6g} s ({:.0f}% jitter, more than the "
                  "{:.0f}% the Savitzky-Golay filters tolerate): resample the log uniformly (--resample)",
                  path, log.jitter_line, t_column, log.t[k] - log.t[k - 1], log.period, 100.0 * log.jitter,
                  100.0 * max_jitter));
}

LogData parse_lines(LineReader& lines, const std::string& path, const LogReadOptions& options) {
  // The physical ranges are checked over the whole log once it is read (check_ranges): the hint then sees the
  // largest value of each quantity, and the quantities in the order their units depend on each other.
  LogReadOptions opt = options;
  opt.max_abs_q = opt.max_abs_tau = opt.max_abs_qdot = 0;
  if (!(opt.gear_ratio > 0))
    throw std::invalid_argument(fmt::format("log options: gear_ratio = {}: expected > 0", opt.gear_ratio));
  const double rg = opt.gear_ratio;
  LogData log;
  log.path = path;
  UnitClaims claims;
  int units_line = 0;
  ColumnMap m;
  bool have_tau = false, have_dq = false, have_qd = false;
  std::vector<Vec3> tau, dq, qd;
  std::vector<std::string_view> cells;
  std::size_t ncols = 0;
  int last_data_line = 0;
  double max_raw_q = 0;
  std::string_view line;
  while (lines.next(line)) {
    const int lineno = lines.lineno();
    const std::string_view tl = trim(line);
    if (tl.empty()) continue;
    if (tl.front() == '#') {
      UnitClaims u;
      if (parse_units_line(line, path, lineno, rg, u)) {
        if (units_line != 0)
          throw InputError(
              fmt::format("{}:{}:1: a second units line (the first is line {}): state all units in one line", path,
                          lineno, units_line));
        if (!log.t.empty())
          throw InputError(fmt::format("{}:{}:1: the units line must come before the first data row (line {})", path,
                                       lineno, log.line.front()));
        for (const char* k : {"t", "q", "tau", "dq"})
          if (!u.get(k)->unit.empty()) merge_claim(k, *claims.get(k), *u.get(k), path, rg);
        units_line = lineno;
      }
      continue;
    }
    if (log.header_line == 0) {
      log.header_line = lineno;
      log.separator = detect_separator(line);
      split_cells(line, log.separator, path, lineno, cells);
      std::vector<std::string> names, units;
      for (auto c : cells) {
        log.header.emplace_back(c);
        names.emplace_back();
        units.emplace_back();
        split_header_cell(c, names.back(), units.back());
      }
      ncols = cells.size();
      m = map_columns(names, log.header, path, lineno);
      header_units(m, units, log.header, path, lineno, rg, claims);
      have_tau = m.tau[0] >= 0;
      have_dq = m.dq[0] >= 0;
      have_qd = m.qd[0] >= 0;
      log.columns = m;
      continue;
    }
    if (log.t.empty()) log.units = combine_units(claims, units_line, log.header_line, rg);
    split_cells(line, log.separator, path, lineno, cells);
    if (cells.size() != ncols)
      throw InputError(fmt::format("{}:{}:{}: expected {} cells as in the header (line {}), found {}{}", path, lineno,
                                   std::min(cells.size(), ncols) + 1, ncols, log.header_line, cells.size(),
                                   decimal_comma_hint(line, log.separator, cells.size(), ncols)));
    const double t = log.units.t_scale * cell_number(cells[m.t], log.separator, path, lineno, m.t, log.header[m.t]);
    if (!log.t.empty() && !(t > log.t.back()))
      throw InputError(
          fmt::format("{}:{}:{}: t = {:.9g} s is not after the previous sample's t = {:.9g} s (line {}): time must "
                      "increase strictly",
                      path, lineno, m.t + 1, t, log.t.back(), log.line.back()));
    auto vec = [&](const std::array<int, 3>& idx, double scale, double limit, const char* what, const char* unit,
                   char kind, Vec3* raw) {
      try {
        return row_vec(cells, idx, scale, limit, what, unit, "", log.separator, log, lineno, raw);
      } catch (const InputError&) {
        // Again, with the hint (built only on the error path).
        Vec3 v;
        for (int j = 0; j < 3; ++j)
          v[j] = scale * cell_number(cells[idx[j]], log.separator, path, lineno, idx[j], log.header[idx[j]]);
        const double worst = v.cwiseAbs().maxCoeff();
        return row_vec(cells, idx, scale, limit, what, unit, range_hint(worst, limit, log.units, kind, rg),
                       log.separator, log, lineno, raw);
      }
    };
    Vec3 raw;
    if (log.t.size() == 1024) reserve_rows(lines, log, tau, dq, qd, have_tau, have_dq, have_qd);
    log.t.push_back(t);
    log.q.push_back(vec(m.q, log.units.q_scale, opt.max_abs_q, "q", "rad", 'q', &raw));
    max_raw_q = std::max(max_raw_q, raw.cwiseAbs().maxCoeff());
    if (have_tau) tau.push_back(vec(m.tau, log.units.tau_scale, opt.max_abs_tau, "tau", "N m", 't', nullptr));
    if (have_dq) dq.push_back(vec(m.dq, log.units.dq_scale, opt.max_abs_qdot, "dq", "rad/s", 'd', nullptr));
    if (have_qd) qd.push_back(vec(m.qd, log.units.q_scale, opt.max_abs_q, "qd", "rad", 'q', nullptr));
    log.line.push_back(lineno);
    last_data_line = lineno;
  }
  if (log.header_line == 0)
    throw InputError(fmt::format("{}: no header row: expected a CSV header with t, q1, q2, q3", path));
  if (log.t.size() < std::max<std::size_t>(opt.min_samples, 2))
    throw InputError(fmt::format(
        "{}:{}:1: the log has {} samples, fewer than the {} the filter window needs (--window)", path,
        log.t.empty() ? log.header_line : last_data_line, log.t.size(), std::max<std::size_t>(opt.min_samples, 2)));
  if (have_tau) log.tau = std::move(tau);
  if (have_dq) log.qdot = std::move(dq);
  if (have_qd) log.q_desired = std::move(qd);
  check_degree_label(log, max_raw_q);

  // Sampling: the filters assume a uniform period; report the jitter and reject a log far from uniform.
  measure_sampling(log);
  check_period(log, options, !claims.t.unit.empty());
  check_ranges(log, options);
  check_jitter(log, path, m.t + 1, opt.max_jitter);
  return log;
}

}  // namespace

LogData parse_log(const std::string& text, const std::string& path, const LogReadOptions& options) {
  LineReader lines(text, path, options.max_line_length);
  return parse_lines(lines, path, options);
}

LogData read_log(const std::string& path, const LogReadOptions& options) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(fmt::format("{}: is a folder, expected a CSV text log, one sample per line", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open the file for reading", path));
  // A regular file's size is known before reading (it sizes the sample vectors); a device or pipe is counted as read.
  const std::uintmax_t size = std::filesystem::is_regular_file(path, ec) ? std::filesystem::file_size(path, ec) : 0;
  if (!ec && size > options.max_file_size)
    throw InputError(
        fmt::format("{}: the file is larger than {} MiB: expected a CSV text log, one sample per line, of at "
                    "most that size",
                    path, options.max_file_size >> 20));
  LineReader lines(in, path, options.max_line_length, options.max_file_size, ec ? 0 : static_cast<std::size_t>(size));
  return parse_lines(lines, path, options);
}

}  // namespace deltatune
