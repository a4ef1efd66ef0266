#pragma once
// Monte Carlo scenario sets (the problem file's `monte_carlo:` block, problems/README.md): `count` sampled plants
// over the base `plant:`, scenario i drawn from its own generator seeded from (seed, i) alone, so that a scenario
// does not depend on the count, on the other scenarios or on the order of the keys in the file. Draws are made in
// the fixed order of McParam, three per key for the per-joint ones.

#include <deltatune/sim/simulator.hpp>

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace deltatune {

enum class DistributionKind { uniform, normal, choice };

/// One distribution: uniform [lo, hi]; normal (mean, sd), optionally truncated to [lo, hi] (by rejection; the
/// window must hold at least kMinTruncatedMass of the normal's probability); or a choice among listed values
/// (equally likely, or with relative weights).
struct Distribution {
  DistributionKind kind = DistributionKind::uniform;
  double a = 0, b = 0;  ///< uniform: lo, hi; normal: mean, sd
  std::optional<std::pair<double, double>> truncate;  ///< normal only
  std::vector<double> choices;                        ///< choice only
  std::vector<double> weights;                        ///< choice: relative weights (> 0), empty = equally likely
  double draw(std::mt19937_64& rng) const;
  /// The distribution's mean and standard deviation (the truncated normal's too), for tests and reports.
  double mean() const;
  double stddev() const;
  /// Smallest and largest value a draw can take.
  double min_value() const;
  double max_value() const;
};
/// Smallest share of a normal's probability a truncation window may keep (rejection sampling stays cheap).
inline constexpr double kMinTruncatedMass = 0.01;
/// Probability mass of N(mean, sd) on [lo, hi].
double normal_mass(double mean, double sd, double lo, double hi);

/// The plant quantities a Monte Carlo block can spread. Per-joint ones take three independent draws.
enum class McParam {
  payload,
  plate_mass_scale,
  arm_mass_scale,
  forearm_mass_scale,
  motor_inertia_scale,
  viscous,         ///< per joint
  coulomb,         ///< per joint
  torque_limit,
  delay_steps,     ///< choice of whole numbers
  encoder_counts,  ///< choice of whole numbers
  initial_error,   ///< per joint
  disturbance_amplitude,  ///< the same on every joint
  disturbance_frequency,
  disturbance_phase,
  disturbance_start,
  disturbance_bandwidth,
};

struct McEntry {
  McParam param;
  std::string name;  ///< key path below `monte_carlo:`, e.g. "disturbance.amplitude"
  Distribution dist;
};

/// Largest `count` of a Monte Carlo block: each scenario is one simulation per evaluation.
inline constexpr int kMaxMonteCarloCount = 100000;

struct MonteCarloSpec {
  int count = 0;                 ///< 0 = no block
  std::uint64_t seed = 1;
  std::vector<McEntry> entries;  ///< sorted by param
  std::optional<DisturbanceKind> disturbance_kind;  ///< the sampled disturbance's kind, when the block has one
  /// Scenario i (0-based) over the base plant: name "mc" + zero-padded i + 1, plant drawn from (seed, i).
  Scenario scenario(const PlantSpec& base, int i) const;
  std::vector<Scenario> scenarios(const PlantSpec& base) const;
};

/// The value of rank ceil(q n) among n values (q in (0, 1]; rank 1 for smaller q): at least a share q of the
/// values are at or below it. The quantile every table, the tune objective and certify use. 0 for no values.
double rank_quantile(std::vector<double> values, double q);

/// The generator of scenario i: mt19937_64 seeded with a splitmix64 mix of (seed, i).
std::mt19937_64 scenario_rng(std::uint64_t seed, std::uint64_t i);

}  // namespace deltatune
