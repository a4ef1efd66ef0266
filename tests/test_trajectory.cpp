// Trajectory (docs/design.md §6): time scaling against its closed forms, sampled derivatives against finite
// differences, the joint-side mapping against FK, path geometry against known arc lengths, and feasibility errors.

#include <deltatune/io/problem_io.hpp>
#include <deltatune/io/trajectory_csv.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <sstream>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using Catch::Matchers::Contains;

namespace {

// The path of problems/paper-case1.yaml, written out here so these tests do not depend on the YAML reader.
TrajectorySpec paper_path() {
  TrajectorySpec t;
  t.start = Vec3(0.0, 0.0, -0.37);
  t.v_max = 7.5;
  t.a_max = 15.0;
  t.hold_end = 0.2;
  SegmentSpec a;
  a.type = SegmentType::line;
  a.to = Vec3(-0.06, -0.03, -0.40);
  SegmentSpec b;
  b.type = SegmentType::semi_ellipse;
  b.to = Vec3(0.06, 0.03, -0.40);
  b.height = 0.04;
  b.bulge = Vec3(0, 0, 1);
  SegmentSpec c;
  c.type = SegmentType::line;
  c.to = Vec3(0.0, 0.0, -0.43);
  t.segments = {a, b, c};
  return t;
}

SegmentSpec line_to(const Vec3& to) {
  SegmentSpec s;
  s.type = SegmentType::line;
  s.to = to;
  return s;
}

// Samples s(t), sd(t), sdd(t) of a scaling on a fine grid.
struct Profile {
  std::vector<double> t, s, sd, sdd;
};
Profile sample(const TimeScaling& ts, int n) {
  Profile p;
  for (int k = 0; k <= n; ++k) {
    const double t = ts.T * k / n;
    double s, sd, sdd;
    ts.eval(t, s, sd, sdd);
    p.t.push_back(t);
    p.s.push_back(s);
    p.sd.push_back(sd);
    p.sdd.push_back(sdd);
  }
  return p;
}
// Trapezoid-rule integral of y over the grid t.
double integrate(const std::vector<double>& t, const std::vector<double>& y) {
  double I = 0;
  for (std::size_t k = 1; k < t.size(); ++k) I += 0.5 * (y[k] + y[k - 1]) * (t[k] - t[k - 1]);
  return I;
}
double max_of(const std::vector<double>& v) {
  double m = -1e300;
  for (double x : v) m = std::max(m, x);
  return m;
}

// Perimeter of an ellipse with semi-axes a, b by the Gauss-Kummer series
// P = pi (a + b) sum_n binom(1/2, n)^2 h^n, h = ((a - b) / (a + b))^2: exact in the limit, independent of the
// library's arc-length table.
double ellipse_perimeter(double a, double b) {
  const double h = std::pow((a - b) / (a + b), 2);
  double sum = 0, c = 1, hn = 1;  // c = binom(1/2, n)
  for (int n = 0; n < 60; ++n) {
    sum += c * c * hn;
    c *= (0.5 - n) / (n + 1.0);
    hn *= h;
  }
  return M_PI * (a + b) * sum;
}

}  // namespace

TEST_CASE("Parabolic scaling peaks at sqrt(a L) and lasts 2 sqrt(L / a)", "[trajectory]") {
  const double L = 0.3, a = 15.0;
  const TimeScaling ts = TimeScaling::make(L, 7.5, a, TimeProfile::parabolic);
  // Closed forms of a rest-to-rest bang-bang profile (docs/design.md §6); 1e-12 is rounding on O(1) numbers.
  CHECK(ts.v_peak == Approx(std::sqrt(a * L)).epsilon(1e-12));
  CHECK(ts.T == Approx(2.0 * std::sqrt(L / a)).epsilon(1e-12));
  double s, sd, sdd;
  ts.eval(0.25 * ts.T, s, sd, sdd);
  CHECK(s == Approx(0.5 * a * std::pow(0.25 * ts.T, 2)).epsilon(1e-12));
  CHECK(sdd == a);
  ts.eval(0.5 * ts.T, s, sd, sdd);
  CHECK(s == Approx(0.5 * L).epsilon(1e-12));
  CHECK(sd == Approx(std::sqrt(a * L)).epsilon(1e-12));
  ts.eval(0.75 * ts.T, s, sd, sdd);
  CHECK(sdd == -a);
  ts.eval(ts.T, s, sd, sdd);
  CHECK(s == Approx(L).epsilon(1e-12));
  CHECK(sd == 0.0);
  // The profile is self-consistent: integrating the speed gives the length, integrating the acceleration gives
  // the speed back (trapezoid rule on 20000 cells: error ~ a dt^2 ~ 1e-9 m, tolerance 1e-8 m).
  const Profile p = sample(ts, 20000);
  CHECK(integrate(p.t, p.sd) == Approx(L).margin(1e-8));
  CHECK(max_of(p.sd) == Approx(std::sqrt(a * L)).margin(1e-3));  // grid max within a dt of the peak: a dt ~ 2e-4
  CHECK(std::abs(integrate(p.t, p.sdd)) < 1e-2);  // net zero; a discontinuity in sdd costs up to a dt on the grid
}

