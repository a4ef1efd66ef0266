#include <deltatune/sim/effective_law.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace deltatune {

const char* to_string(LawKind k) {
  switch (k) {
    case LawKind::linear_pd: return "linear_pd";
    case LawKind::pd_smc: return "pd_smc";
    case LawKind::npd: return "npd";
    case LawKind::npd_smc: return "npd_smc";
  }
  return "?";
}

namespace {

// One gain function's parameters by name, (13) or (14).
struct GainFunction {
  double K0, kmin, kmax, alpha, delta;
  const char *K0_name, *kmin_name, *kmax_name, *alpha_name, *delta_name;
};

GainFunction proportional(const Gains& g) {
  return {g.K_p0, g.K_pmin, g.K_pmax, g.alpha_1, g.delta_1, "K_p0", "K_pmin", "K_pmax", "alpha_1", "delta_1"};
}
GainFunction derivative(const Gains& g) {
  return {g.K_d0, g.K_dmin, g.K_dmax, g.alpha_2, g.delta_2, "K_d0", "K_dmin", "K_dmax", "alpha_2", "delta_2"};
}

double unclamped(const GainFunction& f, double x) { return f.K0 * std::pow(std::max(x, f.delta), f.alpha - 1.0); }

// The value of each region (power: at the extremes met there) and the constant, if the function took one value.
GainFunctionUse use_of(const GainFunction& f, const std::array<std::size_t, 4>& n, std::size_t samples,
                       double power_lo, double power_hi, std::string* formula) {
  GainFunctionUse u;
  if (samples == 0) return u;
  std::vector<double> values;
  for (int i = 0; i < 4; ++i) u.share[i] = static_cast<double>(n[i]) / static_cast<double>(samples);
  u.clamped = u.share[0] + u.share[1];
  const auto at = [&](GainRegion r) { return n[static_cast<int>(r)] > 0; };
  if (at(GainRegion::at_min)) values.push_back(f.kmin);
  if (at(GainRegion::at_max)) values.push_back(f.kmax);
  if (at(GainRegion::floor)) values.push_back(f.K0 * std::pow(f.delta, f.alpha - 1.0));
  if (at(GainRegion::power)) {
    const bool flat = f.alpha == 1.0;
    values.push_back(flat ? f.K0 : std::clamp(unclamped(f, power_lo), f.kmin, f.kmax));
    values.push_back(flat ? f.K0 : std::clamp(unclamped(f, power_hi), f.kmin, f.kmax));
  }
  u.lo = *std::min_element(values.begin(), values.end());
  u.hi = *std::max_element(values.begin(), values.end());
  if (u.lo == u.hi) {
    u.constant = u.lo;
    *formula = at(GainRegion::at_max)   ? f.kmax_name
               : at(GainRegion::at_min) ? f.kmin_name
               : at(GainRegion::floor)  ? fmt::format("{} {}^({} - 1)", f.K0_name, f.delta_name, f.alpha_name)
                                        : f.K0_name;
  }
  return u;
}

// The gain function's parameters whose value entered no torque.
void add_inert(const GainFunction& f, const std::array<std::size_t, 4>& n, std::vector<std::string>& inert) {
  const auto none = [&](GainRegion r) { return n[static_cast<int>(r)] == 0; };
  const bool shaped = !none(GainRegion::floor) || !none(GainRegion::power);
  if (!shaped) inert.push_back(f.K0_name);
  if (none(GainRegion::at_min)) inert.push_back(f.kmin_name);
  if (none(GainRegion::at_max)) inert.push_back(f.kmax_name);
  if (!shaped) inert.push_back(f.alpha_name);
  if (none(GainRegion::floor)) inert.push_back(f.delta_name);
}

// PD and PD-SMC: K_p0 and K_d0 at every sample.
GainFunctionUse fixed_use(double k, std::size_t samples) {
  GainFunctionUse u;
  if (samples == 0) return u;
  u.share[static_cast<int>(GainRegion::power)] = 1.0;
  u.constant = u.lo = u.hi = k;
  return u;
}

}  // namespace

