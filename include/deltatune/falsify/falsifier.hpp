#pragma once
// Falsification (docs/design.md §12): search the uncertainty set for the plant on which a gain set violates the
// specification, by minimising the robustness rho (sim/uncertainty.hpp) of one closed-loop simulation per point.
// Only src/falsify/ and src/tune/ include nlopt.hpp.
//
// Method `optimiser`, on the unit cube of the set's dimensions:
//   1. start: the centre of the set;
//   2. global: NLopt's controlled random search with local mutation (GN_CRS2_LM, seeded with nlopt::srand) over
//      every dimension; a discrete dimension is a coordinate binned into its n values (n equal bins);
//   3. discrete sweep: from the worst point, each discrete dimension in turn takes every one of its values (the
//      others fixed), repeated while it finds a lower rho;
//   4. local: NLopt's Nelder-Mead simplex (LN_NELDERMEAD) from the worst point over the continuous dimensions only,
//      the discrete ones held at the worst point's values, restarted with a wider simplex while budget remains.
// Method `random`: the baseline, uniform samples of the unit cube (std::mt19937_64 from the seed), evaluated in
// batches on the worker threads.
// Every evaluation is a pure function of its point, and the optimiser phases are sequential: the same seed gives
// the same worst case for any thread count (threads only share out the random batches and the sweep).

#include <deltatune/parallel/cluster.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/sim/uncertainty.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace deltatune {

enum class FalsifyMethod { optimiser, random };
const char* to_string(FalsifyMethod m);
FalsifyMethod parse_falsify_method(const std::string& name);  ///< "nlopt" (or "optimiser") | "random"; throws

/// What is being falsified: one gain set under one law on one problem's trajectory.
struct FalsifyTarget {
  const ProblemSetup* setup = nullptr;
  ControllerType controller = ControllerType::npdsmc;
  Gains gains;                 ///< SI, joint side
  Feedforward feedforward;     ///< what the gains file feeds forward
  PlantSpec base;              ///< the plant the set's values replace (the problem's `plant:`)
  UncertaintySet set;
  Spec spec;
};

/// The problem's uncertainty set and spec around a gain set; a problem without them is bad input naming the file
/// (InputError).
FalsifyTarget falsify_target(const ProblemSetup& setup, ControllerType type, const Gains& gains_si,
                             const Feedforward& ff);

/// One value of a dimension with its unit, e.g. "payload 0.0834 kg", "delay_steps 2 periods".
std::string dimension_value(const UncertainDimension& d, double v);

/// A point, one dimension per item; the ranges of a disturbance family that does not act are left out.
std::string point_text(const UncertaintySet& set, const std::vector<double>& values, const char* sep = ", ");

/// The most evaluations one falsify run may be given (--budget): each is one simulation.
inline constexpr long kMaxFalsifyBudget = 1000000;

struct FalsifyOptions {
  long budget = 2000;                       ///< evaluations, 1..kMaxFalsifyBudget
  std::uint64_t seed = 1;                   ///< the search's random draws and the noise family's seed
  int threads = 1;                          ///< 1..256
  FalsifyMethod method = FalsifyMethod::optimiser;
  const std::atomic<bool>* stop = nullptr;  ///< set (e.g. by SIGINT) to stop and keep the worst so far
  std::function<void(long evals, long budget, double worst_rho, double wall_s)> progress;
  /// The MPI ranks the batches are spread over (parallel/cluster.hpp); null = this process alone. Every rank calls
  /// falsify() with the same arguments and gets the same result; `stop` is rank 0's.
  const Cluster* cluster = nullptr;
};

struct FalsifyEvaluation {
  long index = 0;
  std::string phase;            ///< start, global, sweep, local, random
  std::vector<double> values;   ///< one per dimension, in its unit
  double rho = 0;
  std::string binding;          ///< the clause with the lowest rho
};

enum class FalsifyTermination { budget, converged, interrupted };
const char* to_string(FalsifyTermination t);

/// One point simulated: the plant, the run's outcome and its clauses.
struct FalsifyCase {
  std::vector<double> values;
  PlantSpec plant;
  SimResult run;
  std::vector<ClauseValue> clauses;
  double rho = 0;
  std::string binding;
};

struct FalsifyResult {
  FalsifyTermination termination = FalsifyTermination::budget;
  FalsifyMethod method = FalsifyMethod::optimiser;
  std::uint64_t seed = 0;
  int threads = 1;
  long evaluations = 0;
  double wall_s = 0;
  std::string message;          ///< what each phase did
  FalsifyCase worst;            ///< the lowest rho found
  std::vector<FalsifyEvaluation> history;
  bool counterexample() const { return worst.rho < 0; }
  /// The lowest rho after each evaluation (history order).
  std::vector<double> worst_so_far() const;
};

/// Simulates the target at one point of its set (values in the dimensions' units).
FalsifyCase evaluate_point(const FalsifyTarget& target, const std::vector<double>& values, std::uint64_t seed,
                           bool record_trace = false);

/// Runs the search. Throws std::invalid_argument for an empty set or spec, or options out of range.
FalsifyResult falsify(const FalsifyTarget& target, const FalsifyOptions& options);

/// The worst case as a `scenarios:` entry ready to paste into the problem file (two-space indented YAML list
/// item under a comment header with rho per clause and the seed): only the plant keys the set varies are written,
/// with round-trip precision, so that the scenario reproduces the case exactly.
std::string scenario_yaml(const FalsifyTarget& target, const FalsifyResult& result, const std::string& name,
                          const std::string& header);

}  // namespace deltatune
