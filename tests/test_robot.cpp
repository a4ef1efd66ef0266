// Delta model against independent truth (docs/design.md §3-4): the defining geometry, finite differences of
// FK and of J, the physics of energy, and the structural property (P3). Every tolerance states its reason.

#include <deltatune/robot/delta_model.hpp>
#include <deltatune/robot/sincos.hpp>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <functional>
#include <random>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using Catch::Matchers::Contains;

namespace {

const Vec3 kEz(0, 0, 1);

// The robot of problems/paper-case1.yaml: DeltaParams' defaults (test_io checks that the file loads to these).
DeltaParams default_robot() { return DeltaParams{}; }

// Table 1 read literally (docs/design.md §4): a different geometry so that symmetric coincidences of the default cannot
// hide a mix-up of R, r, L_A and L_B; also a non-zero payload and an explicit arm inertia.
DeltaParams literal_robot() {
  DeltaParams p;
  p.upper_arm_length = 0.380;
  p.forearm_length = 0.205;
  p.payload = 0.030;
  p.upper_arm_inertia = 0.006;
  return p;
}

// Elbow E_i from the definition of docs/design.md §3, written out here rather than taken from the library.
Vec3 elbow(const DeltaParams& p, int i, double qi) {
  const double phi = i * 2.0 * M_PI / 3.0;
  const Vec3 u(std::cos(phi), std::sin(phi), 0.0);
  return p.base_radius * u + p.upper_arm_length * (std::cos(qi) * u - std::sin(qi) * kEz);
}
Vec3 radial(int i) {
  const double phi = i * 2.0 * M_PI / 3.0;
  return Vec3(std::cos(phi), std::sin(phi), 0.0);
}

Vec3 fk(const DeltaModel& m, const Vec3& q) {
  Vec3 x;
  REQUIRE(forward_kinematics(m, q, x) == KinStatus::ok);
  return x;
}

// Five-point central difference f'(0) ~ (8 (f(h) - f(-h)) - (f(2h) - f(-2h))) / (12 h): truncation error
// h^4 |f^(5)| / 30, rounding ~ 1.5 eps |f| / h. Fourth order, because near the literal robot's singular band the
// third derivatives of J reach ~1e5 and a plain central difference would leave truncation errors of ~1e-8.
template <class F>
auto five_point(F f, double h) -> decltype(f(0.0)) {
  using R = decltype(f(0.0));
  return R((8.0 * (f(h) - f(-h)) - (f(2 * h) - f(-2 * h))) / (12.0 * h));
}

// Random well-conditioned states (q, qdot): x uniform in a box, q = IK(x), cond J <= 10, |qdot_i| <= 3 rad/s.
struct State {
  Vec3 q, qdot;
};
std::vector<State> random_states(const DeltaModel& m, int n, unsigned seed, double z_lo, double z_hi) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uxy(-0.1, 0.1), uz(z_lo, z_hi), uv(-3.0, 3.0);
  std::vector<State> out;
  DeltaData d;
  while (static_cast<int>(out.size()) < n) {
    const Vec3 x(uxy(rng), uxy(rng), uz(rng));
    Vec3 q;
    if (inverse_kinematics(m, x, q) != KinStatus::ok) continue;
    if (compute_kinematics(m, d, q, Vec3::Zero()) != KinStatus::ok || condition_number(d.J) > 10.0) continue;
    out.push_back({q, Vec3(uv(rng), uv(rng), uv(rng))});
  }
  return out;
}

// Both robots, with a z band where each is reachable and away from its singularity band.
struct RobotCase {
  const char* name;
  DeltaParams params;
  double z_lo, z_hi;
};
std::vector<RobotCase> robot_cases() {
  return {{"default (swapped Table 1)", default_robot(), -0.48, -0.22},
          {"literal Table 1 with payload", literal_robot(), -0.50, -0.42}};
}

}  // namespace