TEST_CASE("v_max caps the parabolic profile with a cruise phase", "[trajectory]") {
  const double L = 0.3, a = 15.0, v = 1.0;  // uncapped peak sqrt(a L) = 2.1 m/s > v_max
  const TimeScaling ts = TimeScaling::make(L, v, a, TimeProfile::parabolic);
  CHECK(ts.v_peak == Approx(v).epsilon(1e-12));
  CHECK(ts.t_acc == Approx(v / a).epsilon(1e-12));
  CHECK(ts.T == Approx(L / v + v / a).epsilon(1e-12));  // closed form for accelerate - cruise - decelerate
  const Profile p = sample(ts, 20000);
  CHECK(max_of(p.sd) <= v * (1 + 1e-12));
  CHECK(integrate(p.t, p.sd) == Approx(L).margin(1e-8));  // trapezoid error ~ a dt^2 ~ 5e-9 m
  double s, sd, sdd;
  ts.eval(0.5 * ts.T, s, sd, sdd);
  CHECK(sd == Approx(v).epsilon(1e-12));
  CHECK(sdd == 0.0);
  ts.eval(0.5 * ts.t_acc, s, sd, sdd);
  CHECK(sdd == a);  // the acceleration phase still uses a_max
}

TEST_CASE("Trapezoidal scaling spends a third of the time in each phase", "[trajectory]") {
  SECTION("under a_max") {
    const double L = 0.3, a = 15.0;
    const TimeScaling ts = TimeScaling::make(L, 7.5, a, TimeProfile::trapezoidal);
    // Thirds: L = v (T - T/3) with v = a T/3, so T = sqrt(4.5 L / a) and v = a T / 3.
    CHECK(ts.T == Approx(std::sqrt(4.5 * L / a)).epsilon(1e-12));
    CHECK(ts.t_acc == Approx(ts.T / 3).epsilon(1e-12));
    CHECK(ts.v_peak == Approx(a * ts.T / 3).epsilon(1e-12));
    double s, sd, sdd;
    for (double f : {0.1, 0.3}) {
      ts.eval(f * ts.T, s, sd, sdd);
      CHECK(sdd == a);
    }
    for (double f : {0.34, 0.5, 0.66}) {
      ts.eval(f * ts.T, s, sd, sdd);
      CHECK(sdd == 0.0);
      CHECK(sd == Approx(ts.v_peak).epsilon(1e-12));
    }
    for (double f : {0.7, 0.95}) {
      ts.eval(f * ts.T, s, sd, sdd);
      CHECK(sdd == -a);
    }
    ts.eval(ts.T / 3, s, sd, sdd);
    CHECK(s == Approx(L / 4).epsilon(1e-12));  // a third of the time at half the peak speed covers a quarter
    const Profile p = sample(ts, 20000);
    CHECK(integrate(p.t, p.sd) == Approx(L).margin(1e-8));
  }
  SECTION("capped by v_max, keeping the thirds and lowering the acceleration") {
    const double L = 0.3, a = 15.0, v = 1.0;  // uncapped peak a T / 3 = 1.5 m/s > v_max
    const TimeScaling ts = TimeScaling::make(L, v, a, TimeProfile::trapezoidal);
    CHECK(ts.v_peak == Approx(v).epsilon(1e-12));
    CHECK(ts.T == Approx(1.5 * L / v).epsilon(1e-12));
    CHECK(ts.t_acc == Approx(ts.T / 3).epsilon(1e-12));
    CHECK(ts.a <= a);
    CHECK(ts.a == Approx(v / (ts.T / 3)).epsilon(1e-12));
    const Profile p = sample(ts, 20000);
    CHECK(max_of(p.sd) <= v * (1 + 1e-12));
    CHECK(integrate(p.t, p.sd) == Approx(L).margin(1e-8));
  }
}

