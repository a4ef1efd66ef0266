#pragma once
// The `falsify` job around falsifier.hpp's search: the search, the random baseline at the same budget and seed
// (what a report compares with), the share of the problem's Monte Carlo plants that meet the spec, and the traced
// runs a report draws. No printing; progress through a callback.

#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/sim/sample_statistics.hpp>
#include <functional>
#include <optional>
#include <string>

namespace deltatune {

/// The most worker threads one falsify run may be given (FalsifyOptions::threads).
inline constexpr int kMaxFalsifyThreads = 256;

struct FalsifyJobOptions {
  FalsifyOptions search;          ///< budget, seed, threads, method, stop flag, cluster (its progress: unused)
  bool with_baseline = false;     ///< also the random baseline (only after an optimiser search not interrupted)
  bool with_report_runs = false;  ///< also the traced nominal and worst-case runs
  /// Called during each search (the baseline's too) with its method; `done` once after each search.
  std::function<void(FalsifyMethod, long evals, long budget, double worst_rho, double wall_s)> progress;
  std::function<void()> done;
  /// Budget 1..kMaxFalsifyBudget and threads 1..kMaxFalsifyThreads (*why: "budget 0: expected 1 to ... evaluations").
  bool IsValid(std::string* why) const;
};

struct FalsifyJobResult {
  FalsifyResult result;
  std::optional<FalsifyResult> baseline;    ///< with_baseline
  std::optional<SampleStatistics> samples;  ///< when the problem has monte_carlo plants (not when interrupted)
  std::optional<SimResult> nominal, worst;  ///< with_report_runs: first scenario and worst case, traced
  bool interrupted() const { return result.termination == FalsifyTermination::interrupted; }
};

/// Runs the job on `target` (falsify_target of the problem): throws std::invalid_argument for invalid options.
FalsifyJobResult run_falsify_job(const FalsifyTarget& target, const FalsifyJobOptions& options);

}  // namespace deltatune
