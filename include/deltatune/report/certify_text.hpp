#pragma once
// The text `certify` prints of its result (the gains in SI, the bounds table, each inequality with its terms and
// single-gain fixes, the summary, the margins, the simulation's evidence and delay sweep, the verdict part by part
// and the notes) and the bounds table `bounds` prints.
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/verdict/verdict.hpp>

#include <optional>
#include <string>

namespace deltatune::report {

/// A number for these texts: "(non-finite)" for a NaN or infinity, else `prec` significant digits.
std::string num(double v, int prec = 6);

/// The region line, the bounds table (with alpha_traj when a lambda is known) and the bounds' notes.
std::string bounds_text(const TheoremBounds& b, std::optional<double> alpha, double alpha_t,
                        std::optional<double> lambda);

/// certify's console text (everything before the effective law and the advice).
std::string certificate_text(const VerdictResult& v, const ProblemSetup& setup, const std::string& problem_file,
                             const GainsFile& gf);

}  // namespace deltatune::report
