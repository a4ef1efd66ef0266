#pragma once
// The text `compare` prints of its results: the plain comparison (the header, each set's gains and feedforward,
// the metrics table, the improvement line and a verdict per set), the tuned comparison, and the unit readings of
// the paper's gains beside its published RMSE.
#include <deltatune/sim/compare.hpp>
#include <deltatune/tune/compare_tuned.hpp>
#include <deltatune/verdict/verdict.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace deltatune::report {

/// The line under the table: NPD-SMC against NPD and PD-SMC for the paper's laws (with the paper's own percentages
/// when the problem's paper_results has the three), else each set against the first; "" for a single set.
std::string compare_result_line(const CompareResult& cr, const Problem& pb);

/// `compare`'s console text; verdicts[i] belongs to cr.runs[i].
std::string compare_text(const CompareResult& cr, const std::vector<VerdictResult>& verdicts,
                         const ProblemSetup& setup, const std::string& problem_file);

/// The line under the tuned table: NPD-SMC against NPD and PD-SMC.
std::string compare_tuned_result_line(const CompareTunedResult& ct);

/// `compare --tuned`'s console text: how each law was tuned, the metrics table and the result line.
std::string compare_tuned_text(const CompareTunedResult& ct, const ProblemSetup& setup, const std::string& problem_file,
                               const std::string& config, std::uint64_t seed);

/// `compare --readings`' console text: the readings and where their gains come from, the RMSE and chattering table
/// with each reading's ranking, and the paper's measured row.
std::string readings_text(const ReadingsResult& rr, const ProblemSetup& setup, const std::string& problem_file);

}  // namespace deltatune::report
