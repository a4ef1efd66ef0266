#pragma once
// Cartesian paths made of segments, time-scaled rest to rest, sampled at the control period and mapped to
// joint space with IK, J and Jdot (docs/design.md §6): qdot_d = J^-1 xdot_d, qddot_d = J^-1 (xddot_d - Jdot qdot_d).

#include <deltatune/robot/delta_model.hpp>
#include <deltatune/trajectory/blend.hpp>
#include <deltatune/trajectory/spline.hpp>

#include <memory>
#include <optional>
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

/// A path given as samples (`trajectory.file`, a planner's CSV), in SI: times [s] and positions [m] (Cartesian)
/// or joint angles [rad], with velocities and accelerations when the file has them.
struct TabulatedPath {
  std::string file;                  ///< for messages
  bool joint_space = false;          ///< q1..q3 instead of x, y, z
  std::vector<double> t;             ///< strictly increasing
  std::vector<Vec3> p, v, a;         ///< v and a empty when not given (a may be empty while v is not)
  std::vector<int> lines;            ///< file line of each sample
  /// The positions' resolution [m or rad]: the finest step any position cell is written to (`-370.125` in mm:
  /// 1 µm); 0 for exact values. It sets when the samples are at rest at an end (see Trajectory).
  double resolution = 0.0;
};

struct TrajectorySpec {
  Vec3 start = Vec3(0, 0, -0.37);     ///< [m]; for a tabulated path, its first point
  std::vector<SegmentSpec> segments;
  /// > 0: consecutive line segments form one non-stop path, each corner rounded by an arc of this radius [m],
  /// time-optimal under v_max and a_max on the whole acceleration; a segment's dwell stops the path there.
  double blend_radius = 0.0;
  std::optional<TabulatedPath> table; ///< set: the path is these samples (segments empty), C2-interpolated
  double v_max = 7.5;                 ///< path speed cap [m/s], > 0
  double a_max = 15.0;                ///< path (tangential) acceleration [m/s^2], > 0
  TimeProfile profile = TimeProfile::parabolic;
  double hold_start = 0.0;            ///< rest before the first segment [s]
  double hold_end = 0.2;              ///< rest after the last segment [s]
  double max_condition = 10.0;        ///< feasibility: cond(J) must stay below this along the path
  /// Feasibility (load_problem): the nominal inverse-dynamics torque along the path stays under the plant's
  /// torque limit. Off only to study a path that saturates on purpose.
  bool torque_check = true;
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
  /// A non-stop stretch of a blended path: its geometry and speed replace p0, p1 and scaling (scaling.T holds
  /// its duration).
  std::shared_ptr<const BlendedChain> chain;
  std::shared_ptr<const SpeedProfile> speed;
  int last_segment = -1;          ///< blended stretch: index of its last segment
  /// Point and its first two derivatives with respect to arc length sigma.
  void geometry(double sigma, Vec3& x, Vec3& dx, Vec3& ddx) const;
};

/// A trajectory sampled at a fixed period. Immutable after construction; shared between simulations.
class Trajectory {
 public:
  /// Samples spec every period_s seconds and maps to joint space. Throws std::invalid_argument with a message
  /// naming the segment (segments[i]) or the file line, and the time, when a point is unreachable, singular or
  /// ill-conditioned, and when the trajectory would have fewer than 2 or more than kMaxSamples samples.
  Trajectory(const DeltaModel& model, const TrajectorySpec& spec, double period_s);

  /// At most this many samples (1000 s at 1 kHz; 144 MB): a longer trajectory is refused before allocating.
  static constexpr double kMaxSamples = 1e6;

  std::size_t size() const { return samples_.size(); }
  const TrajectorySample& operator[](std::size_t k) const { return samples_[k]; }
  const std::vector<TrajectorySample>& samples() const { return samples_; }
  double period() const { return period_; }
  double duration() const { return period_ * static_cast<double>(samples_.size() - 1); }
  double path_length() const { return length_; }
  double max_condition_seen() const { return max_cond_; }
  double peak_speed() const { return peak_speed_; }   ///< max |xdot_d| [m/s]

  /// Cartesian desired state at an arbitrary time t (for tests); clamps t to [0, duration]. For a joint-space
  /// table, through forward kinematics.
  void cartesian(double t, Vec3& x, Vec3& xdot, Vec3& xddot) const;

  /// Where time t [s] falls, for messages: "trajectory.file F line N at t = ..., x = (...) m" for a tabulated path
  /// (the nearest sample's line), else the segment or rest.
  std::string where(double t, const Vec3& x) const;
  /// True for a path given as samples (trajectory.file): v_max and a_max do not apply to it.
  bool tabulated() const { return table_spec_.has_value(); }

 private:
  void build_segments(const TrajectorySpec& spec);
  void build_blended(const TrajectorySpec& spec);
  void build_table(const TrajectorySpec& spec);
  void add_rest(const Vec3& p, double duration);
  void sample(const DeltaModel& model, const TrajectorySpec& spec);
  /// The desired joint state of a joint-space table at time t (rests included).
  void joint_table(double t, Vec3& q, Vec3& qdot, Vec3& qddot) const;

  std::vector<TrajectorySample> samples_;
  std::vector<PathPiece> pieces_;
  std::optional<SampledPath> table_;        ///< a tabulated path
  std::optional<TabulatedPath> table_spec_; ///< its samples (for messages)
  std::shared_ptr<const DeltaModel> fk_model_;  ///< joint-space table: for cartesian()
  double table_t0_ = 0, hold_start_ = 0;    ///< table: first sample time, rest before it
  double period_ = 0, length_ = 0, max_cond_ = 0, peak_speed_ = 0, total_time_ = 0;
};

}  // namespace deltatune