TEST_CASE("Sampled xdot and xddot match finite differences of x", "[trajectory]") {
  const DeltaModel model{DeltaParams{}};
  for (TimeProfile prof : {TimeProfile::parabolic, TimeProfile::trapezoidal}) {
    TrajectorySpec spec = paper_path();
    spec.profile = prof;
    const Trajectory traj(model, spec, 1e-3);
    INFO((prof == TimeProfile::parabolic ? "parabolic" : "trapezoidal"));
    const double h = 1e-5;  // s
    int checked = 0, skipped = 0;
    double worst_v = 0, worst_a = 0;
    // Times off the 1 ms grid and at a spacing of 0.71 ms, so that they do not land on phase switches by construction.
    for (double t = 0.00037; t < traj.duration(); t += 0.00071) {
      Vec3 x, xd, xdd, xp, xdp, xddp, xm, xdm, xddm;
      traj.cartesian(t, x, xd, xdd);
      traj.cartesian(t + h, xp, xdp, xddp);
      traj.cartesian(t - h, xm, xdm, xddm);
      // The acceleration switches at the start, middle and end of each segment, where xdot has a kink: skip a
      // stencil that straddles one (xddot jumps by >= a_max / 3 there, while it varies by < 0.1 m/s^2 over 2h
      // elsewhere).
      if ((xddp - xddm).norm() > 1.0) {
        ++skipped;
        continue;
      }
      worst_v = std::max(worst_v, ((xp - xm) / (2 * h) - xd).norm());
      worst_a = std::max(worst_a, ((xdp - xdm) / (2 * h) - xdd).norm());
      ++checked;
    }
    INFO("worst |xdot - FD| = " << worst_v << " m/s, worst |xddot - FD| = " << worst_a << " m/s^2 over " << checked
                                << " times (" << skipped << " skipped)");
    // 1e-6 m/s: truncation h^2 |jerk| / 6 with |jerk| <~ v^3 / r^2 ~ 3e3 m/s^3 on the arc, ~5e-8; rounding
    // eps |x| / h ~ 1e-11. The peak speed is 1.6 m/s. (Before the arc-length Newton step was fixed, the
    // semi-ellipse gave ~1e-4 m/s.)
    CHECK(worst_v < 1e-6);
    // 1e-5 m/s^2: truncation h^2 |d3 xddot/dt3| / 6 ~ 1e-10 x 1e5 at most on the arc (|xddot| ~ 60 m/s^2,
    // varying on a time scale of ~10 ms), rounding eps |xdot| / h ~ 1e-10. The unfixed arc-length inversion gave
    // 1.8e-3 m/s^2 here.
    CHECK(worst_a < 1e-5);
    CHECK(skipped <= 12);  // 3 segments x 2-3 switches, each straddled at most once at this spacing
    CHECK(checked > 900);
  }
}

