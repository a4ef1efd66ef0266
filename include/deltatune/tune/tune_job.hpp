#pragma once
// The whole tune job around the search (what `tune`, `compare --tuned` and `bench --tune` run):
//   1. the loaded config with the caller's overrides (law, margin targets, feedforward, start, extra scenarios);
//   2. the bounds: estimate_bounds() over the config's region, values of a loaded bounds file overriding them;
//   3. the search: tune() of tuner.hpp, given a TuneOptions built from these options, giving its TuneSummary;
//   4. the re-check of the result with certify's own code: check_theorem() with the l_d the constraints used,
//      and (with_evidence) collect_evidence() and effective_law() on the tuned scenarios with the tuned loop's
//      feedforward;
//   5. (with_verdicts) the verdict (verdict/verdict.hpp) of the start gains and of the result, simulated, with the
//      config's bounds and margin targets: the start's l_d the config's fixed one or simulated, the result's the one
//      its gains file records (so `certify --simulate` on the written file says the same); the result's spec part
//      searches the uncertainty set with verdict_falsify_budget, the start's does not search it.
// TuneJobOptions holds the TuneOptions of step 3 (seed, threads, batch width, budget, progress, stop, cluster) and
// what steps 1, 2 and 4 need; TuneJobResult holds step 3's TuneSummary and what steps 1, 2 and 4 give. The job
// reads no file (io reads the config, the bounds file and the feedforward model) and prints nothing.

#include <deltatune/sim/effective_law.hpp>
#include <deltatune/theorem/advice.hpp>
#include <deltatune/theorem/bound_values.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/theorem/certify.hpp>
#include <deltatune/theorem/margins.hpp>
#include <deltatune/tune/tuner.hpp>
#include <deltatune/verdict/verdict.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

struct TuneJobOptions {
  TuneConfig config;                         ///< as read (load_tune_config); the overrides below apply to a copy
  std::string config_path;                   ///< names the config in error messages
  std::optional<BoundsFile> bounds_file;     ///< its values override the estimated bounds
  /// Given bounds (the CLI's --vm, --ld), as certify takes them: they override the estimates and the bounds file;
  /// a given l_d also replaces the config's constraints l_d (the search then simulates no l_d).
  std::optional<GivenBound> V_m, l_d;
  std::optional<ControllerType> controller;  ///< nullopt: the config's
  long budget = 0;                           ///< evaluations, 0: the config's; else 1..kMaxTuneBudget
  int threads = 1;                           ///< 1..kMaxTuneThreads
  int batch_width = 0;                       ///< TuneOptions::batch_width
  std::uint64_t seed = 1;
  /// Each replaces the config's constraints.margins target (and switches the margins on when they were off).
  std::optional<double> pm_deg, gm_db, ms;
  std::optional<int> extra_delay;
  std::optional<FeedforwardKind> feedforward_kind;  ///< nullopt: the config's
  /// Replaces the config's feedforward model and its source: model nullopt with source "nominal" for the nominal
  /// model, or a model read from a bounds file with that file as source.
  std::optional<Feedforward> feedforward_model;
  /// Counterexample-guided rounds: the gains to start from (replacing the config's start point), and scenarios
  /// of the problem that join the config's objective.scenarios when it lists any.
  std::optional<Gains> start;
  std::vector<std::string> extra_scenarios;
  bool with_evidence = false;  ///< collect_evidence() on the result
  bool with_report_runs = false;  ///< tune_report_runs() on the result (what a tune report draws)
  bool with_verdicts = false;     ///< step 5
  long verdict_falsify_budget = 0;  ///< step 5: the result's search of the uncertainty set (0: none)
  /// TuneOptions::progress: called by the search (the CLI's progress line is one).
  std::function<void(long evals, long budget, double best_cost, bool feasible, double wall_s)> progress;
  const std::atomic<bool>* stop = nullptr;  ///< set (e.g. by SIGINT) to stop the search and keep the best so far
  const Cluster* cluster = nullptr;         ///< TuneOptions::cluster

  /// Budget and threads in range, the given V_m and l_d in [0, kMaxBoundValue], and the margin targets after the
  /// overrides valid (*why names the key as "margins.KEY = V: expected ..." or the option as "budget ...",
  /// "threads ...", "--vm ...").
  bool IsValid(std::string* why) const;
  /// The config with the overrides applied (what the search is given).
  TuneConfig effective_config() const;
};

/// The runs a tune report draws, simulated by the job (TuneJobOptions::with_report_runs) so that the report
/// simulates nothing: the start and the tuned gains on the first tuned scenario, traced; and, when the result has
/// margins, the tuned gains' delay sweep over the tuned scenarios, from the plant's delay up to
/// min(kMaxDelaySteps, delay + max(extra_delay, ceil(worst delay margin)) + 1). Every run has the tuned loop's
/// feedforward.
struct TuneReportRuns {
  std::string scenario;                  ///< the first tuned scenario
  SimResult before, after;               ///< start and tuned gains on it, with traces
  std::optional<DelaySweep> delay_sweep; ///< with margins
};

struct TuneJobResult {
  TuneConfig cfg;                   ///< the config the search was given (effective_config())
  TheoremBounds bounds;             ///< with the l_d the constraints used (simulated when none was given or fitted)
  std::optional<double> fixed_l_d;  ///< given or fitted l_d, if any
  TuneSummary summary;              ///< tune()'s
  Certificate certificate;          ///< check_theorem on the result
  SimulationEvidence evidence;      ///< collect_evidence on the result (when with_evidence)
  std::optional<EffectiveLaw> effective_law;  ///< what the result acts as along the tuned scenarios (with_evidence)
  /// With with_evidence, when the result misses: the gain changes that meet the margins, and (15)-(17)'s dominant
  /// terms and knobs (theorem/advice.hpp).
  std::vector<MarginAdvice> margin_advice;
  TheoremAdvice theorem_advice;
  std::optional<TuneReportRuns> report_runs;  ///< when with_report_runs
  std::optional<VerdictResult> start_verdict, verdict;  ///< when with_verdicts (step 5)
};

/// The l_d a tuned gains file records in its note: "l_d X N m SOURCE" (recorded_l_d of theorem/certify.hpp reads it).
std::string tuned_l_d_note(const TuneSummary& s);

/// Runs the job on `setup`. Throws InputError for options that fail IsValid (its text), for a scenario of the
/// config the problem does not have, for bounds options estimate_bounds() refuses, and for a V_m (a bounds file's
/// or a given one) below the reference's peak joint speed (certify's check, before any search); a stop keeps the
/// best so far.
TuneJobResult run_tune_job(const ProblemSetup& setup, const TuneJobOptions& options);

/// The runs of TuneReportRuns for a job's result on `setup`.
TuneReportRuns tune_report_runs(const ProblemSetup& setup, const TuneJobResult& run);


}  // namespace deltatune
