#pragma once
// The timed runs of `deltatune bench`, under Google Benchmark: one function per bench, inputs already read, the
// figures out as bench/bench.hpp's plain structs (no printing; Google Benchmark's own table goes to standard output
// only when `echo` asks for it). This module is a library of its own (target deltatune_timing), so that the core
// library and its users (the Python module, an installed CMake package) do not link Google Benchmark; it stands
// above `io` because the fit bench writes its simulated log as a CSV file.

#include <deltatune/bench/bench.hpp>
#include <deltatune/sim/problem.hpp>
#include <deltatune/tune/tuner.hpp>
#include <functional>
#include <string>

namespace deltatune {

/// What the benches run on, read by the caller (the command line reads the shipped files).
struct BenchInputs {
  Problem problem;         ///< the problem timed (bench --problem)
  GainsFile tuned;         ///< configs/tuned-paper-case1.yaml
  GainsFile paper;         ///< configs/paper-npdsmc.yaml (the default bench's control step)
  TuneConfig tune_config;  ///< configs/tune-default.yaml (bench --tune)
};

struct BenchOptions {
  long tune_budget = 0;  ///< bench --tune: 0 the config's; bench --scale: 0 is 150
  bool echo = false;     ///< print Google Benchmark's console table on standard output
  /// bench --scale: the deltatune executable it starts, the Monte Carlo problem and config, mpirun ("" without MPI)
  std::string self, scale_problem, scale_config, mpiexec;
  std::function<void(const std::string&)> progress;  ///< one line per --scale run before it starts
  /// tune_budget >= 0 (*why: "tune_budget -1: expected ...").
  bool IsValid(std::string* why) const;
};

/// `bench`: the dynamics, the control step, the batch kernels and the margin analysis, timed together
/// (interleaved: 9 repetitions of 0.1 s each in random order, the median kept), then the integration's accuracy.
DefaultBenchResult time_default_bench(const BenchInputs& in, const BenchOptions& o);
/// `bench --tune`: the default tune on one and two threads, batched and scalar.
TuneBenchResult time_tune_bench(const BenchInputs& in, const BenchOptions& o);
/// `bench --fit`: read and fit a 60 s, 1 kHz log of the fit's test plant (written to a temporary file).
FitBenchResult time_fit_bench(const BenchInputs& in, const BenchOptions& o);
/// `bench --integrators`: each integrator with one sub-step, its cost and its accuracy against rk4 x 10.
IntegratorBenchResult time_integrator_bench(const BenchInputs& in, const BenchOptions& o);
/// `bench --falsify`: a 2000-evaluation falsify of the tuned gains on 1 and 2 threads, mean of 3 runs each.
FalsifyBenchResult time_falsify_bench(const BenchInputs& in, const BenchOptions& o);
/// `bench --scale`: the Monte Carlo tune as child processes (1 rank x 1 and 2 threads, 2 ranks under mpirun);
/// evaluations per second from each run's own JSON wall_s. Throws std::runtime_error when a run gives no result.
ScaleBenchResult time_scale_bench(const Problem& scale_problem, const BenchOptions& o);

}  // namespace deltatune