TEST_CASE("Desired joint trajectory is consistent with FK: x = FK(q_d), xdot = d/dt FK, xddot = d2/dt2 FK",
          "[trajectory]") {
  const DeltaModel model{DeltaParams{}};
  const Trajectory traj(model, paper_path(), 1e-3);
  // The path takes about 0.5 s plus the 0.2 s hold: several hundred 1 ms samples, every third one checked.
  REQUIRE(traj.size() > 500);
  double worst_x = 0, worst_v = 0, worst_a = 0, max_a = 0;
  std::size_t checked = 0;
  for (std::size_t k = 0; k < traj.size(); k += 3) {
    const TrajectorySample& s = traj[k];
    ++checked;
    max_a = std::max(max_a, s.xddot.norm());
    // Along the joint-space curve q(t) = q_d + t qdot_d + t^2/2 qddot_d, the plate moves as FK(q(t)); its
    // derivatives at t = 0 must be xdot_d and xddot_d (this uses FK only, not the library's J or Jdot).
    auto x_of = [&](double t) {
      Vec3 x;
      REQUIRE(forward_kinematics(model, s.q + t * s.qdot + 0.5 * t * t * s.qddot, x) == KinStatus::ok);
      return x;
    };
    const double hv = 1e-5, ha = 1e-4;  // s: smaller for the first derivative, larger against rounding for the second
    const Vec3 x0 = x_of(0), xp = x_of(ha), xm = x_of(-ha);
    worst_x = std::max(worst_x, (x0 - s.x).norm());
    worst_v = std::max(worst_v, ((x_of(hv) - x_of(-hv)) / (2 * hv) - s.xdot).norm());
    worst_a = std::max(worst_a, ((xp - 2 * x0 + xm) / (ha * ha) - s.xddot).norm());
  }
  INFO("worst errors: x " << worst_x << " m, xdot " << worst_v << " m/s, xddot " << worst_a << " m/s^2");
  REQUIRE(checked > 160);
  CHECK(max_a > 10.0);  // the checked samples include the accelerating phases, not only the rests
  CHECK(worst_x < 1e-12);  // IK then FK in doubles (see test_robot: FK(IK(x)) = x)
  // 1e-7 m/s: truncation hv^2 |x'''| / 6 with |x'''| ~ 400 m/s^3 along this joint curve (measured with h = 1e-4),
  // ~7e-9; rounding eps |x| / hv ~ 1e-11. The peak speed is 1.6 m/s.
  CHECK(worst_v < 1e-7);
  // 1e-4 m/s^2: rounding 4 eps |x| / ha^2 ~ 4e-8, truncation ha^2 |x''''| / 12 ~ 1e-5; |xddot| up to ~60 m/s^2.
  CHECK(worst_a < 1e-4);
}

TEST_CASE("The path starts and ends at the stated points, at rest, through every segment end", "[trajectory]") {
  const DeltaModel model{DeltaParams{}};
  const TrajectorySpec spec = paper_path();
  const Trajectory traj(model, spec, 1e-3);
  REQUIRE(traj.size() > 10);
  CHECK_MATRIX_NEAR(traj[0].x, spec.start, 1e-15);  // exact up to rounding of stored constants
  CHECK_MATRIX_NEAR(traj.samples().back().x, spec.segments.back().to, 1e-15);
  CHECK_MATRIX_NEAR(traj[0].xdot, Vec3::Zero(), 0.0);
  CHECK_MATRIX_NEAR(traj.samples().back().xdot, Vec3::Zero(), 0.0);
  CHECK_MATRIX_NEAR(traj.samples().back().qdot, Vec3::Zero(), 0.0);
  for (std::size_t i = 0; i < spec.segments.size(); ++i) {
    double closest = 1e300;
    for (const auto& s : traj.samples()) closest = std::min(closest, (s.x - spec.segments[i].to).norm());
    INFO("segment " << i << ": closest sample " << closest << " m from its end point");
    // Each segment ends at rest, so some 1 ms sample lies within a_max T_s^2 / 2 = 7.5e-6 m of its end point.
    CHECK(closest < 7.5e-6 + 1e-12);
  }
  // The total time is the sum of the segments' closed-form times plus the final hold (to one period).
  const double L0 = (spec.segments[0].to - spec.start).norm(), L2 = (spec.segments[2].to - spec.segments[1].to).norm();
  const double chord = (spec.segments[1].to - spec.segments[0].to).norm();
  const double L1 = 0.5 * ellipse_perimeter(0.5 * chord, spec.segments[1].height);
  CHECK(traj.path_length() == Approx(L0 + L1 + L2).epsilon(1e-9));
  const double T = 2 * std::sqrt(L0 / 15.0) + 2 * std::sqrt(L1 / 15.0) + 2 * std::sqrt(L2 / 15.0) + spec.hold_end;
  CHECK(std::abs(traj.duration() - T) <= 1e-3);
  // The peak speed sqrt(a L) of the longest segment, seen on the 1 ms grid: at most a_max T_s / 2 = 7.5e-3 m/s lower.
  const double v_peak = std::sqrt(15.0 * std::max({L0, L1, L2}));
  CHECK(traj.peak_speed() <= v_peak + 1e-12);
  CHECK(traj.peak_speed() >= v_peak - 7.5e-3);
}

