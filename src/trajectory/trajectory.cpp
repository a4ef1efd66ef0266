#include <deltatune/trajectory/trajectory.hpp>

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {

// A Cartesian table whose points are all unreachable in m but all reachable at the scale of mm or inches was
// written in that unit without saying so: the hint names the units line to add (never applied silently).
std::string length_unit_hint(const DeltaModel& model, const TabulatedPath& tp) {
  const std::pair<const char*, double> units[] = {{"mm", 1e-3}, {"in", 0.0254}};
  for (const auto& [name, scale] : units) {
    bool all = true;
    Vec3 q;
    for (const Vec3& p : tp.p)
      if (!(all = inverse_kinematics(model, Vec3(scale * p), q) == KinStatus::ok)) break;
    if (all)
      return fmt::format("; read in {0} (x {1:g}) every point of {2} is reachable: if that is its unit, add the line "
                         "'# units: x={0}' before its header (velocities and accelerations without a unit follow x)",
                         name, scale, tp.file);
  }
  return "";
}
constexpr int kArcTableSize = 4097;  // theta resolution pi/4096: arc-length interpolation error ~1e-9 m

Vec3 ellipse_point(const PathPiece& p, double th) {
  return p.centre + std::cos(th) * p.axis_a + std::sin(th) * p.axis_b;
}
Vec3 ellipse_d1(const PathPiece& p, double th) { return -std::sin(th) * p.axis_a + std::cos(th) * p.axis_b; }
Vec3 ellipse_d2(const PathPiece& p, double th) { return -std::cos(th) * p.axis_a - std::sin(th) * p.axis_b; }
}  // namespace

TimeScaling TimeScaling::make(double L, double v_max, double a_max, TimeProfile profile) {
  TimeScaling ts;
  ts.L = L;
  if (!(L > 0.0)) return ts;
  if (profile == TimeProfile::parabolic) {
    // Bang-bang: accelerate at a_max for half the time, decelerate for the other half; peak speed sqrt(a L).
    ts.a = a_max;
    ts.t_acc = std::sqrt(L / a_max);
    ts.v_peak = a_max * ts.t_acc;
    if (ts.v_peak > v_max) {  // v_max caps: cruise at v_max
      ts.v_peak = v_max;
      ts.t_acc = v_max / a_max;
    }
    ts.T = 2.0 * ts.t_acc + (L - ts.v_peak * ts.t_acc) / ts.v_peak;
  } else {
    // Thirds: t_acc = T/3 and L = v (T - t_acc) = 2 a T^2 / 9, so T = sqrt(4.5 L / a).
    ts.a = a_max;
    ts.T = std::sqrt(4.5 * L / a_max);
    ts.v_peak = a_max * ts.T / 3.0;
    if (ts.v_peak > v_max) {
      ts.v_peak = v_max;
      ts.T = 1.5 * L / v_max;
      ts.a = v_max / (ts.T / 3.0);
    }
    ts.t_acc = ts.T / 3.0;
  }
  return ts;
}

void TimeScaling::eval(double t, double& s, double& sd, double& sdd) const {
  if (!(T > 0.0) || t <= 0.0) { s = 0.0; sd = 0.0; sdd = 0.0; return; }
  if (t >= T) { s = L; sd = 0.0; sdd = 0.0; return; }
  if (t < t_acc) {
    s = 0.5 * a * t * t; sd = a * t; sdd = a;
  } else if (t <= T - t_acc) {
    s = 0.5 * a * t_acc * t_acc + v_peak * (t - t_acc); sd = v_peak; sdd = 0.0;
  } else {
    const double r = T - t;
    s = L - 0.5 * a * r * r; sd = a * r; sdd = -a;
  }
}

