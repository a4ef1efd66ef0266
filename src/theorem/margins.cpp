// Sampled-data margins of the linearised loop (see margins.hpp for the loop and the figures).
#include <deltatune/theorem/margins.hpp>

#include <deltatune/base/check.hpp>

#include "../sim/spread_simulations.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <fmt/format.h>
#include <limits>

namespace deltatune {

namespace {

using cd = std::complex<double>;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kMaxPoints = 400;
constexpr int kMaxDegree = 40;  // characteristic polynomial: delay (<= kMaxDelaySteps + as many extra) + 3
static_assert(2 * kMaxDelaySteps + 3 <= kMaxDegree);

// How finely one analysis resolves the figures. Full: certify and reports. Fast: the tuner's per-candidate check
// (fewer frequencies, parabolic peaks, looser root tolerances: figures to about 1e-6 relative).
struct Precision {
  int points;         // log-spaced frequencies from 0.01 rad/s (or 1e-4 pi/T) to pi/T
  double root_tol;    // crossing refinement, relative to the frequency
  bool golden;        // golden-section peak refinement, else a parabola through the grid's top three
  double radius_tol;  // spectral radius bisection, relative
};
constexpr Precision kFull{400, 1e-14, true, 1e-14};
constexpr Precision kFast{120, 1e-10, false, 1e-9};

// L(z) of one loop at z with zd = z^-d. The double pole at z = 1 is outside the grid (w > 0).
// num / den without the inf/NaN handling of the library's complex division (den is never 0 on the grid).
inline cd divide(cd num, cd den) { return num * std::conj(den) / std::norm(den); }

cd loop_at_z(const LoopOptions& lp, double J, double kp, double kd, cd z, cd zd) {
  const double T = lp.period;
  const cd zm1 = z - 1.0;
  if (!lp.backward_difference()) return divide(zd * (kp * T * T * (z + 1.0) + 2.0 * kd * T * zm1), 2.0 * J * zm1 * zm1);
  return divide(zd * T * (z + 1.0) * (kp * T * z + kd * zm1), 2.0 * J * z * zm1 * zm1);
}

cd loop_at(const LoopOptions& lp, double J, double kp, double kd, double w) {
  return loop_at_z(lp, J, kp, kd, std::polar(1.0, w * lp.period), std::polar(1.0, -w * lp.period * lp.delay_steps));
}

// The frequency grid with z and z^-d on it, shared by every loop of one analysis.
struct FrequencyGrid {
  Precision prec;
  int n;
  std::array<double, kMaxPoints> w{};
  std::array<cd, kMaxPoints> z{}, zd{};
  double period = 0;
  int delay = -1;
  FrequencyGrid() : prec(kFast), n(0) {}
  FrequencyGrid(const LoopOptions& lp, const Precision& p)
      : prec(p), n(p.points), period(lp.period), delay(lp.delay_steps) {
    const double T = lp.period, w_hi = M_PI / T, w_lo = std::min(1e-2, 1e-4 * w_hi);
    for (int k = 0; k < n; ++k) {
      w[k] = k + 1 == n ? w_hi : w_lo * std::pow(w_hi / w_lo, static_cast<double>(k) / (n - 1));
      z[k] = std::polar(1.0, w[k] * T);
      zd[k] = std::polar(1.0, -w[k] * T * lp.delay_steps);
    }
  }
};

// The tuner analyses thousands of candidates of one loop: its grid is built once per thread.
const FrequencyGrid& fast_grid(const LoopOptions& lp) {
  thread_local FrequencyGrid cached;
  if (cached.n == 0 || cached.period != lp.period || cached.delay != lp.delay_steps) cached = FrequencyGrid(lp, kFast);
  return cached;
}

// A root of f on [a, b], where f(a) and f(b) differ in sign: regula falsi with the Illinois modification
// (superlinear), stopped when the bracket is below tol relative to its end.
template <class F>
double bracket_root(F&& f, double a, double b, double tol) {
  double fa = f(a), fb = f(b);
  for (int i = 0; i < 100; ++i) {
    if (fb == fa) break;
    const double c = (a * fb - b * fa) / (fb - fa), fc = f(c);
    if (fc == 0) return c;
    if ((fc < 0) == (fb < 0)) {
      fa *= 0.5;
    } else {
      a = b;
      fa = fb;
    }
    b = c;
    fb = fc;
    if (std::abs(b - a) <= tol * std::abs(b)) break;
  }
  return b;
}

// Golden-section maximisation of f on [a, b].
template <class F>
double golden_max(F&& f, double a, double b, double* arg) {
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - r * (b - a), d = a + r * (b - a), fc = f(c), fd = f(d);
  for (int i = 0; i < 40 && b - a > 1e-12 * b; ++i) {
    if (fc > fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - r * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + r * (b - a);
      fd = f(d);
    }
  }
  *arg = fc > fd ? c : d;
  return std::max(fc, fd);
}

// Largest root modulus of a real polynomial (coefficients highest power first), by bisection on rho with the
// Schur-Cohn test of p(rho z): all roots of p lie in |z| < rho exactly when those of p(rho z) lie in |z| < 1.
bool schur_stable(const double* c, int n) {  // c[0..n], highest first
  std::array<double, kMaxDegree + 1> a{}, b{};
  for (int i = 0; i <= n; ++i) a[i] = c[n - i];  // a[i]: coefficient of z^i
  for (int deg = n; deg >= 1; --deg) {
    const double an = a[deg], a0 = a[0];
    if (!(std::abs(a0) < std::abs(an))) return false;
    // q(z) = a_n p(z) - a_0 p*(z), divided by z: degree deg - 1.
    for (int i = 1; i <= deg; ++i) b[i - 1] = an * a[i] - a0 * a[deg - i];
    const double scale = std::abs(b[deg - 1]);
    if (!(scale > 0) || !std::isfinite(scale)) return false;
    for (int i = 0; i < deg; ++i) a[i] = b[i] / scale;
  }
  return true;
}

double root_radius(const double* c, int n, double tol) {
  if (n < 1) return 0.0;
  // Every root has |z| <= 1 + max |c_i / c_0| (Cauchy) and the largest is at least the geometric mean.
  double bound = 0;
  for (int i = 1; i <= n; ++i) bound = std::max(bound, std::abs(c[i] / c[0]));
  double lo = std::pow(std::abs(c[n] / c[0]), 1.0 / n) * (1 - 1e-12), hi = 1.0 + bound;
  std::array<double, kMaxDegree + 1> s{};
  for (int it = 0; it < 200 && hi - lo > tol * hi; ++it) {
    const double rho = 0.5 * (lo + hi);
    double p = 1;
    for (int i = n; i >= 0; --i, p *= rho) s[i] = c[i] * p;  // coefficient of z^(n-i) times rho^(n-i)
    (schur_stable(s.data(), n) ? hi : lo) = rho;
  }
  return hi;
}

// The characteristic polynomial D + N of 1 + L = 0 (see the header for L = N / D), highest power first, into
// c[0..degree]; returns the degree. No allocation.
int char_poly(const LoopOptions& lp, double J, double kp, double kd, double* c) {
  const double T = lp.period;
  const int shift = lp.delay_steps + (lp.backward_difference() ? 1 : 0);  // D = 2 J z^shift (z - 1)^2
  const int n = shift + 2;
  for (int i = 0; i <= n; ++i) c[i] = 0.0;
  c[0] = 2.0 * J;
  c[1] = -4.0 * J;
  c[2] = 2.0 * J;
  if (!lp.backward_difference()) {  // N = (k_p T^2 + 2 k_d T) z + (k_p T^2 - 2 k_d T)
    c[n - 1] += kp * T * T + 2.0 * kd * T;
    c[n] += kp * T * T - 2.0 * kd * T;
  } else {  // N = T (z + 1)(k_p T z + k_d (z - 1)) = T ((k_p T + k_d) z^2 + k_p T z - k_d)
    c[n - 2] += T * (kp * T + kd);
    c[n - 1] += T * kp * T;
    c[n] += -T * kd;
  }
  return n;
}

double radius_of(const LoopOptions& lp, double J, double kp, double kd, double tol) {
  std::array<double, kMaxDegree + 1> c{};
  const int n = char_poly(lp, J, kp, kd, c.data());
  return root_radius(c.data(), n, tol);
}

double wrap_deg(double d) {
  while (d > 180.0) d -= 360.0;
  while (d <= -180.0) d += 360.0;
  return d;
}

// The figures of one loop over the grid, with crossings refined by bisection.
LoopMargins analyse_loop(const LoopOptions& lp, const FrequencyGrid& grid, double J, double kp, double kd, int extra) {
  LoopMargins m;
  m.J = J;
  m.k_p = kp;
  m.k_d = kd;
  auto L = [&](double w) { return loop_at(lp, J, kp, kd, w); };
  std::array<cd, kMaxPoints> Lg;
  for (int k = 0; k < grid.n; ++k) Lg[k] = loop_at_z(lp, J, kp, kd, grid.z[k], grid.zd[k]);

  // Gain crossovers: |L| = 1.
  m.pm_deg = kInf;
  m.delay_margin_s = kInf;
  bool any_crossover = false;
  auto on_crossover = [&](double w) {
    const double pm = wrap_deg(180.0 + std::arg(L(w)) * kRadToDeg);
    any_crossover = true;
    const double dm = pm > 0 ? pm / kRadToDeg / w : 0.0;
    if (pm < m.pm_deg) {
      m.pm_deg = pm;
      m.wc = w;
    }
    m.delay_margin_s = std::min(m.delay_margin_s, dm);
  };
  // Phase crossovers: Im L = 0 with Re L < 0.
  double g_up = kInf, g_down = 0, w_up = 0, w_down = 0;
  auto on_phase_crossover = [&](double w, cd l) {
    if (!(l.real() < 0)) return;
    const double g = 1.0 / std::abs(l.real());
    if (g > 1.0 && g < g_up) {
      g_up = g;
      w_up = w;
    }
    if (g < 1.0 && g > g_down) {
      g_down = g;
      w_down = w;
    }
  };
  const int n = grid.n;
  const double tol = grid.prec.root_tol;
  for (int k = 0; k + 1 < n; ++k) {
    const double a = grid.w[k], b = grid.w[k + 1];
    const double ma = std::norm(Lg[k]) - 1.0, mb = std::norm(Lg[k + 1]) - 1.0;
    if ((ma < 0) != (mb < 0)) on_crossover(bracket_root([&](double w) { return std::norm(L(w)) - 1.0; }, a, b, tol));
    const double ia = Lg[k].imag(), ib = Lg[k + 1].imag();
    // The last point is z = -1, where L is real: it is checked below as a crossing of its own.
    if (k + 2 < n && (ia < 0) != (ib < 0)) {
      const double w = bracket_root([&](double x) { return L(x).imag(); }, a, b, tol);
      on_phase_crossover(w, L(w));
    }
  }
  on_phase_crossover(grid.w[n - 1], cd(Lg[n - 1].real(), 0.0));
  if (!any_crossover) {  // |L| > 1 up to the Nyquist frequency (or below 1 from the start): no phase margin
    m.pm_deg = -180.0;
    m.wc = grid.w[n - 1];
    m.delay_margin_s = 0.0;
  }
  m.delay_margin_periods = m.delay_margin_s / lp.period;
  m.gm_up_db = g_up < kInf ? 20.0 * std::log10(g_up) : kInf;
  m.gm_down_db = g_down > 0 ? 20.0 * std::log10(g_down) : -kInf;
  if (m.gm_up_db <= -m.gm_down_db) {
    m.gm_db = m.gm_up_db;
    m.gm_factor = g_up < kInf ? g_up : kInf;
    m.w_gm = w_up;
  } else {
    m.gm_db = -m.gm_down_db;
    m.gm_factor = g_down;
    m.w_gm = w_down;
  }

  // Peak sensitivity and the symmetric disk margin: the grid's maximum, refined around it (golden section, or a
  // parabola in log w through the three top points).
  // Squared magnitudes while searching (monotone in the magnitude), one square root at the end.
  auto S = [](cd l) { return 1.0 / std::norm(1.0 + l); };
  auto D = [](cd l) { return std::norm(1.0 - l) / (4.0 * std::norm(1.0 + l)); };
  auto peak = [&](auto&& f, double* where) {
    int kb = 0;
    double best = -1;
    for (int k = 0; k < n; ++k) {
      const double v = f(Lg[k]);
      if (v > best) {
        best = v;
        kb = k;
      }
    }
    *where = grid.w[kb];
    if (kb == 0 || kb + 1 == n) return best;
    double arg = grid.w[kb], refined;
    if (grid.prec.golden) {
      refined = golden_max([&](double w) { return f(L(w)); }, grid.w[kb - 1], grid.w[kb + 1], &arg);
    } else {
      const double y0 = f(Lg[kb - 1]), y1 = best, y2 = f(Lg[kb + 1]), den = y0 - 2 * y1 + y2;
      const double x = den < 0 ? std::clamp(0.5 * (y0 - y2) / den, -1.0, 1.0) : 0.0;  // in grid steps
      arg = grid.w[kb] * std::pow(grid.w[kb + 1] / grid.w[kb], x);
      refined = f(L(arg));
    }
    if (refined > best) {
      best = refined;
      *where = arg;
    }
    return best;
  };
  m.ms = std::sqrt(peak(S, &m.w_ms));
  double w_disk = 0;
  const double dpeak = std::sqrt(peak(D, &w_disk));
  m.disk_alpha = dpeak > 0 ? 1.0 / dpeak : kInf;
  if (m.disk_alpha < 2.0) {
    m.disk_gain_lo = (2.0 - m.disk_alpha) / (2.0 + m.disk_alpha);
    m.disk_gain_hi = (2.0 + m.disk_alpha) / (2.0 - m.disk_alpha);
  } else {
    m.disk_gain_lo = 0.0;
    m.disk_gain_hi = kInf;
  }
  m.disk_phase_deg = 2.0 * std::atan(m.disk_alpha / 2.0) * kRadToDeg;

  m.spectral_radius = radius_of(lp, J, kp, kd, grid.prec.radius_tol);
  LoopOptions more = lp;
  more.delay_steps = lp.delay_steps + std::max(0, extra);
  m.spectral_radius_extra = extra > 0 ? radius_of(more, J, kp, kd, grid.prec.radius_tol) : m.spectral_radius;
  return m;
}

// Normalised shortfall of each figure against its target (> 0: missed).
struct Scores {
  double pm, gm, ms, stability, extra;
};
Scores scores(const MarginTargets& t, double pm, double gm, double ms, double rho, double rho_extra) {
  auto finite = [](double v) { return std::clamp(v, -1.0, 1e3); };
  return {finite((t.pm_deg - pm) / t.pm_deg), finite((t.gm_db - gm) / std::max(t.gm_db, 1.0)),
          finite((ms - t.ms) / t.ms), finite(rho - 1.0 + 1e-9), finite(rho_extra - 1.0 + 1e-9)};
}

// The relay loop that sgn(s) sees with the linear PD part closed: G = z^-d (lambda P_q + P_v) / (1 + L).
ChatterPrediction predict_chatter(const LoopOptions& lp, const FrequencyGrid& grid, double J, double kp, double kd,
                                  double lambda, double H) {
  ChatterPrediction c;
  const double T = lp.period;
  auto parts = [&](double w, cd* Pq, cd* Sig) {
    const cd z = std::polar(1.0, w * T), zm1 = z - 1.0;
    *Pq = T * T * (z + 1.0) / (2.0 * J * zm1 * zm1);
    const cd Pv = lp.backward_difference() ? cd(zm1 / (z * T)) * *Pq : cd(T / (J * zm1));
    *Sig = lambda * *Pq + Pv;
  };
  auto G = [&](double w) {
    cd Pq, Sig;
    parts(w, &Pq, &Sig);
    return std::polar(1.0, -w * T * lp.delay_steps) * Sig / (1.0 + loop_at(lp, J, kp, kd, w));
  };
  auto report = [&](double w, cd g) {
    cd Pq, Sig;
    parts(w, &Pq, &Sig);
    c.predicted = true;
    c.frequency_hz = w / (2.0 * M_PI);
    c.amplitude_s = 4.0 * H * std::abs(g) / M_PI;
    c.amplitude_q = c.amplitude_s * std::abs(Pq / Sig);
    c.torque_index = 4.0 * H * c.frequency_hz * T;
  };
  cd prev = G(grid.w[0]);
  for (int k = 1; k < grid.n; ++k) {
    const bool last = k + 1 == grid.n;
    const cd cur = last ? cd(G(grid.w[k]).real(), 0.0) : G(grid.w[k]);
    if ((prev.imag() < 0) != (cur.imag() < 0) || last) {
      const double w = last && !((prev.imag() < 0) != (cur.imag() < 0))
                           ? grid.w[k]
                           : bracket_root([&](double x) { return G(x).imag(); }, grid.w[k - 1], grid.w[k],
                                          grid.prec.root_tol);
      const cd g = last ? cur : G(w);
      if (g.real() < 0) {
        report(w, g);
        return c;
      }
    }
    prev = cur;
  }
  return c;
}

}  // namespace

bool MarginTargets::is_valid(std::string* error, const std::string& where) const {
  auto fail = [&](const std::string& key, const std::string& what, double v) {
    if (error) *error = fmt::format("{}.{} = {}: expected {}", where, key, v, what);
    return false;
  };
  if (!(pm_deg > 0 && pm_deg < 180)) return fail("pm_deg", "a phase margin in (0, 180) deg", pm_deg);
  if (!(gm_db >= 0 && std::isfinite(gm_db))) return fail("gm_db", "a gain margin >= 0 dB", gm_db);
  if (!(ms >= 1 && std::isfinite(ms))) return fail("ms", "a peak sensitivity >= 1", ms);
  if (!(extra_delay >= 0 && extra_delay <= kMaxDelaySteps))
    return fail("extra_delay", fmt::format("an integer number of periods in 0..{}", kMaxDelaySteps), extra_delay);
  return true;
}

std::complex<double> loop_response(const LoopOptions& loop, double J, double k_p, double k_d, double w) {
  return loop_at(loop, J, k_p, k_d, w);
}

std::vector<double> characteristic_polynomial(const LoopOptions& lp, double J, double kp, double kd) {
  std::array<double, kMaxDegree + 1> c{};
  const int n = char_poly(lp, J, kp, kd, c.data());
  return {c.begin(), c.begin() + n + 1};
}

double spectral_radius(const LoopOptions& loop, double J, double k_p, double k_d) {
  return radius_of(loop, J, k_p, k_d, kFull.radius_tol);
}

LoopMargins loop_margins(const LoopOptions& loop, double J, double k_p, double k_d, int extra_delay) {
  const FrequencyGrid grid(loop, kFull);
  return analyse_loop(loop, grid, J, k_p, k_d, extra_delay);
}

std::vector<WorstLoop> worst_loops(const MarginAnalysis& a) {
  std::vector<WorstLoop> w;
  if (!a.worst_radius_loop.stable()) w.push_back({"unstable", a.worst_radius_loop});
  w.push_back({"pm", a.worst_pm_loop});
  w.push_back({"gm", a.worst_gm_loop});
  w.push_back({"ms", a.worst_ms_loop});
  w.push_back({"delay_margin", a.worst_delay_margin_loop});
  return w;
}

const LoopMargins& loop_to_show(const MarginAnalysis& a) {
  return a.worst_radius_loop.stable() ? a.where : a.worst_radius_loop;
}

FrequencyResponse frequency_response(const LoopOptions& loop, double J, double k_p, double k_d,
                                     const std::vector<double>& omegas) {
  FrequencyResponse r;
  r.omega = omegas;
  double prev = 0;
  for (std::size_t i = 0; i < omegas.size(); ++i) {
    const cd L = loop_at(loop, J, k_p, k_d, omegas[i]);
    const double arg = std::arg(L) * kRadToDeg;
    double phase = arg > 0 ? arg - 360.0 : arg;  // (-360, 0] at the first frequency
    if (i > 0) phase = prev + wrap_deg(arg - prev);
    prev = phase;
    r.L.push_back(L);
    r.mag_db.push_back(20.0 * std::log10(std::abs(L)));
    r.phase_deg.push_back(phase);
    r.sensitivity_db.push_back(-20.0 * std::log10(std::abs(1.0 + L)));
  }
  return r;
}

std::vector<double> log_frequencies(const LoopOptions& loop, double w_lo, int n) {
  DELTATUNE_DEMAND(n >= 2 && w_lo > 0 && w_lo < M_PI / loop.period, "log_frequencies: n >= 2, 0 < w_lo < pi/T");
  const double w_hi = M_PI / loop.period;
  std::vector<double> w(n);
  for (int k = 0; k < n; ++k) w[k] = k + 1 == n ? w_hi : w_lo * std::pow(w_hi / w_lo, static_cast<double>(k) / (n - 1));
  return w;
}

SlopeRange incremental_gain_range(double K0, double alpha, double delta, double kmin, double kmax) {
  SlopeRange r;
  const double raw = K0 * std::pow(delta, alpha - 1.0);
  r.at_zero = std::clamp(raw, kmin, kmax);
  r.lo = r.hi = r.at_zero;
  if (alpha < 1.0 && raw > kmin) {  // K(e) falls from K_delta to K_min: unclamped slopes alpha K down to alpha K_min
    r.lo = alpha * kmin;
  } else if (alpha > 1.0 && raw < kmax) {  // K(e) rises to K_max: unclamped slopes up to alpha K_max
    r.hi = alpha * kmax;
  }
  if (alpha < 1.0 && raw <= kmin) r.lo = r.hi = kmin;
  if (alpha > 1.0 && raw >= kmax) r.lo = r.hi = kmax;
  return r;
}

MarginConstraints margin_constraints(const MarginAnalysis& a) {
  const Scores s = scores(a.targets, a.worst_pm_deg, a.worst_gm_db, a.worst_ms, a.worst_spectral_radius,
                          a.worst_spectral_radius_extra);
  return {s.pm, s.gm, s.ms, s.stability, s.extra};
}

MarginAnalysis analyse_margins(ControllerType type, const Gains& g, double beta_1, double beta_2,
                               const LoopOptions& loop, const MarginTargets& targets, const MarginSearch& search) {
  MarginAnalysis a;
  a.loop = loop;
  a.targets = targets;
  a.J_lo = std::min(beta_1, beta_2);
  a.J_hi = std::max(beta_1, beta_2);
  const bool scheduled = type == ControllerType::npd || type == ControllerType::npdsmc;
  const bool sliding = type == ControllerType::pdsmc || type == ControllerType::npdsmc;
  SlopeRange p{g.K_p0, g.K_p0, g.K_p0}, d{g.K_d0, g.K_d0, g.K_d0};
  if (scheduled) {
    p = incremental_gain_range(g.K_p0, g.alpha_1, g.delta_1, g.K_pmin, g.K_pmax);
    d = incremental_gain_range(g.K_d0, g.alpha_2, g.delta_2, g.K_dmin, g.K_dmax);
  }
  double add_p = 0, add_d = 0;  // boundary layer slope of H sat(s/phi): lambda H/phi on q~, H/phi on q~'
  a.relay = sliding && g.switching == Switching::sgn && g.H > 0;
  if (sliding && g.switching == Switching::sat && g.phi > 0) {
    add_p = g.lambda * g.H / g.phi;
    add_d = g.H / g.phi;
  }
  a.kp_lo = p.lo + add_p;
  a.kp_hi = p.hi + add_p;
  a.kd_lo = d.lo + add_d;
  a.kd_hi = d.hi + add_d;
  a.kp_op = p.at_zero + add_p;
  a.kd_op = d.at_zero + add_d;

  // Corners only (the tuner): fast precision, and of the box's eight corners the six that map to distinct vertices
  // of the (k_p/J, k_d/J) region L depends on (the two others, all-low and all-high, lie inside it).
  const bool fast = search.grid <= 2;
  std::optional<FrequencyGrid> full;
  if (!fast) full.emplace(loop, kFull);
  const FrequencyGrid& grid = fast ? fast_grid(loop) : *full;
  const int extra = targets.extra_delay;
  if (!fast) {
    a.operating_point.push_back(analyse_loop(loop, grid, a.J_lo, a.kp_op, a.kd_op, extra));
    if (a.J_hi > a.J_lo) a.operating_point.push_back(analyse_loop(loop, grid, a.J_hi, a.kp_op, a.kd_op, extra));
  }

  const int n = std::max(2, search.grid);
  auto axis = [&](double lo, double hi, int i) {
    if (!(hi > lo) || lo <= 0) return i == 0 ? lo : hi;
    return lo * std::pow(hi / lo, static_cast<double>(i) / (n - 1));
  };
  a.worst_gm_db = a.worst_pm_deg = a.worst_delay_margin_s = a.worst_disk_alpha = kInf;
  a.worst_ms = a.worst_spectral_radius = a.worst_spectral_radius_extra = -kInf;
  double worst_score = -kInf;
  bool first = true;
  auto consider = [&](const LoopMargins& m) {
    if (first) {  // a figure that is infinite on every loop (no gain margin) is "worst" at the first loop
      a.worst_pm_loop = a.worst_gm_loop = a.worst_ms_loop = a.worst_delay_margin_loop = a.worst_radius_loop = m;
      first = false;
    }
    const Scores s = scores(targets, m.pm_deg, m.gm_db, m.ms, m.spectral_radius, m.spectral_radius_extra);
    const std::pair<double, const char*> figs[] = {
        {s.gm, "gm"}, {s.pm, "pm"}, {s.ms, "ms"}, {s.stability, "stability"}, {s.extra, "extra_delay"}};
    for (const auto& [v, name] : figs)
      if (v > worst_score) {
        worst_score = v;
        a.where = m;
        a.binding = name;
      }
    if (m.gm_db < a.worst_gm_db) {
      a.worst_gm_db = m.gm_db;
      a.worst_gm_loop = m;
    }
    if (m.pm_deg < a.worst_pm_deg) {
      a.worst_pm_deg = m.pm_deg;
      a.worst_wc = m.wc;
      a.worst_pm_loop = m;
    }
    if (m.delay_margin_s < a.worst_delay_margin_s) {
      a.worst_delay_margin_s = m.delay_margin_s;
      a.worst_delay_margin_loop = m;
    }
    if (m.ms > a.worst_ms) {
      a.worst_ms = m.ms;
      a.worst_ms_loop = m;
    }
    a.worst_disk_alpha = std::min(a.worst_disk_alpha, m.disk_alpha);
    if (m.spectral_radius > a.worst_spectral_radius) {
      a.worst_spectral_radius = m.spectral_radius;
      a.worst_radius_loop = m;
    }
    a.worst_spectral_radius_extra = std::max(a.worst_spectral_radius_extra, m.spectral_radius_extra);
  };
  for (const LoopMargins& m : a.operating_point) consider(m);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const bool ei = i == 0 || i == n - 1, ej = j == 0 || j == n - 1, ek = k == 0 || k == n - 1;
        if (fast && !(ei && ej && ek)) continue;
        // Light inertia with low gains, or heavy inertia with high gains: inside the region when J varies.
        const bool inner = (i == 0 && j == 0 && k == 0) || (i == n - 1 && j == n - 1 && k == n - 1);
        if (fast && inner && a.J_hi > a.J_lo) continue;
        consider(analyse_loop(loop, grid, axis(a.J_lo, a.J_hi, i), axis(a.kp_lo, a.kp_hi, j),
                              axis(a.kd_lo, a.kd_hi, k), extra));
      }
  a.worst_delay_margin_periods = a.worst_delay_margin_s / loop.period;

