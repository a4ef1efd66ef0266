#include <deltatune/fit/log_repair.hpp>
#include <deltatune/sim/problem.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace deltatune {

namespace {

// Resampling fills gaps up to this many periods (a few dropped samples, a stall of the logger); a longer gap is a
// pause of the experiment or a time stamp error, not something to interpolate.
constexpr double kMaxGapPeriods = 50;

// Cubic Hermite interpolation at t in [t0, t1] with values y0, y1 and slopes m0, m1.
double hermite(double t, double t0, double t1, double y0, double y1, double m0, double m1) {
  const double h = t1 - t0, s = (t - t0) / h, s2 = s * s, s3 = s2 * s;
  return (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * m0 + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * m1;
}

// Three-point slopes of a series on a non-uniform grid (one-sided at the ends).
std::vector<Vec3> slopes(const std::vector<double>& t, const std::vector<Vec3>& y) {
  const std::size_t N = t.size();
  std::vector<Vec3> m(N);
  for (std::size_t i = 0; i < N; ++i) {
    if (i == 0) m[i] = (y[1] - y[0]) / (t[1] - t[0]);
    else if (i + 1 == N) m[i] = (y[i] - y[i - 1]) / (t[i] - t[i - 1]);
    else {
      const double hl = t[i] - t[i - 1], hr = t[i + 1] - t[i];
      const Vec3 sl = (y[i] - y[i - 1]) / hl, sr = (y[i + 1] - y[i]) / hr;
      m[i] = (hr * sl + hl * sr) / (hl + hr);
    }
  }
  return m;
}

// The series at the grid times: cubic (smooth = true), held or linear.
std::vector<Vec3> interpolate(const std::vector<double>& t, const std::vector<Vec3>& y, const std::vector<double>& grid,
                              const std::vector<std::size_t>& seg, char how) {
  const std::vector<Vec3> m = how == 'c' ? slopes(t, y) : std::vector<Vec3>();
  std::vector<Vec3> out(grid.size());
  for (std::size_t k = 0; k < grid.size(); ++k) {
    const std::size_t i = seg[k];
    if (i + 1 >= t.size() || grid[k] <= t[i]) {
      out[k] = y[i];
      continue;
    }
    if (how == 'h') out[k] = y[i];
    else if (how == 'l') out[k] = y[i] + (y[i + 1] - y[i]) * ((grid[k] - t[i]) / (t[i + 1] - t[i]));
    else
      for (int j = 0; j < 3; ++j)
        out[k][j] = hermite(grid[k], t[i], t[i + 1], y[i][j], y[i + 1][j], m[i][j], m[i + 1][j]);
  }
  return out;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t n = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + n, v.end());
  if (v.size() % 2) return v[n];
  const double hi = v[n];
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + n));
}

// What the neighbours of sample k predict. q: the cubic through k-2, k-1, k+1, k+2 (Lagrange weights at the ends);
// the residual is the distance from it. tau: the mean of k-1 and k+1; the residual is the distance from the nearer
// of the two when the sample lies beyond both on the same side (a spike), else 0, so that torque steps and ramps
// are not taken for glitches (nor the first and last samples, which have one neighbour).
double predict(const std::vector<double>& x, std::size_t k, bool torque, double* residual) {
  const std::size_t N = x.size();
  double p = 0;
  if (torque) {
    if (k == 0 || k + 1 == N) {
      *residual = 0;
      return x[k];
    }
    const double dl = x[k] - x[k - 1], dr = x[k] - x[k + 1];
    *residual = dl * dr > 0 ? (dl > 0 ? 1.0 : -1.0) * std::min(std::abs(dl), std::abs(dr)) : 0.0;
    return 0.5 * (x[k - 1] + x[k + 1]);
  }
  if (k >= 2 && k + 2 < N) p = (-x[k - 2] + 4 * x[k - 1] + 4 * x[k + 1] - x[k + 2]) / 6;
  else if (k == 0) p = 4 * x[1] - 6 * x[2] + 4 * x[3] - x[4];
  else if (k == 1) p = 0.25 * x[0] + 1.5 * x[2] - x[3] + 0.25 * x[4];
  else if (k == N - 1) p = 4 * x[N - 2] - 6 * x[N - 3] + 4 * x[N - 4] - x[N - 5];
  else p = 0.25 * x[N - 1] + 1.5 * x[N - 3] - x[N - 4] + 0.25 * x[N - 5];
  *residual = x[k] - p;
  return p;
}

