#pragma once
// The tables that the console and the reports both show, built once from the result structs, so that the
// tables in a report match the console output exactly. The console prints TextTable::to_text(); a report renders the
// same cells as HTML and Markdown tables.

#include <deltatune/report/report.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

#include <string>
#include <vector>

namespace deltatune::report {

/// A table cell: 6 significant digits, or "(non-finite)" (never NaN in a report).
std::string g6(double v);

/// "ok", or "diverged (reason)" for a run that did not finish.
std::string sim_status_text(const SimResult& r);

/// `simulate` / `compare`: one row per run with RMSE_x, RMSE_y, RMSE_z, RMSE, max error [m] (%.4e), peak torque
/// [N m] (%.3f), chattering [N m] (%.4f) and the status.
TextTable metrics_table(const std::vector<ControllerRun>& runs);

/// `simulate`'s warning for a finished run with more than 5 % of its control steps at the torque limit (the text
/// after "deltatune simulate: warning: "), or "" when there is none.
std::string saturation_warning(const Metrics& m);

/// `simulate`'s line under the table: RMS torque, saturated share, max ||qdot||, max ||d||.
std::string metrics_line(const Metrics& m);

/// "none (feedback (10) only)", or what fed forward and from which model (one line).
std::string feedforward_line(const Feedforward& ff);

/// `simulate`'s console text: the run's header lines, the metrics table and the metrics line.
std::string simulate_text(const ProblemSetup& setup, const std::string& problem_file, const ControllerRun& run,
                          const Scenario& sc, const SimOptions& opt);

/// `tune`: per scenario, RMSE with the start gains and the tuned gains, peak torque and chattering after, status.
TextTable tune_scenario_table(const TuneSummary& s);

/// `tune`: the certificate of the result, one line per inequality (lhs > rhs, margin, unit, holds/FAILS).
/// The console prints it without a header.
TextTable certificate_lines_table(const Certificate& c);

/// `certify`: the summary table of (15)-(17) (sides, margin, unit, relative margin, verdict, expression); the
/// console prints it after the term-by-term listing and the report shows the same cells.
TextTable certify_inequalities_table(const Certificate& c);
/// `certify` report: the right-side terms of each inequality.
TextTable certify_terms_table(const Certificate& c);

}  // namespace deltatune::report