TEST_CASE("The test helper compare_matrices rejects size mismatches, empty matrices and NaN", "[robot][helpers]") {
  using deltatune::test::compare_matrices;
  const Mat3 A = Mat3::Identity();
  CHECK(compare_matrices(A, A, 0.0).ok);
  CHECK(compare_matrices(Mat3(A + 1e-10 * Mat3::Ones()), A, 1e-9).ok);
  CHECK_FALSE(compare_matrices(Mat3(A + 1e-8 * Mat3::Ones()), A, 1e-9).ok);
  CHECK(compare_matrices(Mat3(2.0 * A), A, 0.0, 1.0).ok);  // |2 - 1| <= 1 x max|expected|
  CHECK_FALSE(compare_matrices(Vec3(1, 0, 0), A, 1.0).ok);
  CHECK_FALSE(compare_matrices(Eigen::VectorXd(), Eigen::VectorXd(), 1.0).ok);
  CHECK_THAT(compare_matrices(Eigen::MatrixXd(), Eigen::MatrixXd(), 1.0).message, Contains("empty"));
  Mat3 N = A;
  N(1, 2) = std::numeric_limits<double>::quiet_NaN();
  CHECK_FALSE(compare_matrices(N, A, 1e300).ok);
  CHECK_FALSE(compare_matrices(A, N, 1e300).ok);
}

TEST_CASE("FK(IK(x)) returns x over a workspace grid of the default robot", "[robot]") {
  const DeltaParams p = default_robot();
  const DeltaModel m(p);
  int n = 0;
  double worst = 0.0, worst_closure = 0.0;
  for (int ix = 0; ix < 9; ++ix)
    for (int iy = 0; iy < 9; ++iy)
      for (int iz = 0; iz < 9; ++iz) {
        const Vec3 x(-0.1 + 0.025 * ix, -0.1 + 0.025 * iy, -0.48 + 0.0325 * iz);
        Vec3 q;
        INFO("x = " << x.transpose());
        // The whole grid is inside the workspace of the default robot (cond J <= 2.8 there).
        REQUIRE(inverse_kinematics(m, x, q) == KinStatus::ok);
        REQUIRE(q.allFinite());
        worst = std::max(worst, (fk(m, q) - x).norm());
        // Closure |P_i - E_i| = L_B from the definition, independently of FK.
        for (int i = 0; i < 3; ++i)
          worst_closure = std::max(
              worst_closure, std::abs((x + p.plate_radius * radial(i) - elbow(p, i, q[i])).norm() - p.forearm_length));
        ++n;
      }
  INFO(n << " points, worst |FK(IK(x)) - x| = " << worst << " m, worst closure error " << worst_closure << " m");
  // 1e-12 m: both maps are closed-form in doubles on lengths of ~0.5 m (eps ~ 1e-16 m), amplified at most by
  // cond J < 3 and a few sqrt/acos steps away from their branch points; 1e-12 m leaves a margin of 1000.
  CHECK(worst < 1e-12);
  CHECK(worst_closure < 1e-12);
}

TEST_CASE("IK picks the elbow-out branch among the two closure solutions", "[robot]") {
  // Independent truth: scan q_i over a full turn for every root of f(q) = |P_i - E_i(q)|^2 - L_B^2 and check that
  // the IK angle is the root with the largest radial elbow coordinate R + L_A cos q (docs/design.md §3).
  const DeltaParams p = default_robot();
  const DeltaModel m(p);
  for (const Vec3& x : {Vec3(0, 0, -0.37), Vec3(0.08, -0.05, -0.30), Vec3(-0.09, 0.07, -0.45)}) {
    Vec3 q;
    REQUIRE(inverse_kinematics(m, x, q) == KinStatus::ok);
    for (int i = 0; i < 3; ++i) {
      const Vec3 P = x + p.plate_radius * radial(i);
      auto f = [&](double a) { return (P - elbow(p, i, a)).squaredNorm() - p.forearm_length * p.forearm_length; };
      std::vector<double> roots;
      const int N = 3600;
      for (int k = 0; k < N; ++k) {
        double a = -M_PI + 2 * M_PI * k / N, b = -M_PI + 2 * M_PI * (k + 1) / N;
        if (f(a) * f(b) > 0) continue;
        for (int it = 0; it < 100; ++it) {
          const double c = 0.5 * (a + b);
          (f(a) * f(c) <= 0 ? b : a) = c;
        }
        roots.push_back(0.5 * (a + b));
      }
      INFO("x = " << x.transpose() << ", arm " << i << ", IK q = " << q[i]);
      REQUIRE(roots.size() == 2);  // a generic reachable point has exactly two elbow positions per arm
      const double best = std::cos(roots[0]) > std::cos(roots[1]) ? roots[0] : roots[1];
      // 1e-9 rad: bisection to 2pi/3600/2^100 is exact to rounding; f's roots are simple here (serial index ~1).
      CHECK(std::abs(std::remainder(q[i] - best, 2 * M_PI)) < 1e-9);
    }
  }
}

