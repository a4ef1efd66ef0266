// `bounds` and `certify`: the theorem's constants for a problem, and a gain set checked against (15)-(17)
// (docs/design.md §8, §11). Parsing, calling the theorem library, printing and exit codes only.
//
// Exit codes: 0 everything holds, 1 an inequality or (with --simulate) an assumption fails, 2 bad input.
// The --json schema is documented in include/deltatune/theorem/certificate.hpp.
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/falsify/sample_statistics.hpp>
#include <deltatune/theorem/certificate.hpp>

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <memory>

#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>

#include "cli_common.hpp"
#include "report_option.hpp"

namespace fs = std::filesystem;

namespace deltatune {
namespace {

struct TheoremArgs {
  std::string problem, gains, bounds, region = "tube", out, controller;
  double tube_margin = 0.05, velocity_margin = 1.2, safety = 1.0, ld = 0, vm = 0, lambda = 0;
  int samples = BoundsOptions{}.samples;
  bool simulate = false, json = false;
  std::string margins = "on";  // certify --margins on|off
  MarginTargets targets;       // --pm, --gm, --ms, --extra-delay
  CLI::Option *ld_opt = nullptr, *vm_opt = nullptr, *lambda_opt = nullptr;
  ReportFlag report;  // certify --report [DIR]
};

// Printing helpers: never print a non-finite number (the library should not produce one; say so if it does).
std::string num(double v, int prec = 6) {
  if (!std::isfinite(v)) return "(non-finite)";
  return fmt::format("{:.{}g}", v, prec);
}
std::string qtext(const Vec3& q) { return fmt::format("({:.4f}, {:.4f}, {:.4f}) rad", q[0], q[1], q[2]); }

BoundsOptions bounds_options(const TheoremArgs& a) {
  BoundsOptions o;
  try {
    o.region = parse_region(a.region);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--region: ") + e.what());
  }
  o.tube_margin = a.tube_margin;
  o.velocity_margin = a.velocity_margin;
  o.samples = a.samples;
  o.safety = a.safety;
  std::string err;
  if (!o.is_valid(&err)) {
    std::string key = err.substr(0, err.find(' '));
    std::string opt = "--" + key;
    for (char& c : opt) c = c == '_' ? '-' : c;
    throw InputError(fmt::format("{}: {}", opt, err));
  }
  return o;
}

/// Every SI gain within +-kMaxBoundValue: beyond, no Delta robot's torque limit is near, and the products of
/// (15)-(17) with the bounds (up to kMaxBoundValue too) would leave the range where the algebra is meaningful.
void check_gain_magnitudes(const GainsFile& gf) {
  for (int i = 0; i < 12; ++i) {
    const double v = gain_value(gf.si, i);
    if (std::abs(v) > kMaxBoundValue)
      throw InputError(fmt::format("{}: gains.{} = {:g} ({:g} {} SI, joint side): expected |{}| <= {:g} {} in SI units",
                                   gf.path, kGainNames[i], gain_value(gf.user, i), v, kGainUnits[i], kGainNames[i],
                                   kMaxBoundValue, kGainUnits[i]));
  }
}

/// --vm or --ld: a finite bound in [0, kMaxBoundValue] (the range a bounds file may give).
double checked_option_bound(const char* opt, double v, const char* unit) {
  if (!(std::isfinite(v) && v >= 0 && v <= kMaxBoundValue))
    throw InputError(fmt::format("{} {}: expected a bound >= 0 and <= {:g} {} (SI, joint side)", opt, v, kMaxBoundValue, unit));
  return v;
}

/// Assumption 1 (||qdot|| <= V_m) must hold along the reference itself, so a given V_m below max ||qdot_d|| is not a
/// bound of this motion (it would make (15) hold by algebra only). Names --vm or the bounds file's key.
void check_v_m_covers_reference(const TheoremBounds& b, const TheoremArgs& a, const std::optional<BoundsFile>& bf) {
  const std::string who = a.vm_opt && a.vm_opt->count() > 0 ? fmt::format("--vm {}", a.vm)
                                                             : fmt::format("{}: bounds.V_m.value {}", bf ? bf->path : "", b.V_m.raw);
  deltatune::check_v_m_covers_reference(b, who);
}

/// Estimates the bounds, then applies --bounds, --vm and --ld (in that order: explicit options win).
TheoremBounds build_bounds(const ProblemSetup& setup, const TheoremArgs& a, const BoundsOptions& o,
                           const std::optional<BoundsFile>& bf) {
  TheoremBounds b;
  try {
    b = estimate_bounds(setup.model, setup.trajectory, o, setup.problem.joint_box);
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    if (m.rfind("tube_margin:", 0) == 0)
      throw InputError(fmt::format("{}: --tube-margin {}: {}", setup.problem.path, a.tube_margin, m.substr(13)));
    throw InputError(fmt::format("{}: {}", setup.problem.path, m));
  }
  if (bf) apply_bounds_file(b, *bf);
  try {
    if (a.vm_opt && a.vm_opt->count() > 0) give_bound(b, "V_m", checked_option_bound("--vm", a.vm, "rad/s"), "--vm");
    if (a.ld_opt && a.ld_opt->count() > 0) {
      if (b.l_d && bf && bf->get("l_d")) b.notes.push_back(fmt::format("--ld overrides l_d of {}", bf->path));
      give_bound(b, "l_d", checked_option_bound("--ld", a.ld, "N m"), "--ld");
    }
  } catch (const std::invalid_argument& e) {
    throw InputError(e.what());
  }
  check_v_m_covers_reference(b, a, bf);
  return b;
}

json bound_json(const BoundEstimate& e) {
  return json{{"value", jnum(e.value)},   {"unit", e.unit},     {"source", e.source},
              {"method", e.method},       {"samples", e.samples}, {"safety", jnum(e.safety)},
              {"raw", jnum(e.raw)},
              {"argmax_q", e.has_argmax ? vec_json(e.argmax_q) : json(nullptr)},
              {"argmax_t", e.has_argmax && e.argmax_t >= 0 ? json(e.argmax_t) : json(nullptr)}};
}

json bounds_json(const TheoremBounds& b, std::optional<double> alpha, double alpha_t, std::optional<double> lambda) {
  json j;
  j["beta_1"] = bound_json(b.beta_1);
  j["beta_2"] = bound_json(b.beta_2);
  j["K_c"] = bound_json(b.K_c);
  j["K_G"] = bound_json(b.K_G);
  j["V_m"] = bound_json(b.V_m);
  j["mu"] = bound_json(b.mu);
  j["l_d"] = b.l_d ? bound_json(*b.l_d) : json(nullptr);
  if (alpha)
    j["alpha_traj"] = json{{"value", jnum(*alpha)}, {"unit", "rad/s^2"}, {"source", "estimated"},
                           {"method", fmt::format("max ||qddot_d + lambda qdot_d|| over the trajectory samples, lambda = {} 1/s",
                                                  num(*lambda))},
                           {"lambda", jnum(*lambda)}, {"safety", 1.0}, {"argmax_t", alpha_t}};
  else
    j["alpha_traj"] = nullptr;
  return j;
}

json region_json(const TheoremBounds& b) {
  return json{{"kind", to_string(b.region)},
              {"tube_margin_rad", b.region == Region::tube ? json(b.tube_margin) : json(nullptr)},
              {"box_lo_rad", b.box ? vec_json(b.box->lo) : json(nullptr)},
              {"box_hi_rad", b.box ? vec_json(b.box->hi) : json(nullptr)},
              {"joint_lo_rad", vec_json(b.region_lo)},
              {"joint_hi_rad", vec_json(b.region_hi)}};
}

std::string region_text(const TheoremBounds& b) {
  if (b.region == Region::tube)
    return fmt::format("tube around q_d(t), margin {} rad (inf-norm); joints span {} to {}", num(b.tube_margin),
                       qtext(b.region_lo), qtext(b.region_hi));
  return fmt::format("joint box region.box from {} to {}", qtext(b.box->lo), qtext(b.box->hi));
}

void print_bounds(const TheoremBounds& b, std::optional<double> alpha, double alpha_t, std::optional<double> lambda) {
  fmt::print("Region: {}\n", region_text(b));
  fmt::print("Bounds (SI, joint side). Safety factor {} multiplies every upper bound and divides beta_1; not alpha_traj.\n",
             num(b.safety));
  fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  {}\n", "bound", "value", "unit", "source", "safety", "where found / how");
  for_each_bound(b, [](const char* name, const BoundEstimate* e) {
    if (!e) {
      fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  not estimable from the model: {}\n", name, "unknown", "N m", "-", "-",
                 kUnknownLdHint);
      return;
    }
    std::string where;
    if (e->has_argmax) {
      where = fmt::format("q = {}", qtext(e->argmax_q));
      if (e->argmax_t >= 0) where += fmt::format(", t = {:.3f} s", e->argmax_t);
    }
    fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  {}\n", name, num(e->value), e->unit, e->source, num(e->safety, 3), where);
    fmt::print("  {:<10} {:>13}  {}{}\n", "", "", e->method, e->samples > 0 ? fmt::format(" [{} evaluations]", e->samples) : "");
  });
  if (alpha)
    fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  max ||qddot_d + lambda qdot_d|| over the trajectory samples, "
               "lambda = {} 1/s, t = {:.3f} s\n",
               "alpha_traj", num(*alpha), "rad/s^2", "estimated", "1", num(*lambda), alpha_t);
  else
    fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  depends on lambda: give --gains FILE or --lambda VALUE\n", "alpha_traj",
               "n/a", "rad/s^2", "-", "-");
  for (const auto& n : b.notes) fmt::print("  note: {}\n", n);
}

