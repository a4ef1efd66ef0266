#include <deltatune/base/check.hpp>

#include <cstdio>
#include <cstdlib>

namespace deltatune::detail {

void check_failed(const char* file, int line, const char* condition, const char* message) noexcept {
  std::fprintf(stderr, "deltatune: internal error: %s:%d: %s: %s\n", file, line, condition, message);
  std::fflush(stderr);
  std::abort();
}

}  // namespace deltatune::detail