TEST_CASE("J equals central finite differences of FK", "[robot]") {
  for (const auto& rc : robot_cases()) {
    SECTION(rc.name) {
      const DeltaModel m(rc.params);
      DeltaData d;
      for (const State& s : random_states(m, 40, 11, rc.z_lo, rc.z_hi)) {
        REQUIRE(compute_kinematics(m, d, s.q, s.qdot) == KinStatus::ok);
        const double h = 1e-5;  // rad
        Mat3 J_fd;
        for (int j = 0; j < 3; ++j)
          J_fd.col(j) = five_point([&](double t) { return fk(m, s.q + t * Vec3::Unit(j)); }, h);
        INFO("q = " << s.q.transpose());
        // 1e-9 m/rad on entries ~0.1-1: rounding 1.5 eps |x| / h ~ 1e-11, truncation h^4 |x^(5)| / 30 < 1e-12.
        CHECK_MATRIX_NEAR(d.J, J_fd, 1e-9);
        // xdot = J qdot against a difference of FK along qdot (same reasons, times |qdot| <= 5.2 rad/s).
        const Vec3 xdot_fd = five_point([&](double t) { return fk(m, s.q + t * s.qdot); }, h);
        CHECK_MATRIX_NEAR(d.xdot, xdot_fd, 1e-8);
      }
    }
  }
}

TEST_CASE("Jdot equals the finite difference of J along qdot", "[robot]") {
  for (const auto& rc : robot_cases()) {
    SECTION(rc.name) {
      const DeltaModel m(rc.params);
      DeltaData d, dp;
      for (const State& s : random_states(m, 40, 12, rc.z_lo, rc.z_hi)) {
        const double h = 1e-5;  // s: J(q(t)) with q(t) = q + t qdot
        REQUIRE(compute_kinematics(m, d, s.q, s.qdot) == KinStatus::ok);
        const Mat3 Jdot_fd = five_point(
            [&](double t) {
              REQUIRE(compute_kinematics(m, dp, s.q + t * s.qdot, s.qdot) == KinStatus::ok);
              return Mat3(dp.J);
            },
            h);
        INFO("q = " << s.q.transpose() << ", qdot = " << s.qdot.transpose());
        // 1e-8 m/(rad s) + 1e-9 relative: J carries a rounding error ~ eps cond(A) |J| ~ 1e-15, over h ~ 1e-10;
        // truncation h^4 |d^5 J/dt^5| / 30 ~ 1e-10 where the literal robot's J varies fastest. |Jdot| is 1-30
        // here, so a wrong term would show at >= 1e-2.
        CHECK_MATRIX_NEAR(d.Jdot, Jdot_fd, 1e-8, 1e-9);
      }
    }
  }
}

TEST_CASE("Mdot - 2C is skew-symmetric (P3) with Mdot from finite differences", "[robot]") {
  for (const auto& rc : robot_cases()) {
    SECTION(rc.name) {
      const DeltaModel m(rc.params);
      DeltaData d, dp;
      double largest_N = 0.0;
      for (const State& s : random_states(m, 40, 13, rc.z_lo, rc.z_hi)) {
        const double h = 1e-5;  // s
        REQUIRE(compute_dynamics(m, d, s.q, s.qdot) == KinStatus::ok);
        const Mat3 Mdot = five_point(
            [&](double t) {
              REQUIRE(compute_dynamics(m, dp, s.q + t * s.qdot, s.qdot) == KinStatus::ok);
              return Mat3(dp.M);
            },
            h);
        const Mat3 N = Mdot - 2.0 * d.C;
        largest_N = std::max(largest_N, N.cwiseAbs().maxCoeff());
        INFO("q = " << s.q.transpose() << ", qdot = " << s.qdot.transpose() << "\nC =\n" << d.C);
        // 1e-10 kg m^2/s: rounding of the M difference 1.5 eps |M| / h ~ 1e-12 (|M| < 0.1 kg m^2), truncation
        // h^4 |d^5 M/dt^5| / 30 ~ 1e-11. Entries of C are 1e-2 to 1, so a wrong C breaks this by >= 1e6.
        CHECK_MATRIX_NEAR(N + N.transpose(), Mat3::Zero(), 1e-10);
      }
      // Not a trivial pass: N itself is far from zero, so its symmetric part really is being tested.
      CHECK(largest_N > 1e-3);
    }
  }
}

