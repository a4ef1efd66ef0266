// Paths beyond rest-to-rest segments (docs/design.md §6): the C2 interpolants against closed-form polynomials,
// trajectories from a CSV against the segment paths they were exported from, blended non-stop paths against
// the speed and acceleration limits and finite differences, robot reuse between problem files, and the
// feasibility limits (torque, sample count) of load_problem.

#include <deltatune/io/problem_io.hpp>
#include <deltatune/io/trajectory_csv.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/trajectory/blend.hpp>
#include <deltatune/trajectory/spline.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <cmath>
#include <fmt/format.h>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using Catch::Matchers::Contains;
using deltatune::test::data_path;
using deltatune::test::run_cli;
using deltatune::test::TempDir;

namespace {

// A cubic per axis and its derivatives: the not-a-knot spline must reproduce it exactly.
Vec3 cubic_p(double t) { return Vec3(1 + 2 * t - 3 * t * t + 0.5 * t * t * t, -t * t * t, 4 * t * t); }
Vec3 cubic_v(double t) { return Vec3(2 - 6 * t + 1.5 * t * t, -3 * t * t, 8 * t); }
Vec3 cubic_a(double t) { return Vec3(-6 + 3 * t, -6 * t, 8.0); }

// A quintic and its derivatives: the quintic Hermite curve through p, v, a must reproduce it exactly.
Vec3 quintic_p(double t) { return Vec3(std::pow(t, 5) - t * t, 0.3 * std::pow(t, 4) + t, 2 - std::pow(t, 3)); }
Vec3 quintic_v(double t) { return Vec3(5 * std::pow(t, 4) - 2 * t, 1.2 * std::pow(t, 3) + 1, -3 * t * t); }
Vec3 quintic_a(double t) { return Vec3(20 * std::pow(t, 3) - 2, 3.6 * t * t, -6 * t); }

// Non-uniform sample times on [0, 1].
std::vector<double> uneven_times(int n) {
  std::vector<double> t;
  for (int i = 0; i < n; ++i) {
    const double u = static_cast<double>(i) / (n - 1);
    t.push_back(u * u * (3 - 2 * u) * 0.6 + 0.4 * u);  // smooth and strictly increasing
  }
  return t;
}

// Writes the desired Cartesian samples of a trajectory as a planner's CSV (every `stride`-th sample).
std::string export_csv(const Trajectory& tr, int stride, bool with_derivatives) {
  std::string s = with_derivatives ? "t,x,y,z,vx,vy,vz,ax,ay,az\n" : "t,x,y,z\n";
  for (std::size_t k = 0; k < tr.size(); k += static_cast<std::size_t>(stride)) {
    const TrajectorySample& p = tr[k];
    s +=
        fmt::format("{:.17g},{:.17g},{:.17g},{:.17g}", static_cast<double>(k) * tr.period(), p.x.x(), p.x.y(), p.x.z());
    if (with_derivatives)
      s += fmt::format(",{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}", p.xdot.x(), p.xdot.y(), p.xdot.z(),
                       p.xddot.x(), p.xddot.y(), p.xddot.z());
    s += "\n";
  }
  return s;
}

// problems/paper-case1.yaml with its trajectory block replaced by `block` (indented YAML under `trajectory:`).
std::string case1_with_trajectory(const std::string& block) {
  const std::string text = deltatune::test::read_text(data_path("problems/paper-case1.yaml"));
  const std::size_t a = text.find("\ntrajectory:\n");
  const std::size_t b = text.find("\nscenarios:");
  REQUIRE(a != std::string::npos);
  REQUIRE(b != std::string::npos);
  return text.substr(0, a + 1) + "trajectory:\n" + block + text.substr(b);
}

double nominal_rmse(const ProblemSetup& s) {
  const GainsFile gf = load_gains(data_path("configs/tuned-paper-case1.yaml"), s.problem.robot.gear_ratio);
  const SimResult r =
      simulate(s.model, s.trajectory, ControllerType::npdsmc, gf.si, s.problem.scenarios.front(), s.problem.sim);
  REQUIRE(r.status == SimStatus::ok);
  return r.metrics.rmse;
}

}  // namespace

