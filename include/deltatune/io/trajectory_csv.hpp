#pragma once
// A trajectory from a motion planner's CSV (`trajectory: {file: ..., space: cartesian | joint}`).
//
// Columns (case-insensitive, any order, extra columns ignored):
//   cartesian: t, x, y, z  [vx, vy, vz  [ax, ay, az]]
//   joint:     t, q1, q2, q3  [dq1, dq2, dq3  [ddq1, ddq2, ddq3]]
// Separators `,` `;` or tab; a UTF-8 byte-order mark, quoted names and `#` comment lines are accepted. Units
// default to SI (s, m or rad, per second); a comment line `# units: t=ms, x=mm, v=mm/s, a=mm/s^2` (joint:
// `q=deg, v=deg/s, a=deg/s^2`) or a unit in the header (`t[ms]`, `x (mm)`) changes them. Velocity and
// acceleration columns are in their own stated units, by default the position unit per time unit of the file
// (squared), as for fit's logs: with `t=ms, x=mm` a column vx is in mm/ms = m/s.

#include <deltatune/trajectory/trajectory.hpp>

#include <string>

namespace deltatune {

/// Reads and checks the file (times strictly increasing, finite numbers, every row complete): a bad file throws
/// InputError naming the file, the line and the column. `space` is "cartesian" or "joint". Values are in SI.
TabulatedPath read_trajectory_csv(const std::string& path, const std::string& space);

/// The same from text already read (path is for messages).
TabulatedPath parse_trajectory_csv(const std::string& text, const std::string& path, const std::string& space);

}  // namespace deltatune
