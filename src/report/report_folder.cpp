#include <fmt/format.h>

#include <deltatune/base/errors.hpp>
#include <deltatune/base/output_path.hpp>
#include <deltatune/report/report.hpp>
#include <deltatune/report/report_folder.hpp>
#include <stdexcept>

namespace deltatune::report {

std::string prepare_report_folder(const std::string& given, bool force, const std::string& problem_name,
                                  const std::string& command) {
  const std::string dir = given.empty() ? fmt::format("reports/{}-{}", safe_file_name(problem_name), command) : given;
  // A folder of the user's (files, no earlier report's marker) would have its index.html, metrics.csv, ... replaced.
  if (is_foreign_folder(dir) && !force)
    throw InputError(
        fmt::format("--report {}: the folder is not empty and holds no earlier deltatune report ({}): "
                    "name a new or empty folder, or add --force to write into it",
                    dir, kReportMarker));
  try {
    check_report_dir(dir);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("--report {}", e.what()));
  }
  return dir;
}

std::string command_text(const std::vector<std::string>& fragments) {
  std::string s;
  for (const auto& w : fragments) {
    if (w.empty()) continue;
    if (!s.empty()) s += ' ';
    s += w;
  }
  return s;
}

}  // namespace deltatune::report