TEST_CASE("The not-a-knot spline reproduces a cubic and the quintic Hermite curve a quintic, at uneven times",
          "[paths]") {
  const std::vector<double> t = uneven_times(9);
  std::vector<Vec3> p, v, a;
  for (double ti : t) {
    p.push_back(cubic_p(ti));
    v.push_back(quintic_v(ti));
  }
  const SampledPath s = SampledPath::cubic(t, p);
  std::vector<Vec3> qp, qv, qa;
  for (double ti : t) {
    qp.push_back(quintic_p(ti));
    qv.push_back(quintic_v(ti));
    qa.push_back(quintic_a(ti));
  }
  const SampledPath h = SampledPath::quintic(t, qp, qv, qa);
  for (int k = 0; k <= 200; ++k) {
    const double tt = static_cast<double>(k) / 200.0;
    Vec3 x, xd, xdd;
    s.eval(tt, x, xd, xdd);
    INFO("t = " << tt);
    CHECK((x - cubic_p(tt)).norm() < 1e-12);
    CHECK((xd - cubic_v(tt)).norm() < 1e-10);
    CHECK((xdd - cubic_a(tt)).norm() < 1e-9);
    h.eval(tt, x, xd, xdd);
    CHECK((x - quintic_p(tt)).norm() < 1e-12);
    CHECK((xd - quintic_v(tt)).norm() < 1e-11);
    CHECK((xdd - quintic_a(tt)).norm() < 1e-10);
  }
  // Without accelerations they come from the spline through the velocities: exact when v is a cubic.
  std::vector<Vec3> cp, cv;
  for (double ti : t) {
    // p = integral of cubic_v: p(0) = 0.
    cp.push_back(Vec3(2 * ti - 3 * ti * ti + 0.5 * ti * ti * ti, -std::pow(ti, 4) / 4, 4 * ti * ti * ti / 3));
    cv.push_back(cubic_v(ti));
  }
  const SampledPath hv = SampledPath::quintic(t, cp, cv, {});
  for (double ti : t) {
    Vec3 x, xd, xdd;
    hv.eval(ti, x, xd, xdd);
    CHECK((xdd - cubic_a(ti)).norm() < 1e-9);
  }
  // Three samples: the parabola through the velocities, exact for a quadratic v; two: the line.
  const std::vector<double> t3 = {0.0, 0.3, 1.0};
  // As velocities: quintic_a's y (3.6 t^2) and z (-6 t) are a quadratic and a line.
  const auto a3 = SampledPath::knot_accelerations(t3, {quintic_a(0.0), quintic_a(0.3), quintic_a(1.0)});
  for (int i = 0; i < 3; ++i) {
    CHECK(a3[static_cast<std::size_t>(i)].y() ==
          Approx(7.2 * t3[static_cast<std::size_t>(i)]).margin(1e-12));        // d/dt 3.6 t^2
    CHECK(a3[static_cast<std::size_t>(i)].z() == Approx(-6.0).margin(1e-12));  // d/dt -6 t
  }
  const auto a2 = SampledPath::knot_accelerations({0.0, 0.5}, {Vec3(1, 2, 3), Vec3(2, 2, 2)});
  CHECK((a2[0] - Vec3(2, 0, -2)).norm() < 1e-12);
  CHECK((a2[1] - Vec3(2, 0, -2)).norm() < 1e-12);
  CHECK_THROWS_WITH(SampledPath::cubic({0, 1, 2}, {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()}), Contains("at least 4"));
  CHECK_THROWS_WITH(SampledPath::cubic({0, 1, 1, 2}, std::vector<Vec3>(4, Vec3::Zero())),
                    Contains("increase strictly"));
}

TEST_CASE("The clamped spline reproduces a cubic given its end slopes, at uneven times", "[paths]") {
  const std::vector<double> t = uneven_times(7);
  std::vector<Vec3> p;
  for (double ti : t) p.push_back(cubic_p(ti));
  // Both ends clamped, and one end of each kind.
  for (const SplineEnds& ends :
       {SplineEnds{cubic_v(t.front()), cubic_v(t.back())}, SplineEnds{cubic_v(t.front()), std::nullopt},
        SplineEnds{std::nullopt, cubic_v(t.back())}}) {
    const SampledPath s = SampledPath::cubic(t, p, ends);
    for (int k = 0; k <= 100; ++k) {
      const double tt = static_cast<double>(k) / 100.0;
      Vec3 x, xd, xdd;
      s.eval(tt, x, xd, xdd);
      INFO("t = " << tt);
      CHECK((x - cubic_p(tt)).norm() < 1e-12);
      CHECK((xd - cubic_v(tt)).norm() < 1e-10);
      CHECK((xdd - cubic_a(tt)).norm() < 1e-9);
    }
  }
}

