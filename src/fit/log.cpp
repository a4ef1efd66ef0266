#include <deltatune/fit/log.hpp>
#include <deltatune/io/problem_io.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fmt/format.h>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace deltatune {

LogUnits LogUnits::from_names(const std::string& t, const std::string& q, const std::string& tau, double rg) {
  constexpr double kDeg = M_PI / 180.0;  // exact definition of the degree
  LogUnits u;
  u.t = t;
  u.q = q;
  u.tau = tau;
  if (t == "s") u.t_scale = 1.0;
  else if (t == "ms") u.t_scale = 1e-3;
  else throw std::invalid_argument(fmt::format("unknown unit '{}' for t: expected s or ms", t));
  // Motor-side angles are r_g times the joint angle: q_joint = q_motor / r_g.
  if (q == "rad") u.q_scale = 1.0;
  else if (q == "deg") u.q_scale = kDeg;
  else if (q == "motor_rad") u.q_scale = 1.0 / rg;
  else if (q == "motor_deg") u.q_scale = kDeg / rg;
  else throw std::invalid_argument(fmt::format("unknown unit '{}' for q: expected rad, deg, motor_rad or motor_deg", q));
  // docs/design.md §3: tau_joint = r_g tau_motor.
  if (tau == "Nm") u.tau_scale = 1.0;
  else if (tau == "motor_Nm") u.tau_scale = rg;
  else throw std::invalid_argument(fmt::format("unknown unit '{}' for tau: expected Nm or motor_Nm", tau));
  return u;
}

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Parses "# units: q=deg, tau=motor_Nm" (the part after '#'). Returns false if the comment is not a units line.
bool parse_units_line(std::string_view line, const std::string& path, int lineno, double rg, LogUnits& out) {
  // Column numbers below are 1-based character positions in the original line.
  std::size_t pos = line.find_first_not_of(" \t#");
  if (pos == std::string_view::npos) return false;
  std::string_view rest = line.substr(pos);
  if (rest.size() < 6 || (rest.substr(0, 6) != "units:" && rest.substr(0, 6) != "Units:")) return false;
  pos += 6;
  std::string t = "s", q = "rad", tau = "Nm";
  int col_t = 0, col_q = 0, col_tau = 0;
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
    const std::string key(trim(tok.substr(0, eq)));
    const std::string val(trim(tok.substr(eq + 1)));
    const std::size_t vcol = line.find(val, start + eq + 1) + 1;
    if (key == "t") t = val, col_t = static_cast<int>(vcol);
    else if (key == "q") q = val, col_q = static_cast<int>(vcol);
    else if (key == "tau") tau = val, col_tau = static_cast<int>(vcol);
    else
      throw InputError(fmt::format("{}:{}:{}: units: unknown quantity '{}': expected t, q or tau (dq and qd follow q)",
                                   path, lineno, start + 1, key));
    pos = end + 1;
  }
  // Validate each quantity separately so that the error points at the offending token.
  auto check = [&](const std::string& tt, const std::string& qq, const std::string& ta, int col) {
    try {
      (void)LogUnits::from_names(tt, qq, ta, rg);
    } catch (const std::invalid_argument& e) {
      throw InputError(fmt::format("{}:{}:{}: units: {}", path, lineno, col, e.what()));
    }
  };
  check(t, "rad", "Nm", col_t);
  check("s", q, "Nm", col_q);
  check("s", "rad", tau, col_tau);
  out = LogUnits::from_names(t, q, tau, rg);
  out.line = lineno;
  return true;
}

// Column index of a name in the header, -1 if absent.
int find_col(const std::vector<std::string>& h, const std::string& name) {
  for (std::size_t i = 0; i < h.size(); ++i)
    if (h[i] == name) return static_cast<int>(i);
  return -1;
}

}  // namespace

