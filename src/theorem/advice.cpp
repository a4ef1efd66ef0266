#include <deltatune/theorem/advice.hpp>
#include <deltatune/theorem/bounds.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <utility>

namespace deltatune {

namespace {

constexpr double kLowestScale = 0.125, kHighestScale = 8.0;
constexpr int kSteps = 49;  // grid points per scale, log-spaced; 1 is one of them (the middle)

std::vector<double> scale_grid() {
  std::vector<double> s(kSteps);
  for (int i = 0; i < kSteps; ++i)
    s[i] = std::exp(std::log(kLowestScale) + (std::log(kHighestScale) - std::log(kLowestScale)) * i / (kSteps - 1));
  return s;
}

Gains scaled(const Gains& g, double a, double b, double c) {
  Gains s = g;
  s.K_p0 *= a; s.K_pmin *= a; s.K_pmax *= a;
  s.K_d0 *= b; s.K_dmin *= b; s.K_dmax *= b;
  s.phi *= c;
  return s;
}

struct Candidate {
  double a, b, c, distance;
};

// The first candidate, nearest first, that the corner search and then the caller's search accept.
bool first_that_holds(std::vector<Candidate> cands, const MarginAnalysis& m, ControllerType type, const Gains& si,
                      const MarginSearch& search, MarginAdvice& out) {
  std::stable_sort(cands.begin(), cands.end(),
                   [](const Candidate& x, const Candidate& y) { return x.distance < y.distance; });
  for (const Candidate& c : cands) {
    const Gains g = scaled(si, c.a, c.b, c.c);
    if (!analyse_margins(type, g, m.J_lo, m.J_hi, m.loop, m.targets, MarginSearch{2}).holds) continue;
    MarginAnalysis check = analyse_margins(type, g, m.J_lo, m.J_hi, m.loop, m.targets, search);
    if (!check.holds) continue;
    out.kp_scale = c.a;
    out.kd_scale = c.b;
    out.phi_scale = c.c;
    out.gains = g;
    out.check = std::move(check);
    return true;
  }
  return false;
}

std::string gain_change_text(const MarginAdvice& v) {
  const Gains& g = v.gains;
  return fmt::format("scale (13) by {:.3g} and (14) by {:.3g}: K_p0 {:.5g}, K_pmin {:.5g}, K_pmax {:.5g}, K_d0 {:.5g}, "
                     "K_dmin {:.5g}, K_dmax {:.5g} (SI)",
                     v.kp_scale, v.kd_scale, g.K_p0, g.K_pmin, g.K_pmax, g.K_d0, g.K_dmin, g.K_dmax);
}

}  // namespace

std::vector<MarginAdvice> margin_advice(const MarginAnalysis& m, ControllerType type, const Gains& si,
                                        const MarginSearch& search) {
  std::vector<MarginAdvice> out;
  if (m.holds) return out;
  const std::vector<double> grid = scale_grid();
  std::vector<Candidate> scales;
  for (double a : grid)
    for (double b : grid) scales.push_back({a, b, 1.0, std::abs(std::log(a)) + std::abs(std::log(b))});
  MarginAdvice v;
  if (first_that_holds(scales, m, type, si, search, v)) {
    v.kind = MarginAdviceKind::gain_scales;
    v.change = gain_change_text(v);
    out.push_back(v);
  }
  const bool smc = type == ControllerType::pdsmc || type == ControllerType::npdsmc;
  if (smc && si.H > 0 && si.switching == Switching::sat) {
    std::vector<Candidate> layers;
    for (double c : grid) layers.push_back({1.0, 1.0, c, std::abs(std::log(c))});
    MarginAdvice w;
    if (first_that_holds(layers, m, type, si, search, w)) {
      w.kind = MarginAdviceKind::boundary_layer;
      w.change = fmt::format("boundary layer phi x {:.3g}: phi {:.5g} rad/s (SI; H/phi {:.4g} N m s/rad)", w.phi_scale,
                             w.gains.phi, w.gains.H / w.gains.phi);
      out.push_back(w);
    }
  }
  return out;
}

std::vector<MarginAdvice> margin_advice(const std::optional<MarginAnalysis>& a, ControllerType type, const Gains& si,
                                        const MarginSearch& search) {
  return a ? margin_advice(*a, type, si, search) : std::vector<MarginAdvice>{};
}

std::vector<std::string> margin_advice_lines(const std::optional<MarginAnalysis>& a,
                                             const std::vector<MarginAdvice>& advice) {
  std::vector<std::string> lines;
  if (!a || a->holds) return lines;
  if (advice.empty()) {
    lines.push_back(fmt::format("  advice: no scale of (13)-(14) in [{:g}, {:g}] (nor of phi) meets the targets",
                                kLowestScale, kHighestScale));
    return lines;
  }
  for (const MarginAdvice& v : advice) {
    const MarginAnalysis& c = v.check;
    lines.push_back(fmt::format("  advice: {} -> worst PM {:.1f} deg, GM {:.2f} dB, M_s {:.3f}, delay margin {:.2f} "
                                "periods: targets met (checked; re-certify (15)-(17))",
                                v.change, c.worst_pm_deg, c.worst_gm_db, c.worst_ms, c.worst_delay_margin_periods));
  }
  return lines;
}

// ---- (15)-(17)

namespace {

// "(15) short by 0.3754 N m: dominant term alpha_traj beta_2 = 2.14 N m (57 % of the right side)".
std::string dominant_text(const InequalityCheck& c) {
  const auto top = std::max_element(c.terms.begin(), c.terms.end(),
                                    [](const auto& x, const auto& y) { return x.second < y.second; });
  return fmt::format("({}) short by {:.4g} {}: dominant term {} = {:.4g} {} ({:.0f} % of the right side {:.4g})",
                     c.id, -c.margin, c.unit, top->first, top->second, c.unit,
                     c.rhs != 0 ? 100.0 * top->second / c.rhs : 0.0, c.rhs);
}

// The bounds and alpha_traj with the trajectory resampled at a_max x f (V_m scaled when it came from the trajectory).
std::array<double, 3> margins_at_a_max(const ProblemSetup& setup, const Gains& g, const TheoremBounds& b, double f) {
  TrajectorySpec spec = setup.problem.trajectory;
  spec.a_max *= f;
  const Trajectory traj(setup.model, spec, setup.problem.period());
  TheoremBounds nb = b;
  if (b.V_m.source == "estimated" && b.max_qdot_d > 0) {
    double peak = 0;
    for (std::size_t k = 0; k < traj.size(); ++k) peak = std::max(peak, traj[k].qdot.norm());
    nb.V_m.value = b.V_m.value * peak / b.max_qdot_d;
    if (b.mu.source == "estimated") nb.mu.value = b.mu.value * peak / b.max_qdot_d;  // mu = K_c V_m
  }
  return theorem_margins(g, nb, alpha_traj(traj, g.lambda));
}

TheoremKnob knob(std::string name, const std::array<double, 3>& m, double before) {
  TheoremKnob k;
  k.knob = std::move(name);
  k.margins = m;
  k.margin_15 = m[0];
  k.text = fmt::format("{}: (15) margin {:+.4g} -> {:+.4g} N m{}; (16) {:+.4g}, (17) {:+.4g}", k.knob, before, m[0],
                       m[0] > 0 ? " (holds)" : "", m[1], m[2]);
  return k;
}

// The largest a_max factor in (0, 1] with which (15) holds, by bisection; none when even a 1 % a_max does not.
std::optional<double> a_max_factor_meeting_15(const ProblemSetup& setup, const Gains& g, const TheoremBounds& b) {
  double lo = 0.01, hi = 1.0;
  if (!(margins_at_a_max(setup, g, b, lo)[0] > 0)) return std::nullopt;
  for (int i = 0; i < 30 && hi - lo > 1e-4; ++i) {
    const double mid = 0.5 * (lo + hi);
    (margins_at_a_max(setup, g, b, mid)[0] > 0 ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace

TheoremAdvice theorem_advice(const ProblemSetup& setup, const Gains& g, const Certificate& c, const TheoremBounds& b) {
  TheoremAdvice adv;
  for (const InequalityCheck& q : c.inequalities)
    if (q.checkable && !q.holds && !q.terms.empty()) adv.dominant.push_back(dominant_text(q));
  const InequalityCheck& c15 = c.inequalities[0];
  const double limit = setup.problem.plant.loop.torque_limit;
  if (!c15.holds && c15.rhs >= limit) {
    adv.h_above_limit = true;
    adv.h_limit_text = fmt::format("(15) needs H > {:.4g} N m, at or above the torque limit {:.4g} N m: no gain "
                                   "change of H alone can meet it; lower its right side",
                                   c15.rhs, limit);
  }
  if (!c15.checkable || c15.holds) return adv;
  const double a_max = setup.problem.trajectory.a_max;
  adv.knobs.push_back(knob(fmt::format("a_max x 0.8 ({:.4g} m/s^2)", 0.8 * a_max),
                           margins_at_a_max(setup, g, b, 0.8), c15.margin));
  Gains lg = g;
  lg.lambda *= 0.5;
  adv.knobs.push_back(knob(fmt::format("lambda x 0.5 ({:.4g} 1/s)", lg.lambda),
                           theorem_margins(lg, b, alpha_traj(setup.trajectory, lg.lambda)), c15.margin));
  if (const auto f = a_max_factor_meeting_15(setup, g, b)) {
    adv.a_max_meeting_15 = *f * a_max;
    adv.knobs.push_back(knob(fmt::format("a_max x {:.3g} ({:.4g} m/s^2, the largest that meets (15))", *f, *f * a_max),
                             margins_at_a_max(setup, g, b, *f), c15.margin));
  }
  return adv;
}

std::vector<std::string> theorem_advice_lines(const TheoremAdvice& a) {
  std::vector<std::string> lines;
  for (const auto& d : a.dominant) lines.push_back("  dominant: " + d);
  if (a.h_above_limit) lines.push_back("  torque limit: " + a.h_limit_text);
  for (const auto& k : a.knobs) lines.push_back("  knob: " + k.text);
  return lines;
}

}  // namespace deltatune