void print_gains(const Gains& g, const GainsFile& gf, ControllerType type, const Gains& tg) {
  fmt::print("Gains {} (controller {}, file units position {} / velocity {} / torque {}), converted to SI joint side:\n",
             gf.path, to_string(type), gf.units.position, gf.units.velocity, gf.units.torque);
  for (int i = 0; i < 12; ++i)
    fmt::print("  {:<8} {:>12} {:<26}{}", kGainNames[i], num(gain_value(g, i)), kGainUnits[i], i % 3 == 2 ? "\n" : "");
  fmt::print("  switching {}{}\n", g.switching == Switching::sat ? "sat" : "sgn",
             g.switching == Switching::sat ? fmt::format(", boundary layer phi = {} rad/s", num(g.phi)) : "");
  if (type != ControllerType::npdsmc)
    fmt::print("  The theorem is stated for NPD-SMC; for {} it sees K_pmin = K_pmax = {} N m/rad, K_dmin = K_dmax = {} N m s/rad, "
               "H = {} N m.\n",
               to_string(type), num(tg.K_pmin), num(tg.K_dmin), num(tg.H));
}

void print_inequality(const InequalityCheck& c) {
  fmt::print("({}) {}    [{}]\n", c.id, c.expression, c.unit);
  fmt::print("     left   {:<20} {:>14}\n", c.lhs_name, num(c.lhs));
  bool first = true;
  for (const auto& [name, v] : c.terms) {
    fmt::print("     {:<6} {:<20} {:>14}\n", first ? "right" : "", name, num(v));
    first = false;
  }
  fmt::print("     {:<6} {:<20} {:>14}{}\n", "", "= right side", num(c.rhs), c.checkable ? "" : "   (without l_d: unknown)");
  const char* verdict = c.holds ? "HOLDS" : (c.checkable ? "FAILS" : "NOT CHECKABLE");
  fmt::print("     margin {} {} ({:+.3g} % of the right side)   {}\n", num(c.margin), c.unit, 100.0 * c.relative_margin,
             verdict);
  if (!c.holds) {
    if (!c.suggestion.empty()) fmt::print("     fix:   {}\n", c.suggestion);
    for (std::size_t i = 1; i < c.changes.size(); ++i) {
      const GainChange& g = c.changes[i];
      fmt::print("     or:    {} {} {} {} (now {} {}){}{}\n", g.gain, g.relation, num(g.threshold), g.unit, num(g.current),
                 g.unit, g.valid_alone ? "" : " [not valid alone]", g.note.empty() ? "" : "; " + g.note);
    }
  }
}

json inequality_json(const InequalityCheck& c) {
  json terms = json::array();
  for (const auto& [n, v] : c.terms) terms.push_back({{"name", n}, {"value", jnum(v)}});
  json ch = json::array();
  for (const auto& g : c.changes)
    ch.push_back({{"gain", g.gain}, {"relation", g.relation}, {"threshold", jnum(g.threshold)}, {"current", jnum(g.current)},
                  {"unit", g.unit}, {"relative_change", jnum(g.relative_change)}, {"valid_alone", g.valid_alone},
                  {"note", g.note}});
  return json{{"id", c.id},       {"expression", c.expression}, {"unit", c.unit},
              {"lhs_name", c.lhs_name}, {"lhs", jnum(c.lhs)}, {"rhs", jnum(c.rhs)},
              {"terms", terms},   {"margin", jnum(c.margin)}, {"relative_margin", jnum(c.relative_margin)},
              {"holds", c.holds}, {"checkable", c.checkable}, {"suggestion", c.suggestion},
              {"changes", ch}};
}

