#include <deltatune/tune/compare_tuned.hpp>

#include <deltatune/base/check.hpp>

namespace deltatune {

bool CompareTunedOptions::IsValid(std::string* why) const {
  if (laws.empty()) {
    if (why) *why = "CompareTunedOptions::laws: expected at least one law";
    return false;
  }
  return true;  // the job's own options are checked by the tune job (InputError naming the key)
}

CompareTunedResult run_compare_tuned(const ProblemSetup& setup, const CompareTunedOptions& options) {
  std::string why;
  DELTATUNE_DEMAND(options.IsValid(&why), why.c_str());
  const Scenario& sc =
      options.scenario.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(options.scenario);
  SimOptions sim_opt = setup.problem.sim;
  sim_opt.record_trace = options.record_trace;
  CompareTunedResult r;
  r.scenario = sc.name;
  for (ControllerType t : options.laws) {
    if (options.on_tune_start) options.on_tune_start(t);
    TuneJobOptions job = options.job;
    job.controller = t;
    TuneJobResult tr = options.tune ? options.tune(setup, job) : run_tune_job(setup, job);
    ControllerRun run{display_name(t), t, "(tuned)", tr.summary.best, {}, {}};
    run.result = simulate(setup.model, setup.trajectory, t, tr.summary.best, sc, sim_opt);
    r.runs.push_back(std::move(run));
    r.tunes.push_back(std::move(tr));
  }
  r.paper_laws = r.runs.size() == 3 && r.runs[0].type == ControllerType::npd &&
                 r.runs[1].type == ControllerType::pdsmc && r.runs[2].type == ControllerType::npdsmc;
  if (r.paper_laws) {
    const double n = r.runs[2].result.metrics.rmse;
    r.improvement_vs_npd = improvement_percent(n, r.runs[0].result.metrics.rmse);
    r.improvement_vs_pdsmc = improvement_percent(n, r.runs[1].result.metrics.rmse);
  }
  return r;
}

}  // namespace deltatune
