#pragma once
// Problem and gains files (YAML), with validation that names the file, line and key of every error.
// Every key is documented with its unit in problems/README.md. Unknown keys are rejected.

#include <deltatune/base/atomic_file.hpp>
#include <deltatune/base/errors.hpp>
#include <deltatune/sim/compare.hpp>
#include <deltatune/sim/problem.hpp>

#include <functional>
#include <optional>
#include <string>

namespace deltatune {

/// Reads and validates a problem file (throws InputError). The trajectory is sampled, and its feasibility and
/// nominal torque checked, once, by the ProblemSetup built from the problem (sim/experiment.hpp).
Problem load_problem(const std::string& path);

/// Reads a gains file; gear_ratio is the problem robot's (for motor-side units). Throws InputError, also for a
/// feedforward_model bounds file that cannot be read as a model (naming the gains file's line and that file's).
GainsFile load_gains(const std::string& path, double gear_ratio);
/// load_gains for a given law: a fixed-gain law (pd, pdsmc) needs alpha_1 = alpha_2 = 1 so that K_p0 and K_d0 have
/// the units of linear gains (N m/rad, N m s/rad) after conversion (InputError naming the file otherwise).
GainsFile load_gains_for(const std::string& path, double gear_ratio, ControllerType type);

/// The paper's gain sets under each reading of their units (`compare --readings`), the laws in kPaperLaws order:
/// "all joint degrees" (configs/paper-LAW-degrees.yaml), "proportional per degree, derivative per rad/s"
/// (configs/paper-LAW.yaml) and "all SI" (the numbers of configs/paper-LAW.yaml as joint_rad, joint_rad_s,
/// joint_Nm). `resolve` maps a repository path ("configs/paper-npd.yaml") to the file to read.
std::vector<GainsReading> paper_gains_readings(double gear_ratio,
                                               const std::function<std::string(const std::string&)>& resolve);

/// Gains file text (SI units) in exactly the format of configs/: load_gains reads it back unchanged. With a
/// feedforward (kind not none) it writes `feedforward:` and `feedforward_model:`; a model file's path is written
/// relative to the folder of out_path when given (the file being written), else as in ff.source.
std::string gains_to_yaml(const Gains& si, std::optional<ControllerType> controller, const std::string& note,
                          const Feedforward& ff = {}, const std::string& out_path = "");

/// trace.csv: t, xd,yd,zd, x,y,z, q1..q3, qd1..qd3 (desired), dq1..dq3, tau1..tau3, d1..d3, s1..s3, and with
/// feedforward tauff1..tauff3 (its part of tau, before saturation).
std::string trace_to_csv(const Trace& trace);

}  // namespace deltatune