TEST_CASE("A semi-ellipse arc has the length of its closed form and a circle gives pi r", "[trajectory]") {
  const DeltaModel model{DeltaParams{}};
  SECTION("circle: height = half chord") {
    const double r = 0.04;
    TrajectorySpec spec;
    spec.start = Vec3(-r, 0.0, -0.40);
    SegmentSpec arc;
    arc.type = SegmentType::semi_ellipse;
    arc.to = Vec3(r, 0.0, -0.40);
    arc.height = r;
    arc.bulge = Vec3(0, 0, 1);
    spec.segments = {arc};
    const Trajectory traj(model, spec, 1e-3);
    // 1e-10 relative: Simpson on 4096 cells integrates this smooth integrand to ~1e-15; rounding dominates.
    CHECK(traj.path_length() == Approx(M_PI * r).epsilon(1e-10));
    const Vec3 centre(0, 0, -0.40);
    double worst = 0;
    for (const auto& s : traj.samples()) {
      worst = std::max(worst, std::abs((s.x - centre).norm() - r));
      CHECK(s.x.z() >= -0.40 - 1e-12);  // bulges upward, never below the chord
      CHECK(std::abs(s.x.y()) < 1e-15);  // stays in the plane of chord and bulge
    }
    CHECK(worst < 1e-9);  // every sample is on the circle (arc-length inversion error ~1e-9 m at most)
    // The top of the arc is passed at half time; the nearest 1 ms sample is within 0.7 mm of arc (half a period at
    // the peak speed sqrt(a pi r) = 1.4 m/s), i.e. within (0.7 mm)^2 / 2r = 6e-6 m below the top.
    double top = -1;
    for (const auto& s : traj.samples()) top = std::max(top, s.x.z());
    CHECK(top == Approx(-0.40 + r).margin(1e-5));
    CHECK(top <= -0.40 + r + 1e-12);
  }
  SECTION("ellipse with a tilted bulge direction") {
    // bulge not perpendicular to the chord: only its component normal to the chord counts.
    TrajectorySpec spec;
    spec.start = Vec3(-0.06, -0.03, -0.40);
    SegmentSpec arc;
    arc.type = SegmentType::semi_ellipse;
    arc.to = Vec3(0.06, 0.03, -0.40);
    arc.height = 0.04;
    arc.bulge = Vec3(0.3, 0.2, 1.0);
    spec.segments = {arc};
    const Trajectory traj(model, spec, 1e-3);
    const double a = 0.5 * std::hypot(0.12, 0.06);
    CHECK(traj.path_length() == Approx(0.5 * ellipse_perimeter(a, 0.04)).epsilon(1e-10));
    double top = -1;
    for (const auto& s : traj.samples()) top = std::max(top, s.x.z());
    // The highest point is centre + height n, n the unit normal of the chord towards the bulge.
    const Vec3 chord = Vec3(0.12, 0.06, 0.0).normalized(), bulge(0.3, 0.2, 1.0);
    const Vec3 n = (bulge - bulge.dot(chord) * chord).normalized();
    // 1e-5 m: the top lies between two 1 ms samples ~2 mm apart on an arc of curvature radius a^2 / b ~ 0.11 m.
    CHECK(top == Approx(-0.40 + 0.04 * n.z()).margin(1e-5));
  }
}

TEST_CASE("A single-point path gives a resting trajectory with zero velocities", "[trajectory]") {
  const DeltaModel model{DeltaParams{}};
  const Vec3 p(0.02, -0.01, -0.38);
  SECTION("no segments") {
    TrajectorySpec spec;
    spec.start = p;
    spec.hold_end = 0.05;
    const Trajectory traj(model, spec, 1e-3);
    CHECK(traj.size() == 51);
    CHECK(traj.path_length() == 0.0);
    for (const auto& s : traj.samples()) {
      CHECK(s.x == p);
      CHECK(s.xdot == Vec3::Zero());
      CHECK(s.xddot == Vec3::Zero());
      CHECK(s.qdot == Vec3::Zero());
      CHECK(s.qddot == Vec3::Zero());
    }
  }
  SECTION("a zero-length segment and no holds still give a valid trajectory") {
    TrajectorySpec spec;
    spec.start = p;
    spec.hold_end = 0.0;
    spec.segments = {line_to(p)};
    const Trajectory traj(model, spec, 1e-3);
    REQUIRE(traj.size() >= 1);
    for (const auto& s : traj.samples()) {
      CHECK(s.x == p);
      CHECK(s.qdot == Vec3::Zero());
      CHECK(s.q.allFinite());
    }
  }
}

