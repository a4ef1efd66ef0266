#pragma once
// The report of each command, as a Document ready for write_report. Builders only assemble tables and
// figures from results the command already has (for `tune`, the job's traced runs: TuneReportRuns); they print
// nothing.
//
// Figures (NAME.png with NAME.csv and NAME.gp beside it):
//   simulate / compare: error_x, error_y, error_z  tracking error e = x_d - x per axis, one curve per controller
//                                                  (the paper's Figs. 3-5 and 9-11)
//                       torques                    tau_1..3 per joint, one curve per controller (Figs. 6-8)
//                       path_3d, path_xz           desired and actual end-effector path, in 3D and in the x-z plane
//                       sliding                    s = q~' + lambda q~ per joint
//   tune:               (tune --falsify-rounds) the rounds table tune_falsify_rounds
//                       tune_cost                  cost of every evaluation and the best feasible so far
//                       tune_constraints           scaled margin -c of every constraint per evaluation (> 0 holds)
//                       tune_error                 tracking error per axis with the start gains and the tuned gains
//   certify:            certify_margins            margins of (15)-(17) relative to their right sides, as bars
//                       certify_qdot, certify_d    (--simulate) ||qdot(t)|| against V_m and ||d(t)|| against l_d,
//                                                  one curve per scenario
//                       certify_sampled_cdf        (--simulate, a `monte_carlo:` problem) the distributions of RMSE and
//                       peak
//                                                  torque over the sampled plants, with the spec's rmse bound
//   fit:                fit_torque                 measured (filtered) and identified-model torque per joint
//                       fit_d_histogram            histogram of ||d(t)|| with l_d (and its quantile) marked
//                       fit_c_norm                 ||C(q, qdot)|| along the log with mu marked
// falsify's figures: report/falsify_report.hpp.
// Traces are plotted at every `stride`-th control sample (row k of a CSV is sample k * stride of the run).

#include <deltatune/sim/sample_statistics.hpp>
#include <deltatune/fit/fit.hpp>
#include <deltatune/report/report.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/theorem/certify.hpp>
#include <deltatune/tune/tune_job.hpp>
#include <deltatune/tune/tune_rounds.hpp>
#include <deltatune/tune/tuner.hpp>
#include <deltatune/verdict/verdict.hpp>

#include <string>
#include <vector>

namespace deltatune::report {

/// The plotting stride for n samples: the smallest k >= 1 with ceil(n / k) <= max_points.
int auto_stride(std::size_t n, std::size_t max_points = 400);

struct RunReportInput {
  std::string command = "compare";  ///< "simulate", "compare" or "compare --tuned": the report title says which
  std::string command_line;         ///< shown at the top of the report
  const ProblemSetup* setup = nullptr;
  std::string scenario;             ///< the scenario the runs used
  std::vector<ControllerRun> runs;  ///< each with result.trace (SimOptions::record_trace); labels name the curves
  int stride = 0;                   ///< plot every stride-th sample; 0 = auto_stride of the longest trace
  std::vector<std::string> notes;   ///< extra lines for the "Runs" section (e.g. how the gains were tuned)
  std::vector<std::string> result_lines;  ///< lines the console printed under the metrics table (same text)
  /// One verdict line per run (same order as runs; "" = none), shown under the run's item in "Runs": where a
  /// certify verdict of each gain set goes when the command computes one.
  std::vector<std::string> verdicts;
};

/// `simulate` and `compare`. Throws std::invalid_argument when a run has no trace.
Document run_report(const RunReportInput& in);

/// The rounds as one table (console and report).
TextTable falsify_rounds_table(const std::vector<FalsifyRound>& rounds);

struct TuneReportInput {
  std::string command_line;
  const ProblemSetup* setup = nullptr;
  const TuneConfig* config = nullptr;
  std::string config_path;
  const TuneSummary* summary = nullptr;
  const TheoremBounds* bounds = nullptr;          ///< with the l_d the constraints used
  const Certificate* certificate = nullptr;       ///< check_theorem of the result
  const SimulationEvidence* evidence = nullptr;   ///< may be null
  std::string gains_written;                      ///< the gains file written, empty when none
  int stride = 0;
  std::vector<FalsifyRound> rounds;               ///< tune --falsify-rounds: one per round; empty otherwise
  const TuneReportRuns* runs = nullptr;           ///< the job's traced runs (TuneJobOptions::with_report_runs)
  const VerdictResult* start_verdict = nullptr;   ///< the job's verdicts (TuneJobOptions::with_verdicts), may be null
  const VerdictResult* verdict = nullptr;
};

/// `tune`: from the job's result and its runs (the before/after traces and the delay sweep); simulates nothing.
Document tune_report(const TuneReportInput& in);

struct CertifyReportInput {
  std::string command_line;
  const ProblemSetup* setup = nullptr;
  std::string gains_path;
  const CertifyResult* result = nullptr;  ///< the certify job's result, with its traces when it simulated
  const VerdictResult* verdict = nullptr;  ///< the verdict on it (judge()); when given, the report's verdict
};

/// The distribution of RMSE and peak torque over sampled plants (empirical CDFs, two panels), with the spec's
/// rmse bound marked when given.
Figure sampled_cdf_figure(const SampleStatistics& st, const Spec& spec, const std::string& name,
                          const std::string& title);

/// `certify`: the verdict and notes, the margins as bars, the sampled-data margins and the delay sweep, the bounds;
/// with evidence, the ||qdot|| and ||d|| figures from the job's traced runs (CertifyOptions::traces); nothing is
/// simulated here.
Document certify_report(const CertifyReportInput& in);

struct FitReportInput {
  std::string command_line;
  std::string problem_name, problem_file;
  const FitSummary* summary = nullptr;  ///< with its series (FitSummary::series), which the figures plot
  std::string console_text;            ///< the console report (FitSummary::FullReport()), shown verbatim
  std::string bounds_written;          ///< the bounds file written, empty when none
};

/// `fit`. Throws std::invalid_argument when a required input is missing.
Document fit_report(const FitReportInput& in);

}  // namespace deltatune::report
