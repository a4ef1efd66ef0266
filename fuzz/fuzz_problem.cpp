// libFuzzer target: the problem reader (load_problem), robot, plant, trajectory and scenarios, and the set-up that
// samples the trajectory and checks it (ProblemSetup).
#include <deltatune/sim/experiment.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = deltatune::fuzz::input_file(data, size);
  deltatune::fuzz::expect_clean([&] { (void)deltatune::ProblemSetup(deltatune::load_problem(path)); });
  return 0;
}
