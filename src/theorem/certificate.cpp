// The inequalities (15)-(17) with their terms, margins and single-gain fixes (docs/design.md §8).
#include <deltatune/theorem/certificate.hpp>

#include "../sim/spread_simulations.hpp"
#include "evidence_codec.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>

namespace deltatune {

namespace {

constexpr const char* kUnitH = "N m";
constexpr const char* kUnitKp = "N m/rad";
constexpr const char* kUnitKd = "N m s/rad";
constexpr const char* kUnitLambda = "1/s";

double relative_margin(double lhs, double rhs) {
  const double m = lhs - rhs;
  if (rhs > 0) return m / rhs;
  if (lhs != 0) return m / std::abs(lhs);
  return 0.0;
}

GainChange change(const char* gain, const char* rel, double threshold, double current, const char* unit, bool valid,
                  std::string note) {
  GainChange c;
  c.gain = gain;
  c.relation = rel;
  c.threshold = threshold;
  c.current = current;
  c.unit = unit;
  c.relative_change = current != 0 ? std::abs(threshold - current) / std::abs(current) : 1.0;
  c.valid_alone = valid;
  c.note = std::move(note);
  return c;
}

std::string change_text(const GainChange& c) {
  const double pct = 100.0 * (c.threshold - c.current) / (c.current != 0 ? std::abs(c.current) : 1.0);
  std::string s = fmt::format("{} {} {:.6g} {} (now {:.6g} {}{})", c.gain, c.relation, c.threshold, c.unit, c.current,
                              c.unit, c.current != 0 ? fmt::format(", {:+.3g} %", pct) : std::string());
  if (!c.note.empty()) s += "; " + c.note;
  return s;
}

// (15) without l_d: how much l_d it tolerates, or the H it needs even with l_d = 0. Values SI divided by
// torque_scale, in torque_unit (the SI text with 1 and "N m").
std::string ld_unknown_suggestion(double margin, double rhs, double H, double torque_scale,
                                  const std::string& torque_unit) {
  if (margin > 0)
    return fmt::format("l_d unknown: give --ld or a bounds file with l_d; (15) holds for any l_d < {:.6g} N m", margin);
  return fmt::format(
      "l_d unknown: give --ld or a bounds file with l_d; even with l_d = 0 it needs H > {:.6g} {} (now {:.6g} {})",
      rhs / torque_scale, torque_unit, H / torque_scale, torque_unit);
}

void finish(InequalityCheck& c) {
  c.rhs = 0;
  for (const auto& t : c.terms) c.rhs += t.second;
  c.margin = c.lhs - c.rhs;
  c.relative_margin = relative_margin(c.lhs, c.rhs);
  c.holds = c.checkable && c.margin > 0;
}

void order_changes(InequalityCheck& c) {
  std::stable_sort(c.changes.begin(), c.changes.end(), [](const GainChange& a, const GainChange& b) {
    if (a.valid_alone != b.valid_alone) return a.valid_alone;
    return a.relative_change < b.relative_change;
  });
  if (!c.holds && !c.changes.empty() && c.suggestion.empty()) c.suggestion = change_text(c.changes.front());
}

}  // namespace

std::array<double, 3> theorem_margins(const Gains& g, const TheoremBounds& b, double alpha) {
  const double lam = g.lambda, mu = b.mu.value, b2 = b.beta_2.value, Vm = b.V_m.value;
  const double ld = b.l_d ? b.l_d->value : 0.0;
  const double r15 = alpha * b2 + b.K_c.value * Vm * Vm + lam * b2 * Vm + b.K_G.value + ld;
  const double r16 = 2 * lam * mu + 2 * lam * lam * mu + lam * g.K_dmax;
  const double r17 = 2 * lam * mu + 2 * mu + lam * g.K_dmax;
  return {g.H - r15, 2 * lam * g.K_pmin - r16, 2 * g.K_dmin - r17};
}

Certificate check_theorem(const Gains& g, const TheoremBounds& b, double alpha) {
  Certificate cert;
  cert.alpha_traj = alpha;
  cert.gains_si = g;
  const double lam = g.lambda, mu = b.mu.value, b2 = b.beta_2.value, Vm = b.V_m.value, Kc = b.K_c.value;

  // (15) H > alpha beta_2 + K_c V_m^2 + lambda beta_2 V_m + K_G + l_d, from (25): the coefficient of ||s||.
  InequalityCheck& c15 = cert.inequalities[0];
  c15.id = "15";
  c15.expression = "H > alpha_traj beta_2 + K_c V_m^2 + lambda beta_2 V_m + K_G + l_d";
  c15.unit = kUnitH;
  c15.lhs_name = "H";
  c15.lhs = g.H;
  c15.terms = {{"alpha_traj beta_2", alpha * b2}, {"K_c V_m^2", Kc * Vm * Vm}, {"lambda beta_2 V_m", lam * b2 * Vm},
               {"K_G", b.K_G.value}};
  c15.checkable = b.l_d.has_value();
  if (b.l_d) c15.terms.emplace_back("l_d", b.l_d->value);
  finish(c15);
  if (!c15.checkable) {
    c15.suggestion = ld_unknown_suggestion(c15.margin, c15.rhs, g.H, 1.0, kUnitH);
    cert.notes.push_back("l_d (Assumption 2) is unknown, so (15) cannot be checked and counts as failing");
  }
  if (!c15.holds)
    c15.changes.push_back(change("H", ">", c15.rhs, g.H, kUnitH, true, c15.checkable ? "" : "without l_d"));
  order_changes(c15);

  // (16) 2 lambda K_pmin > 2 lambda mu + 2 lambda^2 mu + lambda K_dmax, from (29): the coefficient of ||q~||^2.
  InequalityCheck& c16 = cert.inequalities[1];
  c16.id = "16";
  c16.expression = "2 lambda K_pmin > 2 lambda mu + 2 lambda^2 mu + lambda K_dmax";
  c16.unit = "N m/(rad s)";
  c16.lhs_name = "2 lambda K_pmin";
  c16.lhs = 2 * lam * g.K_pmin;
  c16.terms = {{"2 lambda mu", 2 * lam * mu}, {"2 lambda^2 mu", 2 * lam * lam * mu}, {"lambda K_dmax", lam * g.K_dmax}};
  finish(c16);
  if (!c16.holds && lam > 0) {
    // Divided by lambda > 0: K_pmin > mu (1 + lambda) + K_dmax / 2.
    const double kp = mu * (1 + lam) + 0.5 * g.K_dmax;
    c16.changes.push_back(
        change("K_pmin", ">", kp, g.K_pmin, kUnitKp, kp < g.K_pmax,
               kp < g.K_pmax ? "" : fmt::format("also needs K_pmax >= K_pmin (now {:.6g} N m/rad)", g.K_pmax)));
    const double kd = 2 * (g.K_pmin - mu * (1 + lam));
    if (kd > 0)
      c16.changes.push_back(
          change("K_dmax", "<", kd, g.K_dmax, kUnitKd, kd > g.K_dmin,
                 kd > g.K_dmin ? "also relaxes (17)"
                               : fmt::format("below K_dmin = {:.6g} N m s/rad: K_dmin must drop too", g.K_dmin)));
    if (mu > 0) {
      const double l = (g.K_pmin - mu - 0.5 * g.K_dmax) / mu;
      if (l > 0)
        c16.changes.push_back(change("lambda", "<", l, lam, kUnitLambda, true,
                                     "lambda also changes (15) (alpha_traj, lambda beta_2 V_m) and (17): recheck"));
    }
  }
  order_changes(c16);

  // (17) 2 K_dmin > 2 lambda mu + 2 mu + lambda K_dmax, from (29): the coefficient of ||q~'||^2.
  InequalityCheck& c17 = cert.inequalities[2];
  c17.id = "17";
  c17.expression = "2 K_dmin > 2 lambda mu + 2 mu + lambda K_dmax";
  c17.unit = "N m s/rad";
  c17.lhs_name = "2 K_dmin";
  c17.lhs = 2 * g.K_dmin;
  c17.terms = {{"2 lambda mu", 2 * lam * mu}, {"2 mu", 2 * mu}, {"lambda K_dmax", lam * g.K_dmax}};
  finish(c17);
  if (!c17.holds) {
    const double kdmin = mu * (1 + lam) + 0.5 * lam * g.K_dmax;
    c17.changes.push_back(change(
        "K_dmin", ">", kdmin, g.K_dmin, kUnitKd, kdmin < g.K_dmax,
        kdmin < g.K_dmax
            ? ""
            : fmt::format("above K_dmax = {:.6g} N m s/rad; with K_dmin = K_dmax = k, (17) needs k (2 - lambda) > "
                          "2 mu (1 + lambda)",
                          g.K_dmax)));
    if (lam > 0) {
      const double kdmax = (2 * g.K_dmin - 2 * mu * (1 + lam)) / lam;
      if (kdmax > 0)
        c17.changes.push_back(
            change("K_dmax", "<", kdmax, g.K_dmax, kUnitKd, kdmax > g.K_dmin,
                   kdmax > g.K_dmin ? "also relaxes (16)"
                                    : fmt::format("below K_dmin = {:.6g} N m s/rad: K_dmin must drop too", g.K_dmin)));
    }
    const double den = 2 * mu + g.K_dmax;
    if (den > 0) {
      const double l = (2 * g.K_dmin - 2 * mu) / den;
      if (l > 0)
        c17.changes.push_back(change("lambda", "<", l, lam, kUnitLambda, true,
                                     "lambda also changes (15) (alpha_traj, lambda beta_2 V_m) and (16): recheck"));
    }
  }
  order_changes(c17);

  cert.holds = c15.holds && c16.holds && c17.holds;
  if (g.switching == Switching::sat)
    cert.notes.push_back(fmt::format(
        "boundary layer phi = {:.6g} rad/s (Remark 5): the theorem then only gives |s| of order phi", g.phi));
  return cert;
}

void express_changes_in(Certificate& cert, const GainUnits& u) {
  const std::string torque = u.torque, kp = u.torque + "/" + u.position, kd = u.torque + "/" + u.velocity;
  for (InequalityCheck& c : cert.inequalities) {
    const bool derived = !c.changes.empty() && c.suggestion == change_text(c.changes.front());
    for (GainChange& g : c.changes) {
      double scale = 1.0;  // SI = scale * file value (docs/design.md §5)
      if (g.gain == "H") scale = u.torque_scale, g.unit = torque;
      else if (g.gain == "K_pmin" || g.gain == "K_pmax") scale = u.torque_scale * u.position_scale, g.unit = kp;
      else if (g.gain == "K_dmin" || g.gain == "K_dmax") scale = u.torque_scale * u.velocity_scale, g.unit = kd;
      g.threshold /= scale;
      g.current /= scale;
    }
    if (derived) c.suggestion = change_text(c.changes.front());
    else if (c.id == "15" && !c.checkable)
      c.suggestion = ld_unknown_suggestion(c.margin, c.rhs, c.lhs, u.torque_scale, torque);
  }
}

Gains theorem_gains(ControllerType type, const Gains& si) {
  Gains g = si;
  if (type == ControllerType::pdsmc || type == ControllerType::pd) {
    g.K_pmin = g.K_pmax = si.K_p0;
    g.K_dmin = g.K_dmax = si.K_d0;
    g.alpha_1 = g.alpha_2 = 1.0;
  }
  if (type == ControllerType::npd || type == ControllerType::pd) g.H = 0.0;
  return g;
}

std::vector<std::string> standard_notes(const Gains& si, double period_s) {
  std::vector<std::string> n;
  if (si.switching == Switching::sgn)
    n.push_back(
        fmt::format("The theorem is for continuous time and sgn. The controller runs at {:.3g} ms with a zero-order "
                    "hold, so sgn(s) "
                    "chatters and the guarantee only bounds the error near zero, not its exact convergence.",
                    1e3 * period_s));
  else
    n.push_back(fmt::format(
        "The theorem is for continuous time and sgn; these gains switch with sat(s / phi), phi = {:.6g} rad/s, which "
        "does not chatter but gives up exact convergence inside the boundary layer. The controller runs at {:.3g} ms "
        "with a zero-order hold, so the guarantee only bounds the error near zero.",
        si.phi, 1e3 * period_s));
  n.push_back(
      "The proof needs ||qdot|| <= V_m (Assumption 1) and ||d|| <= l_d (Assumption 2) along the whole motion, "
      "and q inside the region the bounds were estimated over; --simulate checks all three along the simulated runs.");
  n.push_back(
      "(16) and (17) come from Young's inequality (28) with weight 1, which adds terms of different units: they hold "
      "as SI numbers (seconds) and would change with the time unit.");
  n.push_back("Region bounds are maxima found by dense sampling plus local refinement: lower estimates of the true "
              "extrema (use --safety for a margin).");
  return n;
}

double kp_integral(const Gains& g, double e) {
  // int_0^|e| r k(r) dr with k(r) = clamp(K_p0 max(r, delta_1)^(alpha_1 - 1), K_pmin, K_pmax) (13); the
  // integrand sigma K_p(sigma) is odd, so the integral is even in e. Pieces between the breakpoints delta_1 and the
  // radii where K_p0 r^(alpha_1 - 1) crosses K_pmin or K_pmax are either constant (k (b^2 - a^2) / 2) or the power
  // law (K_p0 (b^(alpha+1) - a^(alpha+1)) / (alpha + 1)).
  const double E = std::abs(e);
  if (!(E > 0)) return 0.0;
  const double a1 = g.alpha_1, d1 = g.delta_1;
  double pts[5];
  int np = 0;
  pts[np++] = 0.0;
  if (d1 < E) pts[np++] = d1;
  if (a1 != 1.0 && g.K_p0 > 0) {
    for (double K : {g.K_pmin, g.K_pmax}) {
      if (!(K > 0)) continue;
      const double r = std::pow(K / g.K_p0, 1.0 / (a1 - 1.0));
      if (std::isfinite(r) && r > std::max(d1, 0.0) && r < E) pts[np++] = r;
    }
  }
  pts[np++] = E;
  for (int i = 1; i < np; ++i)  // insertion sort of at most 5 points
    for (int j = i; j > 0 && pts[j] < pts[j - 1]; --j) std::swap(pts[j], pts[j - 1]);
  auto k_of = [&](double r) { return std::clamp(g.K_p0 * std::pow(std::max(r, d1), a1 - 1.0), g.K_pmin, g.K_pmax); };
  double I = 0.0;
  for (int i = 0; i + 1 < np; ++i) {
    const double a = pts[i], b = pts[i + 1];
    if (!(b > a)) continue;
    const double m = 0.5 * (a + b);
    if (m <= d1) {
      I += k_of(m) * 0.5 * (b * b - a * a);
      continue;
    }
    const double raw = g.K_p0 * std::pow(m, a1 - 1.0);
    if (raw <= g.K_pmin || raw >= g.K_pmax) I += k_of(m) * 0.5 * (b * b - a * a);
    else I += g.K_p0 * (std::pow(b, a1 + 1.0) - std::pow(a, a1 + 1.0)) / (a1 + 1.0);
  }
  return I;
}

double lyapunov_V(const Mat3& M, const Vec3& s, const Gains& g, const Vec3& qt) {
  double V = 0.5 * s.dot(M * s);  // (18), first term
  for (int i = 0; i < 3; ++i) V += kp_integral(g, qt[i]);
  return V;
}

bool ScenarioEvidence::holds() const {
  return status == SimStatus::ok && assumption_1 && assumption_2.value_or(false);
}

bool SimulationEvidence::holds() const { return all_finished && assumption_1 && assumption_2.value_or(false); }

ScenarioEvidence evidence_from_trace(const DeltaModel& nominal, const Gains& g, const Trace& tr, double T,
                                     const TheoremBounds& b) {
  ScenarioEvidence ev;
  const std::size_t N = tr.t.size();
  ev.steps = static_cast<long>(N);
  if (N == 0) return ev;
  std::vector<double> V(N);
  DeltaData d;
  double se = 0;
  for (std::size_t k = 0; k < N; ++k) {
    const Vec3 qt = tr.q_d[k] - tr.q[k];
    const Vec3 s = (tr.qdot_d[k] - tr.qdot[k]) + g.lambda * qt;  // true state, not the measured one
    compute_dynamics(nominal, d, tr.q[k], Vec3::Zero());
    V[k] = lyapunov_V(d.M, s, g, qt);
    se += qt.squaredNorm();
    ev.max_q_tilde_inf = std::max(ev.max_q_tilde_inf, qt.cwiseAbs().maxCoeff());
    if (b.region == Region::box && b.box)
      ev.inside_region =
          ev.inside_region && (tr.q[k] - b.box->lo).minCoeff() >= 0 && (b.box->hi - tr.q[k]).minCoeff() >= 0;
    const double qn = tr.qdot[k].norm(), dn = tr.d[k].norm();
    if (qn > ev.max_qdot_norm) ev.max_qdot_norm = qn, ev.t_max_qdot = tr.t[k];
    if (dn > ev.max_d_norm) ev.max_d_norm = dn, ev.t_max_d = tr.t[k];
    ev.V_max = std::max(ev.V_max, V[k]);
    if (k + 1 == N) ev.final_joint_error_rad = qt.norm();
  }
  ev.rms_joint_error_rad = std::sqrt(se / static_cast<double>(N));
  ev.V_start = V.front();
  ev.V_end = V.back();
  // Vdot_k = (V_{k+1} - V_{k-1}) / (2 T). Differences below 1e-12 of |V| are rounding, not growth.
  long pos = 0, interior = 0;
  ev.max_vdot = -HUGE_VAL;
  for (std::size_t k = 1; k + 1 < N; ++k) {
    const double dV = V[k + 1] - V[k - 1];
    const double vdot = dV / (2.0 * T);
    ++interior;
    if (dV > 1e-12 * (std::abs(V[k + 1]) + std::abs(V[k - 1]))) ++pos;
    if (vdot > ev.max_vdot) ev.max_vdot = vdot, ev.t_max_vdot = tr.t[k];
  }
  if (interior == 0) ev.max_vdot = 0;
  ev.vdot_positive_fraction = interior > 0 ? static_cast<double>(pos) / static_cast<double>(interior) : 0.0;
  if (b.region == Region::tube) ev.inside_region = ev.max_q_tilde_inf <= b.tube_margin;
  ev.assumption_1 = ev.max_qdot_norm <= b.V_m.value;
  if (b.l_d) ev.assumption_2 = ev.max_d_norm <= b.l_d->value;
  return ev;
}

SimulationEvidence collect_evidence(const DeltaModel& nominal, const Trajectory& traj, ControllerType type,
                                    const Gains& si, const std::vector<Scenario>& scenarios, const TheoremBounds& b,
                                    SimOptions opt, const Cluster* cluster) {
  opt.record_trace = true;
  opt.compute_disturbance = true;
  const Gains tg = theorem_gains(type, si);
  detail::WorkerPool pool(1);
  detail::Fingerprint fp;
  for (int i = 0; i <= kPhiIndex; ++i) fp.add(gain_value(si, i));
  std::vector<detail::SimRun> sim_runs;
  for (const Scenario& sc : scenarios) sim_runs.push_back({&si, &sc});
  const detail::SimCall call{&nominal, &traj, type, &opt};
  const auto evidence = detail::spread_simulations<ScenarioEvidence>(
      cluster, pool, call, sim_runs,
      [&](std::size_t i, SimResult&& r) {
        const Scenario& sc = scenarios[i];
        ScenarioEvidence ev =
            r.trace ? evidence_from_trace(nominal, tg, *r.trace, sc.plant.loop.period, b) : ScenarioEvidence{};
        ev.scenario = sc.name;
        ev.sampled = sc.sampled;
        ev.status = r.status;
        ev.message = r.message;
        ev.rmse_m = r.metrics.rmse;
        ev.final_error_m = r.metrics.final_error;
        return ev;
      },
      fp.value());
  SimulationEvidence all;
  for (ScenarioEvidence ev : *evidence) {
    all.all_finished = all.all_finished && ev.status == SimStatus::ok;
    all.assumption_1 = all.assumption_1 && ev.assumption_1;
    all.inside_region = all.inside_region && ev.inside_region;
    if (ev.assumption_2) all.assumption_2 = all.assumption_2.value_or(true) && *ev.assumption_2;
    if (ev.max_qdot_norm >= all.max_qdot_norm)
      all.max_qdot_norm = ev.max_qdot_norm, all.max_qdot_scenario = ev.scenario;
    if (ev.max_d_norm >= all.max_d_norm) all.max_d_norm = ev.max_d_norm, all.max_d_scenario = ev.scenario;
    all.scenarios.push_back(std::move(ev));
  }
  return all;
}

}  // namespace deltatune
