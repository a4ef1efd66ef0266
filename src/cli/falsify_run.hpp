#pragma once
// tune --falsify-rounds' check of --falsify-budget and --threads (`falsify` itself checks its options with
// FalsifyJobOptions::IsValid, falsify/falsify_job.hpp, which states the same ranges).
#include <deltatune/falsify/falsifier.hpp>

#include <fmt/format.h>
#include <string>

#include "cli_common.hpp"

namespace deltatune {

/// --budget and --threads of falsify (and tune's --falsify-budget), checked before any work.
inline void check_falsify_options(long budget, int threads, const char* budget_option = "--budget") {
  if (budget < 1 || budget > kMaxFalsifyBudget)
    throw InputError(fmt::format("{} {}: expected 1 to {} evaluations", budget_option, budget, kMaxFalsifyBudget));
  if (threads < 1 || threads > kMaxTuneThreads)
    throw InputError(fmt::format("--threads {}: expected 1 to {}", threads, kMaxTuneThreads));
}

}  // namespace deltatune
