#pragma once
// What `falsify` and `tune --falsify-rounds` share on the command line: the option checks (the target and the
// one-line description of a point are falsify/falsifier.hpp's).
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