TEST_CASE("G equals the gradient of potential_energy", "[robot]") {
  for (const auto& rc : robot_cases()) {
    SECTION(rc.name) {
      const DeltaModel m(rc.params);
      DeltaData d, dp;
      for (const State& s : random_states(m, 30, 14, rc.z_lo, rc.z_hi)) {
        REQUIRE(compute_dynamics(m, d, s.q, Vec3::Zero()) == KinStatus::ok);
        const double h = 1e-5;  // rad
        Vec3 G_fd;
        for (int j = 0; j < 3; ++j)
          G_fd[j] = five_point(
              [&](double t) {
                const Vec3 qt = s.q + t * Vec3::Unit(j);
                REQUIRE(compute_dynamics(m, dp, qt, Vec3::Zero()) == KinStatus::ok);
                return potential_energy(m, dp, qt);
              },
              h);
        INFO("q = " << s.q.transpose());
        // 1e-9 N m: rounding 1.5 eps |U| / h ~ 3e-11 (|U| ~ 1 J), truncation h^4 |U^(5)| / 30 ~ 1e-12;
        // |G| ~ 0.2-1 N m.
        CHECK_MATRIX_NEAR(d.G, G_fd, 1e-9);
      }
    }
  }
}

TEST_CASE("Kinetic and potential energy equal the sums over the lumped bodies", "[robot]") {
  // Independent truth from the parameters (docs/design.md §4), not from the model's derived I_b, m_nt, k_b:
  //   T = sum_i 1/2 (I_m r_g^2 + I_arm + (m_c + rho m_fb) L_A^2) qdot_i^2 + 1/2 (m_n + m_payload + 3 (1-rho) m_fb)
  //   |xdot|^2 U = g sum_i [ m_br z(arm centre_i) + (m_c + rho m_fb) z(E_i) ] + g (m_n + m_payload + 3 (1-rho) m_fb)
  //   z(plate)
  // with xdot from a finite difference of FK along qdot and heights from the elbow formula.
  for (const auto& rc : robot_cases()) {
    SECTION(rc.name) {
      const DeltaParams& p = rc.params;
      const DeltaModel m(p);
      DeltaData d;
      const double rho = p.forearm_split, g = p.gravity, LA = p.upper_arm_length;
      const double I_arm = p.upper_arm_inertia.value_or(p.upper_arm_mass * LA * LA / 3.0);
      const double I_joint =
          p.motor_inertia * p.gear_ratio * p.gear_ratio + I_arm + (p.elbow_mass + rho * p.forearm_mass) * LA * LA;
      const double m_plate = p.plate_mass + p.payload + 3.0 * (1.0 - rho) * p.forearm_mass;
      for (const State& s : random_states(m, 20, 15, rc.z_lo, rc.z_hi)) {
        REQUIRE(compute_dynamics(m, d, s.q, s.qdot) == KinStatus::ok);
        const Vec3 xdot = five_point([&](double t) { return fk(m, s.q + t * s.qdot); }, 1e-5);
        const double T = 0.5 * I_joint * s.qdot.squaredNorm() + 0.5 * m_plate * xdot.squaredNorm();
        double U = g * m_plate * d.x.z();
        for (int i = 0; i < 3; ++i) {
          const double zE = elbow(p, i, s.q[i]).z();
          U += g * (p.upper_arm_mass * 0.5 * zE + (p.elbow_mass + rho * p.forearm_mass) * zE);
        }
        INFO("q = " << s.q.transpose() << ", qdot = " << s.qdot.transpose());
        // 1e-11 J: T carries the xdot difference error (~1e-9 m/s x m_plate |xdot| ~ 1e-11); U is exact to
        // rounding (~1e-16 J). Energies here are ~1e-2 to 1 J.
        CHECK(kinetic_energy(d, s.qdot) == Approx(T).margin(1e-11).epsilon(0));
        CHECK(potential_energy(m, d, s.q) == Approx(U).margin(1e-12).epsilon(0));
      }
    }
  }
}

