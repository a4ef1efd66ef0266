#pragma once
// Two tiers of checks, kept apart as Drake and Eigen keep them:
//  - wrong user input is an InputError (base/errors.hpp): one line naming the file, line or key, exit code 2;
//  - a broken invariant of the code itself (a caller passing sizes that disagree, a period that is not the
//    trajectory's, a state no input can reach) is a developer's error, checked here:
//      DELTATUNE_DEMAND(cond, message)  always checked (cheap checks at a job's entry);
//      DELTATUNE_ASSERT(cond, message)  checked in builds with DELTATUNE_ENABLE_ASSERTS (Debug and the sanitized
//                                       build define it); compiled out of Release, so it may sit in hot loops.
// A failed check prints "deltatune: internal error: FILE:LINE: CONDITION: MESSAGE" to stderr and aborts: it is a
// bug to report, never an answer, and no caller catches it.

namespace deltatune::detail {
[[noreturn]] void check_failed(const char* file, int line, const char* condition, const char* message) noexcept;
}  // namespace deltatune::detail

#define DELTATUNE_DEMAND(cond, message)                                                  \
  do {                                                                                   \
    if (!(cond)) ::deltatune::detail::check_failed(__FILE__, __LINE__, #cond, message); \
  } while (false)

#ifdef DELTATUNE_ENABLE_ASSERTS
#define DELTATUNE_ASSERT(cond, message) DELTATUNE_DEMAND(cond, message)
#else
#define DELTATUNE_ASSERT(cond, message) \
  do {                                  \
  } while (false)
#endif
