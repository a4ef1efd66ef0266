#pragma once
// The uncertainty set a gain set must survive and the specification it must meet (docs/design.md §12), the
// problem file's `uncertainty:` and `spec:` blocks (problems/README.md documents every key and its unit).
//
// An uncertainty set is a list of dimensions, each a range of one plant quantity (continuous), an integer range
// (delay_steps) or a finite set (encoder_counts, the disturbance family). A point of the set is one value per
// dimension; plant_at() turns it into the PlantSpec of one simulation. The search works in the unit cube: a
// coordinate u in [0, 1] maps to lo + u (hi - lo) for a continuous dimension, and to the value with index
// min(n - 1, floor(u n)) of the n values of a discrete one (n equal bins).
//
// The specification is a list of clauses, each "value <= bound" with bound > 0, and its robustness
//   rho = (bound - value) / bound,        rho < 0: the clause is violated
// as in signal temporal logic falsifiers (Breach, S-TaLiRo). A run's robustness is the minimum over its clauses.
// A run that does not finish (diverged, singular, left the workspace) violates the clause `completes` with
// rho = -1 - (unfinished fraction of the trajectory), below any clause of a finished run that is at most
// twice its bound.

#include <deltatune/sim/simulator.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

/// The plant quantity one dimension of the uncertainty set varies.
enum class UncertainParam {
  payload,              ///< extra plate mass [kg]
  plate_mass_scale,     ///< [-]
  arm_mass_scale,       ///< [-]
  motor_inertia_scale,  ///< [-]
  viscous,              ///< viscous friction, the same on every joint [N m s/rad]
  coulomb,              ///< Coulomb friction, the same on every joint [N m]
  delay_steps,          ///< integer range [control periods]
  encoder_counts,       ///< a set of motor-side counts per revolution (0 = ideal sensor)
  disturbance_family,   ///< which of the given disturbance families acts (a set of kinds)
  sine_amplitude,       ///< [N m], the same on every joint
  sine_frequency,       ///< [Hz]
  sine_phase,           ///< [rad]
  step_amplitude,       ///< [N m], the same on every joint
  step_onset,           ///< [s]
  noise_amplitude,      ///< standard deviation [N m], the same on every joint
  noise_bandwidth,      ///< [Hz]
  initial_error_1,      ///< q(0) - q_d(0) of joint 1 [rad]
  initial_error_2,
  initial_error_3,
};

struct UncertainDimension {
  UncertainParam param;
  std::string name;  ///< the key path below `uncertainty:`, e.g. "disturbance.sine.amplitude", "initial_error[2]"
  std::string unit;  ///< e.g. "kg", "N m", "-" (for a set of kinds: "")
  double lo = 0, hi = 0;        ///< continuous and integer range (integer: whole numbers)
  std::vector<double> choices;  ///< a set: its values (disturbance_family: DisturbanceKind as a number)
  bool is_integer() const { return param == UncertainParam::delay_steps; }
  bool is_discrete() const { return is_integer() || !choices.empty(); }
  /// Number of values of a discrete dimension (integer range or set); 0 for a continuous one.
  int count() const;
  /// The value at unit-cube coordinate u in [0, 1] (clamped).
  double value_at(double u) const;
  /// The discrete value with index i in 0..count()-1.
  double value_of(int i) const;
  /// The unit-cube coordinate at the centre of discrete value i's bin, or of a continuous value.
  double coordinate_of(double value) const;
};

struct UncertaintySet {
  std::vector<UncertainDimension> dims;
  bool empty() const { return dims.empty(); }
  /// The plant of one point (one value per dimension) over the base plant; the noise family's random seed is
  /// noise_seed. Throws std::invalid_argument when the point has the wrong size.
  PlantSpec plant_at(const PlantSpec& base, const std::vector<double>& values, std::uint64_t noise_seed) const;
  /// Whether dimension i acts at this point: a disturbance family's ranges act only when the family dimension
  /// (present when more than one family is given) picks that family.
  bool acts(std::size_t i, const std::vector<double>& values) const;
  /// The values at unit-cube coordinates u.
  std::vector<double> values_at(const std::vector<double>& u) const;
};

/// `spec:`: every clause is optional; at least one is required.
struct Spec {
  std::optional<double> max_error;  ///< max |x - x_d| after settle_time [m]
  double settle_time = 0.0;         ///< [s] from the start of the trajectory
  std::optional<double> rmse;       ///< RMSE (34) over the whole run [m]
  std::optional<double> max_saturated_fraction;  ///< share of control steps at the torque limit, in (0, 1]
  std::optional<double> l_d;        ///< Assumption 2: max ||d(t)|| <= l_d [N m]
  std::string l_d_source;           ///< "given" or the bounds file it was read from
  bool empty() const { return !max_error && !rmse && !max_saturated_fraction && !l_d; }
};

struct ClauseValue {
  std::string name;   ///< max_error, rmse, max_saturated_fraction, assumption_2, completes
  std::string unit;   ///< of value and bound
  double value = 0, bound = 0;
  double rho = 0;     ///< (bound - value) / bound
};

/// The clauses of the spec on one run (SimOptions::settle_time must have been the spec's settle_time), and
/// `completes`. duration: the trajectory's [s].
std::vector<ClauseValue> evaluate_spec(const Spec& spec, const SimResult& run, double duration);
/// The minimum rho of the clauses, and the clause that attains it.
double robustness(const std::vector<ClauseValue>& clauses, std::string* binding = nullptr);

}  // namespace deltatune
