#pragma once
// Bounds files: the model and disturbance constants of the theorem (15)-(17), written by `fit` (and by
// `bounds --out`), read by `certify --bounds` and `tune --bounds`. SI, joint side.
//
// Format (YAML):
//   kind: deltatune-bounds
//   bounds:                      # any subset; each entry has value, unit, source and an optional note
//     mu:  {value: 0.012, unit: "N m s/rad", source: fitted, note: "max ||C(q, qdot)|| along the log"}
//     K_c: {value: 0.004, unit: "kg m^2/rad", source: fitted}
//     l_d: {value: 0.31,  unit: "N m", source: fitted, note: "max ||d(t)||; q0.999 = 0.29 N m"}
//     V_m: {value: 12.0,  unit: "rad/s", source: fitted}
//     beta_1, beta_2 [kg m^2], K_G [N m] likewise
//   provenance: {...}            # free mapping: log file, samples, options, identified parameters ...
// Units are checked on reading: a value given with another unit than the one below is rejected.

#include <deltatune/theorem/bounds.hpp>
#include <deltatune/sim/feedforward.hpp>
#include <deltatune/theorem/bound_values.hpp>

#include <string>

namespace deltatune {

/// Reads and validates a bounds file: unknown names, wrong units, missing, negative or non-finite values are
/// an InputError naming the file, line and key.
BoundsFile load_bounds(const std::string& path);

/// The dynamic model a bounds file written by `fit --out` carries, for feedforward (sim/feedforward.hpp): the
/// parameters of (R1) in provenance.identification.parameters, each {value, unit, ...} (the identified value, or the
/// nominal one where fit held it: that is the model fit's d(t) was measured against), i.e. I_b [kg m^2], m_nt [kg],
/// k_b [N m] (required) and viscous1..3 [N m s/rad], coulomb1..3 [N m] (0 when absent), with the Coulomb smoothing
/// provenance.options.coulomb_velocity_rad_s [rad/s] (required when a Coulomb value is not 0). The file is validated
/// as by load_bounds first. A file without identified parameters (e.g. from `bounds --out`), a missing key, a wrong
/// unit or a negative or non-finite value is an InputError naming the file, line and key. The geometry is not in the
/// file: the model is evaluated on the problem's (the robot `fit` identified it on).
FeedforwardModel load_feedforward_model(const std::string& path);

/// YAML text of a bounds file; provenance_yaml (already YAML, e.g. from YAML::Emitter) is nested under provenance.
std::string bounds_to_yaml(const BoundsFile& b);

/// `bounds --out`: the YAML text of estimated bounds (raw values, before any safety factor) with a provenance that
/// names the command, the problem file, the region, the velocity margin, the samples and a safety factor given but
/// not applied (when not 1).
std::string estimated_bounds_yaml(const TheoremBounds& b, const std::string& problem, int samples, double safety);

}  // namespace deltatune
