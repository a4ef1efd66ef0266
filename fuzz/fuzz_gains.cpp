// libFuzzer target: the gains reader (load_gains), units and feedforward keys, at the paper robot's gear ratio.
#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = deltatune::fuzz::input_file(data, size);
  deltatune::fuzz::expect_clean([&] { (void)deltatune::load_gains(path, 12.0); });
  return 0;
}
