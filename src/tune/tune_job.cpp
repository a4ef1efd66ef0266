#include <deltatune/tune/tune_job.hpp>

#include <deltatune/base/errors.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace deltatune {

namespace {

// Every scenario the config names is one of the problem's.
void check_scenario_names(const ProblemSetup& setup, const TuneConfig& cfg, const std::string& config_path) {
  for (const auto& n : cfg.scenarios) {
    try {
      (void)setup.problem.scenario(n);
    } catch (const InputError&) {
      std::string list;
      for (const auto& s : setup.problem.scenarios) list += (list.empty() ? "" : ", ") + s.name;
      throw InputError(fmt::format("{}: objective.scenarios: no scenario named '{}' in {}: expected one of {}",
                                   config_path, n, setup.problem.path, list));
    }
  }
}

// Step 2: estimated bounds, a bounds file's values overriding them, then the given V_m and l_d. A V_m below the
// reference's peak speed is refused here, certify's own up-front check: no gain set could be certified with it, so
// the search would spend its whole budget before saying so.
TheoremBounds job_bounds(const ProblemSetup& setup, const TuneJobOptions& o, const TuneConfig& cfg) {
  TheoremBounds b;
  try {
    b = estimate_bounds(setup.model, setup.trajectory, cfg.bounds, setup.problem.joint_box);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("{}: bounds: {}", o.config_path, e.what()));
  }
  const BoundsFile* bf = o.bounds_file ? &*o.bounds_file : nullptr;
  if (bf) apply_bounds_file(b, *bf);
  try {
    if (o.V_m) give_bound(b, "V_m", o.V_m->value, o.V_m->by);
    if (o.l_d) give_bound(b, "l_d", o.l_d->value, o.l_d->by);
  } catch (const std::invalid_argument& e) {
    throw InputError(e.what());
  }
  if (o.V_m)
    check_v_m_covers_reference(b, fmt::format("{} {}", o.V_m->by, o.V_m->value));
  else if (bf && bf->get("V_m"))
    check_v_m_covers_reference(b, fmt::format("{}: bounds.V_m.value {}", bf->path, b.V_m.raw));
  return b;
}

// Step 3's options.
TuneOptions search_options(const TuneJobOptions& o) {
  TuneOptions t;
  t.seed = o.seed;
  t.threads = o.threads;
  t.batch_width = o.batch_width;
  if (o.budget > 0) t.budget = static_cast<int>(o.budget);
  t.stop = o.stop;
  t.cluster = o.cluster;
  t.progress = o.progress;
  return t;
}

// Step 4: the result re-checked with certify's code, with the l_d the constraints used.
void recheck(const ProblemSetup& setup, const TuneJobOptions& o, TuneJobResult& run) {
  TheoremBounds b = run.bounds;
  if (!b.l_d) {
    BoundEstimate ld;
    ld.value = ld.raw = run.summary.best_result.l_d_used;
    ld.unit = "N m";
    ld.source = "simulated";
    ld.method = fmt::format("{} x max ||d(t)|| over the scenario runs of these gains", run.cfg.l_d_safety);
    b.l_d = ld;
  }
  const Gains tg = theorem_gains(run.cfg.controller, run.summary.best);
  run.certificate = check_theorem(tg, b, alpha_traj(setup.trajectory, tg.lambda));
  std::vector<Scenario> scs;
  if (run.cfg.scenarios.empty())
    scs = setup.problem.scenarios;
  else
    for (const auto& n : run.cfg.scenarios) scs.push_back(setup.problem.scenario(n));
  SimOptions so = setup.problem.sim;
  so.feedforward = run.cfg.feedforward;  // the evidence runs the loop that was tuned, feedforward included
  if (o.with_evidence) {
    run.evidence = collect_evidence(setup.model, setup.trajectory, run.cfg.controller, run.summary.best, scs, b, so);
    run.effective_law = effective_law(setup, run.cfg.controller, run.summary.best, so.feedforward, run.cfg.scenarios);
    if (run.cfg.margins)  // enforced: the advice meets the targets the search was given
      run.margin_advice = margin_advice(run.summary.margins, run.cfg.controller, run.summary.best, MarginSearch{});
    if (!run.certificate.holds) run.theorem_advice = theorem_advice(setup, tg, run.certificate, b);
  }
  run.bounds = b;
}

// Step 5's options: the config's bounds and margin targets, simulated, the job's seed and threads.
VerdictOptions verdict_options(const TuneJobOptions& o, const TuneConfig& cfg) {
  VerdictOptions v;
  v.certify.bounds = cfg.bounds;
  v.certify.bounds_file = o.bounds_file;
  v.certify.targets = cfg.margins.value_or(MarginTargets{});
  v.certify.controller = cfg.controller;
  v.certify.simulate = true;
  v.certify.cluster = o.cluster;
  v.seed = o.seed;
  v.threads = o.threads;
  v.stop = o.stop;
  v.simulate_option = "certify --simulate";
  v.budget_option = "--falsify-budget N";
  v.explain = false;  // the job explains its result itself (effective_law, margin_advice, theorem_advice)
  return v;
}

GainsFile in_memory_gains(const TuneConfig& cfg, const Gains& g, std::string path, std::string note) {
  GainsFile gf;
  gf.path = std::move(path);
  gf.controller = cfg.controller;
  gf.user = gf.si = g;
  gf.note = std::move(note);
  gf.feedforward = cfg.feedforward;
  return gf;
}

