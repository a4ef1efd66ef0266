#pragma once
// Tuning configuration files (configs/tune-default.yaml; every key in configs/README.md) and the search's history
// (tune --history).
#include <deltatune/tune/tuner.hpp>

#include <string>

namespace deltatune {

/// Reads and validates a tuning config. gear_ratio is the problem robot's (for a start gains file in motor-side
/// units). A relative `start:` path is resolved from the config file's folder. Throws InputError naming file, line, key.
TuneConfig load_tune_config(const std::string& path, double gear_ratio);

/// tune --history: one CSV row per evaluation, "eval,phase", the free gains by name (cfg.free order), "cost", the
/// constraints by name (s.constraint_names), "feasible,skipped,wall_s".
std::string tune_history_csv(const TuneSummary& s, const TuneConfig& cfg);

}  // namespace deltatune