TEST_CASE("An unreachable segment throws a message naming trajectory.segments[i]", "[trajectory]") {
  const DeltaModel model{DeltaParams{}};
  TrajectorySpec spec = paper_path();
  spec.segments[2].to = Vec3(0.0, 0.0, -0.90);  // beyond L_A + L_B below the base
  CHECK_THROWS_AS(Trajectory(model, spec, 1e-3), std::invalid_argument);
  CHECK_THROWS_WITH(Trajectory(model, spec, 1e-3), Contains("trajectory.segments[2]") && Contains("unreachable"));

  SECTION("an ill-conditioned point names the segment and the limit") {
    TrajectorySpec tight = paper_path();
    tight.max_condition = 1.05;  // the paper path reaches cond J ~ 1.3 (docs/design.md §4: 1.1-2)
    CHECK_THROWS_WITH(Trajectory(model, tight, 1e-3),
                      Contains("trajectory.segments[") && Contains("trajectory.max_condition"));
  }
  SECTION("a semi-ellipse with no height names its key") {
    TrajectorySpec flat = paper_path();
    flat.segments[1].height = 0.0;
    CHECK_THROWS_WITH(Trajectory(model, flat, 1e-3), Contains("trajectory.segments[1].height"));
  }
  SECTION("a bulge along the chord names its key") {
    TrajectorySpec along = paper_path();
    along.segments[1].bulge = Vec3(0.12, 0.06, 0.0);
    CHECK_THROWS_WITH(Trajectory(model, along, 1e-3), Contains("trajectory.segments[1].bulge"));
  }
}

TEST_CASE("A dwell adds a rest of the stated length after its segment", "[trajectory]") {
  const DeltaModel model{DeltaParams{}};
  TrajectorySpec spec = paper_path();
  const Trajectory base(model, spec, 1e-3);
  spec.segments[0].dwell = 0.1;
  const Trajectory with_dwell(model, spec, 1e-3);
  CHECK(std::abs(with_dwell.duration() - base.duration() - 0.1) <= 1e-3 + 1e-12);  // to one sample period
  // During the dwell the plate rests at the end of segment 0.
  const double t_end0 = 2 * std::sqrt((spec.segments[0].to - spec.start).norm() / spec.a_max);
  Vec3 x, xd, xdd;
  with_dwell.cartesian(t_end0 + 0.05, x, xd, xdd);
  CHECK_MATRIX_NEAR(x, spec.segments[0].to, 1e-15);
  CHECK(xd == Vec3::Zero());
}

// ------------------------------------------------------------------------------------------------------------------
// No guessed units in trajectory files and `model --q`

