#pragma once
// What `simulate` and `compare` share on the console and in --json: the feedforward of a run and the metrics table.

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

// The feedforward of a run for summary.json / --json: kind, model ("nominal" or the bounds file) and its parameters.
inline json feedforward_json(const Feedforward& ff) {
  json j{{"kind", to_string(ff.kind)}, {"model", ff.source}, {"timing", to_string(ff.timing)}};
  if (ff.model) {
    const FeedforwardModel& m = *ff.model;
    j["parameters"] = {{"I_b", m.I_b},
                       {"m_nt", m.m_nt},
                       {"k_b", m.k_b},
                       {"viscous", {m.viscous[0], m.viscous[1], m.viscous[2]}},
                       {"coulomb", {m.coulomb[0], m.coulomb[1], m.coulomb[2]}},
                       {"coulomb_velocity", m.coulomb_velocity}};
    j["units"] = {{"I_b", "kg m^2"},        {"m_nt", "kg"},     {"k_b", "N m"},
                  {"viscous", "N m s/rad"}, {"coulomb", "N m"}, {"coulomb_velocity", "rad/s"}};
  }
  return j;
}

// The table is built by the report module, so that a report shows exactly these cells (one builder for the console and
// the report).
inline void print_metrics_table(const std::vector<ControllerRun>& runs) {
  fmt::print("{}", report::metrics_table(runs).to_text());
}

}  // namespace deltatune