// The glitches of one channel (x in SI), largest first, each replaced by its prediction before the next search.
void channel_glitches(std::vector<double> x, bool torque, double floor, const GlitchOptions& o,
                      std::vector<LogGlitch>& out, std::size_t max_total) {
  const std::size_t N = x.size();
  std::vector<double> r(N), a(N), e(N);
  for (std::size_t k = 0; k < N; ++k) e[k] = predict(x, k, torque, &r[k]), a[k] = std::abs(r[k]);
  const double sigma = 1.4826 * median(a);
  double thr = std::max(o.k_sigma * sigma, floor);
  if (torque) {
    std::vector<double> s = a;
    const std::size_t p = static_cast<std::size_t>(0.99 * static_cast<double>(N - 1));
    std::nth_element(s.begin(), s.begin() + p, s.end());
    thr = std::max(thr, 5.0 * s[p]);
  }
  if (!(thr > 0)) return;  // a constant channel has no glitch to find
  while (out.size() < max_total) {
    const std::size_t k = static_cast<std::size_t>(std::max_element(a.begin(), a.end()) - a.begin());
    if (!(a[k] > thr)) return;
    LogGlitch g;
    g.sample = k;
    g.torque = torque;
    g.value = x[k];
    g.expected = e[k];
    g.threshold = thr;
    out.push_back(g);
    x[k] = g.expected;
    for (std::size_t i = k >= 2 ? k - 2 : 0; i <= std::min(N - 1, k + 2); ++i)
      e[i] = predict(x, i, torque, &r[i]), a[i] = std::abs(r[i]);
  }
}

}  // namespace

LogData resample_log(const LogData& log, InputHold torque_hold) {
  const std::size_t N = log.size();
  const double T = log.period;
  LogData out = log;
  double largest_gap = 0;
  int gap_line = 0;
  for (std::size_t k = 1; k < N; ++k)
    if (log.t[k] - log.t[k - 1] > largest_gap) largest_gap = log.t[k] - log.t[k - 1], gap_line = log.line[k];
  if (largest_gap > kMaxGapPeriods * T)
    throw InputError(fmt::format("{}:{}:{}: a gap of {:.6g} s ({:.0f} sample periods of {:.6g} ms) before this line: "
                                 "expected at most {:.0f} periods to fill by resampling (split the log at the gap)",
                                 log.path, gap_line, log.columns.t + 1, largest_gap, largest_gap / T, T * 1e3,
                                 kMaxGapPeriods));
  const std::size_t M = static_cast<std::size_t>(std::floor((log.t.back() - log.t.front()) / T + 1e-6)) + 1;
  out.t.resize(M);
  out.line.resize(M);
  std::vector<std::size_t> seg(M);
  std::size_t i = 0;
  for (std::size_t k = 0; k < M; ++k) {
    const double tk = log.t.front() + static_cast<double>(k) * T;
    // Segment [t_i, t_i+1) holding tk; a grid time within 1e-6 T of a sample is that sample's time.
    while (i + 1 < N && log.t[i + 1] <= tk + 1e-6 * T) ++i;
    out.t[k] = std::abs(tk - log.t[i]) <= 1e-6 * T ? log.t[i] : tk;
    out.line[k] = log.line[i];
    seg[k] = i;
  }
  out.q = interpolate(log.t, log.q, out.t, seg, 'c');
  if (log.qdot) out.qdot = interpolate(log.t, *log.qdot, out.t, seg, 'c');
  if (log.q_desired) out.q_desired = interpolate(log.t, *log.q_desired, out.t, seg, 'c');
  if (log.tau) out.tau = interpolate(log.t, *log.tau, out.t, seg, torque_hold == InputHold::zoh ? 'h' : 'l');
  out.period = T;
  out.jitter = 0;
  out.jitter_line = 0;
  out.warnings.push_back(
      fmt::format("{}: resampled onto a uniform {:.6g} ms grid: {} samples from {} (largest gap {:.6g} ms, ending at "
                  "line {}; jitter "
                  "was {:.3g}%); positions cubic, torques {}",
                  log.path, T * 1e3, M, N, largest_gap * 1e3, gap_line, 100 * log.jitter,
                  torque_hold == InputHold::zoh ? "held (zoh)" : "linear"));
  return out;
}

