#include <deltatune/sim/compare.hpp>

#include <deltatune/base/check.hpp>

namespace deltatune {

bool CompareOptions::IsValid(std::string* why) const {
  if (sets.empty()) {
    if (why) *why = "CompareOptions::sets: expected at least one law with its gains";
    return false;
  }
  return true;
}

CompareResult run_compare(const ProblemSetup& setup, const CompareOptions& options) {
  std::string why;
  DELTATUNE_DEMAND(options.IsValid(&why), why.c_str());
  const Scenario& sc =
      options.scenario.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(options.scenario);
  SimOptions sim_opt = setup.problem.sim;
  sim_opt.record_trace = options.record_trace;
  CompareResult r;
  r.scenario = sc.name;
  r.runs = compare_controllers(setup, sc, options.sets, sim_opt);
  r.all_finished = true;
  for (const ControllerRun& run : r.runs) r.all_finished = r.all_finished && run.result.status == SimStatus::ok;
  r.paper_laws = r.runs.size() == 3 && r.runs[0].type == ControllerType::npd &&
                 r.runs[1].type == ControllerType::pdsmc && r.runs[2].type == ControllerType::npdsmc;
  if (r.paper_laws && r.all_finished) {
    const double n = r.runs[2].result.metrics.rmse;
    r.improvement_vs_npd = improvement_percent(n, r.runs[0].result.metrics.rmse);
    r.improvement_vs_pdsmc = improvement_percent(n, r.runs[1].result.metrics.rmse);
  }
  return r;
}

}  // namespace deltatune