namespace {

// A tiny fixed-step RK4 on the state (q, qdot) with qddot = forward_dynamics(tau = 0). Returns the largest
// |E(t) - E(0)| and fills the range of kinetic energy seen. `drop_coriolis` integrates with C = 0: a deliberately
// wrong model, to show the energy check can fail.
struct EnergyRun {
  double max_drift = 0, ke_min = 1e300, ke_max = 0, max_rel_dM = 0;
  bool stayed_regular = true;
};
EnergyRun integrate_energy(const DeltaModel& m, Vec3 q, Vec3 qd, double duration, double h, bool drop_coriolis) {
  DeltaData d;
  EnergyRun r;
  auto acc = [&](const Vec3& qq, const Vec3& vv) -> Vec3 {
    if (compute_dynamics(m, d, qq, vv) != KinStatus::ok) r.stayed_regular = false;
    if (drop_coriolis) d.C.setZero();
    return forward_dynamics(d, vv, Vec3::Zero());
  };
  auto energy = [&](const Vec3& qq, const Vec3& vv) {
    if (compute_dynamics(m, d, qq, vv) != KinStatus::ok) r.stayed_regular = false;
    return kinetic_energy(d, vv) + potential_energy(m, d, qq);
  };
  const double E0 = energy(q, qd);
  const Mat3 M0 = d.M;
  const int steps = static_cast<int>(std::lround(duration / h));
  for (int k = 0; k < steps && r.stayed_regular; ++k) {
    const Vec3 k1q = qd, k1v = acc(q, qd);
    const Vec3 k2q = qd + 0.5 * h * k1v, k2v = acc(q + 0.5 * h * k1q, k2q);
    const Vec3 k3q = qd + 0.5 * h * k2v, k3v = acc(q + 0.5 * h * k2q, k3q);
    const Vec3 k4q = qd + h * k3v, k4v = acc(q + h * k3q, k4q);
    q += h / 6.0 * (k1q + 2 * k2q + 2 * k3q + k4q);
    qd += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
    const double E = energy(q, qd);
    const double ke = kinetic_energy(d, qd);
    r.max_drift = std::max(r.max_drift, std::abs(E - E0));
    r.ke_min = std::min(r.ke_min, ke);
    r.ke_max = std::max(r.ke_max, ke);
    r.max_rel_dM = std::max(r.max_rel_dM, (d.M - M0).norm() / M0.norm());
  }
  return r;
}

}  // namespace

TEST_CASE("With tau = 0 and no friction total energy is conserved over 0.5 s", "[robot]") {
  const double h = 1e-4;  // s: RK4 global error ~ h^4 omega^5 T, far below the tolerances for omega < 100 rad/s

  SECTION("no gravity, from near the workspace centre with a small velocity") {
    // Without gravity the plate coasts: kinetic energy alone is conserved while M(q) changes along the motion,
    // which holds only if C is the Coriolis matrix of M. (With gravity, tau = 0 from the workspace centre, the robot
    // falls into a parallel singularity within 0.3 s, so gravity is tested separately about the hanging rest.)
    DeltaParams p = default_robot();
    p.gravity = 0.0;
    const DeltaModel m(p);
    Vec3 q0;
    REQUIRE(inverse_kinematics(m, Vec3(0.01, -0.005, -0.35), q0) == KinStatus::ok);
    const Vec3 qd0(0.6, -0.4, 0.2);
    const EnergyRun r = integrate_energy(m, q0, qd0, 0.5, h, false);
    REQUIRE(r.stayed_regular);
    INFO("drift " << r.max_drift << " J, KE " << r.ke_max << " J, max relative change of M " << r.max_rel_dM);
    REQUIRE(r.max_rel_dM > 0.05);  // the configuration really moves: M changes by more than 5 %
    // 1e-9 x KE: measured drift is at rounding level (~1e-14 relative); integrating with C = 0 drifts by ~1e-2.
    const double tol = 1e-9 * r.ke_max;
    CHECK(r.max_drift < tol);
    const EnergyRun wrong = integrate_energy(m, q0, qd0, 0.5, h, true);
    CHECK(wrong.max_drift > 1e3 * tol);  // the check has teeth: a model without C fails it by orders of magnitude
  }

  SECTION("with gravity, swinging about the hanging rest position") {
    // Near the stable rest with the arms hanging (q_i ~ 1.64 rad, cond J ~ 4.4) the robot swings, trading kinetic
    // for potential energy: this exercises G = dU/dq and C together.
    const DeltaModel m(default_robot());
    const Vec3 q0(1.58, 1.70, 1.64), qd0(0.5, -0.3, 0.2);
    const EnergyRun r = integrate_energy(m, q0, qd0, 0.5, h, false);
    REQUIRE(r.stayed_regular);
    const double exchanged = r.ke_max - r.ke_min;
    INFO("drift " << r.max_drift << " J, kinetic energy range " << r.ke_min << " .. " << r.ke_max << " J");
    REQUIRE(exchanged > 1e-3);  // a real exchange: about 90 % of the kinetic energy goes into potential and back
    // 1e-7 x exchanged energy (~1e-10 J): measured drift is rounding of |E| ~ 0.9 J (~3e-16 J); C = 0 drifts ~7e-5 J.
    const double tol = 1e-7 * exchanged;
    CHECK(r.max_drift < tol);
    const EnergyRun wrong = integrate_energy(m, q0, qd0, 0.5, h, true);
    CHECK(wrong.max_drift > 1e3 * tol);
  }
}