json evidence_json(const SimulationEvidence& ev) {
  json sc = json::array();
  for (const auto& s : ev.scenarios)
    sc.push_back({{"scenario", s.scenario},
                  {"status", to_string(s.status)},
                  {"message", s.message},
                  {"steps", s.steps},
                  {"max_qdot_norm", jnum(s.max_qdot_norm)},
                  {"t_max_qdot", jnum(s.t_max_qdot)},
                  {"assumption_1_holds", s.assumption_1},
                  {"max_d_norm", jnum(s.max_d_norm)},
                  {"t_max_d", jnum(s.t_max_d)},
                  {"assumption_2_holds", s.assumption_2 ? json(*s.assumption_2) : json(nullptr)},
                  {"vdot_positive_fraction", jnum(s.vdot_positive_fraction)},
                  {"max_vdot", jnum(s.max_vdot)},
                  {"t_max_vdot", jnum(s.t_max_vdot)},
                  {"V_start", jnum(s.V_start)},
                  {"V_max", jnum(s.V_max)},
                  {"V_end", jnum(s.V_end)},
                  {"rmse_m", jnum(s.rmse_m)},
                  {"final_error_m", jnum(s.final_error_m)},
                  {"rms_joint_error_rad", jnum(s.rms_joint_error_rad)},
                  {"final_joint_error_rad", jnum(s.final_joint_error_rad)},
                  {"max_q_tilde_inf_rad", jnum(s.max_q_tilde_inf)},
                  {"inside_region", s.inside_region},
                  {"holds", s.holds()}});
  return json{{"scenarios", sc},
              {"assumption_1_holds", ev.assumption_1},
              {"assumption_2_holds", ev.assumption_2 ? json(*ev.assumption_2) : json(nullptr)},
              {"all_finished", ev.all_finished},
              {"inside_region", ev.inside_region},
              {"max_qdot_norm", jnum(ev.max_qdot_norm)},
              {"max_qdot_scenario", ev.max_qdot_scenario},
              {"max_d_norm", jnum(ev.max_d_norm)},
              {"max_d_scenario", ev.max_d_scenario},
              {"holds", ev.holds()},
              {"units", {{"qdot", "rad/s"}, {"d", "N m"}, {"V", "J"}, {"vdot", "W"}, {"t", "s"}, {"error_m", "m"}, {"error_rad", "rad"}}}};
}

// The value of rank ceil(q n) of the sampled plants' RMSE [m].
double sampled_rmse_quantile(const SampleStatistics& st, double q) {
  std::vector<double> v;
  for (const SampledOutcome& o : st.runs) v.push_back(o.rmse);
  return rank_quantile(std::move(v), q);
}

void print_samples(const SampleStatistics& st, const Problem& pb) {
  fmt::print("Sampled plants (monte_carlo: count {}, seed {}): {} of {} {}: {:.2f} %, 95 % Wilson interval [{:.2f}, {:.2f}] %; "
             "RMSE median {} m, 99th percentile {} m, worst {} m\n",
             pb.monte_carlo.count, pb.monte_carlo.seed, st.meeting, st.runs.size(),
             st.has_spec ? "meet the problem's spec" : "finish (the problem has no spec)", 100.0 * st.fraction, 100.0 * st.ci_lo,
             100.0 * st.ci_hi, num(sampled_rmse_quantile(st, 0.5), 4), num(sampled_rmse_quantile(st, 0.99), 4),
             num(sampled_rmse_quantile(st, 1.0), 4));
}

json samples_json(const SampleStatistics& st, const Problem& pb) {
  json runs = json::array();
  for (const SampledOutcome& o : st.runs)
    runs.push_back({{"scenario", o.scenario}, {"status", to_string(o.status)}, {"rmse", o.rmse}, {"peak_torque", o.peak_torque},
                    {"rho", jnum(o.rho)}, {"binding", o.binding}});
  return {{"count", pb.monte_carlo.count}, {"seed", pb.monte_carlo.seed}, {"spec", st.has_spec}, {"meeting", st.meeting},
          {"fraction", st.fraction}, {"wilson_95", {st.ci_lo, st.ci_hi}}, {"rmse_median", sampled_rmse_quantile(st, 0.5)},
          {"rmse_p99", sampled_rmse_quantile(st, 0.99)}, {"runs", runs}};
}

void print_evidence(const SimulationEvidence& ev, const TheoremBounds& b, const SimOptions& so) {
  fmt::print("Simulation evidence: {} scenario(s), {:.3g} ms control period, {} x {} sub-steps; d(t) from (3) exactly, V from "
             "(18), Vdot by central differences\n",
             ev.scenarios.size(), 1e3 * so.period, to_string(so.integrator), so.substeps);
  const std::string ld = b.l_d ? num(b.l_d->value, 4) : std::string("?");
  fmt::print("  {:<18} {:<9} {:>15} {:>4} {:>11} {:>4} {:>9} {:>10} {:>10} {:>12} {:>13} {:>14}\n", "scenario", "status",
             "max|qdot| rad/s", "A1", "max|d| N m", "A2", "Vdot>0 %", "RMSE m", "final m", "RMS|q~| rad", "final|q~| rad",
             "max|q~|inf rad");
  std::size_t sampled = 0, sampled_held = 0;
  const ScenarioEvidence* worst_sampled = nullptr;
  for (const auto& s : ev.scenarios) {
    if (s.sampled) {  // Monte Carlo scenarios: one summary line below (every one is in --json)
      ++sampled;
      sampled_held += s.holds() || (!s.assumption_2 && s.status == SimStatus::ok && s.assumption_1) ? 1 : 0;
      if (!worst_sampled || s.rmse_m > worst_sampled->rmse_m || s.status != SimStatus::ok) worst_sampled = &s;
      continue;
    }
    fmt::print("  {:<18} {:<9} {:>15} {:>4} {:>11} {:>4} {:>9} {:>10} {:>10} {:>12} {:>13} {:>14}\n", s.scenario,
               to_string(s.status), num(s.max_qdot_norm, 4), s.assumption_1 ? "ok" : "FAIL", num(s.max_d_norm, 4),
               s.assumption_2 ? (*s.assumption_2 ? "ok" : "FAIL") : "?", num(100.0 * s.vdot_positive_fraction, 3),
               num(s.rmse_m, 3), num(s.final_error_m, 3), num(s.rms_joint_error_rad, 3), num(s.final_joint_error_rad, 3),
               num(s.max_q_tilde_inf, 3) + (s.inside_region ? "" : "*"));
    if (s.status != SimStatus::ok) fmt::print("  {:<18} {}\n", "", s.message);
  }
  if (sampled > 0)
    fmt::print("  {} sampled (Monte Carlo) scenarios: {} finished with Assumption 1{} holding; the largest RMSE {} m on {} "
               "(each one is in --json)\n",
               sampled, sampled_held, b.l_d ? " and 2" : "", num(worst_sampled->rmse_m, 3), worst_sampled->scenario);
  fmt::print("  Assumption 1 (||qdot|| <= V_m = {} rad/s, {}): max {} rad/s on {} -> {}\n", num(b.V_m.value, 4), b.V_m.source,
             num(ev.max_qdot_norm, 4), ev.max_qdot_scenario, ev.assumption_1 ? "holds" : "VIOLATED");
  fmt::print("  Assumption 2 (||d|| <= l_d = {} N m{}): max {} N m on {} -> {}\n", ld,
             b.l_d ? ", " + b.l_d->source : std::string(", unknown"), num(ev.max_d_norm, 4), ev.max_d_scenario,
             ev.assumption_2 ? (*ev.assumption_2 ? "holds" : "VIOLATED") : "not checkable (l_d unknown)");
  if (!ev.all_finished) fmt::print("  At least one run did not finish (see status): the motion itself failed.\n");
  if (!ev.inside_region)
    fmt::print("  * q left the region the bounds were estimated over ({}): the bounds do not cover the whole motion.\n",
               b.region == Region::tube ? fmt::format("tracking error above the tube margin {} rad", num(b.tube_margin))
                                        : std::string("outside region.box"));
}

