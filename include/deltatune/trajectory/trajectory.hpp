#pragma once
// Cartesian paths made of segments, time-scaled rest to rest, sampled at the control period and mapped to
// joint space with IK, J and Jdot (docs/design.md §6): qdot_d = J^-1 xdot_d, qddot_d = J^-1 (xddot_d - Jdot qdot_d).

#include <deltatune/robot/delta_model.hpp>

#include <string>
#include <vector>

namespace deltatune {

enum class SegmentType { line, semi_ellipse };
enum class TimeProfile {
  parabolic,   ///< constant acceleration a_max then deceleration (triangle velocity; cruise only if v_max caps)
  trapezoidal  ///< accelerate, cruise, decelerate in three equal thirds of the segment time (capped by a_max, v_max)
};

struct SegmentSpec {
  SegmentType type = SegmentType::line;
  Vec3 to = Vec3::Zero();         ///< end point [m]
  double height = 0.0;            ///< semi_ellipse only: semi-axis perpendicular to the chord [m], > 0
  Vec3 bulge = Vec3(0, 0, 1);     ///< semi_ellipse only: direction the arc bulges to (projected normal to the chord)
  double dwell = 0.0;             ///< rest after the segment [s], >= 0
};

struct TrajectorySpec {
  Vec3 start = Vec3(0, 0, -0.37);     ///< [m]
  std::vector<SegmentSpec> segments;
  double v_max = 7.5;                 ///< path speed cap [m/s], > 0
  double a_max = 15.0;                ///< path (tangential) acceleration [m/s^2], > 0
  TimeProfile profile = TimeProfile::parabolic;
  double hold_start = 0.0;            ///< rest before the first segment [s]
  double hold_end = 0.2;              ///< rest after the last segment [s]
  double max_condition = 10.0;        ///< feasibility: cond(J) must stay below this along the path
};

/// One desired sample, Cartesian and joint side.
struct TrajectorySample {
  Vec3 x, xdot, xddot;   ///< [m], [m/s], [m/s^2]
  Vec3 q, qdot, qddot;   ///< [rad], [rad/s], [rad/s^2]
};

/// Rest-to-rest scaling of a path of length L: position s(t), speed and acceleration for t in [0, T].
struct TimeScaling {
  double L = 0, T = 0, t_acc = 0, v_peak = 0, a = 0;
  static TimeScaling make(double L, double v_max, double a_max, TimeProfile profile);
  void eval(double t, double& s, double& sd, double& sdd) const;
};

/// One time-scaled segment (or a rest when length is zero), parametrised by arc length.
struct PathPiece {
  SegmentType type = SegmentType::line;
  double t0 = 0;                  ///< start time [s]
  int segment = -1;               ///< index in TrajectorySpec::segments, -1 for a rest
  TimeScaling scaling;
  Vec3 p0 = Vec3::Zero(), p1 = Vec3::Zero();
  Vec3 centre = Vec3::Zero(), axis_a = Vec3::Zero(), axis_b = Vec3::Zero();  ///< ellipse: c + cos th a + sin th b
  std::vector<double> arc_table;  ///< ellipse: arc length at uniformly spaced theta in [0, pi]
  /// Point and its first two derivatives with respect to arc length sigma.
  void geometry(double sigma, Vec3& x, Vec3& dx, Vec3& ddx) const;
};

/// A trajectory sampled at a fixed period. Immutable after construction; shared between simulations.
class Trajectory {
 public:
  /// Samples spec every period_s seconds and maps to joint space. Throws std::invalid_argument with a message
  /// naming the segment (segments[i]) and time when a point is unreachable, singular or ill-conditioned.
  Trajectory(const DeltaModel& model, const TrajectorySpec& spec, double period_s);

  std::size_t size() const { return samples_.size(); }
  const TrajectorySample& operator[](std::size_t k) const { return samples_[k]; }
  const std::vector<TrajectorySample>& samples() const { return samples_; }
  double period() const { return period_; }
  double duration() const { return period_ * static_cast<double>(samples_.size() - 1); }
  double path_length() const { return length_; }
  double max_condition_seen() const { return max_cond_; }
  double peak_speed() const { return peak_speed_; }   ///< max |xdot_d| [m/s]

  /// Cartesian desired state at an arbitrary time t (for tests); clamps t to [0, duration].
  void cartesian(double t, Vec3& x, Vec3& xdot, Vec3& xddot) const;

 private:
  std::vector<TrajectorySample> samples_;
  std::vector<PathPiece> pieces_;
  double period_ = 0, length_ = 0, max_cond_ = 0, peak_speed_ = 0, total_time_ = 0;
};

}  // namespace deltatune
