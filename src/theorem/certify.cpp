// The certify job (theorem/certify.hpp): bounds, l_d, (15)-(17), margins, evidence and the verdict's text.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <deltatune/base/errors.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/theorem/certify.hpp>
#include <regex>
#include <stdexcept>

namespace deltatune {

namespace {

// Never print a non-finite number in a text (the library should not produce one; say so if it does).
std::string num(double v, int prec = 6) {
  if (!std::isfinite(v)) return "(non-finite)";
  return fmt::format("{:.{}g}", v, prec);
}

bool valid_given(const std::optional<GivenBound>& g) {
  return !g || (std::isfinite(g->value) && g->value >= 0 && g->value <= kMaxBoundValue);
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

/// The recorded l_d as a bound: raw as written, the bounds' safety on top.
BoundEstimate recorded_bound(const RecordedLd& r, const GainsFile& gf, double safety) {
  BoundEstimate e;
  e.unit = "N m";
  e.source = "recorded";
  e.raw = r.value;
  e.safety = safety;
  e.value = r.value * safety;
  e.method = fmt::format(
      "recorded by the gains file {} (its note: l_d {} N m {}); give --ld or a fit's --bounds for an "
      "independent check",
      gf.path, num(r.value, 4), r.source);
  return e;
}

/// Where l_d came from, one line ("given by --ld", "unknown: ...").
std::string l_d_text(LdOrigin o, const TheoremBounds& b, const CertifyOptions& opt, const GainsFile& gf) {
  switch (o) {
    case LdOrigin::given:
      return fmt::format("given by {}", opt.l_d->by);
    case LdOrigin::bounds_file:
      return fmt::format("the bounds file {} ({})", opt.bounds_file->path, b.l_d->source);
    case LdOrigin::recorded:
      return fmt::format("recorded by the gains file {} (its note: l_d {} N m {}, times the safety {})", gf.path,
                         num(b.l_d->raw, 4), recorded_l_d(gf)->source, num(b.l_d->safety));
    case LdOrigin::simulated:
      return "simulated: " + b.l_d->method;
    case LdOrigin::none:
      break;
  }
  return std::string("unknown: ") + kUnknownLdHint + ", or --simulate; (15) is not checked";
}

/// The notes every certificate prints after the standard ones: the certificate's and the bounds', the law's
/// mapping to NPD-SMC, and the reading of Vdot > 0 when simulated.
std::vector<std::string> certify_notes(const CertifyResult& r, double period) {
  const Gains& tg = r.theorem_gains;
  std::vector<std::string> notes = standard_notes(tg, period);
  notes.insert(notes.end(), r.certificate.notes.begin(), r.certificate.notes.end());
  notes.insert(notes.end(), r.bounds.notes.begin(), r.bounds.notes.end());
  const ControllerType type = r.controller;
  if (type != ControllerType::npdsmc)
    notes.push_back(fmt::format(
        "The theorem is stated for NPD-SMC (10); the {} gains were mapped to it as printed above.", to_string(type)));
  if (type == ControllerType::npd || type == ControllerType::pd)
    notes.push_back(
        fmt::format("{} has no switching term (H = 0), so (15) can never hold: the H fix applies to the law "
                    "with sgn (NPD-SMC or PD-SMC).",
                    to_string(type)));
  if (r.certificate.assumptions) {
    double worst = 0;
    for (const auto& s : r.certificate.assumptions->scenarios) worst = std::max(worst, s.vdot_positive_fraction);
    notes.push_back(fmt::format(
        "Vdot > 0 on up to {:.3g} % of the control steps: the proof's Vdot <= 0 is a continuous-time statement; {} "
        "Read it as evidence, not as pass/fail.",
        100.0 * worst,
        tg.H > 0 && tg.switching == Switching::sgn
            ? fmt::format("with sgn sampled at {:.3g} ms, s chatters around 0 and V rises between switchings.",
                          1e3 * period)
            : fmt::format("the loop is sampled at {:.3g} ms with a zero-order hold.", 1e3 * period)));
  }
  return notes;
}

// Feedforward: what the theorem does and does not cover with it on (empty when it is off).
std::string feedforward_statement(const Feedforward& ff, bool simulated) {
  if (!ff.enabled()) return {};
  return fmt::format(
      "Feedforward is on ({}). The theorem (15)-(17) is proved for tau = (10) alone; with feedforward tau = tau_ff + "
      "(10), and tau_ff(t) is a torque the proof does not have: read into (1) as part of the disturbance, the loop "
      "with "
      "feedforward is covered only if l_d bounds ||d(t) - tau_ff(t)||. The l_d used here does not include tau_ff: the "
      "verdict on (15)-(17) is about the feedback alone, not a certificate of the loop with feedforward. What carries "
      "over: the sampled-data margins (feedforward does not change the linearised loop){}.",
      ff.describe(),
      simulated ? " and the simulation evidence above, which ran with the feedforward on"
                : "; run --simulate for evidence with it on");
}

/// The simulations of --simulate: the evidence (after the simulated l_d when one is needed), the delay sweep, the
/// sampled plants and, when asked, one traced run per named scenario.
void simulate_evidence(const ProblemSetup& setup, const GainsFile& gf, const CertifyOptions& opt, const SimOptions& so,
                       CertifyResult& r) {
  const ControllerType type = r.controller;
  const auto& scenarios = setup.problem.scenarios;
  if (!r.bounds.l_d) {
    const SimulationEvidence first =
        collect_evidence(setup.model, setup.trajectory, type, r.gains_si, scenarios, r.bounds, so, opt.cluster);
    r.bounds.l_d = simulated_l_d(first, r.bounds.safety);
    r.l_d_origin = LdOrigin::simulated;
  }
  Certificate& cert = r.certificate;
  cert.assumptions =
      collect_evidence(setup.model, setup.trajectory, type, r.gains_si, scenarios, r.bounds, so, opt.cluster);
  if (cert.margins) {
    const int delay = cert.margins->loop.delay_steps;
    const int upto = std::max(delay + cert.margins->targets.extra_delay,
                              delay + static_cast<int>(std::ceil(cert.margins->worst_delay_margin_periods))) +
                     1;
    cert.delay_sweep = delay_sweep(setup.model, setup.trajectory, type, r.gains_si, scenarios, so, *cert.margins,
                                   std::min(kMaxDelaySteps, upto), opt.cluster);
  }
  // The sampled (Monte Carlo) plants against the problem's spec: the share that meets it, with its interval.
  if (setup.problem.monte_carlo.count > 0)
    r.samples = sample_statistics(setup, type, r.gains_si, gf.feedforward, setup.problem.spec, opt.cluster);
  if (!opt.traces) return;
  SimOptions traced = so;
  traced.record_trace = true;
  traced.compute_disturbance = true;
  std::vector<const Scenario*> named;
  for (const Scenario& sc : scenarios)
    if (!sc.sampled) named.push_back(&sc);
  std::vector<SimResult> runs = simulate_batch(setup.model, setup.trajectory, type, r.gains_si, named, traced);
  for (std::size_t i = 0; i < runs.size(); ++i)
    if (runs[i].trace) r.traces.push_back({named[i]->name, std::move(*runs[i].trace)});
}

}  // namespace

const char* to_string(LdOrigin o) {
  switch (o) {
    case LdOrigin::none:
      return "none";
    case LdOrigin::given:
      return "given";
    case LdOrigin::bounds_file:
      return "bounds_file";
    case LdOrigin::recorded:
      return "recorded";
    case LdOrigin::simulated:
      return "simulated";
  }
  return "?";
}

BoundEstimate simulated_l_d(const SimulationEvidence& ev, double safety) {
  BoundEstimate e;
  e.unit = "N m";
  e.source = "simulated";
  e.raw = kSimulatedLdFactor * ev.max_d_norm;
  e.safety = safety;
  e.value = e.raw * safety;
  e.method = fmt::format(
      "{} x max ||d(t)|| of (3) over the simulated scenarios ({} N m on {}), as tune does; Assumption 2 "
      "then holds by construction: give --ld or a fit's --bounds for an independent check",
      kSimulatedLdFactor, num(ev.max_d_norm, 4), ev.max_d_scenario);
  return e;
}

std::optional<RecordedLd> recorded_l_d(const GainsFile& gf) {
  static const std::regex re(R"(\bl_d ([0-9][0-9.]*(?:e[-+]?[0-9]+)?) N m (simulated|fitted|given)\b)");
  std::smatch m;
  if (!std::regex_search(gf.note, m, re)) return std::nullopt;
  const double v = std::strtod(m[1].str().c_str(), nullptr);
  if (!(std::isfinite(v) && v >= 0 && v <= kMaxBoundValue)) return std::nullopt;
  return RecordedLd{v, m[2]};
}

bool CertifyOptions::IsValid(std::string* why) const {
  std::string err;
  const auto fail = [&](std::string text) {
    if (why) *why = std::move(text);
    return false;
  };
  if (!bounds.is_valid(&err)) return fail(err);
  if (margins && !targets.is_valid(&err, "margins")) return fail(err);
  if (!valid_given(l_d))
    return fail(fmt::format("l_d = {}: expected a bound in [0, {:g}] N m", l_d->value, kMaxBoundValue));
  if (!valid_given(V_m))
    return fail(fmt::format("V_m = {}: expected a bound in [0, {:g}] rad/s", V_m->value, kMaxBoundValue));
  if (traces && !simulate) return fail("traces: needs simulate (the traces are the evidence's runs)");
  return true;
}

TheoremBounds certify_bounds(const ProblemSetup& setup, const CertifyOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) throw std::invalid_argument("CertifyOptions: " + why);
  TheoremBounds b;
  try {
    b = estimate_bounds(setup.model, setup.trajectory, opt.bounds, setup.problem.joint_box);
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    if (m.rfind("tube_margin:", 0) == 0)
      throw InputError(
          fmt::format("{}: {} {}: {}", setup.problem.path, opt.tube_margin_key, opt.bounds.tube_margin, m.substr(13)));
    throw InputError(fmt::format("{}: {}", setup.problem.path, m));
  }
  const BoundsFile* bf = opt.bounds_file ? &*opt.bounds_file : nullptr;
  if (bf) apply_bounds_file(b, *bf);
  try {
    if (opt.V_m) give_bound(b, "V_m", opt.V_m->value, opt.V_m->by);
    if (opt.l_d) {
      if (b.l_d && bf && bf->get("l_d"))
        b.notes.push_back(fmt::format("{} overrides l_d of {}", opt.l_d->by, bf->path));
      give_bound(b, "l_d", opt.l_d->value, opt.l_d->by);
    }
  } catch (const std::invalid_argument& e) {
    throw InputError(e.what());
  }
  const std::string who = opt.V_m ? fmt::format("{} {}", opt.V_m->by, opt.V_m->value)
                                  : fmt::format("{}: bounds.V_m.value {}", bf ? bf->path : "", b.V_m.raw);
  check_v_m_covers_reference(b, who);
  return b;
}

CertifyResult certify(const ProblemSetup& setup, const GainsFile& gf, const CertifyOptions& opt) {
  CertifyResult r;
  r.controller = opt.controller.value_or(gf.controller.value_or(ControllerType::npdsmc));
  r.gains_si = gf.si;
  check_gain_magnitudes(gf);
  SimOptions so = setup.problem.sim;
  so.feedforward = gf.feedforward;  // the simulation evidence runs the loop the gains file describes
  r.bounds = certify_bounds(setup, opt);
  if (opt.l_d)
    r.l_d_origin = LdOrigin::given;
  else if (r.bounds.l_d)
    r.l_d_origin = LdOrigin::bounds_file;
  else if (const auto rec = opt.use_recorded_l_d ? recorded_l_d(gf) : std::nullopt) {
    r.bounds.l_d = recorded_bound(*rec, gf, r.bounds.safety);
    r.l_d_origin = LdOrigin::recorded;
  }
  r.theorem_gains = theorem_gains(r.controller, r.gains_si);
  const double alpha = alpha_traj(setup.trajectory, r.theorem_gains.lambda, &r.alpha_t);
  std::optional<MarginAnalysis> margins;
  if (opt.margins)
    margins = analyse_margins(r.controller, r.gains_si, r.bounds.beta_1.value, r.bounds.beta_2.value,
                              setup.problem.plant.loop, opt.targets, MarginSearch{5});
  if (opt.simulate) {
    r.certificate.margins = margins;  // the delay sweep reads them
    simulate_evidence(setup, gf, opt, so, r);
  }
  // The algebra on the final bounds (a simulated l_d is known only after the first evidence run).
  Certificate cert = check_theorem(r.theorem_gains, r.bounds, alpha);
  cert.margins = std::move(margins);
  cert.assumptions = std::move(r.certificate.assumptions);
  cert.delay_sweep = std::move(r.certificate.delay_sweep);
  r.certificate = std::move(cert);
  r.l_d_text = l_d_text(r.l_d_origin, r.bounds, opt, gf);
  r.notes = certify_notes(r, setup.problem.period());
  r.feedforward_statement = feedforward_statement(gf.feedforward, opt.simulate);
  if (!r.feedforward_statement.empty()) r.notes.push_back(r.feedforward_statement);
  r.verdict = verdict_text(r.certificate, r.bounds) +
              (gf.feedforward.enabled() ? " (for the law (10) alone: feedforward is on, see the notes)" : "");
  r.holds = r.certificate.overall_holds();
  return r;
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
    if (!ev.assumption_2)
      v.push_back(fmt::format("Assumption 2 is unchecked (l_d unknown; the simulation saw max ||d|| = {} N m)",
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
  if (!margins.empty())
    why += std::string(why.empty() ? "the algebra (15)-(17) holds, but " : "; ") + "margins: " + margins;
  return "NOT CERTIFIED: " + why + ".";
}

}  // namespace deltatune