namespace {

// The minimum-jerk path from a to b in T (a planner's rest-to-rest move): p = a + (b - a) (10 u^3 - 15 u^4 + 6 u^5),
// u = t / T; its velocity (b - a) 30 u^2 (1 - u)^2 / T is zero at both ends, as are its acceleration.
Vec3 min_jerk(const Vec3& a, const Vec3& b, double T, double t, Vec3* v) {
  const double u = t / T;
  if (v) *v = (b - a) * (30.0 * u * u * (1 - u) * (1 - u) / T);
  return a + (b - a) * (u * u * u * (10 - 15 * u + 6 * u * u));
}

}  // namespace

TEST_CASE("A minimum-jerk CSV ends at rest: it loads with hold_end and its spline's end velocity is zero", "[paths]") {
  const Vec3 a(0, 0, -0.37), b(0.1, 0.05, -0.40);
  const double T = 0.6, h = 0.004;  // every 4 ms, as a planner exports
  TempDir tmp;
  struct Variant {
    const char* name;
    bool mm;  // in mm rounded to 1 um (the data's resolution), else m at full precision
  };
  for (const Variant& f : {Variant{"mm-1um", true}, Variant{"m-exact", false}}) {
    INFO(f.name);
    std::string csv = f.mm ? "t[ms],x[mm],y[mm],z[mm]\n" : "t,x,y,z\n";
    const int n = static_cast<int>(std::lround(T / h));
    for (int i = 0; i <= n; ++i) {
      const Vec3 x = min_jerk(a, b, T, i * h, nullptr);
      csv += f.mm ? fmt::format("{},{:.3f},{:.3f},{:.3f}\n", i * 4, 1e3 * x.x(), 1e3 * x.y(), 1e3 * x.z())
                  : fmt::format("{:.17g},{:.17g},{:.17g},{:.17g}\n", i * h, x.x(), x.y(), x.z());
    }
    const std::string file = tmp.write(std::string(f.name) + ".csv", csv);
    // The not-a-knot spline's end slopes are not zero (the issue: 1.1e-05 m/s refused by hold_end) ...
    const TabulatedPath tp = read_trajectory_csv(file, "cartesian");
    if (f.mm)
      CHECK(tp.resolution == Approx(1e-6).epsilon(1e-9));  // 0.001 mm
    else
      CHECK(tp.resolution < 1e-15);  // 17 significant digits
    const SampledPath nak = SampledPath::cubic(tp.t, tp.p);
    Vec3 x, xd, xdd;
    nak.eval(tp.t.back(), x, xd, xdd);
    INFO("not-a-knot end speed " << xd.norm() << " m/s, resolved "
                                 << SampledPath::end_speed_resolution(tp.t, tp.p, true, tp.resolution) << " m/s");
    CHECK(xd.norm() > 1e-6);
    CHECK(xd.norm() < SampledPath::end_speed_resolution(tp.t, tp.p, true, tp.resolution));
    // ... so both ends are clamped at rest: the problem loads with rests on both sides.
    const std::string prob =
        tmp.write(std::string(f.name) + ".yaml",
                  case1_with_trajectory(fmt::format("  file: {}\n  hold_start: 0.1\n  hold_end: 0.2\n", file)));
    const ProblemSetup s(load_problem(prob));
    const Trajectory& tr = s.trajectory;
    const double period = tr.period();
    // The velocity at every sample against the closed form: within the resolution near the ends (zero at them,
    // continuous into the rests), within the spline's accuracy elsewhere.
    double worst_end = 0, worst = 0;
    for (std::size_t k = 0; k < tr.size(); ++k) {
      const double tt = static_cast<double>(k) * period - 0.1;
      Vec3 v = Vec3::Zero();
      if (tt > 0 && tt < T) min_jerk(a, b, T, tt, &v);
      const double e = (tr[k].xdot - v).norm();
      worst = std::max(worst, e);
      if (tt < 0.02 || tt > T - 0.02) worst_end = std::max(worst_end, e);
    }
    // Rounded to r = 1 um every h = 4 ms, any interpolant's velocity carries noise of order r / h = 2.5e-4 m/s
    // (measured: 3.6e-4 m/s at most, 3.2e-4 near the ends); exact samples leave the spline's own error.
    INFO("worst velocity error " << worst << " m/s, within 20 ms of an end " << worst_end << " m/s");
    CHECK(worst_end < (f.mm ? 2 * 1e-6 / h : 1e-6));
    CHECK(worst < (f.mm ? 2 * 1e-6 / h : 1e-5));
  }
}

