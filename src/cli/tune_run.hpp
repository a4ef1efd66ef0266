#pragma once
// The whole `tune` job (config, bounds, search, re-check), shared by `tune`, `compare --tuned` and `bench --tune`.
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

#include <cstdint>
#include <optional>
#include <string>

namespace deltatune {

struct TuneRun {
  TuneConfig cfg;
  TheoremBounds bounds;             ///< with the l_d the constraints used
  std::optional<double> fixed_l_d;  ///< given or fitted l_d, if any
  TuneSummary summary;
  Certificate certificate;          ///< check_theorem on the result
  SimulationEvidence evidence;      ///< certify --simulate's evidence on the result (when with_evidence)
};

/// Loads the config, estimates the bounds (a bounds file overrides), tunes, and re-checks the result with
/// certify's code. budget 0 keeps the config's. SIGINT stops the search and keeps the best so far.
TuneRun run_tune(const ProblemSetup& setup, const std::string& config_path, const std::string& bounds_path,
                 std::optional<ControllerType> controller, long budget, int threads, std::uint64_t seed, bool progress,
                 bool with_evidence, const std::string& feedforward = "", const std::string& feedforward_model = "");

}  // namespace deltatune
