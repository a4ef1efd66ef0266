#pragma once
// The figures of `deltatune bench`, one plain struct per bench, and the measuring code of the benches that needs no
// timing library: the fit bench's experiment and the integrators' accuracy. The timing loops themselves run under
// Google Benchmark in the command line (the library does not link it); the JSON writers are in io/json_io.hpp.

#include <deltatune/sim/experiment.hpp>
#include <deltatune/sim/problem.hpp>
#include <deltatune/sim/simulator.hpp>

#include <algorithm>
#include <map>
#include <string>
#include <vector>

namespace deltatune {

/// `bench --scale`: one run of the Monte Carlo tune as its own process(es).
struct ScaleBenchRun {
  int ranks = 1, threads = 1;
  long evaluations = 0;
  double wall_s = 0;       ///< the run's own search time [s]
  double evals_per_s = 0;  ///< evaluations / wall_s
};
struct ScaleBenchResult {
  std::string problem;
  std::size_t scenarios = 0;
  long budget = 0;
  bool same_gains = false;  ///< every run returned the same gains and evaluation count
  std::vector<ScaleBenchRun> runs;  ///< the first is the reference (1 rank x 1 thread) of the speed-ups
};

/// `bench --falsify`: a falsify of the shipped tuned gains on 1 and 2 threads.
struct FalsifyBenchResult {
  std::string problem;
  int evaluations = 0;
  std::size_t dimensions = 0;
  double wall_s_1_thread = 0, wall_s_2_threads = 0;  ///< mean of the runs [s]
  double worst_rho = 0;
  std::string binding;
};

/// `bench --fit`: reading and fitting one simulated log.
struct FitBenchResult {
  double log_seconds = 0;
  std::size_t samples = 0;
  double fit_wall_s = 0;  ///< one read + fit, mean of the runs [s]
  std::vector<double> periodic_frequencies;  ///< of the periodic disturbance components found [Hz]
};

/// `bench --fit --log-mib`: the log written.
struct FitBenchLog {
  std::size_t samples = 0, bytes = 0;
  double seconds = 0;    ///< samples x period [s]
  double rate_khz = 0;   ///< 1e-3 / period
  double stretch_s = 0;  ///< the repeated stretch [s]
  double sine_hz = 0;    ///< the plant's sine: a whole number of periods in the stretch, the nearest 2 Hz
};

/// `bench --tune`: one tune, on `threads` threads, batched (width 0) or scalar (width 1).
struct TuneBenchRun {
  int threads = 1, width = 0;
  long evaluations = 0;
  double wall_s = 0;
  double evals_per_s() const { return evaluations / std::max(wall_s, 1e-9); }
};
struct TuneBenchResult {
  std::string problem;
  std::size_t scenarios = 0;
  std::string batch_target;
  int batch_lanes = 0;
  std::vector<TuneBenchRun> runs;  ///< threads 1 then 2; scalar then batched on each
  bool same_result = false;        ///< every evaluation count, best cost and best gain equal
  bool feasible = false;           ///< of the 2-thread batched run
  double best_cost_m = 0;
  const TuneBenchRun& run(int threads, int width) const;  ///< the run of (threads, width); it must exist
};

/// `bench --integrators`: one integrator with one sub-step.
struct IntegratorBenchRow {
  Integrator integrator = Integrator::rk4;
  double step_us = 0;         ///< per control step, nominal scenario
  std::vector<double> diff;   ///< worst_rmse_difference against rk4 x 10, per scenario of the problem
};
struct IntegratorBenchResult {
  std::string problem;
  double period = 0;
  std::vector<std::string> scenarios;
  std::vector<IntegratorBenchRow> rows;  ///< the first is the reference of the costs
};

/// `bench` without a selector: the dynamics, the control step, the batch kernels and the margin analysis.
struct DefaultBenchResult {
  std::string problem, first_scenario;
  SimOptions opt;  ///< the problem's
  double period = 0;  ///< the problem's control period [s]
  std::vector<std::string> scenarios;
  std::size_t candidates = 0, candidate_runs = 0;
  double dyn_ns = 0, margins_tuner_us = 0, margins_certify_us = 0, step_us = 0, rtf = 0;
  std::map<int, double> batch_rtf, candidates_rtf;  ///< aggregate real-time factor per batch width (1, 4, 8)
  std::vector<double> full_rtf;                     ///< per scenario, alone in a full 8-lane batch
  /// Accuracy of the default integration (not timed): the worst RMSE difference against rk4 with 10x the sub-steps.
  struct Accuracy {
    const char* switching;
    double worst_rel = 0;
  };
  std::vector<Accuracy> acc;
};

/// Worst relative difference of RMSE_x, RMSE_y, RMSE_z and RMSE between a run and a reference run [-]:
/// max over the four of |a - ref| / ref.
double worst_rmse_difference(const SimResult& a, const SimResult& ref);

/// Per scenario of the problem: worst_rmse_difference of NPD-SMC with gains g simulated with `options` against the
/// same simulated with `reference`.
std::vector<double> accuracy_per_scenario(const ProblemSetup& setup, const Gains& g, const SimOptions& options,
                                          const SimOptions& reference);

/// The default bench's accuracy figures: NPD-SMC with gains g (switching set to sat, then to sgn) on scenario sc,
/// worst_rmse_difference of `opt` against rk4 with 10x opt's sub-steps.
std::vector<DefaultBenchResult::Accuracy> default_accuracy(const ProblemSetup& setup, const Gains& g,
                                                           const Scenario& sc, const SimOptions& opt);

/// The problem's path back and forth (the segments in reverse back to the start), repeated until it lasts at least
/// `seconds`; its duration in *duration.
std::vector<SegmentSpec> fit_bench_loops(const Problem& problem, double seconds, double* duration);

/// The fit's test plant of `bench --fit`: payload 0.03 kg, viscous 0.01, Coulomb 0.05 and a 0.2 N m sine of
/// `frequency` [Hz], in a loop of control period `period` [s] (the problem's) with LoopOptions' other defaults.
Scenario fit_bench_plant(double frequency, double period);

/// `bench --fit --log-mib`: a log of at most `mib` MiB (t, q1..q3, dq1..dq3, tau1..tau3, at the problem's period)
/// for measuring `fit` on long logs, written to `path` through `path`.part. A 60 s stretch of the fit bench's
/// experiment (fit_bench_loops, fit_bench_plant, NPD-SMC with `tuned`) is simulated twice in a row and its second
/// run (the closed loop in its periodic steady state) repeated; the sine's frequency is the one nearest 2 Hz with a
/// whole number of periods in the stretch, so the repeated log is seamless. Written in a stream: the memory does not
/// grow with `mib`. A file that cannot be written is an InputError naming `path`.
FitBenchLog write_fit_bench_log(Problem pb, const Gains& tuned, double mib, const std::string& path);

}  // namespace deltatune
