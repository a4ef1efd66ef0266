#pragma once
// A problem and a gains file of the repository, loaded as the commands load them: the input of the tests that call
// a library job (certify, judge) from C++.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>

#include <string>
#include <utility>

#include "test_helpers.hpp"

namespace deltatune::test {

struct Loaded {
  ProblemSetup setup;
  GainsFile gains;
};

/// `problem` and `gains` relative to the source tree (data_path).
inline Loaded load(const std::string& problem, const std::string& gains) {
  ProblemSetup setup(load_problem(data_path(problem)));
  GainsFile gf = load_gains(data_path(gains), setup.problem.robot.gear_ratio);
  return {std::move(setup), std::move(gf)};
}

}  // namespace deltatune::test
