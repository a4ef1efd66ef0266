#include <deltatune/tune/tune_rounds.hpp>

#include <deltatune/base/errors.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <optional>

namespace deltatune {

namespace {

// Every tunable (the twelve gains and phi) equal.
bool same_tunables(const Gains& a, const Gains& b) {
  for (int i = 0; i <= kPhiIndex; ++i)
    if (gain_value(a, i) != gain_value(b, i)) return false;
  return true;
}

// Falsify one round's gains over the problem's set: the round's falsify fields.
FalsifyResult falsify_round(const ProblemSetup& setup, const TuneRoundsOptions& o, const TuneJobResult& run,
                            FalsifyRound& fr) {
  FalsifyOptions fo;
  fo.budget = o.falsify_budget;
  fo.seed = o.tune.seed;
  fo.threads = o.tune.threads;
  fo.stop = o.tune.stop;
  fo.cluster = o.tune.cluster;
  const FalsifyTarget t = falsify_target(setup, run.cfg.controller, run.summary.best, run.cfg.feedforward);
  FalsifyResult r = falsify(t, fo);
  fr.falsified_run = true;
  fr.counterexample = r.counterexample();
  fr.falsify_evaluations = r.evaluations;
  fr.worst_rho = r.worst.rho;
  fr.binding = r.worst.binding;
  fr.point = point_text(t.set, r.worst.values);
  return r;
}

// A counterexample the set already holds, or gains the re-tune did not change, would only repeat the round: the
// tune's constraints (or its objective's aggregation) keep it from the worst case. Empty when neither.
std::string repeat_note(const std::vector<FalsifyRound>& rounds, const FalsifyRound& fr, const TuneJobResult& run,
                        const std::optional<Gains>& previous) {
  const bool repeated =
      std::any_of(rounds.begin(), rounds.end(), [&](const FalsifyRound& p) { return p.point == fr.point; });
  const bool unchanged = previous && same_tunables(*previous, run.summary.best);
  if (!fr.counterexample || !(repeated || unchanged)) return {};
  const auto& m = run.summary.margins;
  return fmt::format(
      "{}: the rounds stop{}; feedforward, other margin targets or objective.aggregation max may reach it",
      unchanged ? "the re-tune returned the same gains" : "this worst case is already a scenario",
      m ? fmt::format(" (the result's worst PM {:.1f} deg against the target {:.0f} deg)", m->worst_pm_deg,
                      m->targets.pm_deg)
        : "");
}

}  // namespace

bool TuneRoundsOptions::IsValid(std::string* why) const {
  const auto fail = [why](std::string text) {
    if (why) *why = std::move(text);
    return false;
  };
  if (rounds < 1 || rounds > kMaxFalsifyRounds)
    return fail(fmt::format("rounds {}: expected 1 to {}", rounds, kMaxFalsifyRounds));
  if (falsify_budget < 1 || falsify_budget > kMaxFalsifyBudget)
    return fail(fmt::format("falsify_budget {}: expected 1 to {} evaluations", falsify_budget, kMaxFalsifyBudget));
  return tune.IsValid(why);
}

TuneRoundsResult run_tune_rounds(ProblemSetup& setup, const TuneRoundsOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw InputError(why);
  (void)falsify_target(setup, ControllerType::npdsmc, Gains{}, Feedforward{});  // the problem has a set and a spec
  TuneRoundsResult res;
  TuneJobOptions job = o.tune;
  job.with_report_runs = false;  // the last round's, after the loop
  std::optional<Gains> previous;
  for (int k = 1; k <= o.rounds; ++k) {
    res.last = run_tune_job(setup, job);
    const TuneJobResult& run = res.last;
    FalsifyRound fr;
    fr.round = k;
    fr.tune_evaluations = run.summary.evaluations;
    fr.feasible = run.summary.feasible;
    if (!run.summary.best_result.scenarios.empty())
      fr.nominal_rmse = run.summary.best_result.scenarios.front().metrics.rmse;
    if (!fr.feasible || run.summary.termination == TuneTermination::interrupted) {
      res.rounds.push_back(fr);
      if (o.on_round) o.on_round(fr, run);
      break;
    }
    const FalsifyResult r = falsify_round(setup, o, run, fr);
    res.falsified = r.counterexample();
    fr.note = repeat_note(res.rounds, fr, run, previous);
    previous = run.summary.best;
    const bool stop =
        !r.counterexample() || k == o.rounds || r.termination == FalsifyTermination::interrupted || !fr.note.empty();
    if (!stop) {
      fr.added = fmt::format("falsified_round{}", k);
      setup.problem.scenarios.push_back(Scenario{fr.added, r.worst.plant});
      job.extra_scenarios.push_back(fr.added);
      job.start = run.summary.best;
    }
    res.rounds.push_back(fr);
    if (o.on_round) o.on_round(fr, run);
    if (stop) break;
  }
  if (o.tune.with_report_runs) res.last.report_runs = tune_report_runs(setup, res.last);
  return res;
}

}  // namespace deltatune
