// Sampled-data margins of the linearised loop (see margins.hpp for the loop and the figures).
#include <deltatune/theorem/margins.hpp>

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
constexpr int kGridPoints = 300;  // log-spaced frequencies from 0.01 rad/s to pi/T
constexpr int kBisections = 48;   // crossing refinement: the bracket shrinks by 2^-48

// The frequency grid and z^-d on it, shared by every loop of one analysis (the loop's delay only).
struct FrequencyGrid {
  double T = 1e-3;
  std::array<double, kGridPoints> w{};
  explicit FrequencyGrid(double period) : T(period) {
    const double w_hi = M_PI / T, w_lo = std::min(1e-2, 1e-4 * w_hi);
    for (int k = 0; k < kGridPoints; ++k)
      w[k] = w_lo * std::pow(w_hi / w_lo, static_cast<double>(k) / (kGridPoints - 1));
    w[kGridPoints - 1] = w_hi;
  }
};

// L(z) of one loop at z = exp(j w T). The double pole at z = 1 is outside the grid (w > 0).
cd loop_at(const SampledLoop& lp, double J, double kp, double kd, double w) {
  const double T = lp.period;
  const cd z = std::polar(1.0, w * T);
  const cd zd = std::polar(1.0, -w * T * lp.delay);
  const cd zm1 = z - 1.0;
  if (!lp.backward_difference)
    return zd * (kp * T * T * (z + 1.0) + 2.0 * kd * T * zm1) / (2.0 * J * zm1 * zm1);
  return zd * T * (z + 1.0) * (kp * T * z + kd * zm1) / (2.0 * J * z * zm1 * zm1);
}

