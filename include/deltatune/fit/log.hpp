#pragma once
// Experiment logs for `fit` (docs/design.md §10): a CSV file with a header row.
//
//   required       t [s], q1, q2, q3 [rad, joint side]
//   for l_d / id   tau1, tau2, tau3 [N m, joint side]
//   optional       dq1..dq3 [the log's angle unit per its time unit] (measured velocities, used only as a check of
//                  the filter), qd1..qd3 [rad] (desired trajectory, carried along)
// Other columns are ignored, so `deltatune simulate --out` traces are valid input unchanged.
// Logs as robots write them are accepted: a UTF-8 byte order mark, quoted cells, names in any case, ',' ';' or tab
// as the separator (detected on the header; with ';' or tab a decimal comma is read too), and units in the header
// cells as name[unit] or name (unit), for example t[ms], q1 [deg], tau1 (motor_Nm), dq1[deg/s].
// '#' lines are comments; one of them may state units instead, converted exactly to SI joint side with the gear
// ratio r_g:
//   # units: q=deg, tau=motor_Nm
//   t   s | ms | us | ns                     (us also as µs; a t column without a unit must have a median
//                                              period in [10 us, 100 ms] read as seconds, else it is refused)
//   q   rad | deg | motor_rad | motor_deg      (also applies to qd)
//   dq  ANGLE/TIME, for example rad/s, deg/s   (default: q's unit per t's unit, e.g. deg/ms with q=deg, t=ms)
//   tau Nm | motor_Nm                          (tau_joint = r_g tau_motor)
// Unit names are matched regardless of case and spaces (N m, N*m and Nm are the same). A unit stated twice (header
// and units line) must agree.
// Every validation failure is an InputError "FILE:LINE:COLUMN: what was expected", COLUMN being the 1-based
// position of the cell (or character, for the units line) and the column's name. A line longer than
// LogReadOptions::max_line_length bytes, a NUL byte or a UTF-16 file is refused at its line.

#include <deltatune/robot/delta_model.hpp>

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

/// Units a log declares, and the exact factors to SI joint side (value_SI = scale * value_log).
struct LogUnits {
  std::string t = "s", q = "rad", tau = "Nm", dq = "rad/s";
  double t_scale = 1.0, q_scale = 1.0, tau_scale = 1.0, dq_scale = 1.0;
  bool dq_default = true;    ///< dq's unit was not stated: q's unit per t's unit
  int line = 0;              ///< line of the units comment, 0 if the log has none
  bool from_header = false;  ///< some unit was given in a header cell, name[unit]

  /// Builds the factors from unit names (case and spaces ignored: "N m" is Nm); dq empty = q's unit per t's unit.
  /// Throws std::invalid_argument naming the quantity and the valid units.
  static LogUnits from_names(const std::string& t, const std::string& q, const std::string& tau, double gear_ratio,
                             const std::string& dq = "");
  /// The speed unit whose factor is dq_scale / factor (the logged dq read in it would be factor times smaller than
  /// now), "" if none is within 25%: e.g. factor 1000 with dq in rad/ms gives "rad/s".
  std::string suspect_speed_unit(double factor, double gear_ratio) const;
  /// The same for the torque unit (tau_scale / factor): e.g. factor 12 with motor_Nm and r_g = 12 gives "Nm".
  std::string suspect_torque_unit(double factor, double gear_ratio) const;
  /// The unit of kind 't' (torque) or 's' (speed) whose factor to SI is closest to scale, within 25%, else "".
  static std::string closest_unit(double scale, double gear_ratio, char kind);
};

/// 0-based column of each quantity in the header; -1 when absent.
struct LogColumns {
  int t = -1;
  std::array<int, 3> q{-1, -1, -1}, tau{-1, -1, -1}, dq{-1, -1, -1}, qd{-1, -1, -1};
};

/// Physical-range checks applied while reading (all SI joint side after unit conversion).
struct LogReadOptions {
  double gear_ratio = 12.0;        ///< r_g [-] of the problem's robot, > 0 (motor-side units)
  std::size_t min_samples = 3;     ///< fewer data rows is an error (set to the filter window) [samples]
  double max_jitter = 0.2;         ///< max |dt_k - T| / T with T the median period [-], >= 0
  /// A t column without a unit whose median period T read as seconds is outside [min_period, max_period] is
  /// refused, naming the units (ms, us, ns) that fit: servo logs are sampled at 10 Hz to 100 kHz [s]; max 0: no check.
  double min_period = 1e-5, max_period = 0.1;
  double max_abs_q = 3.14159265358979323846;  ///< |q_i| above this [rad] is not a Delta joint angle (units?)
  double max_abs_tau = 0.0;        ///< |tau_i| above this [N m] is rejected; 0 = no check
  double max_abs_qdot = 0.0;       ///< |dq_i| above this [rad/s] is rejected; 0 = no check
  std::size_t max_line_length = 65536;     ///< a longer line is refused (a binary file, no line breaks) [bytes]
  std::size_t max_file_size = std::size_t(1) << 30;  ///< read_log refuses a larger file [bytes]
};

/// A validated log, SI joint side. Sample k came from file line line[k].
struct LogData {
  std::string path;
  std::vector<std::string> header;   ///< the header cells as written (quotes removed)
  LogColumns columns;
  char separator = ',';              ///< ',', ';' or '\t'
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
  /// One line each, starting with the file name: what the reader noticed (units that look mislabelled, a
  /// resampling, excluded glitches).
  std::vector<std::string> warnings;

  std::size_t size() const { return t.size(); }
  double duration() const { return t.empty() ? 0.0 : t.back() - t.front(); }
};

/// Parses the text of a log (path is used in messages only). Throws InputError on any invalid input.
LogData parse_log(const std::string& text, const std::string& path, const LogReadOptions& options);

/// Reads and validates a log file. Throws InputError on any invalid input, naming the file, line and column.
LogData read_log(const std::string& path, const LogReadOptions& options);

}  // namespace deltatune