std::vector<LogGlitch> find_glitches(const LogData& log, const GlitchOptions& o) {
  std::vector<LogGlitch> out;
  const std::size_t N = log.size();
  if (N < 6) return out;
  const double h = log.period;
  const std::size_t max_total = o.max_glitches + 1;
  std::vector<double> x(N);
  for (int j = 0; j < 3; ++j) {
    for (std::size_t k = 0; k < N; ++k) x[k] = log.q[k][j];
    const std::size_t before = out.size();
    // The q residual is the fourth difference over 6, (D_(k-1) - 2 D_k + D_(k+1)) / 6 with D the second differences,
    // each h^2 times an acceleration: accelerations within a range a move it by at most a h^2 / 3. Floor: 1.5 times
    // that.
    channel_glitches(x, false, 0.5 * o.max_accel_step * h * h, o, out, max_total);
    for (std::size_t n = before; n < out.size(); ++n) out[n].column = log.columns.q[j] + 1;
  }
  if (log.tau)
    for (int j = 0; j < 3; ++j) {
      for (std::size_t k = 0; k < N; ++k) x[k] = (*log.tau)[k][j];
      const std::size_t before = out.size();
      channel_glitches(x, true, o.torque_floor, o, out, max_total);
      for (std::size_t n = before; n < out.size(); ++n) out[n].column = log.columns.tau[j] + 1;
    }
  for (auto& g : out) {
    g.line = log.line[g.sample];
    g.name = g.column >= 1 && g.column <= static_cast<int>(log.header.size()) ? log.header[g.column - 1] : "?";
  }
  std::sort(out.begin(), out.end(), [](const LogGlitch& a, const LogGlitch& b) {
    return a.line != b.line ? a.line < b.line : a.column < b.column;
  });
  return out;
}

std::string describe_glitch(const LogData& log, const LogGlitch& g) {
  const char* unit = g.torque ? "N m" : "rad";
  return fmt::format(
      "{}:{}:{}: {} = {:.6g} {} (SI joint side) is a glitch: {:.3g} {} off the {:.6g} {} its neighbours "
      "give (threshold {:.3g} {})",
      log.path, g.line, g.column, g.name, g.value, unit, std::abs(g.value - g.expected), unit, g.expected, unit,
      g.threshold, unit);
}

void exclude_glitches(LogData& log, const std::vector<LogGlitch>& glitches) {
  for (const auto& g : glitches) {
    const int j =
        static_cast<int>(std::find(log.columns.q.begin(), log.columns.q.end(), g.column - 1) - log.columns.q.begin());
    if (g.torque) {
      const int jt = static_cast<int>(std::find(log.columns.tau.begin(), log.columns.tau.end(), g.column - 1) -
                                      log.columns.tau.begin());
      (*log.tau)[g.sample][jt] = g.expected;
    } else {
      log.q[g.sample][j] = g.expected;
    }
    log.warnings.push_back(describe_glitch(log, g) + ": excluded (--outliers exclude), the sample takes that value");
  }
}

}  // namespace deltatune