void PathPiece::geometry(double sigma, Vec3& x, Vec3& dx, Vec3& ddx) const {
  if (type == SegmentType::line || arc_table.empty()) {
    const Vec3 d = p1 - p0;
    const double L = d.norm();
    const Vec3 t = L > 0.0 ? Vec3(d / L) : Vec3::Zero();
    x = p0 + sigma * t;
    dx = t;
    ddx.setZero();
    return;
  }
  // Invert the arc-length table for theta, then use the analytic derivatives:
  // dx/dsigma = x'/|x'|, d2x/dsigma2 = (x'' - (x'.x''/|x'|^2) x') / |x'|^2.
  const int n = static_cast<int>(arc_table.size());
  const double h = M_PI / (n - 1);
  sigma = std::clamp(sigma, 0.0, arc_table.back());
  auto it = std::upper_bound(arc_table.begin(), arc_table.end(), sigma);
  int k = std::clamp(static_cast<int>(it - arc_table.begin()) - 1, 0, n - 2);
  const double f = (sigma - arc_table[k]) / std::max(arc_table[k + 1] - arc_table[k], 1e-300);
  double th = (k + f) * h;
  // One Newton step on sigma(theta) - sigma using |x'(theta)| as the derivative, with sigma(theta) from the table
  // node plus Simpson on [theta_k, theta] (the table's own rule, so it is continuous at the nodes). The linear
  // interpolation alone leaves ~5e-8 rad, which makes x, xdot and xddot inconsistent by ~1e-4 relative; the step
  // squares that error away. (Comparing with the linearly interpolated sigma itself would be a no-op.)
  const double tk = k * h;
  const double s_th =
      arc_table[k] + (th - tk) / 6.0 *
                         (ellipse_d1(*this, tk).norm() + 4.0 * ellipse_d1(*this, 0.5 * (tk + th)).norm() +
                          ellipse_d1(*this, th).norm());
  th += (sigma - s_th) / std::max(ellipse_d1(*this, th).norm(), 1e-300);
  x = ellipse_point(*this, th);
  const Vec3 d1 = ellipse_d1(*this, th), d2 = ellipse_d2(*this, th);
  const double n2 = d1.squaredNorm();
  dx = d1 / std::sqrt(n2);
  ddx = (d2 - (d1.dot(d2) / n2) * d1) / n2;
}

Trajectory::Trajectory(const DeltaModel& model, const TrajectorySpec& spec, double period_s) : period_(period_s) {
  if (!(period_s > 0.0)) throw std::invalid_argument("control.period: expected a period > 0 s");
  if (!(spec.a_max > 0.0)) throw std::invalid_argument("trajectory.a_max: expected an acceleration > 0 m/s^2");
  if (!(spec.v_max > 0.0)) throw std::invalid_argument("trajectory.v_max: expected a speed > 0 m/s");
  if (!(spec.hold_start >= 0.0) || !(spec.hold_end >= 0.0))
    throw std::invalid_argument("trajectory.hold_start/hold_end: expected a time >= 0 s");
  if (!(spec.blend_radius >= 0.0)) throw std::invalid_argument("trajectory.blend_radius: expected a length >= 0 m");
  if (spec.table) build_table(spec);
  else if (spec.blend_radius > 0.0) build_blended(spec);
  else build_segments(spec);
  sample(model, spec);
  if (spec.table && spec.table->joint_space) fk_model_ = std::make_shared<const DeltaModel>(model);
}

void Trajectory::add_rest(const Vec3& p, double dur) {
  if (!(dur > 0.0)) return;
  PathPiece r;
  r.t0 = total_time_;
  r.p0 = r.p1 = p;
  r.scaling.T = dur;
  pieces_.push_back(r);
  total_time_ += dur;
}

// Each segment rest to rest under its own time scaling (docs/design.md §6).
void Trajectory::build_segments(const TrajectorySpec& spec) {
  Vec3 cur = spec.start;
  add_rest(cur, spec.hold_start);
  for (std::size_t i = 0; i < spec.segments.size(); ++i) {
    const SegmentSpec& sg = spec.segments[i];
    PathPiece pc;
    pc.type = sg.type;
    pc.t0 = total_time_;
    pc.segment = static_cast<int>(i);
    pc.p0 = cur;
    pc.p1 = sg.to;
    double L = (sg.to - cur).norm();
    if (sg.type == SegmentType::semi_ellipse) {
      if (!(sg.height > 0.0))
        throw std::invalid_argument(fmt::format("trajectory.segments[{}].height: expected a length > 0 m", i));
      if (!(L > 0.0))
        throw std::invalid_argument(
            fmt::format("trajectory.segments[{}].to: a semi_ellipse needs distinct end points", i));
      pc.centre = 0.5 * (cur + sg.to);
      pc.axis_a = cur - pc.centre;
      const Vec3 chord = (sg.to - cur) / L;
      Vec3 nrm = sg.bulge - sg.bulge.dot(chord) * chord;
      if (!(nrm.norm() > 1e-9))
        throw std::invalid_argument(fmt::format("trajectory.segments[{}].bulge: must not be parallel to the chord", i));
      pc.axis_b = sg.height * nrm.normalized();
      pc.arc_table.resize(kArcTableSize);
      pc.arc_table[0] = 0.0;
      const double h = M_PI / (kArcTableSize - 1);
      for (int k = 1; k < kArcTableSize; ++k) {  // Simpson on each cell
        const double a = (k - 1) * h, b = k * h;
        const double fa = ellipse_d1(pc, a).norm(), fm = ellipse_d1(pc, 0.5 * (a + b)).norm(),
                     fb = ellipse_d1(pc, b).norm();
        pc.arc_table[k] = pc.arc_table[k - 1] + h / 6.0 * (fa + 4.0 * fm + fb);
      }
      L = pc.arc_table.back();
    }
    if (!(sg.dwell >= 0.0))
      throw std::invalid_argument(fmt::format("trajectory.segments[{}].dwell: expected a time >= 0 s", i));
    pc.scaling = TimeScaling::make(L, spec.v_max, spec.a_max, spec.profile);
    length_ += L;
    if (L > 0.0) {
      pieces_.push_back(pc);
      total_time_ += pc.scaling.T;
    }
    cur = sg.to;
    add_rest(cur, sg.dwell);
  }
  add_rest(cur, spec.hold_end);
}

