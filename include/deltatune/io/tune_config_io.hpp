#pragma once
// Tuning configuration files (configs/tune-default.yaml; every key in configs/README.md), the search's history
// (tune --history) and the note of a tuned gains file.
#include <deltatune/tune/tuner.hpp>

#include <string>

namespace deltatune {

/// Reads and validates a tuning config. gear_ratio is the problem robot's (for a start gains file in motor-side
/// units). A relative `start:` path is resolved from the config file's folder. Throws InputError naming file, line,
/// key.
TuneConfig load_tune_config(const std::string& path, double gear_ratio);

/// tune --history: one CSV row per evaluation, "eval,phase", the free gains by name (cfg.free order), "cost", the
/// constraints by name (s.constraint_names), "feasible,skipped,wall_s".
std::string tune_history_csv(const TuneSummary& s, const TuneConfig& cfg);

/// The note of a tuned gains file (gains_to_yaml): the problem's name, seed, evaluations, threads, the l_d the
/// constraints used and the termination; after `rounds` counterexample-guided rounds (0: none), whether the last
/// falsify still found a counterexample. certify reads the l_d back from it (recorded_l_d).
std::string tuned_gains_note(const std::string& problem, const TuneSummary& s, std::size_t rounds = 0,
                             bool falsified = false);

}  // namespace deltatune
