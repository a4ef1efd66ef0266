// libFuzzer target: the bounds reader (load_bounds) and, on the same text, the feedforward model reader.
#include <deltatune/io/bounds_io.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = deltatune::fuzz::input_file(data, size);
  deltatune::fuzz::expect_clean([&] { (void)deltatune::load_bounds(path); });
  deltatune::fuzz::expect_clean([&] { (void)deltatune::load_feedforward_model(path); });
  return 0;
}
