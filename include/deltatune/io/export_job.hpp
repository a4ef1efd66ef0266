#pragma once
// The export job (`deltatune export`): a gains file as a robot controller's file (a ros2_control parameter file,
// a JSON document or a C++ header), SI joint side, with where the gains came from and, given the problem, the loop
// they were checked for (period, delay, torque limit of its nominal scenario) and the one verdict of `certify`:
// judge() with certify's defaults (l_d from ExportOptions::ld, else the one the gains file records, else none and
// (15) is not checked). The caller reads the problem and the gains file; the job prints nothing and writes no file.

#include <deltatune/io/json_io.hpp>
#include <deltatune/sim/experiment.hpp>

#include <optional>
#include <string>

namespace deltatune {

struct ExportOptions {
  std::string format;                      ///< "ros2", "json" or "header"
  std::string name = "npdsmc_controller";  ///< the ros2 node and the C++ namespace: a C++ name and a plain YAML key
  std::string ros2_type;  ///< ros2: the controller's pluginlib class; empty: default_ros2_type(law)
  std::string joints;     ///< ros2: "a,b,c", joint 1 first; empty: the problem's robot.joint_names, else defaults
  std::optional<double> ld;  ///< l_d [N m] for (15), 0 to 1e6; needs a problem

  /// The format one of the three, the name both a C++ identifier and a plain YAML key, ros2_type and joints with
  /// the ros2 format only, ld in range. `has_problem`: whether the job gets a problem (ld needs one).
  bool IsValid(bool has_problem, std::string* why) const;
};

struct ExportResult {
  ControllerType controller = ControllerType::npdsmc;  ///< the gains file's law (NPD-SMC when it states none)
  ExportProvenance provenance;  ///< where the gains came from; with a problem its loop and the verdict
  std::string text;             ///< the file

  /// With a problem: whether its verdict holds; without one, false (nothing was checked).
  bool certified() const { return provenance.verdict && provenance.verdict->verdict.holds; }
};

/// Runs the job on `gf` (read for its own law, load_gains_for) and the problem of `setup` (nullptr: none; then
/// the gains file must not be in motor-side units). Throws InputError for invalid options or gains a real-time
/// controller would refuse.
ExportResult run_export_job(const GainsFile& gf, const ProblemSetup* setup, const ExportOptions& options);

/// The C++ header: the law, the switching function, the 12 gains and phi as constexpr values with their units,
/// and with a problem kPeriod, kDelaySteps, kTorqueLimit and kCertified; `p.lines` are its leading comments.
std::string export_header_text(const std::string& name, const GainsFile& gf, ControllerType type,
                               const ExportProvenance& p);

}  // namespace deltatune