TEST_CASE("A CSV exported from a segment path reproduces its q_d, qdot_d, qddot_d and its simulation RMSE", "[paths]") {
  const ProblemSetup seg(load_problem(data_path("problems/paper-case1.yaml")));
  const double rmse_seg = nominal_rmse(seg);
  TempDir tmp;
  struct Variant {
    const char* name;
    int stride;
    bool derivatives;
    double tol_q, tol_qd, tol_qdd_rms;  // [rad], [rad/s], fraction of the RMS of qddot_d
  };
  // With velocities and accelerations the samples are reproduced to rounding. Positions alone (1 ms): the
  // spline's slope and curvature differ from the exact ones only near the acceleration jumps of the bang-bang
  // profile (the paths have 6), which the spline cannot follow within one sample: measured 0.019 rad/s at most
  // (of a peak qdot_d near 7 rad/s) and 4.6 % RMS in qddot_d.
  for (const Variant& v :
       {Variant{"pva", 1, true, 1e-12, 1e-9, 1e-9}, Variant{"positions", 1, false, 1e-12, 0.03, 0.08}}) {
    const std::string csv =
        tmp.write(std::string(v.name) + ".csv", export_csv(seg.trajectory, v.stride, v.derivatives));
    const std::string prob = tmp.write(std::string(v.name) + ".yaml",
                                       case1_with_trajectory(fmt::format("  file: {}\n  space: cartesian\n", csv)));
    const ProblemSetup tab(load_problem(prob));
    INFO(v.name);
    REQUIRE(tab.trajectory.size() == seg.trajectory.size());
    double max_q = 0, max_qd = 0, sum_dd = 0, sum_ref = 0;
    for (std::size_t k = 1; k + 1 < seg.trajectory.size(); ++k) {  // interior samples
      const TrajectorySample &a = seg.trajectory[k], &b = tab.trajectory[k];
      max_q = std::max(max_q, (a.q - b.q).cwiseAbs().maxCoeff());
      max_qd = std::max(max_qd, (a.qdot - b.qdot).cwiseAbs().maxCoeff());
      sum_dd += (a.qddot - b.qddot).squaredNorm();
      sum_ref += a.qddot.squaredNorm();
    }
    const double dd_rel = std::sqrt(sum_dd / sum_ref);
    INFO("max |dq| " << max_q << " rad, max |dqdot| " << max_qd << " rad/s, RMS qddot error " << dd_rel
                     << " of RMS qddot");
    CHECK(max_q < v.tol_q);
    CHECK(max_qd < v.tol_qd);
    CHECK(dd_rel < v.tol_qdd_rms);
    const double rmse_tab = nominal_rmse(tab);
    INFO("RMSE segments " << rmse_seg << " m, CSV " << rmse_tab << " m");
    CHECK(std::abs(rmse_tab / rmse_seg - 1.0) < 0.01);
  }
}

TEST_CASE("A joint-space CSV gives the Cartesian path by forward kinematics, consistent with the segment path",
          "[paths]") {
  const ProblemSetup seg(load_problem(data_path("problems/paper-case1.yaml")));
  std::string s = "# units: q=deg, v=deg/s, a=deg/s^2, t=ms\nt;q1;q2;q3;dq1;dq2;dq3;ddq1;ddq2;ddq3\n";
  constexpr double kDeg = 180.0 / M_PI;
  for (std::size_t k = 0; k < seg.trajectory.size(); ++k) {
    const TrajectorySample& p = seg.trajectory[k];
    s += fmt::format("{:.17g};{:.17g};{:.17g};{:.17g};{:.17g};{:.17g};{:.17g};{:.17g};{:.17g};{:.17g}\n",
                     1e3 * static_cast<double>(k) * 1e-3, kDeg * p.q[0], kDeg * p.q[1], kDeg * p.q[2], kDeg * p.qdot[0],
                     kDeg * p.qdot[1], kDeg * p.qdot[2], kDeg * p.qddot[0], kDeg * p.qddot[1], kDeg * p.qddot[2]);
  }
  TempDir tmp;
  const std::string csv = tmp.write("joint.csv", s);
  const ProblemSetup tab(
      load_problem(tmp.write("joint.yaml", case1_with_trajectory(fmt::format("  file: {}\n  space: joint\n", csv)))));
  REQUIRE(tab.trajectory.size() == seg.trajectory.size());
  double max_x = 0, max_xd = 0, max_xdd = 0;
  for (std::size_t k = 1; k + 1 < seg.trajectory.size(); ++k) {
    max_x = std::max(max_x, (seg.trajectory[k].x - tab.trajectory[k].x).norm());
    max_xd = std::max(max_xd, (seg.trajectory[k].xdot - tab.trajectory[k].xdot).norm());
    max_xdd = std::max(max_xdd, (seg.trajectory[k].xddot - tab.trajectory[k].xddot).norm());
  }
  INFO("max |dx| " << max_x << " m, |dxdot| " << max_xd << " m/s, |dxddot| " << max_xdd << " m/s^2");
  CHECK(max_x < 1e-9);
  CHECK(max_xd < 1e-7);
  CHECK(max_xdd < 1e-5);
}