LogData parse_log(const std::string& text, const std::string& path, const LogReadOptions& opt) {
  if (!(opt.gear_ratio > 0)) throw std::invalid_argument(fmt::format("log options: gear_ratio = {}: expected > 0", opt.gear_ratio));
  LogData log;
  log.path = path;
  std::vector<int> idx_q(3, -1), idx_tau(3, -1), idx_dq(3, -1), idx_qd(3, -1);
  int idx_t = -1;
  bool have_tau = false, have_dq = false, have_qd = false;
  std::vector<Vec3> tau, dq, qd;
  std::vector<std::string_view> cells;
  std::size_t ncols = 0;
  int lineno = 0;
  int last_data_line = 0;
  std::size_t p = 0;
  while (p <= text.size()) {
    std::size_t e = text.find('\n', p);
    if (e == std::string::npos) e = text.size();
    std::string_view line(text.data() + p, e - p);
    ++lineno;
    p = e + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string_view tl = trim(line);
    if (tl.empty()) {
      if (e == text.size()) break;
      continue;
    }
    if (tl.front() == '#') {
      LogUnits u;
      if (parse_units_line(line, path, lineno, opt.gear_ratio, u)) {
        if (log.units.line != 0)
          throw InputError(fmt::format("{}:{}:1: a second units line (the first is line {}): state all units in one line",
                                       path, lineno, log.units.line));
        if (!log.t.empty())
          throw InputError(fmt::format("{}:{}:1: the units line must come before the first data row (line {})", path,
                                       lineno, log.line.front()));
        log.units = u;
      }
      continue;
    }
    // Split on commas.
    cells.clear();
    std::size_t s = 0;
    while (true) {
      const std::size_t c = line.find(',', s);
      cells.push_back(trim(line.substr(s, c == std::string_view::npos ? std::string_view::npos : c - s)));
      if (c == std::string_view::npos) break;
      s = c + 1;
    }
    if (log.header_line == 0) {
      log.header_line = lineno;
      for (auto c : cells) log.header.emplace_back(c);
      ncols = cells.size();
      auto need = [&](const std::string& name) {
        const int i = find_col(log.header, name);
        if (i < 0)
          throw InputError(fmt::format("{}:{}: missing required column '{}' (the header needs t, q1, q2, q3; "
                                       "tau1..tau3 for l_d and identification)",
                                       path, lineno, name));
        return i;
      };
      idx_t = need("t");
      for (int j = 0; j < 3; ++j) idx_q[j] = need(fmt::format("q{}", j + 1));
      // Optional triples: all three or none.
      auto triple = [&](const char* stem, std::vector<int>& idx) {
        int found = 0;
        for (int j = 0; j < 3; ++j) found += (idx[j] = find_col(log.header, fmt::format("{}{}", stem, j + 1))) >= 0;
        if (found != 0 && found != 3)
          for (int j = 0; j < 3; ++j)
            if (idx[j] < 0)
              throw InputError(fmt::format("{}:{}: missing column '{}{}': {}1..{}3 come as a set of three", path,
                                           lineno, stem, j + 1, stem, stem));
        return found == 3;
      };
      have_tau = triple("tau", idx_tau);
      have_dq = triple("dq", idx_dq);
      have_qd = triple("qd", idx_qd);
      continue;
    }
    if (cells.size() != ncols)
      throw InputError(fmt::format("{}:{}:{}: expected {} cells as in the header (line {}), found {}", path, lineno,
                                   std::min(cells.size(), ncols) + 1, ncols, log.header_line, cells.size()));
    auto num = [&](int col) {
      std::string_view c = cells[col];
      if (!c.empty() && c.front() == '+') c.remove_prefix(1);
      double v = 0;
      const auto r = std::from_chars(c.data(), c.data() + c.size(), v);
      if (c.empty() || r.ec != std::errc() || r.ptr != c.data() + c.size())
        throw InputError(fmt::format("{}:{}:{}: {} = '{}': expected a number", path, lineno, col + 1, log.header[col],
                                     cells[col]));
      if (!std::isfinite(v))
        throw InputError(fmt::format("{}:{}:{}: {} = '{}': expected a finite number (NaN and Inf are not allowed)",
                                     path, lineno, col + 1, log.header[col], cells[col]));
      return v;
    };
    auto vec = [&](const std::vector<int>& idx, double scale, double limit, const char* what, const char* unit) {
      Vec3 v;
      for (int j = 0; j < 3; ++j) {
        v[j] = scale * num(idx[j]);
        if (limit > 0 && std::abs(v[j]) > limit)
          throw InputError(fmt::format("{}:{}:{}: {} = {} {} (SI joint side) is outside the physical range |{}| <= {} {}: "
                                       "check the units line (# units: ...)",
                                       path, lineno, idx[j] + 1, log.header[idx[j]], v[j], unit, what, limit, unit));
      }
      return v;
    };
    const double t = log.units.t_scale * num(idx_t);
    if (!log.t.empty() && !(t > log.t.back()))
      throw InputError(fmt::format("{}:{}:{}: t = {:.9g} s is not after the previous sample's t = {:.9g} s (line {}): time must "
                                   "increase strictly",
                                   path, lineno, idx_t + 1, t, log.t.back(), log.line.back()));
    log.t.push_back(t);
    log.q.push_back(vec(idx_q, log.units.q_scale, opt.max_abs_q, "q", "rad"));
    if (have_tau) tau.push_back(vec(idx_tau, log.units.tau_scale, opt.max_abs_tau, "tau", "N m"));
    if (have_dq) dq.push_back(vec(idx_dq, log.units.q_scale / log.units.t_scale, opt.max_abs_qdot, "dq", "rad/s"));
    if (have_qd) qd.push_back(vec(idx_qd, log.units.q_scale, opt.max_abs_q, "qd", "rad"));
    log.line.push_back(lineno);
    last_data_line = lineno;
    if (e == text.size()) break;
  }
  if (log.header_line == 0) throw InputError(fmt::format("{}: no header row: expected a CSV header with t, q1, q2, q3", path));
  if (log.t.size() < std::max<std::size_t>(opt.min_samples, 2))
    throw InputError(fmt::format("{}:{}:1: the log has {} samples, fewer than the {} the filter window needs (--window)",
                                 path, log.t.empty() ? log.header_line : last_data_line, log.t.size(),
                                 std::max<std::size_t>(opt.min_samples, 2)));
  if (have_tau) log.tau = std::move(tau);
  if (have_dq) log.qdot = std::move(dq);
  if (have_qd) log.q_desired = std::move(qd);

  // Sampling: the filters assume a uniform period; report the jitter and reject a log far from uniform.
  std::vector<double> dt(log.t.size() - 1);
  for (std::size_t k = 1; k < log.t.size(); ++k) dt[k - 1] = log.t[k] - log.t[k - 1];
  std::vector<double> sorted = dt;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  log.period = sorted[sorted.size() / 2];
  for (std::size_t k = 0; k < dt.size(); ++k) {
    const double j = std::abs(dt[k] - log.period) / log.period;
    if (j > log.jitter) {
      log.jitter = j;
      log.jitter_line = log.line[k + 1];
    }
  }
  if (log.jitter > opt.max_jitter) {
    const std::size_t k = static_cast<std::size_t>(
        std::find(log.line.begin(), log.line.end(), log.jitter_line) - log.line.begin());
    throw InputError(fmt::format("{}:{}:{}: sample period {:.6g} s against the median {:.6g} s ({:.0f}% jitter, more than the "
                                 "{:.0f}% the Savitzky-Golay filters tolerate): resample the log uniformly",
                                 path, log.jitter_line, idx_t + 1, log.t[k] - log.t[k - 1], log.period,
                                 100.0 * log.jitter, 100.0 * opt.max_jitter));
  }
  return log;
}

LogData read_log(const std::string& path, const LogReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open the log for reading", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_log(ss.str(), path, options);
}

}  // namespace deltatune
