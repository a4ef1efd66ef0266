#pragma once
// What `simulate` and `compare` share on the console: the feedforward line of a run and the metrics table.

#include <fmt/format.h>

#include <deltatune/report/tables.hpp>
#include <deltatune/sim/experiment.hpp>
#include <string>
#include <vector>

#include "cli_common.hpp"

namespace deltatune {

// "none (feedback (10) only)", or what fed forward and from which model (one line).
inline std::string feedforward_line(const Feedforward& ff) {
  if (!ff.enabled()) return "none (feedback (10) only)";
  return ff.describe() + fmt::format(", {} timing; tau = tau_ff + (10), saturated as a sum", to_string(ff.timing));
}

// The table is built by the report module, so that a report shows exactly these cells (one builder for the console and
// the report).
inline void print_metrics_table(const std::vector<ControllerRun>& runs) {
  fmt::print("{}", report::metrics_table(runs).to_text());
}

}  // namespace deltatune
