#pragma once
// Experiment logs for `fit` (docs/design.md §10): a CSV file with a header row.
//
//   required       t [s], q1, q2, q3 [rad, joint side]
//   for l_d / id   tau1, tau2, tau3 [N m, joint side]
//   optional       dq1..dq3 [rad/s] (measured velocities, used only as a check of the filter),
//                  qd1..qd3 [rad] (desired trajectory, carried along)
// Other columns are ignored, so `deltatune simulate --out` traces are valid input unchanged.
// '#' lines are comments; one of them may state units, converted exactly to SI joint side with the gear ratio r_g:
//   # units: q=deg, tau=motor_Nm
//   t   s | ms
//   q   rad | deg | motor_rad | motor_deg      (also applies to dq [unit/s] and qd)
//   tau Nm | motor_Nm                          (tau_joint = r_g tau_motor)
// Every validation failure is an InputError "FILE:LINE:COLUMN: what was expected", COLUMN being the 1-based
// position of the cell (or character, for the units line) and the column's name.

#include <deltatune/robot/delta_model.hpp>

#include <optional>
#include <string>
#include <vector>

namespace deltatune {

/// Units a log declares, and the exact factors to SI joint side (value_SI = scale * value_log).
struct LogUnits {
  std::string t = "s", q = "rad", tau = "Nm";
  double t_scale = 1.0, q_scale = 1.0, tau_scale = 1.0;
  int line = 0;  ///< line of the units comment, 0 if the log has none (SI joint side assumed)

  /// Builds the factors from unit names; throws std::invalid_argument naming the quantity and the valid units.
  static LogUnits from_names(const std::string& t, const std::string& q, const std::string& tau, double gear_ratio);
};

/// Physical-range checks applied while reading (all SI joint side after unit conversion).
struct LogReadOptions {
  double gear_ratio = 12.0;        ///< r_g [-] of the problem's robot, > 0 (motor-side units)
  std::size_t min_samples = 3;     ///< fewer data rows is an error (set to the filter window) [samples]
  double max_jitter = 0.2;         ///< max |dt_k - T| / T with T the median period [-], >= 0
  double max_abs_q = 3.14159265358979323846;  ///< |q_i| above this [rad] is not a Delta joint angle (units?)
  double max_abs_tau = 0.0;        ///< |tau_i| above this [N m] is rejected; 0 = no check
  double max_abs_qdot = 0.0;       ///< |dq_i| above this [rad/s] is rejected; 0 = no check
};

/// A validated log, SI joint side. Sample k came from file line line[k].
struct LogData {
  std::string path;
  std::vector<std::string> header;
  LogUnits units;
  std::vector<double> t;                         ///< [s], strictly increasing
  std::vector<Vec3> q;                           ///< [rad]
  std::optional<std::vector<Vec3>> tau;          ///< [N m], when the log has tau1..tau3
  std::optional<std::vector<Vec3>> qdot;         ///< [rad/s], when the log has dq1..dq3
  std::optional<std::vector<Vec3>> q_desired;    ///< [rad], when the log has qd1..qd3
  std::vector<int> line;                         ///< file line (1-based) of each sample
  int header_line = 0;                           ///< file line of the header
  double period = 0;                             ///< median sample period T [s]
  double jitter = 0;                             ///< max |dt_k - T| / T [-]
  int jitter_line = 0;                           ///< line where the largest deviation ends

  std::size_t size() const { return t.size(); }
  double duration() const { return t.empty() ? 0.0 : t.back() - t.front(); }
};

/// Parses the text of a log (path is used in messages only). Throws InputError on any invalid input.
LogData parse_log(const std::string& text, const std::string& path, const LogReadOptions& options);

/// Reads and validates a log file. Throws InputError on any invalid input, naming the file, line and column.
LogData read_log(const std::string& path, const LogReadOptions& options);

}  // namespace deltatune