TEST_CASE("inverse_dynamics and forward_dynamics are each other's inverse", "[robot]") {
  for (const auto& rc : robot_cases()) {
    SECTION(rc.name) {
      const DeltaModel m(rc.params);
      DeltaData d;
      std::mt19937 rng(16);
      std::uniform_real_distribution<double> ua(-50.0, 50.0), ut(-3.0, 3.0);
      for (const State& s : random_states(m, 40, 17, rc.z_lo, rc.z_hi)) {
        REQUIRE(compute_dynamics(m, d, s.q, s.qdot) == KinStatus::ok);
        const Vec3 qdd(ua(rng), ua(rng), ua(rng));
        const Vec3 tau = inverse_dynamics(d, s.qdot, qdd);
        // 1e-9 rad/s^2 on |qdd| <= 87: Cholesky solve with cond(M) < 100 loses < 1e-13 relative.
        CHECK_MATRIX_NEAR(forward_dynamics(d, s.qdot, tau), qdd, 1e-9);
        const Vec3 tau2(ut(rng), ut(rng), ut(rng));
        // 1e-12 N m on |tau| <= 5 N m: the same solve, then a matrix product.
        CHECK_MATRIX_NEAR(inverse_dynamics(d, s.qdot, forward_dynamics(d, s.qdot, tau2)), tau2, 1e-12);
        // At rest and without acceleration the torque is exactly the gravity torque (the holding torque).
        CHECK_MATRIX_NEAR(inverse_dynamics(d, Vec3::Zero(), Vec3::Zero()), d.G, 0.0);
      }
    }
  }
}

