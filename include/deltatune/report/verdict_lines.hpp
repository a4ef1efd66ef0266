#pragma once
// The verdict (verdict/verdict.hpp) as text: one line per part and one overall line, the same on every console
// (certify, tune, export) and in export's comments.

#include <deltatune/verdict/verdict.hpp>

#include <string>
#include <vector>

namespace deltatune::report {

/// Five lines: "theorem     holds        WHY", margins, simulation, spec (a part not checked names what checks
/// it), then "VERDICT: " + verdict_line(r).
std::vector<std::string> verdict_lines(const VerdictResult& r);

}  // namespace deltatune::report
