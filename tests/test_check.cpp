// The developer-invariant tier (base/check.hpp): a failed DELTATUNE_DEMAND aborts with the file, line, condition and
// message; DELTATUNE_ASSERT does the same where DELTATUNE_ENABLE_ASSERTS is defined and is compiled out elsewhere.
// Each check runs in a forked child (an abort would end the test binary).

#include "test_helpers.hpp"

#include <deltatune/base/check.hpp>

#include <csignal>
#include <fmt/format.h>
#include <functional>

using namespace deltatune::test;

namespace {

struct ChildEnd {
  bool aborted = false;
  int exit_code = -1;
  std::string err;
};

ChildEnd run_in_child(const std::function<void()>& body) {
  TempDir dir;
  const std::string err_path = dir.file("stderr");
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("test: fork failed");
  if (pid == 0) {
    const int fe = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (fe < 0) ::_exit(126);
    ::dup2(fe, STDERR_FILENO);
    ::close(fe);
    body();
    ::_exit(0);
  }
  const int status = wait_child(pid);
  ChildEnd end;
  end.aborted = WIFSIGNALED(status) && WTERMSIG(status) == SIGABRT;
  if (WIFEXITED(status)) end.exit_code = WEXITSTATUS(status);
  end.err = read_text(err_path);
  return end;
}

int checked_value(int x) {
  DELTATUNE_DEMAND(x > 0, "x must be positive");
  return x;
}

}  // namespace

TEST_CASE("check: a failed DELTATUNE_DEMAND aborts naming the file, line, condition and message", "[check]") {
  const int line = line_of(read_text(__FILE__), "DELTATUNE_DEMAND(x > 0");  // checked_value()'s check
  REQUIRE(line > 0);
  const ChildEnd bad = run_in_child([] { checked_value(-1); });
  CHECK(bad.aborted);
  CHECK(bad.err == fmt::format("deltatune: internal error: {}:{}: x > 0: x must be positive\n", __FILE__, line));
  const ChildEnd good = run_in_child([] { checked_value(3); });
  CHECK_FALSE(good.aborted);
  CHECK(good.exit_code == 0);
  CHECK(good.err.empty());
}

TEST_CASE("check: DELTATUNE_ASSERT is checked exactly where DELTATUNE_ENABLE_ASSERTS is defined", "[check]") {
  const ChildEnd end = run_in_child([] { DELTATUNE_ASSERT(1 + 1 == 3, "arithmetic"); });
#ifdef DELTATUNE_ENABLE_ASSERTS
  CHECK(end.aborted);
  CHECK(end.err.find("1 + 1 == 3: arithmetic") != std::string::npos);
#else
  CHECK_FALSE(end.aborted);
  CHECK(end.exit_code == 0);
  CHECK(end.err.empty());
#endif
}