// Line segments as non-stop stretches: corners rounded with blend_radius, a stop only where a segment dwells.
void Trajectory::build_blended(const TrajectorySpec& spec) {
  if (spec.profile != TimeProfile::parabolic)
    throw std::invalid_argument(
        "trajectory.profile: a blended path (blend_radius > 0) is time-optimal under v_max and a_max: "
        "leave profile out or set it to parabolic");
  Vec3 cur = spec.start;
  add_rest(cur, spec.hold_start);
  std::vector<Vec3> points{cur};
  std::size_t first = 0;  // first segment of the current stretch
  auto close_stretch = [&](std::size_t last) {
    BlendedChain chain = [&] {
      try {
        return BlendedChain(points, spec.blend_radius);
      } catch (const BlendError& e) {
        // Waypoint k of the stretch is the end of segment first + k - 1.
        throw std::invalid_argument(fmt::format("trajectory.segments[{}].to: corner with segments[{}]: {}",
                                                first + e.corner - 1, first + e.corner, e.what()));
      }
    }();
    if (chain.length() > 0.0) {
      PathPiece pc;
      pc.t0 = total_time_;
      pc.segment = static_cast<int>(first);
      pc.last_segment = static_cast<int>(last);
      pc.p0 = points.front();
      pc.p1 = points.back();
      auto c = std::make_shared<const BlendedChain>(std::move(chain));
      pc.speed = std::make_shared<const SpeedProfile>(*c, spec.v_max, spec.a_max);
      pc.chain = std::move(c);
      pc.scaling.L = pc.chain->length();
      pc.scaling.T = pc.speed->duration();
      length_ += pc.scaling.L;
      total_time_ += pc.scaling.T;
      pieces_.push_back(std::move(pc));
    }
    points = {points.back()};
    first = last + 1;
  };
  for (std::size_t i = 0; i < spec.segments.size(); ++i) {
    const SegmentSpec& sg = spec.segments[i];
    if (sg.type != SegmentType::line)
      throw std::invalid_argument(
          fmt::format("trajectory.segments[{}].type: a blended path (blend_radius > 0) takes line segments", i));
    if (!(sg.dwell >= 0.0))
      throw std::invalid_argument(fmt::format("trajectory.segments[{}].dwell: expected a time >= 0 s", i));
    points.push_back(sg.to);
    cur = sg.to;
    if (sg.dwell > 0.0 || i + 1 == spec.segments.size()) {
      close_stretch(i);
      add_rest(cur, sg.dwell);
    }
  }
  add_rest(cur, spec.hold_end);
}

namespace {

// The cubic spline through a planner's positions: not-a-knot, except at an end where the samples are at rest, whose
// not-a-knot slope the samples cannot tell from zero (SampledPath::end_speed_resolution, returned in resolved):
// there it is clamped to zero, so that a rest can follow without a jump in velocity.
SampledPath cubic_at_rest(const TabulatedPath& tp, std::array<double, 2>& resolved) {
  SampledPath s = SampledPath::cubic(tp.t, tp.p);
  SplineEnds ends;
  for (const bool at_end : {false, true}) {
    Vec3 p, v, a;
    s.eval(at_end ? s.t_end() : s.t_begin(), p, v, a);
    const double r = SampledPath::end_speed_resolution(tp.t, tp.p, at_end, tp.resolution);
    resolved[at_end ? 1 : 0] = r;
    if (v.norm() > r || v.norm() == 0.0) continue;
    (at_end ? ends.end_slope : ends.begin_slope) = Vec3::Zero();
  }
  if (ends.begin_slope || ends.end_slope) s = SampledPath::cubic(tp.t, tp.p, ends);
  return s;
}

}  // namespace