// A margin figure: +-inf means "no such crossing below the Nyquist frequency".
std::string mnum(double v, int prec = 4) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return num(v, prec);
}

MarginTargets margin_targets(const TheoremArgs& a) {
  check_margin_options(a.targets);
  return a.targets;
}

std::string loop_text(const SampledLoop& l, DelayKind kind) {
  return fmt::format("T = {:.3g} ms, delay {} period(s) ({} kind), velocity {}", 1e3 * l.period, l.delay, to_string(kind),
                     l.backward_difference ? "by backward difference (encoder)" : "measured");
}

void print_margins(const MarginAnalysis& m, DelayKind kind) {
  const MarginTargets& t = m.targets;
  fmt::print("Sampled-data margins of the linearised loop: {}; J in [{}, {}] kg m^2 (beta_1, beta_2)\n",
             loop_text(m.loop, kind), num(m.J_lo, 4), num(m.J_hi, 4));
  fmt::print("  incremental gains: k_p in [{}, {}] N m/rad (operating point {}), k_d in [{}, {}] N m s/rad (operating "
             "point {}){}\n",
             num(m.kp_lo, 4), num(m.kp_hi, 4), num(m.kp_op, 4), num(m.kd_lo, 4), num(m.kd_hi, 4), num(m.kd_op, 4),
             m.relay ? "; sgn: H has no linear slope (relay, chattering predicted below)" : "");
  fmt::print("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", "loop", "J kg m^2",
             "k_p", "k_d", "GM dB", "PM deg", "w_c rad/s", "DM ms", "DM per.", "M_s", "disk", "rho", "rho+" + std::to_string(t.extra_delay));
  auto row = [&](const std::string& name, const LoopMargins& l) {
    fmt::print("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", name, num(l.J, 4),
               num(l.k_p, 4), num(l.k_d, 4), mnum(l.gm_db, 3), num(l.pm_deg, 3), num(l.wc, 4),
               num(1e3 * l.delay_margin_s, 3), num(l.delay_margin_periods, 3), num(l.ms, 3), mnum(l.disk_alpha, 3),
               num(l.spectral_radius, 4), num(l.spectral_radius_extra, 4));
  };
  for (const LoopMargins& l : m.operating_point) row("operating", l);
  row("binding", m.where);
  fmt::print("  {:<12} {:>10} {:>9} {:>9} {:>8} {:>8} {:>9} {:>9} {:>9} {:>6} {:>6} {:>8} {:>8}\n", "worst of box", "", "", "",
             mnum(m.worst_gm_db, 3), num(m.worst_pm_deg, 3), num(m.worst_wc, 4), num(1e3 * m.worst_delay_margin_s, 3),
             num(m.worst_delay_margin_periods, 3), num(m.worst_ms, 3), mnum(m.worst_disk_alpha, 3),
             num(m.worst_spectral_radius, 4), num(m.worst_spectral_radius_extra, 4));
  fmt::print("  (worst of box: each figure's worst over the J x k_p x k_d box, its corners and a grid; binding: the loop of "
             "the figure with the least margin, {})\n", m.binding);
  if (std::isfinite(m.where.disk_alpha) && m.where.disk_alpha < 2)
    fmt::print("  disk margin {} at the binding loop: gains x[{}, {}] or phase +-{} deg together, guaranteed\n",
               num(m.where.disk_alpha, 3), num(m.where.disk_gain_lo, 3), num(m.where.disk_gain_hi, 3),
               num(m.where.disk_phase_deg, 3));
  if (m.chatter) {
    if (m.chatter->predicted)
      fmt::print("  sgn chattering predicted (describing function 4H/(pi a), J = {} kg m^2): {} Hz, |s| amplitude {} rad/s, "
                 "|q~| {} rad, relay torque chattering index {} N m per step\n",
                 num(std::sqrt(m.J_lo * m.J_hi), 4), num(m.chatter->frequency_hz, 4), num(m.chatter->amplitude_s, 3),
                 num(m.chatter->amplitude_q, 3), num(m.chatter->torque_index, 3));
    else
      fmt::print("  sgn chattering: the relay loop never reaches -180 deg below the Nyquist frequency (no limit cycle "
                 "predicted)\n");
  }
  fmt::print("  targets: PM >= {} deg, GM >= {} dB, M_s <= {}, stable at delay {} + {}: {}\n", num(t.pm_deg), num(t.gm_db),
             num(t.ms), m.loop.delay, t.extra_delay, m.holds ? "MET" : "MISSED");
  for (const auto& f : m.failures) fmt::print("    missed: {}\n", f);
}