TEST_CASE("Trajectory CSV variants (BOM, quotes, header units, separators, case) read the same as the plain file",
          "[paths]") {
  const std::string plain = "t,x,y,z\n0,0,0,-0.37\n0.1,0.01,0,-0.37\n0.2,0.02,0.001,-0.375\n0.3,0.02,0.002,-0.38\n";
  const TabulatedPath ref = parse_trajectory_csv(plain, "plain.csv", "cartesian");
  const std::vector<std::string> variants = {
      "\xEF\xBB\xBFt,x,y,z\n0,0,0,-0.37\n0.1,0.01,0,-0.37\n0.2,0.02,0.001,-0.375\n0.3,0.02,0.002,-0.38\n",
      "\"T\";\"X\";\"Y\";\"Z\"\n0;0;0;-0.37\n0.1;0.01;0;-0.37\n0.2;0.02;0.001;-0.375\n0.3;0.02;0.002;-0.38\n",
      "t[ms]\tx[mm]\ty (mm)\tz[m]\n0\t0\t0\t-0.37\n100\t10\t0\t-0.37\n200\t20\t1\t-0.375\n300\t20\t2\t-0.38\n",
      "# units: t=ms, x=mm\n# a "
      "comment\nextra,z,y,x,t\n1,-370,0,0,0\n2,-370,0,10,100\n3,-375,1,20,200\n4,-380,2,20,300\n",
  };
  for (const std::string& v : variants) {
    const TabulatedPath tp = parse_trajectory_csv(v, "v.csv", "cartesian");
    INFO(v);
    REQUIRE(tp.t.size() == ref.t.size());
    for (std::size_t i = 0; i < ref.t.size(); ++i) {
      CHECK(std::abs(tp.t[i] - ref.t[i]) < 1e-12);
      CHECK((tp.p[i] - ref.p[i]).norm() < 1e-12);
    }
  }
}

TEST_CASE("Velocity and acceleration columns are in the file's position unit per its time unit unless stated",
          "[paths]") {
  // t in ms, x in mm: vx in mm/ms = m/s, ax in mm/ms^2 = 1000 m/s^2; with `v=mm/s, a=mm/s^2` as stated.
  const std::string rows = "0,0,0,-370,1,0,0,0.002,0,0\n1,1,0,-370,1,0,0,0.002,0,0\n";
  const TabulatedPath per_file =
      parse_trajectory_csv("# units: t=ms, x=mm\nt,x,y,z,vx,vy,vz,ax,ay,az\n" + rows, "a.csv", "cartesian");
  REQUIRE(per_file.v.size() == 2);
  CHECK(per_file.v[0].x() == Approx(1.0));       // 1 mm/ms = 1 m/s
  CHECK(per_file.a[0].x() == Approx(2.0));       // 0.002 mm/ms^2 = 2 m/s^2
  const TabulatedPath stated = parse_trajectory_csv(
      "# units: t=ms, x=mm, v=mm/s, a=mm/s^2\nt,x,y,z,vx,vy,vz,ax,ay,az\n" + rows, "b.csv", "cartesian");
  CHECK(stated.v[0].x() == Approx(1e-3));
  CHECK(stated.a[0].x() == Approx(2e-6));
  const TabulatedPath header =
      parse_trajectory_csv("t[ms],x[mm],y[mm],z[mm],vx[m/s],vy,vz,ax,ay,az\n" + rows, "c.csv", "cartesian");
  CHECK(header.v[0].x() == Approx(1.0));         // stated in its cell
  CHECK(header.a[0].x() == Approx(2.0));         // mm/ms^2 from the positions' and time's header units
}

