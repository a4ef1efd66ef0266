#pragma once
// `--report [DIR]` for simulate, compare, tune, fit, certify, margins and falsify: the option, the default folder, the
// up-front folder check (bad folder: one line naming the option, exit 2) and the console line after writing.
//
// DIR is optional: `--report` alone writes into reports/PROBLEM-COMMAND/ (PROBLEM is the problem file's `name:`, made
// safe by safe_file_name). CLI11 lets an optional value swallow the next word, so put `--report` after the problem
// file, or write `--report=DIR`.

#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <deltatune/report/report.hpp>
#include <deltatune/report/report_folder.hpp>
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
  f.opt =
      app->add_option("--report", f.dir,
                      "Write a report into DIR: index.html (offline), report.md, PNG plots (gnuplot) with the CSV and "
                      "gnuplot script of each; without DIR: reports/PROBLEM-COMMAND/ (put --report after the problem "
                      "file, or write --report=DIR)")
          ->expected(0, 1);
  app->add_flag(
      "--force", f.force,
      "With --report: write into a non-empty folder that holds no earlier report (its files of the same names are "
      "replaced)");
}

/// The report folder (report/report_folder.hpp), checked before the command does its work; empty when --report was
/// not given. Throws InputError "--report DIR: ...".
inline std::string prepare_report_dir(const ReportFlag& f, const std::string& problem_name,
                                      const std::string& command) {
  return f.given() ? report::prepare_report_folder(f.dir, f.force, problem_name, command) : std::string();
}

using report::command_text;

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
