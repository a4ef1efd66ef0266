#pragma once
// Tuning configuration files (configs/tune-default.yaml; every key in configs/README.md).
#include <deltatune/tune/tuner.hpp>

#include <string>

namespace deltatune {

/// Reads and validates a tuning config. gear_ratio is the problem robot's (for a start gains file in motor-side
/// units). A relative `start:` path is resolved from the config file's folder. Throws InputError naming file, line, key.
TuneConfig load_tune_config(const std::string& path, double gear_ratio);

}  // namespace deltatune