// Samples of a planner: C2 interpolation (docs/design.md §6), rests before and after only where it is at rest.
void Trajectory::build_table(const TrajectorySpec& spec) {
  const TabulatedPath& tp = *spec.table;
  const std::size_t n = tp.t.size();
  if (tp.v.empty() && n < 4)
    throw std::invalid_argument(
        fmt::format("{}: {} sample(s): a path of positions needs at least 4 rows (2 with velocities)", tp.file, n));
  if (n < 2) throw std::invalid_argument(fmt::format("{}: {} sample(s): a path needs at least 2 rows", tp.file, n));
  std::array<double, 2> resolved{0.0, 0.0};  // the end speeds the samples cannot tell from zero
  try {
    table_ = tp.v.empty() ? cubic_at_rest(tp, resolved) : SampledPath::quintic(tp.t, tp.p, tp.v, tp.a);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{}: {}", tp.file, e.what()));
  }
  const char* unit = tp.joint_space ? "rad/s" : "m/s";
  auto check_rest = [&](double t, const char* key, double hold, int line, double resolves) {
    Vec3 p, v, a;
    table_->eval(t, p, v, a);
    if (hold > 0.0 && v.norm() > 1e-6)
      throw std::invalid_argument(
          fmt::format("trajectory.{}: {} line {} moves at {:.4g} {}{}: a rest there would jump in velocity; "
                      "set {}: 0 or make the path start and end at rest",
                      key, tp.file, line, v.norm(), unit,
                      resolves > 0.0 ? fmt::format(" (its samples resolve {:.2g} {})", resolves, unit) : "", key));
  };
  check_rest(tp.t.front(), "hold_start", spec.hold_start, tp.lines.front(), resolved[0]);
  check_rest(tp.t.back(), "hold_end", spec.hold_end, tp.lines.back(), resolved[1]);
  table_spec_ = tp;
  table_t0_ = tp.t.front();
  hold_start_ = spec.hold_start;
  total_time_ = spec.hold_start + (tp.t.back() - tp.t.front()) + spec.hold_end;
  length_ = 0.0;
}

void Trajectory::joint_table(double t, Vec3& q, Vec3& qdot, Vec3& qddot) const {
  const double tt = t - hold_start_ + table_t0_;
  table_->eval(tt, q, qdot, qddot);
  if (tt <= table_->t_begin() || tt >= table_->t_end()) {  // the rests
    qdot.setZero();
    qddot.setZero();
  }
}

std::string Trajectory::where(double t, const Vec3& x) const {
  const std::string at = fmt::format("at t = {:.3f} s, x = ({:.4f}, {:.4f}, {:.4f}) m", t, x.x(), x.y(), x.z());
  if (table_spec_) {
    const auto& ts = table_spec_->t;
    const double tt = std::clamp(t - hold_start_ + table_t0_, ts.front(), ts.back());
    const auto it = std::lower_bound(ts.begin(), ts.end(), tt);
    std::size_t i = static_cast<std::size_t>(it - ts.begin());
    if (i > 0 && (i == ts.size() || tt - ts[i - 1] < ts[i] - tt)) --i;
    return fmt::format("trajectory.file {} line {} {}", table_spec_->file, table_spec_->lines[i], at);
  }
  const auto it =
      std::upper_bound(pieces_.begin(), pieces_.end(), t, [](double v, const PathPiece& p) { return v < p.t0; });
  const PathPiece& p = *std::prev(it == pieces_.begin() ? std::next(it) : it);
  if (p.segment < 0) return "trajectory (rest) " + at;
  if (p.chain) return fmt::format("trajectory.segments[{}..{}] (blended) {}", p.segment, p.last_segment, at);
  return fmt::format("trajectory.segments[{}] {}", p.segment, at);
}