json loop_json(const LoopMargins& l) {
  return json{{"J", jnum(l.J)}, {"k_p", jnum(l.k_p)}, {"k_d", jnum(l.k_d)}, {"gm_db", jnum(l.gm_db)},
              {"gm_up_db", jnum(l.gm_up_db)}, {"gm_down_db", jnum(l.gm_down_db)}, {"pm_deg", jnum(l.pm_deg)},
              {"wc", jnum(l.wc)}, {"delay_margin_s", jnum(l.delay_margin_s)},
              {"delay_margin_periods", jnum(l.delay_margin_periods)}, {"ms", jnum(l.ms)},
              {"disk_alpha", jnum(l.disk_alpha)}, {"disk_gain_range", {jnum(l.disk_gain_lo), jnum(l.disk_gain_hi)}},
              {"disk_phase_deg", jnum(l.disk_phase_deg)}, {"spectral_radius", jnum(l.spectral_radius)},
              {"spectral_radius_extra", jnum(l.spectral_radius_extra)}};
}

json margins_json(const MarginAnalysis& m, DelayKind kind) {
  json op = json::array();
  for (const auto& l : m.operating_point) op.push_back(loop_json(l));
  json j{{"targets", {{"pm_deg", m.targets.pm_deg}, {"gm_db", m.targets.gm_db}, {"ms", m.targets.ms},
                      {"extra_delay", m.targets.extra_delay}}},
         {"loop", {{"period_s", m.loop.period}, {"delay_steps", m.loop.delay}, {"delay_kind", to_string(kind)},
                   {"velocity", m.loop.backward_difference ? "backward_difference" : "measured"}}},
         {"box", {{"J", {m.J_lo, m.J_hi}}, {"k_p", {jnum(m.kp_lo), jnum(m.kp_hi)}}, {"k_d", {jnum(m.kd_lo), jnum(m.kd_hi)}},
                  {"k_p_operating", jnum(m.kp_op)}, {"k_d_operating", jnum(m.kd_op)}}},
         {"operating_point", op},
         {"worst", {{"gm_db", jnum(m.worst_gm_db)}, {"pm_deg", jnum(m.worst_pm_deg)}, {"wc", jnum(m.worst_wc)},
                    {"delay_margin_s", jnum(m.worst_delay_margin_s)},
                    {"delay_margin_periods", jnum(m.worst_delay_margin_periods)}, {"ms", jnum(m.worst_ms)},
                    {"disk_alpha", jnum(m.worst_disk_alpha)}, {"spectral_radius", jnum(m.worst_spectral_radius)},
                    {"spectral_radius_extra", jnum(m.worst_spectral_radius_extra)}, {"binding", m.binding},
                    {"where", {{"J", jnum(m.where.J)}, {"k_p", jnum(m.where.k_p)}, {"k_d", jnum(m.where.k_d)}}}}},
         {"holds", m.holds},
         {"failures", m.failures},
         {"units", {{"J", "kg m^2"}, {"k_p", "N m/rad"}, {"k_d", "N m s/rad"}, {"wc", "rad/s"}, {"delay_margin_s", "s"}}}};
  if (m.chatter)
    j["chatter"] = {{"predicted", m.chatter->predicted}, {"frequency_hz", jnum(m.chatter->frequency_hz)},
                    {"amplitude_s", jnum(m.chatter->amplitude_s)}, {"amplitude_q_rad", jnum(m.chatter->amplitude_q)},
                    {"torque_index", jnum(m.chatter->torque_index)}};
  else
    j["chatter"] = nullptr;
  return j;
}

void print_delay_sweep(const DelaySweep& sw, const MarginAnalysis& m) {
  fmt::print("Delay sweep (nonlinear simulation, each scenario's delay raised one period at a time; an event is RMSE "
             "doubled, a step at the torque limit, or a run that does not finish):\n");
  fmt::print("  predicted first unstable delay {} periods (worst-case delay margin {} periods beyond {}); required: no "
             "event up to delay {}\n",
             sw.predicted_first_unstable, num(m.worst_delay_margin_periods, 3), m.loop.delay, sw.required_delay);
  std::size_t sampled = 0, sampled_events = 0;
  for (const auto& s : sw.scenarios) {
    if (s.sampled) {
      ++sampled;
      sampled_events += s.first_event_delay >= 0 && s.first_event_delay <= sw.required_delay ? 1 : 0;
      continue;
    }
    std::string curve;
    for (std::size_t i = 0; i < s.delays.size(); ++i)
      curve += fmt::format("{}d={}: {} mm", i ? ", " : "", s.delays[i],
                           s.status[i] == SimStatus::ok ? num(1e3 * s.rmse[i], 3) : std::string(to_string(s.status[i])));
    fmt::print("  {:<18} {}  -> {}\n", s.scenario, curve,
               s.first_event_delay < 0 ? std::string("no event")
                                       : fmt::format("{} at delay {}", s.event, s.first_event_delay));
  }
  if (sampled > 0)
    fmt::print("  {} sampled (Monte Carlo) scenarios: {} with an event at or below delay {} (each one is in --json)\n", sampled,
               sampled_events, sw.required_delay);
  fmt::print("  -> {}\n", sw.holds ? "every scenario holds up to the required delay" : "FAILS: an event at or below the required delay");
}

json delay_sweep_json(const DelaySweep& sw) {
  json sc = json::array();
  for (const auto& s : sw.scenarios) {
    json st = json::array();
    for (auto x : s.status) st.push_back(to_string(x));
    json rm = json::array();
    for (double r : s.rmse) rm.push_back(jnum(r));
    sc.push_back({{"scenario", s.scenario}, {"base_delay", s.base_delay}, {"delays", s.delays}, {"rmse_m", rm},
                  {"saturated_fraction", s.saturated_fraction}, {"status", st},
                  {"first_event_delay", s.first_event_delay < 0 ? json(nullptr) : json(s.first_event_delay)},
                  {"event", s.event}});
  }
  return json{{"scenarios", sc}, {"predicted_first_unstable", sw.predicted_first_unstable},
              {"required_delay", sw.required_delay}, {"holds", sw.holds}};
}

