#pragma once
// The whole `tune` job (config, bounds, search, re-check), shared by `tune`, `compare --tuned` and `bench --tune`.
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

struct TuneRun {
  TuneConfig cfg;
  TheoremBounds bounds;             ///< with the l_d the constraints used
  std::optional<double> fixed_l_d;  ///< given or fitted l_d, if any
  TuneSummary summary;
  Certificate certificate;          ///< check_theorem on the result
  SimulationEvidence evidence;      ///< certify --simulate's evidence on the result (when with_evidence)
};

/// What one tune job is asked to do: the config and the command line's overrides of it.
struct TuneRequest {
  std::string config_path;
  std::string bounds_path;                  ///< empty: none
  std::optional<ControllerType> controller; ///< nullopt: the config's
  long budget = 0;                          ///< 0: the config's
  int threads = 1;
  int batch_width = 0;                      ///< TuneOptions::batch_width (bench --tune compares 1 with 0)
  std::uint64_t seed = 1;
  bool progress = false;                    ///< progress line on stderr
  bool with_evidence = false;               ///< certify --simulate's evidence on the result
  std::string feedforward;                  ///< empty: the config's
  std::string feedforward_model;            ///< empty: the config's
  /// --pm, --gm, --ms, --extra-delay: each replaces the config's constraints.margins target (and switches the
  /// margins on when the config had them off).
  std::optional<double> pm_deg, gm_db, ms;
  std::optional<int> extra_delay;
  /// Counterexample-guided rounds: the gains to start from (replacing the config's start point), and scenarios
  /// of the problem (counterexamples added to it) that join the config's objective.scenarios when it lists any.
  std::optional<Gains> start;
  std::vector<std::string> extra_scenarios;
};

/// Loads the config, estimates the bounds (a bounds file overrides), tunes, and re-checks the result with
/// certify's code. SIGINT stops the search and keeps the best so far.
TuneRun run_tune(const ProblemSetup& setup, const TuneRequest& request);

}  // namespace deltatune
