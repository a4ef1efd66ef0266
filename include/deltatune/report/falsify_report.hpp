#pragma once
// The report of `falsify`: the search (rho against evaluations for the optimiser and the random baseline at the
// same budget and seed), the worst case's clauses and plant, and its trace against the nominal one.
//
// Figures (NAME.png with NAME.csv and NAME.gp beside it):
//   falsify_rho     the lowest rho after each evaluation, optimiser and random baseline (rho < 0: violated)
//   falsify_error   ||x - x_d|| along the run on the nominal scenario and on the worst case, with max_error
//                   and settle_time marked when the spec has them
//   falsify_torque  the joint torques of the worst case with the torque limit

#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/report/report.hpp>

#include <optional>
#include <string>
#include <vector>

namespace deltatune::report {

struct FalsifyReportInput {
  std::string command_line;
  std::string gains_path;
  const FalsifyTarget* target = nullptr;
  const FalsifyResult* result = nullptr;
  const FalsifyResult* baseline = nullptr;  ///< the random baseline at the same budget; may be null
  SimResult nominal;                        ///< the gains on the problem's first scenario, traced
  SimResult worst;                          ///< the worst case, traced
  std::string nominal_name;                 ///< the first scenario's name
  std::string worst_file;                   ///< --out, empty when none
};

/// The clause table (clause, value, bound, unit, rho, verdict): the console prints the same cells.
TextTable falsify_clause_table(const std::vector<ClauseValue>& clauses);

/// Throws std::invalid_argument when a run has no trace.
Document falsify_report(const FalsifyReportInput& in);

}  // namespace deltatune::report