void Trajectory::sample(const DeltaModel& model, const TrajectorySpec& spec) {
  if (pieces_.empty() && !table_)
    add_rest(spec.start, period_);  // a single point still gives a valid, resting trajectory
  const double count = std::floor(total_time_ / period_ + 1e-9) + 1.0;
  if (!(count <= kMaxSamples))
    throw std::invalid_argument(
        fmt::format("trajectory: {:.4g} s at control.period {:.4g} s is {:.4g} samples, more than the limit of "
                    "{:.0f} (check the path length, v_max, a_max, hold_start, hold_end and control.period)",
                    total_time_, period_, count, kMaxSamples));
  if (count < 2.0)
    throw std::invalid_argument(
        fmt::format("control.period: {:.4g} s leaves {:.0f} sample(s) of a {:.4g} s trajectory: expected a "
                    "period shorter than half the trajectory",
                    period_, count, total_time_));
  const auto n = static_cast<std::size_t>(count);
  samples_.resize(n);
  const bool joint = table_spec_ && table_spec_->joint_space;
  DeltaData data;
  for (std::size_t k = 0; k < n; ++k) {
    TrajectorySample& smp = samples_[k];
    const double tk = static_cast<double>(k) * period_;
    if (joint) {
      joint_table(tk, smp.q, smp.qdot, smp.qddot);
      if (forward_kinematics(model, smp.q, smp.x) != KinStatus::ok)
        throw std::invalid_argument(where(tk, smp.x) + ": joint angles out of the robot's assembly");
    } else {
      cartesian(tk, smp.x, smp.xdot, smp.xddot);
      if (inverse_kinematics(model, smp.x, smp.q) != KinStatus::ok)
        throw std::invalid_argument(where(tk, smp.x) + ": point is unreachable for this robot" +
                                    (table_spec_ ? length_unit_hint(model, *table_spec_) : std::string()));
    }
    const KinStatus st = compute_kinematics(model, data, smp.q, Vec3::Zero());
    if (st != KinStatus::ok) throw std::invalid_argument(where(tk, smp.x) + ": " + to_string(st));
    const double cond = condition_number(data.J);
    max_cond_ = std::max(max_cond_, cond);
    if (!(cond <= spec.max_condition))
      throw std::invalid_argument(
          where(tk, smp.x) +
          fmt::format(": cond(J) = {:.3g} exceeds trajectory.max_condition = {:.3g}", cond, spec.max_condition));
    if (joint) {
      // xdot = J qdot, xddot = J qddot + Jdot qdot (docs/design.md §6, the other way round).
      compute_kinematics(model, data, smp.q, smp.qdot);
      smp.xdot = data.J * smp.qdot;
      smp.xddot = data.J * smp.qddot + data.Jdot * smp.qdot;
    } else {
      const Eigen::PartialPivLU<Mat3> lu(data.J);
      smp.qdot = lu.solve(smp.xdot);
      compute_kinematics(model, data, smp.q, smp.qdot);
      smp.qddot = lu.solve(smp.xddot - data.Jdot * smp.qdot);
    }
    peak_speed_ = std::max(peak_speed_, smp.xdot.norm());
    if (k > 0 && table_spec_) length_ += (smp.x - samples_[k - 1].x).norm();
  }
}

void Trajectory::cartesian(double t, Vec3& x, Vec3& xdot, Vec3& xddot) const {
  t = std::clamp(t, 0.0, total_time_);
  if (table_) {
    if (!fk_model_) {
      table_->eval(t - hold_start_ + table_t0_, x, xdot, xddot);
      const double tt = t - hold_start_ + table_t0_;
      if (tt <= table_->t_begin() || tt >= table_->t_end()) {
        xdot.setZero();
        xddot.setZero();
      }
      return;
    }
    Vec3 q, qd, qdd;
    joint_table(t, q, qd, qdd);
    DeltaData d;
    forward_kinematics(*fk_model_, q, x);
    compute_kinematics(*fk_model_, d, q, qd);
    xdot = d.J * qd;
    xddot = d.J * qdd + d.Jdot * qd;
    return;
  }
  // The piece with t0 <= t (binary search: a long path has many pieces).
  const auto it =
      std::upper_bound(pieces_.begin(), pieces_.end(), t, [](double v, const PathPiece& p) { return v < p.t0; });
  const PathPiece& p = *std::prev(it == pieces_.begin() ? std::next(it) : it);
  double s, sd, sdd;
  Vec3 dx, ddx;
  if (p.chain) {
    p.speed->eval(t - p.t0, s, sd, sdd);
    p.chain->geometry(s, x, dx, ddx);
  } else {
    p.scaling.eval(t - p.t0, s, sd, sdd);
    if (p.scaling.L == 0.0) {  // rest
      x = p.p0; xdot.setZero(); xddot.setZero();
      return;
    }
    p.geometry(s, x, dx, ddx);
  }
  // Chain rule: xdot = x' sd, xddot = x'' sd^2 + x' sdd.
  xdot = dx * sd;
  xddot = ddx * sd * sd + dx * sdd;
}

}  // namespace deltatune