EffectiveLaw effective_law(ControllerType type, const Gains& g, const LawCounts& c,
                           std::vector<std::string> scenarios) {
  EffectiveLaw law;
  law.controller = type;
  law.scenarios = std::move(scenarios);
  law.counts = c;
  const bool nonlinear = type == ControllerType::npd || type == ControllerType::npdsmc;
  const bool smc = type == ControllerType::pdsmc || type == ControllerType::npdsmc;
  law.switching = smc && g.H > 0;
  law.boundary_layer = law.switching && g.switching == Switching::sat;
  law.phi = g.phi;
  const double n = static_cast<double>(c.samples);
  law.s_inside = c.samples > 0 ? static_cast<double>(c.s_inside) / n : 0.0;
  law.saturated = c.steps > 0 ? static_cast<double>(c.saturated_steps) / static_cast<double>(c.steps) : 0.0;
  std::string kp_f = "K_p0", kd_f = "K_d0";
  if (nonlinear) {
    law.kp = use_of(proportional(g), c.kp, c.samples, c.power_e_lo, c.power_e_hi, &kp_f);
    law.kd = use_of(derivative(g), c.kd, c.samples, c.power_ed_lo, c.power_ed_hi, &kd_f);
    add_inert(proportional(g), c.kp, law.inert);
    add_inert(derivative(g), c.kd, law.inert);
  } else {
    law.kp = fixed_use(g.K_p0, c.samples);
    law.kd = fixed_use(g.K_d0, c.samples);
    for (const char* p : {"K_pmin", "K_pmax", "alpha_1", "delta_1", "K_dmin", "K_dmax", "alpha_2", "delta_2"})
      law.inert.push_back(p);
  }
  if (!law.switching) {
    for (const char* p : {"H", "lambda"}) law.inert.push_back(p);
  }
  if (!law.boundary_layer) law.inert.push_back("phi");
  const bool constant = law.kp.constant && law.kd.constant;
  const bool linear_switching = law.boundary_layer && c.samples > 0 && c.s_inside == c.samples;
  if (constant && (!law.switching || linear_switching)) {
    law.kind = LawKind::linear_pd;
    law.k_p = *law.kp.constant + (law.switching ? g.H * g.lambda / g.phi : 0.0);
    law.k_d = *law.kd.constant + (law.switching ? g.H / g.phi : 0.0);
    law.k_p_formula = kp_f + (law.switching ? " + H lambda/phi" : "");
    law.k_d_formula = kd_f + (law.switching ? " + H/phi" : "");
  } else if (constant) {
    law.kind = LawKind::pd_smc;
    law.k_p = *law.kp.constant;
    law.k_d = *law.kd.constant;
    law.k_p_formula = kp_f;
    law.k_d_formula = kd_f;
  } else {
    law.kind = law.switching ? LawKind::npd_smc : LawKind::npd;
  }
  return law;
}

EffectiveLaw effective_law(const ProblemSetup& setup, ControllerType type, const Gains& g, const Feedforward& ff,
                           const std::vector<std::string>& names) {
  SimOptions so = setup.problem.sim;
  so.feedforward = ff;
  so.record_trace = false;
  so.compute_disturbance = false;  // d(t) is not fed back: the runs are the same without it
  LawCounts total;
  std::vector<std::string> ran;
  const auto run = [&](const Scenario& sc) {
    (void)simulate_tallied(setup.model, setup.trajectory, type, g, sc, so, total);
    ran.push_back(sc.name);
  };
  if (names.empty()) {
    for (const Scenario& sc : setup.problem.scenarios)
      if (!sc.sampled) run(sc);
  } else {
    for (const std::string& name : names) run(setup.problem.scenario(name));
  }
  return effective_law(type, g, total, std::move(ran));
}

namespace {

std::string pct(double share) { return fmt::format("{:.1f}%", 100.0 * share); }

std::string regions_text(const GainFunctionUse& u, const char* kmin, const char* kmax) {
  return fmt::format("on a clamp {} ({} {}, {} {}; floor {}, power {})", pct(u.clamped), kmin, pct(u.share[0]), kmax,
                     pct(u.share[1]), pct(u.share[2]), pct(u.share[3]));
}

std::string what_it_acts_as(const EffectiveLaw& l) {
  const auto gains = [&] {
    return fmt::format("k_p = {} = {:.5g} N m/rad, k_d = {} = {:.5g} N m s/rad", l.k_p_formula, *l.k_p,
                       l.k_d_formula, *l.k_d);
  };
  switch (l.kind) {
    case LawKind::linear_pd:
      return "acts as a linear PD: " + gains();
    case LawKind::pd_smc:
      return fmt::format("acts as PD-SMC: {}, the switching term H {} acting on {} of the samples", gains(),
                         l.boundary_layer ? "sat(s/phi)" : "sgn(s)",
                         pct(l.boundary_layer ? 1.0 - l.s_inside : 1.0));
    case LawKind::npd:
    case LawKind::npd_smc:
      return fmt::format("acts as {}: k_p from {:.5g} to {:.5g} N m/rad, k_d from {:.5g} to {:.5g} N m s/rad",
                         l.kind == LawKind::npd ? "NPD (nonlinear gains)" : "NPD-SMC (nonlinear gains)", l.kp.lo,
                         l.kp.hi, l.kd.lo, l.kd.hi);
  }
  return "?";
}

}  // namespace

std::vector<std::string> effective_law_lines(const EffectiveLaw& l) {
  std::vector<std::string> lines;
  const LawCounts& c = l.counts;
  std::string runs;
  for (const auto& s : l.scenarios) runs += (runs.empty() ? "" : ", ") + s;
  const bool shaped = l.controller == ControllerType::npd || l.controller == ControllerType::npdsmc;
  std::string shares = shaped ? fmt::format("k_p {}; k_d {}", regions_text(l.kp, "K_pmin", "K_pmax"),
                                            regions_text(l.kd, "K_dmin", "K_dmax"))
                              : std::string("k_p = K_p0, k_d = K_d0 (the law has no gain functions)");
  if (l.boundary_layer)
    shares += fmt::format("; |s| inside phi = {:.4g} rad/s {} (max |s| {:.4g} rad/s)", l.phi, pct(l.s_inside),
                          c.max_abs_s);
  lines.push_back(
      fmt::format("Effective law along {} run(s) ({}; {} control steps):", l.scenarios.size(), runs, c.steps));
  lines.push_back(fmt::format("  {}; torque limit on {} of steps", shares, pct(l.saturated)));
  std::string inert;
  for (const auto& p : l.inert) inert += (inert.empty() ? "" : ", ") + p;
  lines.push_back(fmt::format("  {}; inert along these runs: {}", what_it_acts_as(l), inert.empty() ? "none" : inert));
  return lines;
}

}  // namespace deltatune
