#pragma once
// What `falsify` and `tune --falsify-rounds` share: the target built from a problem and a gain set, the option
// checks, and the one-line descriptions of a point and of a result.
#include <deltatune/falsify/falsifier.hpp>

#include <fmt/format.h>
#include <string>

#include "cli_common.hpp"

namespace deltatune {

/// The problem's uncertainty set and spec around a gain set; a problem without them is bad input naming the file.
inline FalsifyTarget falsify_target(const ProblemSetup& setup, ControllerType type, const Gains& gains_si, const Feedforward& ff) {
  const Problem& pb = setup.problem;
  if (pb.uncertainty.empty())
    throw InputError(fmt::format("{}: uncertainty: the problem has no `uncertainty:` block: expected the ranges to search "
                                 "(problems/README.md, \"uncertainty set and specification\")", pb.path));
  if (pb.spec.empty())
    throw InputError(fmt::format("{}: spec: the problem has no `spec:` block: expected the clauses to check "
                                 "(problems/README.md, \"uncertainty set and specification\")", pb.path));
  FalsifyTarget t;
  t.setup = &setup;
  t.controller = type;
  t.gains = gains_si;
  t.feedforward = ff;
  t.base = pb.plant;
  t.set = pb.uncertainty;
  t.spec = pb.spec;
  return t;
}

/// --budget and --threads of falsify (and tune's --falsify-budget), checked before any work.
inline void check_falsify_options(long budget, int threads, const char* budget_option = "--budget") {
  if (budget < 1 || budget > kMaxFalsifyBudget)
    throw InputError(fmt::format("{} {}: expected 1 to {} evaluations", budget_option, budget, kMaxFalsifyBudget));
  if (threads < 1 || threads > kMaxTuneThreads)
    throw InputError(fmt::format("--threads {}: expected 1 to {}", threads, kMaxTuneThreads));
}

/// One value of a dimension with its unit, e.g. "payload 0.0834 kg", "delay_steps 2 periods".
inline std::string dimension_value(const UncertainDimension& d, double v) {
  if (d.param == UncertainParam::disturbance_family)
    return fmt::format("{} {}", d.name, v == static_cast<double>(DisturbanceKind::sine) ? "sine"
                                        : v == static_cast<double>(DisturbanceKind::step) ? "step" : "noise");
  if (d.is_discrete()) return fmt::format("{} {:.0f} {}", d.name, v, d.unit);
  return fmt::format("{} {:.4g} {}", d.name, v, d.unit);
}

/// A point, one dimension per item; the ranges of a disturbance family that does not act are left out.
inline std::string point_text(const UncertaintySet& set, const std::vector<double>& values, const char* sep = ", ") {
  std::string s;
  for (std::size_t i = 0; i < set.dims.size() && i < values.size(); ++i)
    if (set.acts(i, values)) s += (s.empty() ? "" : sep) + dimension_value(set.dims[i], values[i]);
  return s;
}

}  // namespace deltatune
