#pragma once
// Gain tuning (docs/design.md §9): minimise the tracking error over a seeded scenario set by simulation, subject to the
// theorem's inequalities (15)-(17) as graded constraints, with NLopt. Only src/tune/ and src/falsify/ include
// nlopt.hpp.
//
// Decision variables: any subset of the twelve gains and the boundary layer phi (kPhiIndex), each scaled to [0, 1] (log
// or linear). Objective:
//   J = agg_s RMSE_s + w_tau agg_s RMS_tau_s + w_chat agg_s chattering_s       (agg = mean, max, CVaR or quantile)
// where a run that does not finish costs 1 m plus its unfinished fraction (finite, never NaN).
// Constraints, each scaled to about [-1, 1] and feasible when <= 0:
//   c15, c16, c17 = -(lhs - rhs) / (|lhs| + |rhs|) of (15)-(17), lambda-dependent terms recomputed per candidate
//   c_order_p = (K_pmin - K_pmax) / K_pmax,  c_order_d = (K_dmin - K_dmax) / K_dmax
//   c_sat     = max_s saturated_fraction_s - max_saturated_fraction        (peak torque within the limit)
//   c_A1      = max_s max ||qdot||_s / V_m - 1                               (Assumption 1 along every run)
//   pm, gm, ms, stability, extra_delay: margin_constraints() of the sampled-data margins (theorem/margins.hpp) of
//             the linearised loop over J in [beta_1, beta_2], when TuneConfig::margins is set (its own switch,
//             independent of the theorem mode, for every law). They are computed before any simulation: a
//             candidate unstable at the plant's delay, or with any other margin constraint above kSkipMargin, is
//             not simulated (cost kSkippedCost, infeasible, counted in TuneSummary::skipped).
// l_d in (15) is given, fitted (bounds file) or, by default, simulated: max_s max ||d(t)||_s of the candidate
// times l_d_safety, so that Assumption 2 holds on the scenario set by construction.

#include <deltatune/control/controller.hpp>
#include <deltatune/parallel/cluster.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/margins.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

enum class Aggregation { mean, max, cvar, quantile };
enum class ConstraintMode { theorem, off };
const char* to_string(Aggregation a);
const char* to_string(ConstraintMode c);

/// One free gain: its index in kGainNames (or kPhiIndex for phi) and its SI range.
struct FreeGain {
  int index = 0;
  double lo = 0, hi = 0;   ///< SI range, lo < hi (lo > 0 for log scale)
  bool log_scale = true;
};

/// The tuning configuration (configs/tune-default.yaml; every key documented in configs/README.md).
struct TuneConfig {
  ControllerType controller = ControllerType::npdsmc;
  Gains start;                         ///< SI: the start point and the values of the fixed gains
  std::string start_source;            ///< where start came from (file or "config")
  /// Model-based feedforward under the tuned feedback (the start file's, or the config's `feedforward:` keys): every
  /// candidate is simulated with it; the margins do not depend on it.
  Feedforward feedforward;
  std::vector<FreeGain> free;          ///< free gains; the others stay at start
  double torque_weight = 0.0;          ///< w_tau [m per N m], >= 0
  double chattering_weight = 0.0;      ///< w_chat [m per N m], >= 0
  Aggregation aggregation = Aggregation::mean;
  double cvar_fraction = 0.5;          ///< CVaR: mean over this worst fraction of scenarios, in (0, 1]
  double quantile = 0.99;              ///< quantile: the value of rank ceil(q n) among the n scenarios, q in (0, 1]
  std::vector<std::string> scenarios;  ///< scenario names; empty = all of the problem
  ConstraintMode constraints = ConstraintMode::theorem;
  double max_saturated_fraction = 0.0; ///< allowed fraction of steps at the torque limit, in [0, 1]
  bool assumption_1 = true;            ///< constrain max ||qdot|| <= V_m on every run
  std::optional<double> l_d;           ///< given l_d [N m]; else fitted (--bounds) or simulated
  double l_d_safety = 1.2;             ///< simulated l_d = safety * max ||d||, >= 1
  /// Sampled-data margin targets (constraints.margins); nullopt = off. Independent of `constraints`.
  std::optional<MarginTargets> margins = MarginTargets{};
  BoundsOptions bounds;                ///< how beta, K_c, K_G, V_m are estimated
  std::string global_algorithm = "lhs";   ///< lhs | random | isres | direct | none
  std::string local_algorithm = "cobyla"; ///< cobyla | bobyqa | neldermead | none
  int budget = 2000;                   ///< evaluations (each simulates every scenario), >= 1
  double global_fraction = 0.5;        ///< share of the budget for the global phase, in [0, 1]
  double time_limit = 0.0;             ///< [s], 0 = none
  int batch = 32;                      ///< candidates evaluated together in the lhs/random phase, >= 1

  /// Checks ranges, names and orderings; fills *error naming the key.
  bool is_valid(std::string* error) const;
};

/// Valid algorithm names, for error messages.
extern const char* const kGlobalAlgorithms;
extern const char* const kLocalAlgorithms;