std::string verdict_text(const Certificate& c, const TheoremBounds& b) {
  std::string fails;
  for (const auto& q : c.inequalities) {
    if (q.holds) continue;
    if (!fails.empty()) fails += "; ";
    fails += q.checkable ? fmt::format("({}) fails by {} {}", q.id, num(-q.margin, 4), q.unit)
                         : fmt::format("({}) not checkable without l_d", q.id);
  }
  std::string sim;
  if (c.assumptions) {
    const auto& ev = *c.assumptions;
    std::vector<std::string> v;
    if (!ev.all_finished) v.push_back("a simulated run did not finish");
    if (!ev.assumption_1)
      v.push_back(fmt::format("Assumption 1 (max ||qdot|| = {} rad/s > V_m = {} rad/s on {})", num(ev.max_qdot_norm, 4),
                              num(b.V_m.value, 4), ev.max_qdot_scenario));
    if (ev.assumption_2 && !*ev.assumption_2)
      v.push_back(fmt::format("Assumption 2 (max ||d|| = {} N m > l_d = {} N m on {})", num(ev.max_d_norm, 4),
                              num(b.l_d->value, 4), ev.max_d_scenario));
    if (!ev.assumption_2) v.push_back(fmt::format("Assumption 2 is unchecked (l_d unknown; the simulation saw max ||d|| = {} N m)",
                                                  num(ev.max_d_norm, 4)));
    for (const auto& s : v) sim += (sim.empty() ? "" : ", ") + s;
  }
  std::string margins;
  if (c.margins && !c.margins->holds)
    for (const auto& f : c.margins->failures) margins += (margins.empty() ? "" : ", ") + f;
  if (c.delay_sweep && !c.delay_sweep->holds)
    margins += std::string(margins.empty() ? "" : ", ") +
               fmt::format("the delay sweep has an event at or below delay {}", c.delay_sweep->required_delay);
  const std::string with_margins = c.margins ? ", the sampled-data margins are met" : "";
  const std::string sweep = c.delay_sweep ? ", every scenario survives the delay sweep" : "";
  if (c.overall_holds())
    return c.assumptions ? "CERTIFIED: (15), (16) and (17) hold" + with_margins +
                               ", and the simulation satisfied Assumptions 1 and 2 on every scenario" + sweep + "."
                         : "CERTIFIED: (15), (16) and (17) hold" + with_margins +
                               " (run --simulate for the assumptions and the delay sweep).";
  const bool sim_fails = c.assumptions && !c.assumptions->holds();
  std::string why;
  if (!c.holds) {
    why = fails + (sim_fails ? "; simulation: " + sim : "");
  } else if (sim_fails) {
    why = "the algebra (15)-(17) holds, but the simulation violates " + sim +
          ": the theorem's assumptions do not hold along this motion";
  }
  if (!margins.empty()) why += std::string(why.empty() ? "the algebra (15)-(17) holds, but " : "; ") + "margins: " + margins;
  return "NOT CERTIFIED: " + why + ".";
}

int run_bounds(const TheoremArgs& a) {
  check_out_file(a.out, "--out");
  ProblemSetup setup(load_problem(a.problem));
  const BoundsOptions o = bounds_options(a);
  std::optional<double> lambda;
  std::optional<GainsFile> gf;
  if (!a.gains.empty()) {
    gf = load_gains(a.gains, setup.problem.robot.gear_ratio);
    lambda = gf->si.lambda;
  }
  if (a.lambda_opt && a.lambda_opt->count() > 0) {
    if (!(std::isfinite(a.lambda) && a.lambda > 0)) throw InputError(fmt::format("--lambda: expected lambda > 0 1/s, got {}", a.lambda));
    lambda = a.lambda;
  }
  std::optional<BoundsFile> bf;
  if (!a.bounds.empty()) bf = load_bounds(a.bounds);
  const TheoremBounds b = build_bounds(setup, a, o, bf);
  std::optional<double> alpha;
  double alpha_t = 0;
  if (lambda) alpha = alpha_traj(setup.trajectory, *lambda, &alpha_t);

  if (!a.out.empty()) {
    YAML::Emitter em;
    em << YAML::BeginMap << YAML::Key << "command" << YAML::Value << "deltatune bounds";
    em << YAML::Key << "problem" << YAML::Value << a.problem;
    em << YAML::Key << "region" << YAML::Value << to_string(b.region);
    if (b.region == Region::tube) em << YAML::Key << "tube_margin_rad" << YAML::Value << b.tube_margin;
    em << YAML::Key << "velocity_margin" << YAML::Value << b.velocity_margin;
    em << YAML::Key << "samples" << YAML::Value << o.samples;
    em << YAML::Key << "values" << YAML::Value << "raw, before any safety factor";
    if (a.safety != 1.0) em << YAML::Key << "safety_not_applied" << YAML::Value << a.safety;
    em << YAML::EndMap;
    write_file_atomic(a.out, bounds_to_yaml(to_bounds_file(b, em.c_str())));
  }
  if (a.json) {
    json j{{"schema", "deltatune-bounds/1"}, {"problem", setup.problem.name}, {"problem_file", a.problem},
           {"region", region_json(b)}, {"safety", b.safety}, {"max_qdot_d", b.max_qdot_d},
           {"bounds", bounds_json(b, alpha, alpha_t, lambda)}, {"notes", b.notes}};
    fmt::print("{}\n", j.dump(2));
    return 0;
  }
  fmt::print("Theorem bounds for problem {} ({}), trajectory {:.3f} s, {} samples at {:.3g} ms\n", setup.problem.name, a.problem,
             setup.trajectory.duration(), setup.trajectory.size(), 1e3 * setup.trajectory.period());
  print_bounds(b, alpha, alpha_t, lambda);
  if (!a.out.empty()) fmt::print("Wrote {} (raw values, before the safety factor)\n", a.out);
  return 0;
}

// Without a given or fitted l_d, certify --simulate takes it from the simulation as tune does: the largest
// ||d(t)|| of (3) over the scenarios, times kSimulatedLdSafety. Assumption 2 then holds by construction.
constexpr double kSimulatedLdSafety = 1.2;
BoundEstimate simulated_l_d(const ProblemSetup& setup, ControllerType type, const Gains& si, const TheoremBounds& b) {
  const SimulationEvidence ev =
      collect_evidence(setup.model, setup.trajectory, type, si, setup.problem.scenarios, b, setup.problem.sim, spread_cluster());
  BoundEstimate e;
  e.unit = "N m";
  e.source = "simulated";
  e.raw = kSimulatedLdSafety * ev.max_d_norm;
  e.safety = b.safety;
  e.value = e.raw * b.safety;
  e.method = fmt::format("{} x max ||d(t)|| of (3) over the simulated scenarios ({} N m on {}), as tune does; Assumption 2 "
                         "then holds by construction: give --ld or a fit's --bounds for an independent check",
                         kSimulatedLdSafety, num(ev.max_d_norm, 4), ev.max_d_scenario);
  return e;
}