// Step 5.
void verdicts(const ProblemSetup& setup, const TuneJobOptions& o, TuneJobResult& run) {
  VerdictOptions v = verdict_options(o, run.cfg);
  if (run.cfg.l_d) v.certify.l_d = GivenBound{*run.cfg.l_d, "the config's constraints.l_d"};
  run.start_verdict = judge(setup, in_memory_gains(run.cfg, run.cfg.start, run.cfg.start_source, ""), v);
  v.certify.l_d.reset();
  v.falsify_budget = o.verdict_falsify_budget;
  run.verdict = judge(setup, in_memory_gains(run.cfg, run.summary.best, "the tuned gains",
                                             tuned_l_d_note(run.summary)),
                      v);
}

}  // namespace

std::string tuned_l_d_note(const TuneSummary& s) {
  return fmt::format("l_d {:.4g} N m {}", s.best_result.l_d_used, s.l_d_source);
}

TuneReportRuns tune_report_runs(const ProblemSetup& setup, const TuneJobResult& run) {
  const TuneConfig& cfg = run.cfg;
  const TuneSummary& s = run.summary;
  const Scenario& sc =
      cfg.scenarios.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(cfg.scenarios.front());
  SimOptions so = setup.problem.sim;
  so.feedforward = cfg.feedforward;
  TuneReportRuns r;
  r.scenario = sc.name;
  if (s.margins) {
    const MarginAnalysis& m = *s.margins;
    std::vector<Scenario> tuned;
    for (const auto& t : s.best_result.scenarios) tuned.push_back(setup.problem.scenario(t.scenario));
    const int beyond = std::max(m.targets.extra_delay, static_cast<int>(std::ceil(m.worst_delay_margin_periods)));
    const int upto = std::min(kMaxDelaySteps, m.loop.delay_steps + beyond + 1);
    r.delay_sweep = delay_sweep(setup.model, setup.trajectory, cfg.controller, s.best, tuned, so, m, upto);
  }
  so.record_trace = true;
  r.before = simulate(setup.model, setup.trajectory, cfg.controller, cfg.start, sc, so);
  r.after = simulate(setup.model, setup.trajectory, cfg.controller, s.best, sc, so);
  return r;
}

TuneConfig TuneJobOptions::effective_config() const {
  TuneConfig c = config;
  if (controller) c.controller = *controller;
  if (pm_deg || gm_db || ms || extra_delay) {
    MarginTargets t = c.margins.value_or(MarginTargets{});
    if (pm_deg) t.pm_deg = *pm_deg;
    if (gm_db) t.gm_db = *gm_db;
    if (ms) t.ms = *ms;
    if (extra_delay) t.extra_delay = *extra_delay;
    c.margins = t;
  }
  if (start) {
    c.start = *start;
    c.start_source = "the previous round's tuned gains";
  }
  if (!c.scenarios.empty()) c.scenarios.insert(c.scenarios.end(), extra_scenarios.begin(), extra_scenarios.end());
  if (feedforward_kind) c.feedforward.kind = *feedforward_kind;
  if (feedforward_model) {
    c.feedforward.model = feedforward_model->model;
    c.feedforward.source = feedforward_model->source;
  }
  return c;
}

bool TuneJobOptions::IsValid(std::string* why) const {
  const auto fail = [why](std::string text) {
    if (why) *why = std::move(text);
    return false;
  };
  if (budget != 0 && (budget < 1 || budget > kMaxTuneBudget))
    return fail(fmt::format("budget {}: expected 1 to {} evaluations (or 0: the config's)", budget, kMaxTuneBudget));
  if (threads < 1 || threads > kMaxTuneThreads)
    return fail(fmt::format("threads {}: expected 1 to {}", threads, kMaxTuneThreads));
  for (const auto* g : {&V_m, &l_d})
    if (*g && !(std::isfinite((*g)->value) && (*g)->value >= 0 && (*g)->value <= kMaxBoundValue))
      return fail(fmt::format("{} {}: expected a bound >= 0 and <= {:g} {} (SI, joint side)", (*g)->by, (*g)->value,
                              kMaxBoundValue, g == &V_m ? "rad/s" : "N m"));
  if (pm_deg || gm_db || ms || extra_delay) {
    const std::optional<MarginTargets> m = effective_config().margins;
    std::string err;
    if (m && !m->is_valid(&err, "margins")) return fail(err);
  }
  return true;
}

TuneJobResult run_tune_job(const ProblemSetup& setup, const TuneJobOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw InputError(why);
  TuneJobResult run;
  run.cfg = o.effective_config();
  check_scenario_names(setup, run.cfg, o.config_path);
  run.bounds = job_bounds(setup, o, run.cfg);
  if (o.l_d) run.cfg.l_d = run.bounds.l_d->value;  // a given l_d replaces the config's (source "given")
  if (run.cfg.l_d)
    run.fixed_l_d = *run.cfg.l_d;
  else if (run.bounds.l_d)
    run.fixed_l_d = run.bounds.l_d->value;
  run.summary = tune(setup, run.cfg, run.bounds, run.fixed_l_d, search_options(o));
  recheck(setup, o, run);
  if (o.with_verdicts) verdicts(setup, o, run);
  if (o.with_report_runs) run.report_runs = tune_report_runs(setup, run);
  return run;
}

}  // namespace deltatune