TEST_CASE("A bad trajectory CSV exits 2 with one line naming the file, the line and the column", "[paths][cli]") {
  TempDir tmp;
  struct Case {
    const char* name;
    std::string csv;
    std::vector<std::string> expect;
  };
  const std::string head = "t,x,y,z\n0,0,0,-0.37\n0.1,0.01,0,-0.37\n";
  const std::vector<Case> cases = {
      {"unreachable",
       head + "0.2,0.5,0,-0.37\n0.3,0.02,0,-0.37\n0.4,0.02,0,-0.37\n",
       {"unreachable.csv line", "unreachable"}},
      {"nan", head + "0.2,nan,0,-0.37\n0.3,0.02,0,-0.37\n", {"nan.csv:4:", "column x", "finite"}},
      {"text", head + "0.2,abc,0,-0.37\n0.3,0.02,0,-0.37\n", {"text.csv:4:", "column x", "'abc'"}},
      {"time", head + "0.1,0.02,0,-0.37\n0.3,0.02,0,-0.37\n", {"time.csv:4:", "column t", "strictly increasing"}},
      {"few", head, {"few.csv:", "2 row(s)", "at least 4"}},
      {"missing", "t,x,y\n0,0,0\n", {"missing.csv:1:", "missing column 'z'", "the header has t, x, y"}},
      {"fields", head + "0.2,0.02,0\n0.3,0.02,0,-0.37\n", {"fields.csv:4:", "3 field(s)"}},
      {"unit", "t[h],x,y,z\n0,0,0,-0.37\n", {"unit.csv:1:", "column t", "unit 'h'", "s, ms"}},
      {"units-line", "# units: x=inch\nt,x,y,z\n0,0,0,-0.37\n", {"units-line.csv:1:", "x=inch", "m, mm"}},
      {"moving-end", head + "0.2,0.02,0,-0.37\n0.3,0.05,0,-0.37\n", {"hold_end", "moving-end.csv line 5", "at rest"}},
  };
  for (const Case& c : cases) {
    const std::string csv = tmp.write(std::string(c.name) + ".csv", c.csv);
    const std::string hold = std::string(c.name) == "moving-end" ? "  hold_end: 0.1\n" : "";
    const std::string prob =
        tmp.write(std::string(c.name) + ".yaml", case1_with_trajectory(fmt::format("  file: {}\n{}", csv, hold)));
    const std::string out = tmp.file(std::string(c.name) + "-out");
    const auto r = run_cli({"simulate", prob, "--out", out});
    INFO(c.name << "\n" << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    for (const auto& e : c.expect) CHECK_THAT(r.err, Contains(e));
    CHECK_FALSE(std::filesystem::exists(out));
  }
  // A folder, and a device that never ends a line (no hang, no memory blow-up).
  for (const std::string& f : {tmp.path(), std::string("/dev/zero")}) {
    const std::string prob = tmp.write("dev.yaml", case1_with_trajectory(fmt::format("  file: {}\n", f)));
    const auto r = run_cli({"simulate", prob});
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Contains(f == "/dev/zero" ? "the line is longer than 65536 bytes" : "is a folder"));
  }
}

TEST_CASE("A blended path keeps moving through its corners and respects v_max and a_max on the whole acceleration",
          "[paths]") {
  const DeltaModel model(load_problem(data_path("problems/paper-case1.yaml")).robot);
  TrajectorySpec spec;
  spec.start = Vec3(-0.1, 0.0, -0.42);
  spec.v_max = 2.0;
  spec.a_max = 20.0;
  spec.hold_end = 0.0;
  spec.blend_radius = 0.01;
  for (const Vec3& p :
       {Vec3(-0.1, 0.0, -0.395), Vec3(0.1, 0.0, -0.395), Vec3(0.1, 0.05, -0.42), Vec3(0.0, 0.05, -0.43)}) {
    SegmentSpec s;
    s.to = p;
    spec.segments.push_back(s);
  }
  const Trajectory tr(model, spec, 1e-3);
  const std::size_t n = tr.size();
  REQUIRE(n > 100);
  double max_a = 0, max_v = 0, min_inner_v = 1e9;
  for (std::size_t k = 0; k < n; ++k) {
    max_a = std::max(max_a, tr[k].xddot.norm());
    max_v = std::max(max_v, tr[k].xdot.norm());
    if (k > 0 && k + 1 < n) min_inner_v = std::min(min_inner_v, tr[k].xdot.norm());
  }
  INFO("max |xddot| " << max_a << " m/s^2, max |xdot| " << max_v << " m/s, min inner |xdot| " << min_inner_v << " m/s");
  CHECK(max_a <= spec.a_max * (1 + 1e-9));
  CHECK(max_a > 0.9 * spec.a_max);  // time-optimal: the bound is used
  CHECK(max_v <= spec.v_max * (1 + 1e-9));
  CHECK(min_inner_v > 0.0);  // no stop inside the path
  // At rest at both ends and through the waypoints' neighbourhood: the path passes within the blend of each corner.
  // The motion ends within one period after the last sample (hold_end 0): at most a_max T from rest there.
  CHECK(tr[0].xdot.norm() == 0.0);
  CHECK(tr[n - 1].xdot.norm() <= spec.a_max * 1e-3 * (1 + 1e-9));
  CHECK((tr[n - 1].x - spec.segments.back().to).norm() <= 0.5 * spec.a_max * 1e-6 * (1 + 1e-9));
  // xdot and xddot are the derivatives of x (central differences of the continuous-time path).
  double worst_v = 0, worst_a = 0;
  const double h = 1e-6;
  for (std::size_t k = 5; k + 5 < n; k += 7) {
    const double t = static_cast<double>(k) * 1e-3;
    Vec3 x, xd, xdd, xp, xdp, xddp, xm, xdm, xddm;
    tr.cartesian(t, x, xd, xdd);
    tr.cartesian(t + h, xp, xdp, xddp);
    tr.cartesian(t - h, xm, xdm, xddm);
    worst_v = std::max(worst_v, ((xp - xm) / (2 * h) - xd).norm());
    // The acceleration jumps where a cell or an arc begins: compare only where it is continuous across [t - h, t + h].
    if ((xddp - xddm).norm() < 1e-3) worst_a = std::max(worst_a, ((xdp - xdm) / (2 * h) - xdd).norm());
  }
  INFO("finite differences: velocity " << worst_v << " m/s, acceleration " << worst_a << " m/s^2");
  CHECK(worst_v < 1e-6);
  CHECK(worst_a < 1e-3);
  // Centripetal bound on the arcs: through a corner the speed is at most sqrt(a_max R).
  // The path is shorter than the one through the sharp corners by 2 R tan(theta/2) - R theta per 90 deg corner.
  const double sharp = 0.025 + 0.2 + std::hypot(0.05, 0.025) + std::hypot(0.1, 0.01);
  CHECK(tr.path_length() < sharp);
  CHECK(tr.path_length() > sharp - 4 * 0.01 * (2 - M_PI / 2));
}