int run_certify(const TheoremArgs& a) {
  check_out_file(a.out, "--out");
  ProblemSetup setup(load_problem(a.problem));
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "certify");
  const double rg = setup.problem.robot.gear_ratio;
  GainsFile gf = load_gains(a.gains, rg);
  const ControllerType type = !a.controller.empty() ? parse_controller_option(a.controller)
                                                    : gf.controller.value_or(ControllerType::npdsmc);
  gf = load_gains_for(a.gains, rg, type);
  check_gain_magnitudes(gf);
  setup.problem.sim.feedforward = gf.feedforward;  // the simulation evidence runs the loop the gains file describes
  const BoundsOptions o = bounds_options(a);
  std::optional<BoundsFile> bf;
  if (!a.bounds.empty()) bf = load_bounds(a.bounds);
  TheoremBounds b = build_bounds(setup, a, o, bf);
  if (a.simulate && !b.l_d) b.l_d = simulated_l_d(setup, type, gf.si, b);

  const Gains tg = theorem_gains(type, gf.si);
  double alpha_t = 0;
  const double alpha = alpha_traj(setup.trajectory, tg.lambda, &alpha_t);
  Certificate cert = check_theorem(tg, b, alpha);
  if (a.margins != "on" && a.margins != "off") throw InputError(fmt::format("--margins {}: expected on or off", a.margins));
  const SampledLoop loop = sampled_loop_of(setup.problem.plant, setup.problem.sim.period);
  if (a.margins == "on")
    cert.margins = analyse_margins(type, gf.si, b.beta_1.value, b.beta_2.value, loop, margin_targets(a), MarginSearch{5});
  if (a.simulate)
    cert.assumptions =
        collect_evidence(setup.model, setup.trajectory, type, gf.si, setup.problem.scenarios, b, setup.problem.sim, spread_cluster());
  if (a.simulate && cert.margins) {
    const int upto = std::max(loop.delay + cert.margins->targets.extra_delay,
                              loop.delay + static_cast<int>(std::ceil(cert.margins->worst_delay_margin_periods))) + 1;
    cert.delay_sweep = delay_sweep(setup.model, setup.trajectory, type, gf.si, setup.problem.scenarios, setup.problem.sim,
                                   *cert.margins, std::min(kMaxDelaySteps, upto), spread_cluster());
  }
  // The sampled (Monte Carlo) plants against the problem's spec: the share that meets it, with its interval.
  std::optional<SampleStatistics> samples;
  if (a.simulate && setup.problem.monte_carlo.count > 0)
    samples = sample_statistics(setup, type, gf.si, gf.feedforward, setup.problem.spec, spread_cluster());
  if (!cli_cluster().leader()) return 0;  // an MPI worker: rank 0 prints and writes
  std::vector<std::string> notes = standard_notes(tg, setup.problem.sim.period);
  notes.insert(notes.end(), cert.notes.begin(), cert.notes.end());
  notes.insert(notes.end(), b.notes.begin(), b.notes.end());
  if (type != ControllerType::npdsmc)
    notes.push_back(fmt::format("The theorem is stated for NPD-SMC (10); the {} gains were mapped to it as printed above.",
                                to_string(type)));
  if (type == ControllerType::npd || type == ControllerType::pd)
    notes.push_back(fmt::format("{} has no switching term (H = 0), so (15) can never hold: the H fix applies to the law "
                                "with sgn (NPD-SMC or PD-SMC).", to_string(type)));
  if (cert.assumptions) {
    double worst = 0;
    for (const auto& s : cert.assumptions->scenarios) worst = std::max(worst, s.vdot_positive_fraction);
    notes.push_back(fmt::format(
        "Vdot > 0 on up to {:.3g} % of the control steps: the proof's Vdot <= 0 is a continuous-time statement; {} "
        "Read it as evidence, not as pass/fail.",
        100.0 * worst,
        tg.H > 0 && tg.switching == Switching::sgn ? fmt::format("with sgn sampled at {:.3g} ms, s chatters around 0 and V rises between switchings.",
                               1e3 * setup.problem.sim.period)
                 : fmt::format("the loop is sampled at {:.3g} ms with a zero-order hold.", 1e3 * setup.problem.sim.period)));
  }
  // Feedforward: what the theorem does and does not cover with it on.
  std::string ff_statement;
  if (gf.feedforward.enabled()) {
    ff_statement = fmt::format(
        "Feedforward is on ({}). The theorem (15)-(17) is proved for tau = (10) alone; with feedforward tau = tau_ff + "
        "(10), and tau_ff(t) is a torque the proof does not have: read into (1) as part of the disturbance, the loop with "
        "feedforward is covered only if l_d bounds ||d(t) - tau_ff(t)||. The l_d used here does not include tau_ff: the "
        "verdict on (15)-(17) is about the feedback alone, not a certificate of the loop with feedforward. What carries "
        "over: the sampled-data margins (feedforward does not change the linearised loop){}.",
        gf.feedforward.describe(),
        a.simulate ? " and the simulation evidence above, which ran with the feedforward on" : "; run --simulate for evidence with it on");
    notes.push_back(ff_statement);
  }
  const std::string verdict =
      verdict_text(cert, b) + (gf.feedforward.enabled() ? " (for the law (10) alone: feedforward is on, see the notes)" : "");
  const bool ok = cert.overall_holds();

  json j{{"schema", "deltatune-certificate/1"},
         {"problem", setup.problem.name},
         {"problem_file", a.problem},
         {"gains_file", a.gains},
         {"controller", to_string(type)},
         {"gains_units", {{"position", gf.units.position}, {"velocity", gf.units.velocity}, {"torque", gf.units.torque}}},
         {"gains_si", gains_json(tg)},
         {"bounds", bounds_json(b, alpha, alpha_t, tg.lambda)},
         {"region", region_json(b)},
         {"inequalities", json::array()},
         {"algebra_holds", cert.holds}};
  for (const auto& c : cert.inequalities) j["inequalities"].push_back(inequality_json(c));
  if (cert.assumptions) j["assumptions"] = evidence_json(*cert.assumptions);
  j["margins"] = cert.margins ? margins_json(*cert.margins, setup.problem.plant.delay_kind) : json(nullptr);
  j["delay_sweep"] = cert.delay_sweep ? delay_sweep_json(*cert.delay_sweep) : json(nullptr);
  j["sampled_plants"] = samples ? samples_json(*samples, setup.problem) : json(nullptr);
  j["holds"] = ok;
  j["verdict"] = verdict;
  j["notes"] = notes;
  j["feedforward"] = {{"kind", to_string(gf.feedforward.kind)},
                      {"model", gf.feedforward.source},
                      {"theorem_scope", gf.feedforward.enabled() ? "tau = (10) alone: the loop with feedforward is not covered"
                                                                 : "tau = (10): the loop that runs"},
                      {"statement", gf.feedforward.enabled() ? json(ff_statement) : json(nullptr)}};
  if (!a.out.empty()) write_file_atomic(a.out, j.dump(2) + "\n");
  const auto write_report = [&] {
    if (report_dir.empty()) return;
    report::CertifyReportInput in;
    in.command_line = command_text({"deltatune certify", a.problem, "--gains " + a.gains, a.controller.empty() ? "" : "--controller " + a.controller,
                                    a.bounds.empty() ? "" : "--bounds " + a.bounds,
                                    a.ld_opt && a.ld_opt->count() ? fmt::format("--ld {}", a.ld) : "",
                                    a.vm_opt && a.vm_opt->count() ? fmt::format("--vm {}", a.vm) : "", a.simulate ? "--simulate" : "",
                                    a.margins == "off" ? "--margins off" : "",
                                    "--report " + report_dir});
    in.setup = &setup;
    in.gains_path = a.gains;
    in.controller = type;
    in.gains_si = gf.si;
    in.certificate = &cert;
    in.bounds = &b;
    in.verdict = verdict;
    in.notes = notes;
    in.samples = samples ? &*samples : nullptr;
    write_cli_report(report::certify_report(in), report_dir, a.json);
  };

  if (a.json) {
    fmt::print("{}\n", j.dump(2));
    write_report();
    return ok ? 0 : 1;
  }
  fmt::print("Certificate of the NPD-SMC stability theorem (15)-(17) for problem {} ({})\n", setup.problem.name, a.problem);
  fmt::print("Trajectory {:.3f} s, {} samples at {:.3g} ms\n\n", setup.trajectory.duration(), setup.trajectory.size(),
             1e3 * setup.trajectory.period());
  print_gains(gf.si, gf, type, tg);
  fmt::print("\n");
  print_bounds(b, alpha, alpha_t, tg.lambda);
  fmt::print("\n");
  Certificate in_file_units = cert;  // the fixes in the gains file's own units (the JSON keeps SI)
  express_changes_in(in_file_units, gf.units);
  for (const auto& c : in_file_units.inequalities) print_inequality(c);
  fmt::print("\nSummary of (15)-(17):\n{}", report::certify_inequalities_table(cert).to_text());
  if (cert.margins) {
    fmt::print("\n");
    print_margins(*cert.margins, setup.problem.plant.delay_kind);
  }
  if (cert.assumptions) {
    fmt::print("\n");
    print_evidence(*cert.assumptions, b, setup.problem.sim);
  }
  if (samples) print_samples(*samples, setup.problem);
  if (cert.delay_sweep) {
    fmt::print("\n");
    print_delay_sweep(*cert.delay_sweep, *cert.margins);
  }
  fmt::print("\nVERDICT: {}\n", verdict);
  fmt::print("Notes:\n");
  for (const auto& n : notes) fmt::print("  - {}\n", n);
  if (!a.out.empty()) fmt::print("Wrote {} (JSON certificate)\n", a.out);
  write_report();
  return ok ? 0 : 1;
}