  if (a.relay) {
    const double J_mid = std::sqrt(a.J_lo * a.J_hi);
    a.chatter = predict_chatter(loop, grid, J_mid, a.kp_op, a.kd_op, g.lambda, g.H);
  }

  if (a.worst_pm_deg < targets.pm_deg)
    a.failures.push_back(fmt::format("phase margin {:.1f} deg < {:.1f} deg", a.worst_pm_deg, targets.pm_deg));
  if (a.worst_gm_db < targets.gm_db)
    a.failures.push_back(fmt::format("gain margin {:.2f} dB < {:.2f} dB", a.worst_gm_db, targets.gm_db));
  if (a.worst_ms > targets.ms)
    a.failures.push_back(fmt::format("peak sensitivity {:.3f} > {:.3f}", a.worst_ms, targets.ms));
  if (!(a.worst_spectral_radius < 1.0))
    a.failures.push_back(fmt::format("closed loop unstable at delay {} (spectral radius {:.4f})", loop.delay_steps,
                                     a.worst_spectral_radius));
  if (!(a.worst_spectral_radius_extra < 1.0))
    a.failures.push_back(fmt::format("closed loop unstable at delay {} = {} + {} (spectral radius {:.4f})",
                                     loop.delay_steps + extra, loop.delay_steps, extra, a.worst_spectral_radius_extra));
  a.holds = a.failures.empty();
  return a;
}

}  // namespace deltatune

