#pragma once
// The compare job: NPD vs PD-SMC vs NPD-SMC (or any laws) on one scenario of a problem, each with its gains.
// The caller loads the problem and the gains files; the job runs, measures and prints nothing.
//
// Result: runs[i] is options.sets[i] simulated on the scenario with the problem's SimOptions (record_trace as
// asked), labelled options.labels[i] (default: the law's display name); when the runs are (NPD, PD-SMC, NPD-SMC)
// and all finished, improvement_vs_npd and improvement_vs_pdsmc are improvement_percent(rmse NPD-SMC, rmse other)
// (positive = NPD-SMC better); when all finished, improvement_vs_first[i] = improvement_percent(rmse i, rmse 0)
// (any laws, also two sets of one law: `compare --gains A --gains B`).

#include <deltatune/sim/experiment.hpp>

#include <string>
#include <utility>
#include <vector>

namespace deltatune {

struct CompareOptions {
  std::vector<std::pair<ControllerType, GainsFile>> sets;  ///< each law with its gains, in the order to run
  std::string scenario;                                    ///< scenario name; empty: the problem's first
  bool record_trace = false;                               ///< keep each run's trace (for a report)
  /// One label per set (legend, table row, CSV column prefix); empty = the laws' display names. Labels are
  /// non-empty and distinct.
  std::vector<std::string> labels;

  /// At least one set, labels empty or one per set, non-empty and distinct; the problem's scenario name is checked
  /// by the job (InputError).
  bool IsValid(std::string* why) const;
};

struct CompareResult {
  std::string scenario;            ///< the scenario run
  std::vector<ControllerRun> runs;  ///< one per set, in order
  bool all_finished = false;        ///< every run's status is ok
  bool paper_laws = false;          ///< the sets are NPD, PD-SMC, NPD-SMC in this order
  double improvement_vs_npd = 0;    ///< [%], when paper_laws && all_finished
  double improvement_vs_pdsmc = 0;  ///< [%], when paper_laws && all_finished
  std::vector<double> improvement_vs_first;  ///< [%] per run (0 for the first), when all_finished
};

/// The labels of gain sets given as files (`compare --gains`): the law's display name when no other set has that
/// law, else the file's stem ("tuned-paper-case1"), with " (2)", " (3)" added to a stem seen before.
std::vector<std::string> gains_labels(const std::vector<std::pair<ControllerType, GainsFile>>& sets);

/// Runs the compare job; DELTATUNE_DEMAND(options.IsValid).
CompareResult run_compare(const ProblemSetup& setup, const CompareOptions& options);

}  // namespace deltatune
