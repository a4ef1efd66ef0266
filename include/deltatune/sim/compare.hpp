#pragma once
// The compare job: NPD vs PD-SMC vs NPD-SMC (or any laws) on one scenario of a problem, each with its gains.
// The caller loads the problem and the gains files; the job runs, measures and prints nothing.
//
// Result: runs[i] is options.sets[i] simulated on the scenario with the problem's SimOptions (record_trace as
// asked); when the runs are (NPD, PD-SMC, NPD-SMC) and all finished, improvement_vs_npd and
// improvement_vs_pdsmc are improvement_percent(rmse NPD-SMC, rmse other) (positive = NPD-SMC better).

#include <deltatune/sim/experiment.hpp>

#include <string>
#include <utility>
#include <vector>

namespace deltatune {

struct CompareOptions {
  std::vector<std::pair<ControllerType, GainsFile>> sets;  ///< each law with its gains, in the order to run
  std::string scenario;                                    ///< scenario name; empty: the problem's first
  bool record_trace = false;                               ///< keep each run's trace (for a report)

  /// At least one set; the problem's scenario name is checked by the job (InputError).
  bool IsValid(std::string* why) const;
};

struct CompareResult {
  std::string scenario;            ///< the scenario run
  std::vector<ControllerRun> runs;  ///< one per set, in order
  bool all_finished = false;        ///< every run's status is ok
  bool paper_laws = false;          ///< the sets are NPD, PD-SMC, NPD-SMC in this order
  double improvement_vs_npd = 0;    ///< [%], when paper_laws && all_finished
  double improvement_vs_pdsmc = 0;  ///< [%], when paper_laws && all_finished
};

/// Runs the compare job; DELTATUNE_DEMAND(options.IsValid).
CompareResult run_compare(const ProblemSetup& setup, const CompareOptions& options);

}  // namespace deltatune
