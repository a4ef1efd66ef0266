#pragma once
// The text `tune` prints of its result on standard output: the bounds, the evaluations, the scenario table with the
// start gains' verdict beside the result's, the tuned gains, their certificate, the margins line and the verdict of
// the tuned gains part by part (with, when the spec fails where the margins bind, what would meet it).
#include <deltatune/tune/tune_job.hpp>
#include <deltatune/tune/tune_rounds.hpp>

#include <string>
#include <vector>

namespace deltatune::report {

/// Everything but the lines about the files written, the effective law and the advice; `rounds` of
/// --falsify-rounds (empty without).
std::string tune_result_text(const TuneJobResult& run, const std::vector<FalsifyRound>& rounds);

}  // namespace deltatune::report
