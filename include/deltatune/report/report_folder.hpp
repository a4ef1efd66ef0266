#pragma once
// Where a command's report goes, checked before the command does its work, and the command line its header shows.

#include <string>
#include <vector>

namespace deltatune::report {

/// The report folder of `command` on a problem: `dir`, or reports/PROBLEM-COMMAND when `dir` is empty (PROBLEM the
/// problem's `name:` made safe by safe_file_name), created and checked for writing. A non-empty folder without an
/// earlier report's marker is the user's: refused unless `force`. Throws InputError "--report DIR: ...".
std::string prepare_report_folder(const std::string& dir, bool force, const std::string& problem_name,
                                  const std::string& command);

/// A command line for the report's header: the non-empty fragments ("deltatune compare", "--scenario x", ...)
/// joined by spaces.
std::string command_text(const std::vector<std::string>& fragments);

}  // namespace deltatune::report