TEST_CASE("Blended corners too tight for the radius, a reversal or a non-line segment are refused naming the segment",
          "[paths]") {
  const DeltaModel model(load_problem(data_path("problems/paper-case1.yaml")).robot);
  TrajectorySpec spec;
  spec.start = Vec3(0, 0, -0.42);
  spec.blend_radius = 0.02;
  SegmentSpec a, b;
  a.to = Vec3(0, 0, -0.40);  // 20 mm up: half of it (10 mm) is too short for a 20 mm arc at 90 deg
  b.to = Vec3(0.1, 0, -0.40);
  spec.segments = {a, b};
  CHECK_THROWS_WITH(Trajectory(model, spec, 1e-3), Contains("trajectory.segments[0].to: corner with segments[1]") &&
                                                       Contains("radius of at most 0.01 m"));
  spec.blend_radius = 0.005;
  CHECK_NOTHROW(Trajectory(model, spec, 1e-3));
  SegmentSpec back;
  back.to = Vec3(0, 0, -0.40);  // straight back along b
  spec.segments = {a, b, back};
  CHECK_THROWS_WITH(Trajectory(model, spec, 1e-3), Contains("segments[1].to") && Contains("reverses"));
  spec.segments[1].dwell = 0.1;  // a dwell stops there: no blend needed
  CHECK_NOTHROW(Trajectory(model, spec, 1e-3));
  SegmentSpec arc;
  arc.type = SegmentType::semi_ellipse;
  arc.to = Vec3(0.05, 0, -0.40);
  arc.height = 0.01;
  spec.segments = {a, arc};
  CHECK_THROWS_WITH(Trajectory(model, spec, 1e-3), Contains("segments[1].type") && Contains("line segments"));
}

