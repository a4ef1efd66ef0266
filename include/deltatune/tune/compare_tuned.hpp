#pragma once
// The `compare --tuned` job: each law tuned by the tune job with the same options (config, budget, seed), then
// its tuned gains simulated on one scenario of the problem. The caller reads the config (TuneJobOptions::config);
// the job prints nothing (on_tune_start is the caller's progress line).
//
// Result: tunes[i] is law i's tune job result and runs[i] its tuned gains (TuneSummary::best) on the scenario,
// with the problem's SimOptions (record_trace as asked), labelled with the law's display name. For the laws
// (NPD, PD-SMC, NPD-SMC) in this order, improvement_vs_npd and improvement_vs_pdsmc are
// improvement_percent(rmse NPD-SMC, rmse other) (positive = NPD-SMC better).

#include <deltatune/sim/experiment.hpp>
#include <deltatune/tune/tune_job.hpp>

#include <functional>
#include <string>
#include <vector>

namespace deltatune {

struct CompareTunedOptions {
  TuneJobOptions job;  ///< the tune job's options for every law (its controller is set per law)
  std::vector<ControllerType> laws{ControllerType::npd, ControllerType::pdsmc, ControllerType::npdsmc};
  std::string scenario;       ///< scenario name; empty: the problem's first
  bool record_trace = false;  ///< keep each run's trace (for a report)
  std::function<void(ControllerType)> on_tune_start;  ///< called before each law's tune (a progress line)
  /// Runs one tune (the CLI's routes Ctrl-C to the stop flag); empty: run_tune_job.
  std::function<TuneJobResult(const ProblemSetup&, const TuneJobOptions&)> tune;

  /// At least one law (the tune job checks its own options: InputError naming the key).
  bool IsValid(std::string* why) const;
};

struct CompareTunedResult {
  std::string scenario;
  std::vector<TuneJobResult> tunes;  ///< one per law, in order
  std::vector<ControllerRun> runs;   ///< one per law: its tuned gains on the scenario
  bool paper_laws = false;           ///< the laws are NPD, PD-SMC, NPD-SMC in this order
  double improvement_vs_npd = 0;     ///< [%], when paper_laws
  double improvement_vs_pdsmc = 0;   ///< [%], when paper_laws
};

/// Runs the job; DELTATUNE_DEMAND(options.IsValid). The scenario name is checked first (InputError).
CompareTunedResult run_compare_tuned(const ProblemSetup& setup, const CompareTunedOptions& options);

}  // namespace deltatune
