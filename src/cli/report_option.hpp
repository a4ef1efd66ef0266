#pragma once
// `--report [DIR]` for simulate, compare, tune, fit, certify, margins and falsify: the option, the default folder, the
// up-front folder check (bad folder: one line naming the option, exit 2) and the console line after writing.
//
// DIR is optional: `--report` alone writes into reports/PROBLEM-COMMAND/ (PROBLEM is the problem file's `name:`, made safe by safe_file_name).
// CLI11 lets an optional value swallow the next word, so put `--report` after the problem file, or write
// `--report=DIR`.

#include <deltatune/report/report.hpp>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <string>
#include <vector>

#include "cli_common.hpp"

namespace deltatune {

struct ReportFlag {
  std::string dir;
  bool force = false;  ///< --force: write into a non-empty folder deltatune did not make
  CLI::Option* opt = nullptr;
  bool given() const { return opt && opt->count() > 0; }
};

inline void add_report_option(CLI::App* app, ReportFlag& f) {
  f.opt = app->add_option("--report", f.dir,
                          "Write a report into DIR: index.html (offline), report.md, PNG plots (gnuplot) with the CSV and "
                          "gnuplot script of each; without DIR: reports/PROBLEM-COMMAND/ (put --report after the problem "
                          "file, or write --report=DIR)")
              ->expected(0, 1);
  app->add_flag("--force", f.force,
                "With --report: write into a non-empty folder that holds no earlier report (its files of the same names are "
                "replaced)");
}

/// The report folder (the given DIR or reports/PROBLEM-COMMAND), created and checked for writing before the
/// command does its work; empty when --report was not given. Throws InputError "--report DIR: ...".
inline std::string prepare_report_dir(const ReportFlag& f, const std::string& problem_name, const std::string& command) {
  if (!f.given()) return {};
  const std::string dir = f.dir.empty() ? fmt::format("reports/{}-{}", safe_file_name(problem_name), command) : f.dir;
  // A folder of the user's (files, no earlier report's marker) would have its index.html, metrics.csv, ... replaced.
  if (report::is_foreign_folder(dir) && !f.force)
    throw InputError(fmt::format("--report {}: the folder is not empty and holds no earlier deltatune report ({}): name a new "
                                 "or empty folder, or add --force to write into it",
                                 dir, report::kReportMarker));
  try {
    report::check_report_dir(dir);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("--report {}", e.what()));
  }
  return dir;
}

/// A command line for the report's header: the non-empty fragments ("deltatune compare", "--scenario x", ...)
/// joined by spaces.
inline std::string command_text(const std::vector<std::string>& fragments) {
  std::string s;
  for (const auto& w : fragments) {
    if (w.empty()) continue;
    if (!s.empty()) s += ' ';
    s += w;
  }
  return s;
}

/// Writes the report and prints one line (to stderr when stdout carries JSON). A file the system refuses (a full
/// disk, no permission) is an OutputError (exit 4); any other file that cannot be written is a bad --report folder
/// (InputError, exit 2).
inline report::ReportSummary write_cli_report(const report::Document& doc, const std::string& dir, bool to_stderr) {
  report::ReportSummary s;
  try {
    s = report::write_report(doc, dir, report::ReportOptions{});
  } catch (const OutputError& e) {
    throw OutputError(fmt::format("--report {}: {}", dir, e.what()));
  } catch (const std::runtime_error& e) {
    throw InputError(fmt::format("--report {}: {}", dir, e.what()));
  }
  fmt::print(to_stderr ? stderr : stdout, "{}\n", s.console_line());
  return s;
}

}  // namespace deltatune
