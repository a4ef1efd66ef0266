#pragma once
// Repairs of a validated log before `fit`, each reported (LogData::warnings), never silent:
//   resample_log     dropped samples or jitter: the log onto a uniform grid (fit --resample);
//   find_glitches    single corrupted samples of q or tau (an encoder or bus glitch): each with its line, so that
//                    `fit` rejects the log (the default) or, with --outliers exclude, replaces the sample by what its
//                    neighbours say (exclude_glitches).
#include <deltatune/fit/log.hpp>
#include <deltatune/fit/savgol.hpp>

#include <string>
#include <vector>

namespace deltatune {

/// The log on the uniform grid t_0 + k T, T the median period, up to the last sample. Positions (q, qd) and the
/// logged velocities are interpolated by cubic Hermite segments with three-point slopes (exact for quadratics);
/// torques are held (zoh: the value of the last sample at or before the grid time) or interpolated linearly
/// (sample). Each new sample carries the file line of the original sample at or before it. Adds one warning naming
/// the largest gap and its line. Throws InputError naming the line when a gap exceeds 50 periods.
LogData resample_log(const LogData& log, InputHold torque_hold);

/// One glitch: a sample of one channel far off what its neighbours predict.
struct LogGlitch {
  std::size_t sample = 0;  ///< index in the log
  int line = 0;            ///< file line
  int column = 0;          ///< 1-based cell
  std::string name;        ///< header name of the column
  bool torque = false;     ///< a tau column (else q)
  double value = 0;        ///< as logged, SI joint side [rad] or [N m]
  double expected = 0;     ///< the neighbours' prediction, same unit
  double threshold = 0;    ///< |value - expected| above this is a glitch, same unit
};

struct GlitchOptions {
  /// Range of a joint's acceleration over a few samples that the robot can make [rad/s^2], >= 0 (fit uses a
  /// reversal of the whole drive range on the arm inertia, 2 tau_max / I_b). Accelerations within a range a bend q
  /// off the cubic through its four neighbours by at most a T^2 / 3 (chattering at the sample rate does), so 1.5
  /// times that, a T^2 / 2, is the floor of the q threshold.
  double max_accel_step = 0;
  double torque_floor = 0;       ///< floor of the tau threshold [N m], >= 0
  double k_sigma = 10;           ///< threshold in robust standard deviations (1.4826 MAD) of the channel's residual
  std::size_t max_glitches = 20; ///< at most this many are searched (one more is returned when there are more)
};

/// Glitches on q1..q3 and tau1..tau3, by line. Residual of a q sample: its distance from the cubic through the two
/// samples either side, (-q_(k-2) + 4 q_(k-1) + 4 q_(k+1) - q_(k+2)) / 6 (exact for cubics); of a tau sample: from
/// the nearer of its two neighbours when it lies beyond both on the same side (a spike; torque may step and ramp),
/// expected value their mean. A sample is a glitch when its residual exceeds max(k_sigma sigma,
/// floor) (tau: also 5 times the channel's 99th percentile, so that chattering is not taken for glitches); the
/// largest is taken first and replaced by its prediction before the next is looked for.
std::vector<LogGlitch> find_glitches(const LogData& log, const GlitchOptions& options);

/// One line: "FILE:LINE:COLUMN: q2 = 0.81 rad is a glitch: 0.3 rad off its neighbours' 0.51 rad (threshold ...)".
std::string describe_glitch(const LogData& log, const LogGlitch& g);

/// Replaces each glitch's value by its expected value and adds a warning for it to log.warnings.
void exclude_glitches(LogData& log, const std::vector<LogGlitch>& glitches);

}  // namespace deltatune