TEST_CASE("robot: from another problem file takes its robot, with overrides, and cycles and missing files are refused",
          "[paths][io]") {
  TempDir tmp;
  const Problem base = load_problem(data_path("problems/paper-case1.yaml"));
  const std::string text = deltatune::test::read_text(data_path("problems/paper-case1.yaml"));
  const std::size_t a = text.find("\nrobot:\n"), b = text.find("\ncontrol:");
  REQUIRE(a != std::string::npos);
  REQUIRE(b != std::string::npos);
  auto with_robot = [&](const std::string& robot) { return text.substr(0, a + 1) + robot + text.substr(b); };
  // The same robot by reference: every parameter equal.
  const Problem same = load_problem(
      tmp.write("same.yaml", with_robot(fmt::format("robot: {{from: {}}}\n", data_path("problems/paper-case1.yaml")))));
  CHECK(same.robot.upper_arm_length == base.robot.upper_arm_length);
  CHECK(same.robot.forearm_length == base.robot.forearm_length);
  CHECK(same.robot.plate_mass == base.robot.plate_mass);
  CHECK(same.robot.motor_inertia == base.robot.motor_inertia);
  CHECK(same.robot.gear_ratio == base.robot.gear_ratio);
  CHECK(same.robot.forearm_split == base.robot.forearm_split);
  // Relative to the including file, with an override; chained once more.
  std::filesystem::create_directories(tmp.file("sub"));
  std::filesystem::copy_file(data_path("problems/paper-case1.yaml"), tmp.file("sub/base.yaml"));
  tmp.write("sub/mid.yaml", "robot: {from: base.yaml, payload: 0.05}\n");
  const Problem over =
      load_problem(tmp.write("over.yaml", with_robot("robot:\n  from: sub/mid.yaml\n  plate_mass: 0.05\n")));
  CHECK(over.robot.payload == 0.05);
  CHECK(over.robot.plate_mass == 0.05);
  CHECK(over.robot.base_radius == base.robot.base_radius);
  // A cycle, a missing file, an unknown key beside from.
  tmp.write("c1.yaml", "robot: {from: c2.yaml}\n");
  tmp.write("c2.yaml", "robot: {from: c1.yaml}\n");
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"robot: {from: c1.yaml}\n", "include cycle"},
      {"robot: {from: nowhere.yaml}\n", "no file at"},
      {"robot: {from: sub}\n", "is a folder"},
      {fmt::format("robot: {{from: {}, wheels: 4}}\n", data_path("problems/paper-case1.yaml")),
       "robot.wheels: unknown key"},
  };
  for (const auto& [robot, msg] : bad) {
    const auto r = run_cli({"simulate", tmp.write("bad.yaml", with_robot(robot))});
    INFO(robot << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Contains(msg));
  }
}

TEST_CASE("A path the nominal model cannot follow under the torque limit is refused, unless torque_check is off",
          "[paths][io]") {
  TempDir tmp;
  const std::string text = deltatune::test::read_text(data_path("problems/paper-case1.yaml"));
  // Case 1's path at a_max 15 m/s^2 needs well under the limit; at 150 m/s^2 the nominal model needs 3.75 N m.
  const std::string fast = deltatune::test::replace_once(text, "a_max: 15.0 ", "a_max: 150.0 ");
  const auto r = run_cli({"simulate", tmp.write("fast.yaml", fast)});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK_THAT(r.err,
             Contains("the nominal model needs") && Contains("above plant.torque_limit 3.4 N m") && Contains("joint"));
  const std::string off =
      deltatune::test::replace_once(fast, "  max_condition: 10\n", "  max_condition: 10\n  torque_check: false\n");
  CHECK_NOTHROW(ProblemSetup{load_problem(tmp.write("off.yaml", off))});
}

TEST_CASE("Trajectories too long or too coarse for the memory or the period are refused before allocating",
          "[paths][io][cli]") {
  TempDir tmp;
  const std::string text = deltatune::test::read_text(data_path("problems/paper-case1.yaml"));
  struct Case {
    std::string from, to, expect;
  };
  const std::vector<Case> cases = {
      {"hold_end: 0.2 ", "hold_end: 1e5 ", "more than the limit of 1000000"},
      {"v_max: 7.5 ", "v_max: 1e-9 ", "more than the limit"},
      {"a_max: 15.0 ", "a_max: 4.9e-324 ", "more than the limit"},
      {"start: [0.0, 0.0, -0.37]", "start: [1e12, 0.0, -0.37]", "more than the limit"},
      {"period: 0.001 ", "period: 10 ", "control.period: 10 s leaves 1 sample(s)"},
  };
  for (const Case& c : cases) {
    const auto r = run_cli({"simulate", tmp.write("p.yaml", deltatune::test::replace_once(text, c.from, c.to))});
    INFO(c.to << "\n" << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Contains(c.expect));
  }
}

TEST_CASE("A path of 20000 segments loads and simulates (pieces are found by binary search)", "[paths]") {
  const DeltaModel model(load_problem(data_path("problems/paper-case1.yaml")).robot);
  TrajectorySpec spec;
  spec.start = Vec3(0, 0, -0.40);
  spec.a_max = 15.0;
  spec.hold_end = 0.0;
  for (int i = 0; i < 20000; ++i) {
    SegmentSpec s;
    s.to = Vec3(i % 2 ? 0.0 : 1e-4, 0, -0.40);
    spec.segments.push_back(s);
  }
  const Trajectory tr(model, spec, 1e-3);
  // Each 0.1 mm segment lasts 2 sqrt(L / a) = 5.16 ms: 20000 of them 103 s.
  CHECK(tr.duration() == Approx(20000 * 2 * std::sqrt(1e-4 / 15.0)).epsilon(1e-3));
  CHECK(std::abs(tr[tr.size() / 2].x.z() + 0.40) < 1e-12);
}
