#pragma once
// The console text of `falsify`: the uncertainty set and spec searched, and the search's outcome.

#include <deltatune/falsify/falsify_job.hpp>
#include <string>

namespace deltatune::report {

/// The set, one dimension a line, and the spec's clauses in one line.
std::string falsify_set_text(const FalsifyTarget& t);

/// The evaluations, the worst case with its clause table, the baseline and the Monte Carlo share when the job has
/// them, and the verdict line (COUNTEREXAMPLE or "No counterexample ..."). `out`: the --out file, empty when none;
/// `mc_seed`: the problem's monte_carlo seed.
std::string falsify_result_text(const FalsifyTarget& t, const FalsifyJobResult& j, const std::string& out,
                                std::uint64_t seed, std::uint64_t mc_seed);

}  // namespace deltatune::report
