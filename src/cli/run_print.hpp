#pragma once
// What `simulate` and `compare` share on the console: the feedforward line of a run and the metrics table
// (report/tables.hpp).

#include <fmt/format.h>

#include <deltatune/report/tables.hpp>
#include <deltatune/sim/experiment.hpp>
#include <string>
#include <vector>

#include "cli_common.hpp"

namespace deltatune {

using report::feedforward_line;

// The table is built by the report module, so that a report shows exactly these cells (one builder for the console and
// the report).
inline void print_metrics_table(const std::vector<ControllerRun>& runs) {
  fmt::print("{}", report::metrics_table(runs).to_text());
}

}  // namespace deltatune
