#pragma once
// The spec over a problem's sampled (Monte Carlo) plants: each sampled scenario simulated once with a gain set,
// its RMSE, peak torque and robustness against the spec, and the share of plants that meet the spec with a
// binomial confidence interval (Wilson's score interval), e.g. "97.3 % of sampled plants meet it, 95 % interval
// [96.2, 98.1] %".

#include <deltatune/sim/experiment.hpp>
#include <deltatune/sim/uncertainty.hpp>

#include <string>
#include <utility>
#include <vector>

namespace deltatune {

class Cluster;  // parallel/cluster.hpp

struct SampledOutcome {
  std::string scenario;
  SimStatus status = SimStatus::ok;
  double rmse = 0;         ///< [m]
  double peak_torque = 0;  ///< [N m]
  double rho = 0;          ///< the spec's robustness (+inf without a spec)
  std::string binding;     ///< its clause
};

struct SampleStatistics {
  std::vector<SampledOutcome> runs;  ///< one per sampled scenario, in problem order
  bool has_spec = false;
  std::size_t meeting = 0;           ///< runs with rho >= 0 (with a spec), or finished (without)
  double fraction = 0;               ///< meeting / runs
  double ci_lo = 0, ci_hi = 0;       ///< Wilson score interval at `confidence`
  double confidence = 0.95;
};

/// Wilson's score interval for k successes in n > 0 trials at the two-sided normal quantile z (1.96: 95 %).
std::pair<double, double> wilson_interval(std::size_t k, std::size_t n, double z = 1.959963984540054);

/// The value of rank ceil(q n) of the sampled plants' RMSE [m] (rank_quantile of sim/monte_carlo.hpp).
double rmse_quantile(const SampleStatistics& st, double q);

/// Simulates every sampled scenario of the problem (Scenario::sampled) with the gains and the feedforward. With
/// an empty spec a plant "meets" it when its run finishes. Empty `runs` when the problem has none. With a cluster
/// (every rank calling) the plants are shared out as collect_evidence does.
SampleStatistics sample_statistics(const ProblemSetup& setup, ControllerType type, const Gains& gains_si,
                                   const Feedforward& ff, const Spec& spec, const Cluster* cluster = nullptr);

}  // namespace deltatune