// Bisection of f on [a, b] where f(a) and f(b) differ in sign; returns the root's abscissa.
template <class F>
double bisect(F&& f, double a, double b) {
  double fa = f(a);
  for (int i = 0; i < kBisections; ++i) {
    const double m = 0.5 * (a + b), fm = f(m);
    if ((fm < 0) == (fa < 0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

// Golden-section maximisation of f on [a, b].
template <class F>
double golden_max(F&& f, double a, double b, double* arg) {
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  double c = b - r * (b - a), d = a + r * (b - a), fc = f(c), fd = f(d);
  for (int i = 0; i < 40; ++i) {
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
  std::array<double, 40> a{}, b{};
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

double root_radius(const std::vector<double>& c) {
  const int n = static_cast<int>(c.size()) - 1;
  if (n < 1) return 0.0;
  double bound = 0;  // Cauchy: every root has |z| < 1 + max |c_i / c_0|
  for (int i = 1; i <= n; ++i) bound = std::max(bound, std::abs(c[i] / c[0]));
  double lo = 0, hi = 1.0 + bound;
  std::array<double, 40> s{};
  for (int it = 0; it < 60 && hi - lo > 1e-14 * hi; ++it) {
    const double rho = 0.5 * (lo + hi);
    double p = 1;
    for (int i = n; i >= 0; --i, p *= rho) s[i] = c[i] * p;  // coefficient of z^(n-i) times rho^(n-i)
    (schur_stable(s.data(), n) ? hi : lo) = rho;
  }
  return hi;
}

// Polynomial product, highest power first.
std::vector<double> poly_mul(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> r(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}

std::vector<double> poly_add(std::vector<double> a, const std::vector<double>& b) {
  if (b.size() > a.size()) a.insert(a.begin(), b.size() - a.size(), 0.0);
  const std::size_t off = a.size() - b.size();
  for (std::size_t i = 0; i < b.size(); ++i) a[off + i] += b[i];
  return a;
}

double wrap_deg(double d) {
  while (d > 180.0) d -= 360.0;
  while (d <= -180.0) d += 360.0;
  return d;
}

// The figures of one loop over the grid, with crossings refined by bisection.
LoopMargins analyse_loop(const SampledLoop& lp, const FrequencyGrid& grid, double J, double kp, double kd, int extra) {
  LoopMargins m;
  m.J = J;
  m.k_p = kp;
  m.k_d = kd;
  auto L = [&](double w) { return loop_at(lp, J, kp, kd, w); };
  std::array<cd, kGridPoints> Lg;
  for (int k = 0; k < kGridPoints; ++k) Lg[k] = L(grid.w[k]);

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
  for (int k = 0; k + 1 < kGridPoints; ++k) {
    const double a = grid.w[k], b = grid.w[k + 1];
    const double ma = std::abs(Lg[k]) - 1.0, mb = std::abs(Lg[k + 1]) - 1.0;
    if ((ma < 0) != (mb < 0)) on_crossover(bisect([&](double w) { return std::abs(L(w)) - 1.0; }, a, b));
    const double ia = Lg[k].imag(), ib = Lg[k + 1].imag();
    // The last point is z = -1, where L is real: it is checked below as a crossing of its own.
    if (k + 2 < kGridPoints && (ia < 0) != (ib < 0)) {
      const double w = bisect([&](double x) { return L(x).imag(); }, a, b);
      on_phase_crossover(w, L(w));
    }
  }
  on_phase_crossover(grid.w[kGridPoints - 1], cd(Lg[kGridPoints - 1].real(), 0.0));
  if (!any_crossover) {  // |L| > 1 up to the Nyquist frequency (or below 1 from the start): no phase margin
    m.pm_deg = -180.0;
    m.wc = grid.w[kGridPoints - 1];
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

  // Peak sensitivity and the symmetric disk margin: grid maximum, then golden section around it.
  auto S = [&](double w) { return 1.0 / std::abs(1.0 + L(w)); };
  auto D = [&](double w) {
    const cd l = L(w);
    return std::abs((1.0 - l) / (2.0 * (1.0 + l)));
  };
  auto peak = [&](auto&& f, double* where) {
    int kb = 0;
    double best = -1;
    for (int k = 0; k < kGridPoints; ++k) {
      const double v = f(grid.w[k]);
      if (v > best) {
        best = v;
        kb = k;
      }
    }
    const double a = grid.w[std::max(0, kb - 1)], b = grid.w[std::min(kGridPoints - 1, kb + 1)];
    double arg = grid.w[kb];
    const double refined = golden_max(f, a, b, &arg);
    if (refined > best) {
      best = refined;
    } else {
      arg = grid.w[kb];
    }
    *where = arg;
    return best;
  };
  m.ms = peak(S, &m.w_ms);
  double w_disk = 0;
  const double dpeak = peak(D, &w_disk);
  m.disk_alpha = dpeak > 0 ? 1.0 / dpeak : kInf;
  if (m.disk_alpha < 2.0) {
    m.disk_gain_lo = (2.0 - m.disk_alpha) / (2.0 + m.disk_alpha);
    m.disk_gain_hi = (2.0 + m.disk_alpha) / (2.0 - m.disk_alpha);
  } else {
    m.disk_gain_lo = 0.0;
    m.disk_gain_hi = kInf;
  }
  m.disk_phase_deg = 2.0 * std::atan(m.disk_alpha / 2.0) * kRadToDeg;

  m.spectral_radius = spectral_radius(lp, J, kp, kd);
  SampledLoop more = lp;
  more.delay = lp.delay + std::max(0, extra);
  m.spectral_radius_extra = spectral_radius(more, J, kp, kd);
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
ChatterPrediction predict_chatter(const SampledLoop& lp, const FrequencyGrid& grid, double J, double kp, double kd,
                                  double lambda, double H) {
  ChatterPrediction c;
  const double T = lp.period;
  auto parts = [&](double w, cd* Pq, cd* Sig) {
    const cd z = std::polar(1.0, w * T), zm1 = z - 1.0;
    *Pq = T * T * (z + 1.0) / (2.0 * J * zm1 * zm1);
    const cd Pv = lp.backward_difference ? cd(zm1 / (z * T)) * *Pq : cd(T / (J * zm1));
    *Sig = lambda * *Pq + Pv;
  };
  auto G = [&](double w) {
    cd Pq, Sig;
    parts(w, &Pq, &Sig);
    return std::polar(1.0, -w * T * lp.delay) * Sig / (1.0 + loop_at(lp, J, kp, kd, w));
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
  for (int k = 1; k < kGridPoints; ++k) {
    const cd cur = k + 1 == kGridPoints ? cd(G(grid.w[k]).real(), 0.0) : G(grid.w[k]);
    const bool last = k + 1 == kGridPoints;
    if ((prev.imag() < 0) != (cur.imag() < 0) || last) {
      const double w = last && !((prev.imag() < 0) != (cur.imag() < 0))
                           ? grid.w[k]
                           : bisect([&](double x) { return G(x).imag(); }, grid.w[k - 1], grid.w[k]);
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

SampledLoop sampled_loop_of(const PlantSpec& plant, double period) {
  SampledLoop l;
  l.period = period;
  l.delay = plant.delay_steps;
  l.backward_difference = plant.encoder_counts > 0;
  return l;
}

bool MarginTargets::is_valid(std::string* error, const std::string& where) const {
  auto fail = [&](const std::string& key, const std::string& what, double v) {
    if (error) *error = fmt::format("{}.{} = {}: expected {}", where, key, v, what);
    return false;
  };
  if (!(pm_deg > 0 && pm_deg < 180)) return fail("pm_deg", "a phase margin in (0, 180) deg", pm_deg);
  if (!(gm_db >= 0 && std::isfinite(gm_db))) return fail("gm_db", "a gain margin >= 0 dB", gm_db);
  if (!(ms >= 1 && std::isfinite(ms))) return fail("ms", "a peak sensitivity >= 1", ms);
  if (!(extra_delay >= 0 && extra_delay <= 15)) return fail("extra_delay", "an integer number of periods in 0..15", extra_delay);
  return true;
}

std::complex<double> loop_response(const SampledLoop& loop, double J, double k_p, double k_d, double w) {
  return loop_at(loop, J, k_p, k_d, w);
}

std::vector<double> characteristic_polynomial(const SampledLoop& lp, double J, double kp, double kd) {
  // 1 + N/D = 0 with D, N from L = N/D (see the header), i.e. D + N = 0.
  const double T = lp.period;
  std::vector<double> zpow(static_cast<std::size_t>(lp.delay + (lp.backward_difference ? 1 : 0)) + 1, 0.0);
  zpow[0] = 1.0;  // z^(d) or z^(d+1)
  std::vector<double> D = poly_mul(poly_mul({2.0 * J}, zpow), poly_mul({1.0, -1.0}, {1.0, -1.0}));
  std::vector<double> N;
  if (!lp.backward_difference)
    N = {kp * T * T + 2.0 * kd * T, kp * T * T - 2.0 * kd * T};
  else
    N = poly_mul({T, T}, {kp * T + kd, -kd});
  return poly_add(D, N);
}

double spectral_radius(const SampledLoop& loop, double J, double k_p, double k_d) {
  return root_radius(characteristic_polynomial(loop, J, k_p, k_d));
}

LoopMargins loop_margins(const SampledLoop& loop, double J, double k_p, double k_d, int extra_delay) {
  const FrequencyGrid grid(loop.period);
  return analyse_loop(loop, grid, J, k_p, k_d, extra_delay);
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
                               const SampledLoop& loop, const MarginTargets& targets, const MarginSearch& search) {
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

  const FrequencyGrid grid(loop.period);
  const int extra = targets.extra_delay;
  a.operating_point.push_back(analyse_loop(loop, grid, a.J_lo, a.kp_op, a.kd_op, extra));
  if (a.J_hi > a.J_lo) a.operating_point.push_back(analyse_loop(loop, grid, a.J_hi, a.kp_op, a.kd_op, extra));

  // The box: every corner, plus an n x n x n grid (log-spaced) when asked for.
  const int n = std::max(2, search.grid);
  auto axis = [&](double lo, double hi, int i) {
    if (!(hi > lo) || lo <= 0) return i == 0 ? lo : hi;
    return lo * std::pow(hi / lo, static_cast<double>(i) / (n - 1));
  };
  a.worst_gm_db = a.worst_pm_deg = a.worst_delay_margin_s = a.worst_disk_alpha = kInf;
  a.worst_ms = a.worst_spectral_radius = a.worst_spectral_radius_extra = -kInf;
  double worst_score = -kInf;
  auto consider = [&](const LoopMargins& m) {
    const Scores s = scores(targets, m.pm_deg, m.gm_db, m.ms, m.spectral_radius, m.spectral_radius_extra);
    const std::pair<double, const char*> figs[] = {
        {s.gm, "gm"}, {s.pm, "pm"}, {s.ms, "ms"}, {s.stability, "stability"}, {s.extra, "extra_delay"}};
    for (const auto& [v, name] : figs)
      if (v > worst_score) {
        worst_score = v;
        a.where = m;
        a.binding = name;
      }
    a.worst_gm_db = std::min(a.worst_gm_db, m.gm_db);
    if (m.pm_deg < a.worst_pm_deg) {
      a.worst_pm_deg = m.pm_deg;
      a.worst_wc = m.wc;
    }
    a.worst_delay_margin_s = std::min(a.worst_delay_margin_s, m.delay_margin_s);
    a.worst_ms = std::max(a.worst_ms, m.ms);
    a.worst_disk_alpha = std::min(a.worst_disk_alpha, m.disk_alpha);
    a.worst_spectral_radius = std::max(a.worst_spectral_radius, m.spectral_radius);
    a.worst_spectral_radius_extra = std::max(a.worst_spectral_radius_extra, m.spectral_radius_extra);
  };
  for (const LoopMargins& m : a.operating_point) consider(m);
  const bool grid_search = search.grid > 2;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const bool corner = (i == 0 || i == n - 1) && (j == 0 || j == n - 1) && (k == 0 || k == n - 1);
        if (!corner && !grid_search) continue;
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
  if (a.worst_ms > targets.ms) a.failures.push_back(fmt::format("peak sensitivity {:.3f} > {:.3f}", a.worst_ms, targets.ms));
  if (!(a.worst_spectral_radius < 1.0))
    a.failures.push_back(fmt::format("closed loop unstable at delay {} (spectral radius {:.4f})", loop.delay,
                                     a.worst_spectral_radius));
  if (!(a.worst_spectral_radius_extra < 1.0))
    a.failures.push_back(fmt::format("closed loop unstable at delay {} = {} + {} (spectral radius {:.4f})",
                                     loop.delay + extra, loop.delay, extra, a.worst_spectral_radius_extra));
  a.holds = a.failures.empty();
  return a;
}

}  // namespace deltatune
