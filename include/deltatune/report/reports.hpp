#pragma once
// The report of each command (issue 6), as a Document ready for write_report. Builders only assemble tables and
// figures from results the command already has (plus, for `tune`, the two traced runs of its before/after plot);
// they print nothing.
//
// Figures (NAME.png with NAME.csv and NAME.gp beside it):
//   simulate / compare: error_x, error_y, error_z  tracking error e = x_d - x per axis, one curve per controller
//                                                  (the paper's Figs. 3-5 and 9-11)
//                       torques                    tau_1..3 per joint, one curve per controller (Figs. 6-8)
//                       path_3d, path_xz           desired and actual end-effector path, in 3D and in the x-z plane
//                       sliding                    s = q~' + lambda q~ per joint
//   tune:               tune_cost                  cost of every evaluation and the best feasible so far
//                       tune_constraints           scaled margin -c of every constraint per evaluation (> 0 holds)
//                       tune_error                 tracking error per axis with the start gains and the tuned gains
// Traces are plotted at every `stride`-th control sample (row k of a CSV is sample k * stride of the run).

#include <deltatune/report/report.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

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
};

/// `simulate` and `compare`. Throws std::invalid_argument when a run has no trace.
Document run_report(const RunReportInput& in);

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
};

/// `tune`: simulates the start gains and the tuned gains once on the first tuned scenario (traced) for the
/// before/after figure.
Document tune_report(const TuneReportInput& in);

}  // namespace deltatune::report
