// libFuzzer target: the two CSV readers on the same bytes: the experiment log reader (parse_log, with the
// default physical-range checks) and the trajectory CSV reader (parse_trajectory_csv, both spaces).
#include <deltatune/fit/log.hpp>
#include <deltatune/io/trajectory_csv.hpp>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  deltatune::fuzz::expect_clean([&] { (void)deltatune::parse_log(text, "fuzz.csv", deltatune::LogReadOptions{}); });
  deltatune::fuzz::expect_clean([&] { (void)deltatune::parse_trajectory_csv(text, "fuzz.csv", "cartesian"); });
  deltatune::fuzz::expect_clean([&] { (void)deltatune::parse_trajectory_csv(text, "fuzz.csv", "joint"); });
  return 0;
}
