// The one verdict (verdict/verdict.hpp): the certify job, the spec's simulations, and the four parts.
#include <deltatune/verdict/verdict.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace deltatune {

namespace {

std::string g4(double v) { return std::isfinite(v) ? fmt::format("{:.4g}", v) : std::string("(non-finite)"); }

std::string joined(const std::vector<std::string>& v, const char* sep = ", ") {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

/// Where l_d came from, in words (no path: the same gains give the same text from every command).
std::string l_d_source(const CertifyResult& r) {
  const BoundEstimate& e = *r.bounds.l_d;
  switch (r.l_d_origin) {
    case LdOrigin::given:
      return r.l_d_text;  // "given by --ld"
    case LdOrigin::bounds_file:
      return "the bounds file (" + e.source + ")";
    case LdOrigin::recorded:
      return e.method.find(" simulated)") != std::string::npos
                 ? "recorded in the gains file's note, simulated by tune from these gains' own runs: Assumption 2 "
                   "holds by construction"
                 : "recorded in the gains file's note";
    case LdOrigin::simulated:
      return fmt::format("simulated: {} x max ||d(t)|| of these gains' own runs: Assumption 2 holds by construction",
                         kSimulatedLdFactor);
    case LdOrigin::none:
      break;
  }
  return "unknown";
}

VerdictPart theorem_part(const CertifyResult& r) {
  VerdictPart p;
  const Certificate& c = r.certificate;
  const TheoremBounds& b = r.bounds;
  p.numbers.push_back({"V_m", b.V_m.value, "rad/s", b.V_m.source});
  if (b.l_d) p.numbers.push_back({"l_d", b.l_d->value, "N m", l_d_source(r)});
  bool unchecked = false;
  std::vector<std::string> fails;
  for (const InequalityCheck& q : c.inequalities) {
    if (q.checkable) p.numbers.push_back({"margin_" + q.id, q.margin, q.unit, "(" + q.id + "): lhs - rhs"});
    if (!q.checkable) {
      unchecked = true;
    } else if (!q.holds) {
      p.misses.push_back("(" + q.id + ")");
      fails.push_back(fmt::format("({}) fails by {} {}", q.id, g4(-q.margin), q.unit));
    }
  }
  const std::string bounds = fmt::format("V_m {} rad/s ({})", g4(b.V_m.value), b.V_m.source) +
                             (b.l_d ? fmt::format(", l_d {} N m ({})", g4(b.l_d->value), l_d_source(r)) : "");
  if (!fails.empty()) {
    p.status = PartStatus::fails;
    p.why = joined(fails, "; ") + " with " + bounds;
  } else if (unchecked) {
    p.status = PartStatus::not_checked;
    p.why = "l_d is unknown, so (15) is not checked ((16) and (17) hold); " + bounds;
    p.check_with = "--ld, a fit's --bounds, or --simulate (l_d then by construction)";
    p.misses.push_back("(15) unchecked");
  } else {
    p.status = PartStatus::holds;
    p.why = "(15), (16) and (17) hold with " + bounds;
  }
  return p;
}

std::vector<std::string> margin_misses(const MarginAnalysis& m) {
  const MarginTargets& t = m.targets;
  std::vector<std::string> v;
  if (m.worst_pm_deg < t.pm_deg) v.push_back(fmt::format("PM {:.1f} deg", m.worst_pm_deg));
  if (m.worst_gm_db < t.gm_db) v.push_back(fmt::format("GM {:.1f} dB", m.worst_gm_db));
  if (m.worst_ms > t.ms) v.push_back(fmt::format("M_s {:.2f}", m.worst_ms));
  if (!(m.worst_spectral_radius < 1.0)) v.push_back(fmt::format("unstable at delay {}", m.loop.delay_steps));
  if (!(m.worst_spectral_radius_extra < 1.0))
    v.push_back(fmt::format("unstable at delay {}", m.loop.delay_steps + t.extra_delay));
  return v;
}

VerdictPart margins_part(const CertifyResult& r) {
  VerdictPart p;
  const auto& mm = r.certificate.margins;
  if (!mm) {
    p.why = "the sampled-data margins were not analysed";
    p.check_with = "--margins on";
    return p;
  }
  const MarginAnalysis& m = *mm;
  const MarginTargets& t = m.targets;
  const std::string src = fmt::format("worst over the J x k_p x k_d box of the loop sampled at {:.3g} ms, delay {}",
                                      1e3 * m.loop.period, m.loop.delay_steps);
  p.numbers = {{"worst_pm_deg", m.worst_pm_deg, "deg", src},
               {"worst_gm_db", m.worst_gm_db, "dB", src},
               {"worst_ms", m.worst_ms, "-", src},
               {"worst_delay_margin_periods", m.worst_delay_margin_periods, "periods", src},
               {"pm_target_deg", t.pm_deg, "deg", "target"},
               {"gm_target_db", t.gm_db, "dB", "target"},
               {"ms_target", t.ms, "-", "target"},
               {"extra_delay_target", static_cast<double>(t.extra_delay), "periods", "target"}};
  p.misses = margin_misses(m);
  p.status = m.holds ? PartStatus::holds : PartStatus::fails;
  p.why = m.holds ? fmt::format("worst PM {:.1f} deg, GM {:.2f} dB, M_s {:.3f}, stable at delay {} + {}: targets met",
                                m.worst_pm_deg, m.worst_gm_db, m.worst_ms, m.loop.delay_steps, t.extra_delay)
                  : "missed: " + joined(m.failures);
  return p;
}

VerdictPart simulation_part(const CertifyResult& r, const VerdictOptions& o) {
  VerdictPart p;
  const Certificate& c = r.certificate;
  if (!c.assumptions) {
    p.why = "Assumptions 1 and 2 along the scenarios and the delay sweep were not simulated";
    p.check_with = o.simulate_option;
    return p;
  }
  const SimulationEvidence& ev = *c.assumptions;
  const TheoremBounds& b = r.bounds;
  p.numbers.push_back({"max_qdot_norm", ev.max_qdot_norm, "rad/s", "simulated on " + ev.max_qdot_scenario});
  p.numbers.push_back({"max_d_norm", ev.max_d_norm, "N m", "(3) exactly, simulated on " + ev.max_d_scenario});
  std::vector<std::string> why;
  if (!ev.all_finished) {
    p.misses.push_back("a run did not finish");
    why.push_back("a simulated run did not finish");
  }
  if (!ev.assumption_1) {
    p.misses.push_back("Assumption 1");
    why.push_back(fmt::format("Assumption 1: max ||qdot|| {} rad/s > V_m {} rad/s on {}", g4(ev.max_qdot_norm),
                              g4(b.V_m.value), ev.max_qdot_scenario));
  }
  if (ev.assumption_2 && !*ev.assumption_2) {
    p.misses.push_back("Assumption 2");
    why.push_back(fmt::format("Assumption 2: max ||d|| {} N m > l_d {} N m on {}", g4(ev.max_d_norm),
                              g4(b.l_d->value), ev.max_d_scenario));
  }
  if (c.delay_sweep) {
    p.numbers.push_back({"required_delay", static_cast<double>(c.delay_sweep->required_delay), "periods",
                         "the plant's delay plus the margins' extra delay"});
    if (!c.delay_sweep->holds) {
      p.misses.push_back("delay sweep");
      why.push_back(fmt::format("the delay sweep has an event at or below delay {}", c.delay_sweep->required_delay));
    }
  }
  const bool bad = !why.empty();
  p.status = bad ? PartStatus::fails : PartStatus::holds;
  if (!bad)
    p.why = fmt::format("Assumption 1 (max ||qdot|| {} <= V_m {} rad/s){} on {} scenario(s){}", g4(ev.max_qdot_norm),
                        g4(b.V_m.value),
                        ev.assumption_2 ? fmt::format(" and Assumption 2 (max ||d|| {} <= l_d {} N m{})",
                                                      g4(ev.max_d_norm), g4(b.l_d->value),
                                                      r.l_d_origin == LdOrigin::simulated ? ", by construction" : "")
                                        : std::string(""),
                        ev.scenarios.size(), c.delay_sweep ? ", no event in the delay sweep" : "");
  else
    p.why = joined(why, "; ");
  return p;
}

/// The spec part's numbers and misses from the named runs, the sampled plants and the search.
void spec_findings(const SpecEvidence& s, VerdictPart& p, std::vector<std::string>& why) {
  const SpecRun* worst = nullptr;
  for (const SpecRun& n : s.named)
    if (!worst || n.rho < worst->rho) worst = &n;
  if (worst) {
    p.numbers.push_back({"named_lowest_rho", worst->rho, "-", worst->scenario + " (" + worst->binding + ")"});
    std::size_t meeting = 0;
    for (const SpecRun& n : s.named) meeting += n.rho >= 0 ? 1 : 0;
    why.push_back(fmt::format("{} of {} named scenarios meet it (lowest rho {:+.4f} on {}, {})", meeting,
                              s.named.size(), worst->rho, worst->scenario, worst->binding));
    if (worst->rho < 0) p.misses.push_back(fmt::format("spec on {}", worst->scenario));
  }
  if (s.samples && !s.samples->runs.empty()) {
    const SampleStatistics& st = *s.samples;
    p.numbers.push_back({"sampled_share", st.fraction, "-",
                         fmt::format("{} of {} Monte Carlo plants, 95 % Wilson interval [{:.4f}, {:.4f}]", st.meeting,
                                     st.runs.size(), st.ci_lo, st.ci_hi)});
    why.push_back(fmt::format("{} of {} sampled plants ({:.1f} %, 95 % interval [{:.1f}, {:.1f}] %)", st.meeting,
                              st.runs.size(), 100.0 * st.fraction, 100.0 * st.ci_lo, 100.0 * st.ci_hi));
    if (st.meeting < st.runs.size())  // the share that misses it, not the share that meets it
      p.misses.push_back(fmt::format("spec on {} of {} sampled plants", st.runs.size() - st.meeting, st.runs.size()));
  }
  if (s.search) {
    const FalsifyResult& f = *s.search;
    p.numbers.push_back({"search_lowest_rho", f.worst.rho, "-",
                         fmt::format("falsify over the uncertainty set, {} of budget {} evaluations, seed {}: {}",
                                     f.evaluations, s.budget, s.seed, s.search_point)});
    why.push_back(fmt::format("the search of the uncertainty set ({} evaluations, seed {}): lowest rho {:+.4f} ({}){}",
                              f.evaluations, s.seed, f.worst.rho, f.worst.binding,
                              f.counterexample() ? " at " + s.search_point : ""));
    if (f.counterexample()) p.misses.push_back(fmt::format("spec rho {:+.3f}", f.worst.rho));
  }
}

VerdictPart spec_part(const CertifyResult& r, const SpecEvidence& s, const VerdictOptions& o) {
  VerdictPart p;
  if (!s.has_spec) {
    p.why = "the problem states no spec (no `spec:` block)";
    p.check_with = "a `spec:` block, and an `uncertainty:` set to search, in the problem file";
    return p;
  }
  if (!r.certificate.assumptions) {
    p.why = "the problem's spec was not simulated";
    p.check_with = o.simulate_option + (s.has_uncertainty ? " and " + o.budget_option : "");
    return p;
  }
  std::vector<std::string> why;
  spec_findings(s, p, why);
  if (s.has_uncertainty && !s.search) p.check_with = o.budget_option + " searches the uncertainty set";
  p.status = p.misses.empty() ? PartStatus::holds : PartStatus::fails;
  p.why = (p.misses.empty() ? "meets the spec: " : "misses the spec: ") + joined(why, "; ");
  if (s.search && s.search->counterexample() && s.with_feedforward) {
    const double rho = s.with_feedforward->worst.rho;
    p.why += fmt::format(
        "; the same gains with inverse-dynamics feedforward (nominal model) {} it over the same search (lowest rho "
        "{:+.4f})",
        rho >= 0 ? "meet" : "still miss", rho);
  }
  return p;
}

// The spec's runs on the named scenarios (settle time as the spec's, the gains file's feedforward).
std::vector<SpecRun> named_spec_runs(const ProblemSetup& setup, ControllerType type, const Gains& g,
                                     const Feedforward& ff) {
  SimOptions so = setup.problem.sim;
  so.feedforward = ff;
  so.settle_time = setup.problem.spec.settle_time;
  std::vector<SpecRun> out;
  for (const Scenario& sc : setup.problem.scenarios) {
    if (sc.sampled) continue;
    const SimResult run = simulate(setup.model, setup.trajectory, type, g, sc, so);
    SpecRun s{sc.name, 0, ""};
    s.rho = robustness(evaluate_spec(setup.problem.spec, run, setup.trajectory.duration()), &s.binding);
    out.push_back(s);
  }
  return out;
}

FalsifyResult search_set(const ProblemSetup& setup, ControllerType type, const Gains& g, const Feedforward& ff,
                         const VerdictOptions& o, std::string* point) {
  FalsifyOptions fo;
  fo.budget = o.falsify_budget;
  fo.seed = o.seed;
  fo.threads = o.threads;
  fo.stop = o.stop;
  fo.cluster = o.certify.cluster;
  const FalsifyTarget t = falsify_target(setup, type, g, ff);
  FalsifyResult f = falsify(t, fo);
  if (point) *point = point_text(t.set, f.worst.values);
  return f;
}

SpecEvidence spec_evidence(const ProblemSetup& setup, const GainsFile& gf, const CertifyResult& r,
                           const VerdictOptions& o) {
  SpecEvidence s;
  s.has_spec = !setup.problem.spec.empty();
  s.has_uncertainty = !setup.problem.uncertainty.empty();
  s.seed = o.seed;
  if (!s.has_spec || !o.certify.simulate) return s;
  s.named = named_spec_runs(setup, r.controller, r.gains_si, gf.feedforward);
  s.samples = r.samples;
  if (!s.has_uncertainty || o.falsify_budget <= 0) return s;
  s.budget = o.falsify_budget;
  s.search = search_set(setup, r.controller, r.gains_si, gf.feedforward, o, &s.search_point);
  if (s.search->counterexample() && !gf.feedforward.enabled() && o.measure_feedforward) {
    Feedforward ff;
    ff.kind = FeedforwardKind::inverse_dynamics;
    s.with_feedforward = search_set(setup, r.controller, r.gains_si, ff, o, nullptr);
  }
  return s;
}

}  // namespace

const char* to_string(PartStatus s) {
  switch (s) {
    case PartStatus::holds:
      return "holds";
    case PartStatus::fails:
      return "fails";
    case PartStatus::not_checked:
      return "not_checked";
  }
  return "?";
}

std::vector<std::string> Verdict::misses() const {
  std::vector<std::string> v;
  for (const VerdictPart* p : {&theorem, &margins, &simulation, &spec})
    v.insert(v.end(), p->misses.begin(), p->misses.end());
  return v;
}

std::string Verdict::short_text() const {
  const std::vector<std::string> m = misses();
  return m.empty() ? (holds ? "holds" : "not checked") : "misses " + joined(m);
}

bool VerdictOptions::IsValid(std::string* why) const {
  if (!certify.IsValid(why)) return false;
  if (falsify_budget < 0 || falsify_budget > kMaxFalsifyBudget) {
    if (why) *why = fmt::format("falsify_budget {}: expected 0 to {} evaluations", falsify_budget, kMaxFalsifyBudget);
    return false;
  }
  return true;
}

Verdict assemble_verdict(const CertifyResult& r, const SpecEvidence& spec, const VerdictOptions& o) {
  Verdict v;
  v.theorem = theorem_part(r);
  v.margins = margins_part(r);
  v.simulation = simulation_part(r, o);
  v.spec = spec_part(r, spec, o);
  v.holds = v.theorem.status == PartStatus::holds && v.margins.status != PartStatus::fails &&
            v.simulation.status != PartStatus::fails && v.spec.status != PartStatus::fails;
  return v;
}

VerdictResult judge(const ProblemSetup& setup, const GainsFile& gf, const VerdictOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("VerdictOptions: " + why);
  VerdictResult r;
  r.certify = certify(setup, gf, o.certify);
  r.spec = spec_evidence(setup, gf, r.certify, o);
  r.verdict = assemble_verdict(r.certify, r.spec, o);
  if (o.explain) {
    const CertifyResult& c = r.certify;
    r.effective_law = effective_law(setup, c.controller, c.gains_si, gf.feedforward);
    r.margin_advice = margin_advice(c.certificate.margins, c.controller, c.gains_si, MarginSearch{});
    r.theorem_advice = theorem_advice(setup, c.theorem_gains, c.certificate, c.bounds);
  }
  return r;
}

std::string verdict_line(const VerdictResult& r) {
  const Verdict& v = r.verdict;
  std::string s;
  if (v.holds)
    s = r.certify.verdict;
  else if (r.certify.holds)  // the certificate holds: the spec is what fails
    s = "NOT CERTIFIED: (15)-(17), the margins and the simulation hold, but the spec fails (" + joined(v.spec.misses) +
        "; see the spec line).";
  else
    s = r.certify.verdict;
  std::vector<std::string> unchecked;
  for (const auto& [name, p] : {std::pair<const char*, const VerdictPart*>{"theorem", &v.theorem},
                                {"margins", &v.margins},
                                {"simulation", &v.simulation},
                                {"spec", &v.spec}})
    if (p->status == PartStatus::not_checked) unchecked.push_back(fmt::format("{} ({})", name, p->check_with));
  if (!unchecked.empty()) s += " Not checked: " + joined(unchecked, "; ") + ".";
  return s;
}

std::vector<VerdictResult> judge_each(const ProblemSetup& setup,
                                      const std::vector<std::pair<ControllerType, GainsFile>>& sets,
                                      const VerdictOptions& options) {
  std::vector<VerdictResult> out;
  for (const auto& [type, gf] : sets) {
    VerdictOptions o = options;
    o.certify.controller = type;
    out.push_back(judge(setup, gf, o));
  }
  return out;
}

}  // namespace deltatune
