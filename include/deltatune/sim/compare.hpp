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

#include <array>
#include <optional>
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

/// The paper's laws in its tables' column order: NPD, PD-SMC, NPD-SMC.
inline constexpr std::array<ControllerType, 3> kPaperLaws = {ControllerType::npd, ControllerType::pdsmc,
                                                             ControllerType::npdsmc};

/// "NPD-SMC < NPD < PD-SMC": the paper's laws sorted by rmse (one value per kPaperLaws entry), lowest first; ties
/// keep the column order.
std::string rmse_ranking(const std::array<double, 3>& rmse);

/// One reading of the paper's gain units (`compare --readings`): its name, where its gains come from, and the
/// three laws' gain sets read that way (kPaperLaws order).
struct GainsReading {
  std::string name;   ///< e.g. "all joint degrees"
  std::string files;  ///< where the gains come from, in words
  std::vector<std::pair<ControllerType, GainsFile>> sets;
};

struct ReadingRow {
  std::string name, files;
  std::vector<ControllerRun> runs;     ///< NPD, PD-SMC, NPD-SMC
  std::optional<std::string> ranking;  ///< rmse_ranking of the runs; none when a run did not finish
};

/// The readings job: every reading's three laws on one scenario, beside the problem's published results.
struct ReadingsResult {
  std::string scenario;                ///< the scenario run
  std::vector<ReadingRow> rows;        ///< one per reading, in order
  bool any_unfinished = false;         ///< some run diverged or left the model
  /// The problem's paper_results entry per law (kPaperLaws order), nullptr when absent; they point into the setup.
  std::array<const PaperResult*, 3> paper{nullptr, nullptr, nullptr};
  std::optional<std::string> paper_ranking;  ///< rmse_ranking of the paper's figures, when all three are given
};

/// Runs each reading's sets on `scenario` (empty: the problem's first) with run_compare; DELTATUNE_DEMAND that
/// each reading has the three paper laws in order.
ReadingsResult run_compare_readings(const ProblemSetup& setup, const std::string& scenario,
                                    const std::vector<GainsReading>& readings);

}  // namespace deltatune
