#include <deltatune/trajectory/trajectory.hpp>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr int kArcTableSize = 4097;  // theta resolution pi/4096: arc-length interpolation error ~1e-9 m

Vec3 ellipse_point(const PathPiece& p, double th) { return p.centre + std::cos(th) * p.axis_a + std::sin(th) * p.axis_b; }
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
  const double s_th = arc_table[k] + (th - tk) / 6.0 *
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

  double t = 0.0;
  auto add_rest = [&](const Vec3& p, double dur) {
    if (!(dur > 0.0)) return;
    PathPiece r;
    r.t0 = t; r.p0 = r.p1 = p; r.scaling.T = dur;
    pieces_.push_back(r);
    t += dur;
  };
  Vec3 cur = spec.start;
  add_rest(cur, spec.hold_start);
  for (std::size_t i = 0; i < spec.segments.size(); ++i) {
    const SegmentSpec& sg = spec.segments[i];
    PathPiece pc;
    pc.type = sg.type;
    pc.t0 = t;
    pc.segment = static_cast<int>(i);
    pc.p0 = cur;
    pc.p1 = sg.to;
    double L = (sg.to - cur).norm();
    if (sg.type == SegmentType::semi_ellipse) {
      if (!(sg.height > 0.0))
        throw std::invalid_argument(fmt::format("trajectory.segments[{}].height: expected a length > 0 m", i));
      if (!(L > 0.0))
        throw std::invalid_argument(fmt::format("trajectory.segments[{}].to: a semi_ellipse needs distinct end points", i));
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
        const double fa = ellipse_d1(pc, a).norm(), fm = ellipse_d1(pc, 0.5 * (a + b)).norm(), fb = ellipse_d1(pc, b).norm();
        pc.arc_table[k] = pc.arc_table[k - 1] + h / 6.0 * (fa + 4.0 * fm + fb);
      }
      L = pc.arc_table.back();
    }
    if (!(sg.dwell >= 0.0)) throw std::invalid_argument(fmt::format("trajectory.segments[{}].dwell: expected a time >= 0 s", i));
    pc.scaling = TimeScaling::make(L, spec.v_max, spec.a_max, spec.profile);
    length_ += L;
    if (L > 0.0) {
      pieces_.push_back(pc);
      t += pc.scaling.T;
    }
    cur = sg.to;
    add_rest(cur, sg.dwell);
  }
  add_rest(cur, spec.hold_end);
  if (pieces_.empty()) add_rest(cur, period_s);  // a single point still gives a valid, resting trajectory
  total_time_ = t;

  const std::size_t n = static_cast<std::size_t>(std::floor(total_time_ / period_s + 1e-9)) + 1;
  samples_.resize(n);
  DeltaData data;
  for (std::size_t k = 0; k < n; ++k) {
    TrajectorySample& smp = samples_[k];
    const double tk = static_cast<double>(k) * period_s;
    cartesian(tk, smp.x, smp.xdot, smp.xddot);
    peak_speed_ = std::max(peak_speed_, smp.xdot.norm());
    auto where = [&]() {
      std::size_t p = 0;
      while (p + 1 < pieces_.size() && tk >= pieces_[p + 1].t0) ++p;
      const int seg = pieces_[p].segment;
      const std::string name = seg >= 0 ? fmt::format("trajectory.segments[{}]", seg) : std::string("trajectory (rest)");
      return fmt::format("{} at t = {:.3f} s, x = ({:.4f}, {:.4f}, {:.4f}) m", name, tk, smp.x.x(), smp.x.y(), smp.x.z());
    };
    if (inverse_kinematics(model, smp.x, smp.q) != KinStatus::ok)
      throw std::invalid_argument(where() + ": point is unreachable for this robot");
    const KinStatus st = compute_kinematics(model, data, smp.q, Vec3::Zero());
    if (st != KinStatus::ok) throw std::invalid_argument(where() + ": " + to_string(st));
    const double cond = condition_number(data.J);
    max_cond_ = std::max(max_cond_, cond);
    if (!(cond <= spec.max_condition))
      throw std::invalid_argument(
          where() + fmt::format(": cond(J) = {:.3g} exceeds trajectory.max_condition = {:.3g}", cond, spec.max_condition));
    const Eigen::PartialPivLU<Mat3> lu(data.J);
    smp.qdot = lu.solve(smp.xdot);
    compute_kinematics(model, data, smp.q, smp.qdot);
    smp.qddot = lu.solve(smp.xddot - data.Jdot * smp.qdot);
  }
}

void Trajectory::cartesian(double t, Vec3& x, Vec3& xdot, Vec3& xddot) const {
  t = std::clamp(t, 0.0, total_time_);
  std::size_t i = 0;
  while (i + 1 < pieces_.size() && t >= pieces_[i + 1].t0) ++i;
  const PathPiece& p = pieces_[i];
  double s, sd, sdd;
  p.scaling.eval(t - p.t0, s, sd, sdd);
  if (p.scaling.L == 0.0) {  // rest
    x = p.p0; xdot.setZero(); xddot.setZero();
    return;
  }
  Vec3 dx, ddx;
  p.geometry(s, x, dx, ddx);
  // Chain rule: xdot = x' sd, xddot = x'' sd^2 + x' sdd.
  xdot = dx * sd;
  xddot = ddx * sd * sd + dx * sdd;
}

}  // namespace deltatune
