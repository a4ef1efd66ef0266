#pragma once
// Ctrl-C for long jobs: a process-wide flag that SIGINT and SIGTERM set while a StopOnSignals lives, handed to a
// job's options as its stop flag (the search stops at its next check and keeps its best result).

#include <atomic>

namespace deltatune {

/// Set by Ctrl-C (SIGINT) or SIGTERM while a StopOnSignals lives: a long search stops and keeps its best result.
/// SIGTERM counts too: it is what mpirun sends every rank when Ctrl-C reaches it, and what a batch system sends
/// at a job's time limit.
std::atomic<bool>& stop_requested();

/// Routes SIGINT and SIGTERM to stop_requested() (which, once set, stays set for the process: one command per
/// process); the destructor puts the previous handlers back. Nested objects restore each other in turn.
class StopOnSignals {
 public:
  StopOnSignals();
  ~StopOnSignals();
  StopOnSignals(const StopOnSignals&) = delete;
  StopOnSignals& operator=(const StopOnSignals&) = delete;

 private:
  void (*previous_int_)(int);
  void (*previous_term_)(int);
};

}  // namespace deltatune