/// One evaluation's numbers (a row of --history).
struct Evaluation {
  long index = 0;
  std::vector<double> values;       ///< free gains, SI, in TuneConfig::free order
  double cost = 0;                  ///< objective [m]
  std::vector<double> constraints;  ///< scaled constraint values (<= 0 feasible), names in constraint_names()
  bool feasible = false;
  double wall_s = 0;                ///< since the start of the tune
  std::string phase;                ///< "start", "global", "local"
  bool skipped = false;             ///< failed the margins by far: not simulated
};

struct ScenarioMetrics {
  std::string scenario;
  SimStatus status = SimStatus::ok;
  Metrics metrics;
  bool sampled = false;  ///< a `monte_carlo:` scenario
};

/// Everything one evaluation of a gain set gives.
struct CandidateResult {
  double cost = 0;
  std::vector<double> constraints;
  bool feasible = false;
  double l_d_used = 0;              ///< [N m] the l_d (15) used (0 when simulated and the candidate was skipped)
  bool skipped = false;             ///< failed the margins by far: not simulated (no scenarios)
  std::vector<ScenarioMetrics> scenarios;
};

/// A candidate is skipped (not simulated) when it is unstable at the plant's own delay or any other graded margin
/// constraint exceeds kSkipMargin (PM below half its target, GM below half, M_s above 1.5 times its target, or a
/// spectral radius above 1.5 with the extra delay). The start point is always simulated.
inline constexpr double kSkipMargin = 0.5;
/// The cost of a skipped candidate [m]: what a run that does not finish costs (1 m plus its unfinished fraction),
/// with nothing simulated, on every scenario.
inline constexpr double kSkippedCost = 2.0;

enum class TuneTermination { converged, budget, time_limit, interrupted, no_feasible, failed };
const char* to_string(TuneTermination t);

struct TuneSummary {
  TuneTermination termination = TuneTermination::failed;
  std::string message;              ///< human-readable reason (which algorithm stopped how, tightest constraint, ...)
  bool feasible = false;            ///< best is feasible
  Gains best;                       ///< SI gains: the best feasible, else the least infeasible
  CandidateResult best_result, start_result;
  long evaluations = 0;
  long skipped = 0;                 ///< evaluations not simulated (failed the margins by far)
  double wall_s = 0;
  std::uint64_t seed = 0;
  int threads = 1;
  std::vector<Evaluation> history;
  std::vector<std::string> constraint_names;
  TheoremBounds bounds;             ///< the bounds the constraints used (l_d as given/fitted, if any)
  std::string l_d_source;           ///< "given", "fitted" or "simulated"
  /// The tightest constraint of the least infeasible point, e.g. "(16): 2 lambda K_pmin short by 3.2 N m/rad".
  std::string tightest;
  /// The sampled-data margins of `best` (certify's grid), against TuneConfig::margins or, when the margins are
  /// off, the default targets (shown, not enforced). Empty when beta_1 is not positive.
  std::optional<MarginAnalysis> margins;
};

/// The most worker threads a tune accepts (TuneOptions::threads, --threads): more only adds start-up cost and risk.
inline constexpr int kMaxTuneThreads = 256;
/// Most evaluations one tune may be given (algorithm.budget, --budget): each evaluation simulates every scenario,
/// so a budget above 10^6 is a typo rather than a plan, and the global phase's sample table grows with the budget
/// (budget x free gains doubles: 104 MB at 10^6 and 13 free gains).
inline constexpr long kMaxTuneBudget = 1000000;

struct TuneOptions {
  std::uint64_t seed = 1;
  int threads = 1;                         ///< worker threads for scenario and batch parallelism, 1..kMaxTuneThreads
  std::optional<int> budget;               ///< overrides TuneConfig::budget
  const std::atomic<bool>* stop = nullptr; ///< set (e.g. by SIGINT) to stop and keep the best so far
  std::function<void(long evals, long budget, double best_cost, bool feasible, double wall_s)> progress;
  /// Test hook: replaces the simulation-based objective (cost and extra constraints come from here).
  std::function<double(const Gains&)> surrogate;
  /// The MPI ranks the batches are spread over (parallel/cluster.hpp); null = this process alone. Every rank calls
  /// tune() with the same arguments and returns the same summary; stops (time limit, `stop`) are rank 0's.
  const Cluster* cluster = nullptr;
  /// Lanes of the batched simulator (sim/batch.hpp) for the candidates' scenario runs (a batch may hold several
  /// candidates'): 0 = the widest this machine has, 1 = simulate() one scenario at a time (the reference; the
  /// result is the same bit for bit), 4 or 8.
  int batch_width = 0;
};

/// One term of the objective over the scenarios' values: their mean, max, CVaR (mean of the worst
/// ceil(cvar_fraction n)) or quantile (the value of rank ceil(quantile n)), as cfg.aggregation says; 0 for none.
double aggregate_scenarios(std::vector<double> values, const TuneConfig& cfg);

/// The constraint names in the order of CandidateResult::constraints.
std::vector<std::string> constraint_names(const TuneConfig& cfg);

/// Runs the two-phase search. Never throws for an optimiser failure: it is reported in the summary.
/// Throws std::invalid_argument for an invalid configuration (names the key).
TuneSummary tune(const ProblemSetup& setup, const TuneConfig& cfg, const TheoremBounds& bounds,
                 const std::optional<double>& fixed_l_d, const TuneOptions& options);

}  // namespace deltatune
