#pragma once
// The constants of the theorem (15)-(17) as values with their source: estimated from the model, fitted from a log,
// or given. io/bounds_io reads and writes them as bounds files.

#include <map>
#include <optional>
#include <string>

namespace deltatune {

/// Where a bound came from: estimated from the model (sampling + refinement), fitted from a log, or given.
enum class BoundSource { estimated, fitted, given };
const char* to_string(BoundSource s);

struct BoundValue {
  double value = 0;
  BoundSource source = BoundSource::given;
  std::string note;  ///< method, sample count, where found, quantile ...
};

/// The names a bounds file may hold and their SI units.
inline constexpr const char* kBoundNames[7] = {"beta_1", "beta_2", "K_c", "K_G", "V_m", "mu", "l_d"};
/// Largest bound value a bounds file may give, SI joint side (every bound is in [0, kMaxBoundValue]; beta_1 > 0).
inline constexpr double kMaxBoundValue = 1e6;
inline constexpr const char* kBoundUnits[7] = {"kg m^2", "kg m^2", "kg m^2/rad", "N m", "rad/s", "N m s/rad", "N m"};
const char* bound_unit(const std::string& name);  ///< nullptr for an unknown name

struct BoundsFile {
  std::string path;
  std::map<std::string, BoundValue> values;  ///< keyed by kBoundNames
  std::string provenance_yaml;               ///< the provenance block, re-emitted verbatim-ish as YAML text
  std::optional<BoundValue> get(const std::string& name) const;
};

}  // namespace deltatune