void add_common(CLI::App* c, TheoremArgs& a) {
  c->add_option("problem", a.problem, "Problem file (YAML)")->required();
  c->add_option("--region", a.region, "tube (joint tube swept by q_d, widened) | box (problem's region.box)")->capture_default_str();
  c->add_option("--tube-margin", a.tube_margin, "Tube half-width around q_d [rad]")->capture_default_str();
  c->add_option("--velocity-margin", a.velocity_margin, "V_m = margin x max ||qdot_d|| [-]")->capture_default_str();
  c->add_option("--samples", a.samples, "Configurations of the dense sampling stage")->capture_default_str();
  c->add_option("--safety", a.safety, "Safety factor >= 1: multiplies every upper bound, divides beta_1")->capture_default_str();
  c->add_option("--bounds", a.bounds, "Bounds file (from `fit` or `bounds --out`): its values override the estimates");
  a.ld_opt = c->add_option("--ld", a.ld, "l_d, bound on the lumped disturbance ||d(t)|| (8) [N m]");
  a.vm_opt = c->add_option("--vm", a.vm, "V_m, bound on ||qdot|| (7) [rad/s] (instead of the trajectory estimate)");
  c->add_flag("--json", a.json, "Print JSON");
}

const bool registered = register_command(30, [](CLI::App& app, Commands& cmds) {
  auto ab = std::make_shared<TheoremArgs>();
  auto* bnd = app.add_subcommand("bounds", "Estimate the theorem's constants beta_1, beta_2, K_c, K_G, V_m, mu, alpha_traj");
  add_common(bnd, *ab);
  bnd->add_option("--gains", ab->gains, "Gains file: its lambda gives alpha_traj");
  ab->lambda_opt = bnd->add_option("--lambda", ab->lambda, "lambda for alpha_traj [1/s] (instead of --gains)");
  bnd->add_option("--out", ab->out, "Write the bounds as a bounds file (raw values, YAML)");
  cmds.push_back({bnd, [ab] { return run_bounds(*ab); }});

  auto ac = std::make_shared<TheoremArgs>();
  auto* cer = app.add_subcommand("certify", "Check a gain set against the theorem (15)-(17); exit 0 holds, 1 fails, 2 bad input, 4 --out not written");
  add_common(cer, *ac);
  cer->add_option("--gains", ac->gains, "Gains file (YAML, any units: block)")->required();
  cer->add_option("--controller", ac->controller, "npdsmc | pdsmc | npd | pd (default: the gains file's controller)");
  cer->add_flag("--simulate", ac->simulate,
                "Simulate every scenario: Assumptions 1, 2 and Vdot of (18) along the run, and the delay sweep");
  cer->add_option("--margins", ac->margins, "on | off: the sampled-data margins are part of the verdict")->capture_default_str();
  cer->add_option("--pm", ac->targets.pm_deg, "Phase margin target [deg]")->capture_default_str();
  cer->add_option("--gm", ac->targets.gm_db, "Gain margin target [dB]")->capture_default_str();
  cer->add_option("--ms", ac->targets.ms, "Peak sensitivity target [-]")->capture_default_str();
  cer->add_option("--extra-delay", ac->targets.extra_delay, "Periods of delay beyond the plant's that must stay stable")
      ->capture_default_str();
  cer->add_option("--out", ac->out, "Also write the JSON certificate to this file");
  add_report_option(cer, ac->report);
  cmds.push_back({cer, [ac] { return run_certify(*ac); }});
});

}  // namespace
}  // namespace deltatune