TEST_CASE("An unreachable point gives KinStatus::unreachable and writes no NaN", "[robot]") {
  const DeltaModel m(default_robot());
  const Vec3 sentinel(7.0, 8.0, 9.0);

  SECTION("IK of a point beyond the arms' reach leaves q untouched") {
    for (const Vec3& x : {Vec3(0, 0, -1.0), Vec3(0.6, 0, -0.3), Vec3(0, 0, 0.8)}) {
      Vec3 q = sentinel;
      INFO("x = " << x.transpose());
      CHECK(inverse_kinematics(m, x, q) == KinStatus::unreachable);
      CHECK(q == sentinel);
    }
  }

  SECTION("FK and the full evaluation of joint angles the forearms cannot close") {
    // With L_B = 0.2 m and all arms horizontal, the sphere centres are sqrt(3) (R - r + L_A) = 0.58 m apart,
    // more than 2 L_B: no plate position exists.
    DeltaParams p = default_robot();
    p.forearm_length = 0.2;
    const DeltaModel short_arms(p);
    Vec3 x = sentinel;
    CHECK(forward_kinematics(short_arms, Vec3::Zero(), x) == KinStatus::unreachable);
    CHECK(x == sentinel);
    // Evaluate one DeltaData first at a valid state, so every member holds a non-zero value, then poison the members
    // with NaN: the failed evaluation must overwrite what it reports, not leave a fresh object's zeros in place.
    DeltaData d;
    REQUIRE(compute_dynamics(m, d, Vec3::Constant(0.6), Vec3(1, 2, 3)) == KinStatus::ok);
    REQUIRE(d.J.norm() > 0.0);
    REQUIRE(d.Jdot.norm() > 0.0);
    REQUIRE(d.xdot.norm() > 0.0);
    REQUIRE(d.C.norm() > 0.0);
    REQUIRE(d.parallel_index > 0.0);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    d.J.setConstant(nan);
    d.Jdot.setConstant(nan);
    d.xdot.setConstant(nan);
    d.M.setConstant(nan);
    d.C.setConstant(nan);
    d.G.setConstant(nan);
    d.parallel_index = d.serial_index = nan;
    CHECK(compute_dynamics(short_arms, d, Vec3::Zero(), Vec3(1, 2, 3)) == KinStatus::unreachable);
    CHECK(d.status == KinStatus::unreachable);
    // What the evaluation promises on failure (delta_model.hpp: "Never NaN: a failed evaluation says why"; the
    // implementation zeroes J, Jdot and xdot, sets M = I_b I, C = 0, G = 0 and both indices to 0).
    CHECK(d.J == Mat3::Zero());
    CHECK(d.Jdot == Mat3::Zero());
    CHECK(d.xdot == Vec3::Zero());
    CHECK(d.M == short_arms.I_b() * Mat3::Identity());
    CHECK(d.C == Mat3::Zero());
    CHECK(d.G == Vec3::Zero());
    CHECK(d.parallel_index == 0.0);
    CHECK(d.serial_index == 0.0);
    // The same through compute_kinematics alone.
    REQUIRE(compute_kinematics(m, d, Vec3::Constant(0.6), Vec3(1, 2, 3)) == KinStatus::ok);
    d.J.setConstant(nan);
    d.Jdot.setConstant(nan);
    d.xdot.setConstant(nan);
    CHECK(compute_kinematics(short_arms, d, Vec3::Zero(), Vec3(1, 2, 3)) == KinStatus::unreachable);
    CHECK(d.status == KinStatus::unreachable);
    CHECK(d.J == Mat3::Zero());
    CHECK(d.Jdot == Mat3::Zero());
    CHECK(d.xdot == Vec3::Zero());
  }

  SECTION("a parallel singularity is reported as a status with finite outputs") {
    // With L_B = 0.3 m the plate reaches the elbows' height when R - r + L_A cos q = L_B (all s_i horizontal,
    // det A = 0). Just below that, the forearms are almost coplanar.
    DeltaParams p = default_robot();
    p.forearm_length = 0.3;
    const DeltaModel flat(p);
    const double q_star = std::acos((p.forearm_length - (p.base_radius - p.plate_radius)) / p.upper_arm_length);
    DeltaData d;
    const KinStatus st = compute_dynamics(flat, d, Vec3::Constant(q_star + 1e-7), Vec3(0.1, 0.2, 0.3));
    INFO("status " << to_string(st) << ", parallel index " << d.parallel_index);
    CHECK(st == KinStatus::parallel_singular);
    CHECK(d.parallel_index < DeltaModel::kParallelSingularTol);
    CHECK(d.J.allFinite());
    CHECK(d.Jdot.allFinite());
    CHECK(d.M.allFinite());
    CHECK(d.C.allFinite());
    CHECK(d.G.allFinite());
  }
}

TEST_CASE("A zero or negative length or mass in DeltaParams is rejected naming the key", "[robot]") {
  struct Bad {
    const char* key;
    std::function<void(DeltaParams&)> set;
  };
  const std::vector<Bad> bad = {
      {"base_radius", [](DeltaParams& p) { p.base_radius = 0.0; }},
      {"plate_radius", [](DeltaParams& p) { p.plate_radius = -0.01; }},
      {"upper_arm_length", [](DeltaParams& p) { p.upper_arm_length = 0.0; }},
      {"upper_arm_length", [](DeltaParams& p) { p.upper_arm_length = -0.205; }},
      {"forearm_length", [](DeltaParams& p) { p.forearm_length = -0.38; }},
      {"forearm_length", [](DeltaParams& p) { p.forearm_length = std::nan(""); }},
      {"plate_mass", [](DeltaParams& p) { p.plate_mass = -0.042; }},
      {"upper_arm_mass", [](DeltaParams& p) { p.upper_arm_mass = -0.098; }},
      {"forearm_mass", [](DeltaParams& p) { p.forearm_mass = -0.028; }},
      {"elbow_mass", [](DeltaParams& p) { p.elbow_mass = -0.015; }},
      {"gear_ratio", [](DeltaParams& p) { p.gear_ratio = 0.0; }},
      {"payload", [](DeltaParams& p) { p.payload = -0.1; }},
  };
  for (const auto& b : bad) {
    DeltaParams p = default_robot();
    b.set(p);
    INFO("key " << b.key);
    std::string err;
    CHECK_FALSE(p.is_valid(&err));
    CHECK_THAT(err, Contains(b.key));
    CHECK_THROWS_WITH(DeltaModel(p), Contains(std::string("robot.") + b.key));
  }
  std::string err;
  CHECK(default_robot().is_valid(&err));
  CHECK(literal_robot().is_valid(&err));
}

