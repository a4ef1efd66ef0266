// libFuzzer target: the experiment log CSV reader (parse_log) with the default physical-range checks.
#include <deltatune/fit/log.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  deltatune::fuzz::expect_clean([&] { (void)deltatune::parse_log(text, "fuzz.csv", deltatune::LogReadOptions{}); });
  return 0;
}