namespace deltatune {

DelaySweep delay_sweep(const DeltaModel& nominal, const Trajectory& traj, ControllerType type, const Gains& si,
                       const std::vector<Scenario>& scenarios, const SimOptions& options, const MarginAnalysis& margins,
                       int max_delay, const Cluster* cluster) {
  DelaySweep sw;
  const int d0 = margins.loop.delay_steps;
  sw.required_delay = d0 + margins.targets.extra_delay;
  const double dm = margins.worst_delay_margin_periods;
  sw.predicted_first_unstable =
      margins.worst_spectral_radius >= 1.0 ? d0 : d0 + static_cast<int>(std::ceil(dm - 1e-12));
  if (margins.worst_spectral_radius < 1.0 && dm == std::floor(dm))
    sw.predicted_first_unstable = d0 + static_cast<int>(dm) + 1;
  SimOptions o = options;
  o.record_trace = false;
  o.compute_disturbance = false;
  const double duration = traj.duration();
  detail::WorkerPool pool(1);
  detail::Fingerprint fp;
  for (int i = 0; i <= kPhiIndex; ++i) fp.add(gain_value(si, i));
  // Round r runs every scenario still sweeping at its base delay + r, all through the batched simulator together.
  std::vector<DelaySweepScenario> swept(scenarios.size());
  std::vector<int> last_delay(scenarios.size());
  std::vector<std::size_t> open;
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    swept[i].scenario = scenarios[i].name;
    swept[i].sampled = scenarios[i].sampled;
    swept[i].base_delay = scenarios[i].plant.loop.delay_steps;
    last_delay[i] = std::max(swept[i].base_delay, std::min(kMaxDelaySteps, max_delay));
    open.push_back(i);
  }
  fp.add(max_delay);
  for (int round = 0; !open.empty(); ++round) {
    std::vector<Scenario> at;
    at.reserve(open.size());
    for (std::size_t i : open) {
      at.push_back(scenarios[i]);
      at.back().plant.loop.delay_steps = swept[i].base_delay + round;
    }
    std::vector<detail::SimRun> runs;
    for (const Scenario& sc : at) runs.push_back({&si, &sc});
    const detail::SimCall call{&nominal, &traj, type, &o};
    const auto results = detail::spread_simulations<SimResult>(
        cluster, pool, call, runs, [](std::size_t, SimResult&& r) { return std::move(r); }, fp.add(round).value());
    std::vector<std::size_t> still_open;
    for (std::size_t k = 0; k < open.size(); ++k) {
      DelaySweepScenario& s = swept[open[k]];
      const int d = s.base_delay + round;
      const SimResult& r = (*results)[k];
      s.delays.push_back(d);
      s.rmse.push_back(r.rmse_or_penalty(duration));
      s.saturated_fraction.push_back(r.metrics.saturated_fraction);
      s.status.push_back(r.status);
      if (r.status != SimStatus::ok) s.event = to_string(r.status);
      else if (d == s.base_delay) s.event.clear();
      else if (r.metrics.rmse >= 2.0 * s.rmse.front()) s.event = "rmse doubled";
      else if (r.metrics.saturated_fraction > 0 && s.saturated_fraction.front() == 0) s.event = "saturated";
      if (!s.event.empty()) s.first_event_delay = d;
      else if (d < last_delay[open[k]]) still_open.push_back(open[k]);
    }
    open = std::move(still_open);
  }
  for (DelaySweepScenario& s : swept) {
    if (s.first_event_delay >= 0 && s.first_event_delay <= std::max(sw.required_delay, s.base_delay)) sw.holds = false;
    sw.scenarios.push_back(std::move(s));
  }
  return sw;
}

}  // namespace deltatune
