#include <fmt/format.h>

#include <deltatune/falsify/falsify_job.hpp>
#include <stdexcept>

namespace deltatune {

bool FalsifyJobOptions::IsValid(std::string* why) const {
  std::string m;
  if (search.budget < 1 || search.budget > kMaxFalsifyBudget)
    m = fmt::format("budget {}: expected 1 to {} evaluations", search.budget, kMaxFalsifyBudget);
  else if (search.threads < 1 || search.threads > kMaxFalsifyThreads)
    m = fmt::format("threads {}: expected 1 to {}", search.threads, kMaxFalsifyThreads);
  if (why && !m.empty()) *why = m;
  return m.empty();
}

namespace {

FalsifyResult search(const FalsifyTarget& target, const FalsifyJobOptions& o, FalsifyMethod method) {
  FalsifyOptions so = o.search;
  so.method = method;
  so.progress = nullptr;
  if (o.progress)
    so.progress = [&o, method](long evals, long total, double worst, double wall) {
      o.progress(method, evals, total, worst, wall);
    };
  FalsifyResult r = falsify(target, so);
  if (o.done) o.done();
  return r;
}

}  // namespace

FalsifyJobResult run_falsify_job(const FalsifyTarget& target, const FalsifyJobOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("falsify job options: " + why);
  FalsifyJobResult j;
  j.result = search(target, o, o.search.method);
  if (o.with_baseline && o.search.method == FalsifyMethod::optimiser && !j.interrupted())
    j.baseline = search(target, o, FalsifyMethod::random);
  // The problem's sampled (Monte Carlo) plants, beside the search: the share of them the spec holds on.
  const ProblemSetup& setup = *target.setup;
  if (setup.problem.monte_carlo.count > 0 && !j.interrupted())
    j.samples =
        sample_statistics(setup, target.controller, target.gains, target.feedforward, target.spec, o.search.cluster);
  if (o.with_report_runs) {
    SimOptions so = setup.problem.sim;
    so.feedforward = target.feedforward;
    so.record_trace = true;
    j.nominal =
        simulate(setup.model, setup.trajectory, target.controller, target.gains, setup.problem.scenarios.front(), so);
    j.worst = evaluate_point(target, j.result.worst.values, o.search.seed, true).run;
  }
  return j;
}

}  // namespace deltatune
