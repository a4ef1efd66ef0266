// libFuzzer target: the tune configuration reader (load_tune_config); `start:` resolves against copies of configs/.
#include <deltatune/io/tune_config_io.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = deltatune::fuzz::input_file(data, size);
  deltatune::fuzz::expect_clean([&] { (void)deltatune::load_tune_config(path, 12.0); });
  return 0;
}