TEST_CASE("The hot-loop dynamics terms assemble to the same M and C qdot + G as compute_dynamics", "[robot]") {
  const DeltaModel m(default_robot());
  DeltaParams heavy = default_robot();
  heavy.payload = 0.05;  // same geometry, other masses: one evaluation of the terms serves both models
  heavy.elbow_mass = 0.03;
  const DeltaModel mh(heavy);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  int checked = 0;
  for (int k = 0; k < 300; ++k) {
    const Vec3 x(0.08 * U(rng), 0.08 * U(rng), -0.40 + 0.05 * U(rng));
    Vec3 q;
    if (inverse_kinematics(m, x, q) != KinStatus::ok) continue;
    const Vec3 qd(5 * U(rng), 5 * U(rng), 5 * U(rng));
    DynamicsTerms t;
    REQUIRE(dynamics_terms(m, q, qd, t) == KinStatus::ok);
    for (const DeltaModel* model : {&m, &mh}) {
      DeltaData d;
      REQUIRE(compute_dynamics(*model, d, q, qd) == KinStatus::ok);
      Mat3 M;
      Vec3 h;
      t.assemble(*model, M, h);
      // Both paths evaluate the same closed forms in a different order: agreement to ~1e-12 relative is roundoff.
      CHECK_MATRIX_NEAR(M, d.M, 1e-14, 1e-11);
      CHECK_MATRIX_NEAR(h, Vec3(d.C * qd + d.G), 1e-13, 1e-11);
      CHECK_MATRIX_NEAR(t.x, d.x, 1e-15, 1e-12);
      // torque() is M qddot + h without forming M: the same as inverse_dynamics to roundoff.
      const Vec3 qdd(40 * U(rng), 40 * U(rng), 40 * U(rng));
      CHECK_MATRIX_NEAR(t.torque(*model, qdd), inverse_dynamics(d, qd, qdd), 1e-13, 1e-11);
    }
    ++checked;
  }
  CHECK(checked > 200);
}

TEST_CASE("sin_cos is within 1 ulp of std::sin and std::cos, keeps -0 and passes NaN and inf on", "[robot]") {
  // The kernels are below 1 ulp on [-pi/4, pi/4] and the reduction is exact to ~1e-26 for |n| < 2^13, so against
  // glibc's (correctly rounded in practice) sin and cos the difference is at most one unit in the last place.
  const auto ulp_diff = [](double a, double b) {
    if (a == b) return 0.0;
    return std::abs(a - b) / std::abs(std::nextafter(b, INFINITY) - b);
  };
  std::mt19937_64 rng(11);
  double worst = 0.0;
  for (const double range : {1.0, 4.0, 100.0, 12000.0, 1e6}) {  // the last beyond the reduction limit
    std::uniform_real_distribution<double> U(-range, range);
    for (int k = 0; k < 200000; ++k) {
      const double x = U(rng);
      double s, c;
      sin_cos(x, s, c);
      worst = std::max({worst, ulp_diff(s, std::sin(x)), ulp_diff(c, std::cos(x))});
    }
  }
  CHECK(worst <= 1.0);
  // Next to multiples of pi/2, where the reduced argument is tiny: the result near 0 agrees absolutely (its ulp
  // measures the reduction's last bits, which are good to ~1e-26), the one near +-1 within 1 ulp.
  const auto close = [&](double a, double b) { return std::abs(a - b) < 1e-24 || ulp_diff(a, b) <= 1.0; };
  for (int n = -8; n <= 8; ++n) {
    double x = n * M_PI / 2;
    for (int j = 0; j < 50; ++j, x = std::nextafter(x, 100.0)) {
      double s, c;
      sin_cos(x, s, c);
      CHECK(close(s, std::sin(x)));
      CHECK(close(c, std::cos(x)));
    }
  }
  double s, c;
  sin_cos(-0.0, s, c);
  CHECK((s == 0.0 && std::signbit(s) && c == 1.0));
  sin_cos(1e-30, s, c);
  CHECK((s == 1e-30 && c == 1.0));
  sin_cos(std::numeric_limits<double>::quiet_NaN(), s, c);
  CHECK((std::isnan(s) && std::isnan(c)));
  sin_cos(std::numeric_limits<double>::infinity(), s, c);
  CHECK((std::isnan(s) && std::isnan(c)));
}
