#include <csignal>
#include <deltatune/base/stop_signal.hpp>

namespace deltatune {

std::atomic<bool>& stop_requested() {
  static std::atomic<bool> flag{false};
  return flag;
}

extern "C" void deltatune_on_stop_signal(int) { stop_requested().store(true); }

StopOnSignals::StopOnSignals() {
  previous_int_ = std::signal(SIGINT, deltatune_on_stop_signal);
  previous_term_ = std::signal(SIGTERM, deltatune_on_stop_signal);
}

StopOnSignals::~StopOnSignals() {
  std::signal(SIGINT, previous_int_);
  std::signal(SIGTERM, previous_term_);
}

}  // namespace deltatune