namespace {

// problems/pick-place-csv.yaml and its planner CSV (mm, 4 ms) copied to dir, the CSV's header replaced and its
// numbers (positions only) multiplied by factor.
std::string pick_place_copy(const test::TempDir& dir, const std::string& header, double factor) {
  std::ifstream yf(test::data_path("problems/pick-place-csv.yaml")),
      cf(test::data_path("problems/pick-place-cycle-planner.csv"));
  std::stringstream ys, out;
  ys << yf.rdbuf();
  bool header_done = false;
  for (std::string line; std::getline(cf, line);) {
    if (line.empty() || line[0] == '#') continue;
    if (!header_done) {
      out << header << "\n";
      header_done = true;
      continue;
    }
    std::stringstream cs(line);
    std::string cell;
    std::vector<double> v;
    while (std::getline(cs, cell, ',')) v.push_back(std::stod(cell));
    out << fmt::format("{},{},{},{}\n", v[0], v[1] * factor, v[2] * factor, v[3] * factor);
  }
  dir.write("pick-place-cycle-planner.csv", out.str());
  std::ifstream rf(test::data_path("problems/paper-case1.yaml"));  // its robot: {from: paper-case1.yaml}
  std::stringstream rs;
  rs << rf.rdbuf();
  dir.write("paper-case1.yaml", rs.str());
  return dir.write("p.yaml", ys.str());
}

bool contains(const std::string& s, const std::string& sub) { return s.find(sub) != std::string::npos; }

std::string load_error(const std::string& path) {
  try {
    (void)ProblemSetup(load_problem(path));  // the set-up samples the trajectory and checks it
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("A Cartesian trajectory CSV in mm or inches without a unit names the units line that makes it reachable",
          "[trajectory][units]") {
  test::TempDir dir;
  // The shipped file states mm in its header; without it the numbers are read as m and are unreachable.
  const std::string mm = load_error(pick_place_copy(dir, "t[ms],x,y,z", 1.0));
  INFO(mm);
  CHECK(contains(mm, "point is unreachable for this robot"));
  CHECK(contains(mm, "read in mm (x 0.001) every point of"));
  CHECK(contains(mm, "'# units: x=mm'"));
  CHECK(mm.find('\n') == std::string::npos);
  // Following the advice loads, with the same path as the shipped file.
  const std::string fixed = pick_place_copy(dir, "# units: x=mm\nt[ms],x,y,z", 1.0);
  CHECK(load_error(fixed).empty());
  const Problem ref = load_problem(test::data_path("problems/pick-place-csv.yaml"));
  const Problem got = load_problem(fixed);
  REQUIRE(got.trajectory.table);
  REQUIRE(ref.trajectory.table);
  CHECK((got.trajectory.table->p[7] - ref.trajectory.table->p[7]).norm() < 1e-15);
  // Inches: the mm values / 25.4.
  const std::string in = load_error(pick_place_copy(dir, "t[ms],x,y,z", 1.0 / 25.4));
  INFO(in);
  CHECK(contains(in, "'# units: x=in'"));
  const Problem inch = load_problem(pick_place_copy(dir, "t[ms],x[in],y[in],z[in]", 1.0 / 25.4));
  REQUIRE(inch.trajectory.table);
  CHECK((inch.trajectory.table->p[7] - ref.trajectory.table->p[7]).norm() < 1e-12);
}

TEST_CASE("A joint-space trajectory CSV in degrees without a unit is refused with the line to add",
          "[trajectory][units]") {
  // Joint angles of a small motion in degrees (38 deg = 0.66 rad); read as rad 38 is no joint angle.
  std::string rows;
  for (int k = 0; k < 20; ++k)
    rows += fmt::format("{},{},{},{}\n", 0.01 * k, 20 + k, 30 + 0.25 * k, 25 - 0.2 * k);
  const std::string err = [&] {
    try {
      (void)parse_trajectory_csv("t,q1,q2,q3\n" + rows, "j.csv", "joint");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  }();
  INFO(err);
  CHECK(contains(err, "j.csv:21: column q1: |q| = 39 rad is outside a joint angle's range |q| <= pi rad"));
  CHECK(contains(err, "add the line '# units: q=deg'"));
  const TabulatedPath tp = parse_trajectory_csv("# units: q=deg\nt,q1,q2,q3\n" + rows, "j.csv", "joint");
  CHECK(tp.p[19][0] == Approx(39.0 * M_PI / 180.0).epsilon(1e-15));
  // Stated in radians and still out of range: refused, without offering degrees.
  CHECK_THROWS_WITH(parse_trajectory_csv("# units: q=rad\nt,q1,q2,q3\n" + rows, "j.csv", "joint"),
                    Contains("outside a joint angle's range") && !Contains("q=deg'"));
}

TEST_CASE("model --q refuses angles outside the robot's joint range, naming the value and the range",
          "[trajectory][units]") {
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const auto r = test::run_cli({"model", problem, "--q", "100,0.7,0.8"});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK(contains(r.err, "--q: q1 = 100 rad is outside a joint angle's range [-pi, pi] rad"));
  CHECK(contains(r.out, "\"status\"") == false);
  // In range: evaluated (the paper's start pose from inverse kinematics, a joint angle of the robot).
  const Problem pb = load_problem(problem);
  Vec3 q;
  REQUIRE(inverse_kinematics(DeltaModel(pb.robot), pb.trajectory.start, q) == KinStatus::ok);
  const auto ok = test::run_cli({"model", problem, "--q", fmt::format("{},{},{}", q[0], q[1], q[2])});
  INFO(ok.describe());
  CHECK(ok.exit_code == 0);
  CHECK(contains(ok.out, "\"status\": \"ok\""));
}
