// Controllers (docs/design.md §5): the gain functions (13)-(14), the structure of the four laws, sgn vs sat,
// and the exact unit conversion of gains files to SI joint side.

#include <deltatune/base/name_table.hpp>
#include <deltatune/control/controller.hpp>

#include <cmath>
#include <random>

#include "test_helpers.hpp"

using namespace deltatune;
using Catch::Matchers::Contains;

namespace {

// Gains with round numbers whose clamps do not act between them: K_p(delta_1) = 2 * 0.01^-0.5 = 20.
Gains test_gains() {
  Gains g;
  g.K_p0 = 2.0;
  g.alpha_1 = 0.5;
  g.delta_1 = 0.01;
  g.K_pmin = 5.0;
  g.K_pmax = 30.0;
  g.K_d0 = 0.3;
  g.alpha_2 = 0.6;
  g.delta_2 = 0.05;
  g.K_dmin = 0.2;
  g.K_dmax = 1.5;
  g.lambda = 4.0;
  g.H = 0.7;
  return g;
}

double sgn(double s) { return s > 0 ? 1.0 : (s < 0 ? -1.0 : 0.0); }

// Rounding only: pow, a product and a clamp in doubles (~1e-15 relative).
constexpr double kRel = 1e-13;

}  // namespace

TEST_CASE("K_p (13) is K_p0 delta_1^(alpha_1 - 1) at and below delta_1 and K_p0 |e|^(alpha_1 - 1) above", "[control]") {
  const Gains g = test_gains();
  const double at_delta = 2.0 * std::pow(0.01, -0.5);  // = 20, inside [5, 30]
  CHECK(kp_gain(g, 0.01) == Approx(at_delta).epsilon(kRel));
  CHECK(kp_gain(g, -0.01) == Approx(at_delta).epsilon(kRel));
  // Below delta the gain is constant: max(|e|, delta) = delta (including e = 0, where |e|^(alpha-1) is infinite).
  for (double e : {0.0, 1e-9, 0.003, -0.005, 0.0099999})
    CHECK(kp_gain(g, e) == Approx(at_delta).epsilon(kRel));
  // Above delta it follows the power law, even in sign.
  for (double e : {0.0100001, 0.02, -0.04, 0.1}) {
    INFO("e = " << e);
    CHECK(kp_gain(g, e) == Approx(2.0 * std::pow(std::abs(e), -0.5)).epsilon(kRel));
  }
  // Continuous across delta: one-sided values 1e-9 away differ by ~|dK/de| 1e-9 = 1e-6 at most.
  CHECK(std::abs(kp_gain(g, 0.01 * (1 + 1e-9)) - kp_gain(g, 0.01 * (1 - 1e-9))) < 1e-6);
  // With alpha < 1 the largest gain is at small errors (docs/design.md §5: we implement the formula, not Remark 3).
  CHECK(kp_gain(g, 0.001) > kp_gain(g, 0.05));
}

TEST_CASE("K_p (13) is clamped to K_pmin for large errors and to K_pmax for small ones", "[control]") {
  Gains g = test_gains();
  // 2 |e|^-0.5 < 5 when |e| > 0.16: clamped to K_pmin.
  CHECK(kp_gain(g, 0.5) == g.K_pmin);
  CHECK(kp_gain(g, -3.0) == g.K_pmin);
  CHECK(kp_gain(g, 0.15) == Approx(2.0 * std::pow(0.15, -0.5)).epsilon(kRel));  // just inside: 5.16
  // Lower K_pmax below K_p0 delta^(alpha-1) = 20: small errors get K_pmax.
  g.K_pmax = 15.0;
  CHECK(kp_gain(g, 0.0) == 15.0);
  CHECK(kp_gain(g, 0.01) == 15.0);
  CHECK(kp_gain(g, 0.02) == Approx(2.0 * std::pow(0.02, -0.5)).epsilon(kRel));  // 14.1, below the cap
}

TEST_CASE("K_d (14) has the same shape with K_d0, alpha_2, delta_2 and its own clamps", "[control]") {
  Gains g = test_gains();
  const double at_delta = 0.3 * std::pow(0.05, -0.4);  // 0.99
  CHECK(kd_gain(g, 0.05) == Approx(at_delta).epsilon(kRel));
  CHECK(kd_gain(g, 0.0) == Approx(at_delta).epsilon(kRel));
  CHECK(kd_gain(g, -0.02) == Approx(at_delta).epsilon(kRel));
  CHECK(kd_gain(g, 0.2) == Approx(0.3 * std::pow(0.2, -0.4)).epsilon(kRel));
  CHECK(kd_gain(g, 10.0) == g.K_dmin);  // 0.3 x 10^-0.4 = 0.12 < 0.2
  g.K_dmax = 0.8;
  CHECK(kd_gain(g, 0.0) == 0.8);
  // The p-gain parameters do not leak into K_d and vice versa.
  Gains h = g;
  h.K_p0 = 99;
  h.alpha_1 = 2.0;
  h.delta_1 = 1.0;
  CHECK(kd_gain(h, 0.3) == kd_gain(g, 0.3));
  h = g;
  h.K_d0 = 99;
  h.alpha_2 = 2.0;
  CHECK(kp_gain(h, 0.03) == kp_gain(g, 0.03));
}

TEST_CASE("NPD-SMC torque saturates at K_pmax for large errors", "[control]") {
  // With alpha_1 > 1 the gain K_p0 |e|^(alpha_1 - 1) grows with the error until K_pmax caps it: the torque then
  // grows linearly with slope K_pmax (plus the switching term), no faster.
  Gains g = test_gains();
  g.alpha_1 = 1.5;
  g.K_p0 = 100.0;   // K_p(e) = 100 sqrt|e|: reaches K_pmax = 30 at |e| = 0.09
  g.K_pmin = 1.0;
  const Vec3 zero = Vec3::Zero();
  for (double e : {0.2, 0.5, 1.0, 3.0}) {
    const Vec3 q_tilde(e, -e, 0.5 * e);
    const Vec3 tau = control_torque(ControllerType::npdsmc, g, q_tilde, zero);
    INFO("e = " << e);
    for (int i = 0; i < 3; ++i)
      CHECK(tau[i] == Approx(g.K_pmax * q_tilde[i] + g.H * sgn(g.lambda * q_tilde[i])).epsilon(kRel));
  }
  // Below the cap the power law holds.
  const Vec3 small(0.04, 0, 0);
  CHECK(control_torque(ControllerType::npdsmc, g, small, zero)[0] ==
        Approx(100.0 * std::sqrt(0.04) * 0.04 + g.H).epsilon(kRel));
  // And with the paper's alpha_1 < 1 large errors get K_pmin instead.
  const Gains p = test_gains();
  CHECK(control_torque(ControllerType::npdsmc, p, Vec3(1.0, 0, 0), zero)[0] ==
        Approx(p.K_pmin * 1.0 + p.H).epsilon(kRel));
}

TEST_CASE("sgn switches between -1, 0 and 1 while sat is linear inside the boundary layer", "[control]") {
  Gains g = test_gains();
  g.switching = Switching::sgn;
  CHECK(switching_term(g, 1e-12) == 1.0);
  CHECK(switching_term(g, -1e-12) == -1.0);
  CHECK(switching_term(g, 0.0) == 0.0);
  CHECK(switching_term(g, 50.0) == 1.0);
  g.switching = Switching::sat;
  g.phi = 0.2;
  CHECK(switching_term(g, 0.05) == Approx(0.25).epsilon(kRel));
  CHECK(switching_term(g, -0.1) == Approx(-0.5).epsilon(kRel));
  CHECK(switching_term(g, 0.2) == 1.0);
  CHECK(switching_term(g, 0.7) == 1.0);
  CHECK(switching_term(g, -5.0) == -1.0);
  CHECK(switching_term(g, 0.0) == 0.0);
  // In the controller: inside the layer PD-SMC with sat adds H s / phi, with sgn the full H.
  const Vec3 e(0.001, 0, 0), ed(0.01, 0, 0);  // s = 0.01 + 4 x 0.001 = 0.014
  const double pd = g.K_p0 * 0.001 + g.K_d0 * 0.01;
  CHECK(control_torque(ControllerType::pdsmc, g, e, ed)[0] == Approx(pd + g.H * 0.014 / 0.2).epsilon(kRel));
  g.switching = Switching::sgn;
  CHECK(control_torque(ControllerType::pdsmc, g, e, ed)[0] == Approx(pd + g.H).epsilon(kRel));
}

TEST_CASE("PD, PD-SMC, NPD and NPD-SMC have the structure of docs/design.md §5, joint by joint", "[control]") {
  const Gains g = test_gains();
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> ue(-0.2, 0.2), ued(-2.0, 2.0);
  for (int k = 0; k < 200; ++k) {
    const Vec3 e(ue(rng), ue(rng), ue(rng)), ed(ued(rng), ued(rng), ued(rng));
    const Vec3 pd = control_torque(ControllerType::pd, g, e, ed);
    const Vec3 pdsmc = control_torque(ControllerType::pdsmc, g, e, ed);
    const Vec3 npd = control_torque(ControllerType::npd, g, e, ed);
    const Vec3 npdsmc = control_torque(ControllerType::npdsmc, g, e, ed);
    for (int i = 0; i < 3; ++i) {
      // By hand, per joint, from the formulas (13), (14), (10):
      const double Kp =
          std::clamp(g.K_p0 * std::pow(std::max(std::abs(e[i]), g.delta_1), g.alpha_1 - 1), g.K_pmin, g.K_pmax);
      const double Kd =
          std::clamp(g.K_d0 * std::pow(std::max(std::abs(ed[i]), g.delta_2), g.alpha_2 - 1), g.K_dmin, g.K_dmax);
      const double sw = g.H * sgn(ed[i] + g.lambda * e[i]);
      CHECK(pd[i] == Approx(g.K_p0 * e[i] + g.K_d0 * ed[i]).epsilon(kRel).margin(1e-15));
      CHECK(pdsmc[i] == Approx(g.K_p0 * e[i] + g.K_d0 * ed[i] + sw).epsilon(kRel).margin(1e-15));
      CHECK(npd[i] == Approx(Kp * e[i] + Kd * ed[i]).epsilon(kRel).margin(1e-15));
      CHECK(npdsmc[i] == Approx(Kp * e[i] + Kd * ed[i] + sw).epsilon(kRel).margin(1e-15));
    }
  }
  // NPD and PD do not use H; PD and PD-SMC do not use the clamps or exponents.
  Gains h = g;
  h.H = 50.0;
  h.K_pmin = h.K_pmax = 1000.0;
  h.alpha_1 = 3.0;
  const Vec3 e(0.03, -0.07, 0.11), ed(0.4, 0.1, -0.9);
  CHECK(control_torque(ControllerType::pd, h, e, ed) == control_torque(ControllerType::pd, g, e, ed));
  Gains h2 = g;
  h2.H = 50.0;
  CHECK(control_torque(ControllerType::npd, h2, e, ed) == control_torque(ControllerType::npd, g, e, ed));
  // Joints are independent: changing joint 2's error does not change joints 1 and 3.
  const Vec3 e2(0.03, 0.5, 0.11);
  const Vec3 a = control_torque(ControllerType::npdsmc, g, e, ed),
             b = control_torque(ControllerType::npdsmc, g, e2, ed);
  CHECK(a[0] == b[0]);
  CHECK(a[2] == b[2]);
  CHECK(a[1] != b[1]);
  // Zero error gives zero torque for every law with sgn (sgn(0) = 0).
  for (ControllerType t : {ControllerType::pd, ControllerType::pdsmc, ControllerType::npd, ControllerType::npdsmc})
    CHECK(control_torque(t, g, Vec3::Zero(), Vec3::Zero()) == Vec3::Zero());
}

TEST_CASE("An unknown controller name is rejected listing the valid names", "[control]") {
  CHECK(parse_controller("npdsmc") == ControllerType::npdsmc);
  CHECK(parse_controller("pd") == ControllerType::pd);
  CHECK_THROWS_WITH(parse_controller("smc"), Contains("smc") && Contains("npdsmc") && Contains("pdsmc") &&
                                                 Contains("npd") && Contains("pd"));
  for (ControllerType t : {ControllerType::pd, ControllerType::pdsmc, ControllerType::npd, ControllerType::npdsmc})
    CHECK(parse_controller(to_string(t)) == t);
}

TEST_CASE("Gains::is_valid rejects K_pmin > K_pmax and names the key", "[control]") {
  Gains g = test_gains();
  std::string err;
  CHECK(g.is_valid(&err));
  g.K_pmin = 40.0;
  CHECK_FALSE(g.is_valid(&err));
  CHECK_THAT(err, Contains("K_pmin") && Contains("K_pmax"));
  g = test_gains();
  g.K_dmin = 2.0;
  CHECK_FALSE(g.is_valid(&err));
  CHECK_THAT(err, Contains("K_dmin"));
  g = test_gains();
  g.switching = Switching::sat;
  g.phi = 0.0;
  CHECK_FALSE(g.is_valid(&err));
  CHECK_THAT(err, Contains("boundary_layer"));
  g = test_gains();
  g.lambda = 0.0;
  CHECK_FALSE(g.is_valid(&err));
  CHECK_THAT(err, Contains("lambda"));
}

TEST_CASE("The SI law gives the same torque as the user-unit law for random errors", "[control]") {
  // The paper's NPD-SMC gains as written in configs/paper-npdsmc.yaml, read in each unit system in turn. The
  // user-unit torque is computed here by hand from the user-unit gains:
  //   e_u = s_e e, ed_u = s_e ed, tau_u = K_p(e_u) e_u + K_d(ed_u) ed_u + H sw(ed_u + lambda e_u),  tau_SI = s_o tau_u
  // with s_e and s_o derived here from the unit names (docs/design.md §5), independently of GainUnits.
  Gains user;
  user.K_p0 = 2.2;
  user.K_d0 = 0.5;
  user.K_pmin = 1.2;
  user.K_pmax = 3.0;
  user.K_dmin = 0.3;
  user.K_dmax = 0.7;
  user.lambda = 0.5;
  user.alpha_1 = 0.4;
  user.alpha_2 = 0.6;
  user.delta_1 = 0.2;
  user.delta_2 = 0.7;
  user.H = 2.0;
  const double r_g = 12.0, deg = 180.0 / M_PI;
  struct Case {
    const char* position;
    const char* torque;
    double s_e, s_o;
  };
  const Case cases[] = {{"joint_rad", "joint_Nm", 1.0, 1.0},       {"joint_deg", "joint_Nm", deg, 1.0},
                        {"motor_rad", "joint_Nm", r_g, 1.0},       {"motor_deg", "joint_Nm", r_g * deg, 1.0},
                        {"joint_rad", "motor_Nm", 1.0, r_g},       {"joint_deg", "motor_Nm", deg, r_g},
                        {"motor_rad", "motor_Nm", r_g, r_g},       {"motor_deg", "motor_Nm", r_g * deg, r_g}};
  for (Switching sw : {Switching::sgn, Switching::sat}) {
    Gains u = user;
    u.switching = sw;
    u.phi = 0.8;  // user units of s (per s); unused with sgn
    for (const Case& c : cases) {
      INFO(c.position << " / " << c.torque << (sw == Switching::sat ? ", sat" : ", sgn"));
      const GainUnits units = GainUnits::from_names(c.position, c.torque, r_g);
      CHECK(units.position_scale == Approx(c.s_e).epsilon(1e-15));
      CHECK(units.torque_scale == Approx(c.s_o).epsilon(1e-15));
      const Gains si = to_si(u, units);
      std::mt19937 rng(31);
      // Errors from 1e-5 to 4 rad and 1e-4 to 10 rad/s (log-uniform, random sign) cover both sides of delta and
      // both clamps in every unit system (in joint_rad, K_p falls to K_pmin only beyond 2.75 rad).
      std::uniform_real_distribution<double> le(std::log(1e-5), std::log(4.0)), led(std::log(1e-4), std::log(10.0)),
          coin(0.0, 1.0);
      int below_delta = 0, at_min = 0, at_max = 0;
      for (int k = 0; k < 300; ++k) {
        Vec3 e, ed;
        for (int i = 0; i < 3; ++i) {
          e[i] = std::exp(le(rng)) * (coin(rng) < 0.5 ? -1 : 1);
          ed[i] = std::exp(led(rng)) * (coin(rng) < 0.5 ? -1 : 1);
        }
        for (ControllerType type : {ControllerType::npdsmc, ControllerType::npd}) {
          const Vec3 tau_si = control_torque(type, si, e, ed);
          for (int i = 0; i < 3; ++i) {
            const double eu = c.s_e * e[i], edu = c.s_e * ed[i];
            const double kp_raw = u.K_p0 * std::pow(std::max(std::abs(eu), u.delta_1), u.alpha_1 - 1);
            const double Kp = std::clamp(kp_raw, u.K_pmin, u.K_pmax);
            const double Kd =
                std::clamp(u.K_d0 * std::pow(std::max(std::abs(edu), u.delta_2), u.alpha_2 - 1), u.K_dmin, u.K_dmax);
            const double su = edu + u.lambda * eu;
            const double swu = sw == Switching::sat ? std::clamp(su / u.phi, -1.0, 1.0) : sgn(su);
            double tau_u = Kp * eu + Kd * edu;
            if (type == ControllerType::npdsmc) tau_u += u.H * swu;
            below_delta += std::abs(eu) < u.delta_1;
            at_min += kp_raw < u.K_pmin;
            at_max += kp_raw > u.K_pmax;
            // 1e-12 relative + 1e-14 N m: the two routes differ only by rounding in pow and the scalings.
            CHECK(tau_si[i] == Approx(c.s_o * tau_u).epsilon(1e-12).margin(1e-14));
          }
        }
      }
      // The sample really exercised every branch of (13).
      CHECK(below_delta > 0);
      CHECK(at_min > 0);
      CHECK(at_max > 0);
    }
  }
}

namespace {
// The paper's NPD-SMC numbers as written (user units), with a boundary layer of 0.1: the unit-conversion cases.
Gains paper_numbers() {
  Gains u;
  u.K_p0 = 2.2;
  u.alpha_1 = 0.4;
  u.K_d0 = 0.5;
  u.alpha_2 = 0.6;
  u.K_pmin = 1.2;
  u.K_pmax = 3.0;
  u.K_dmin = 0.3;
  u.K_dmax = 0.7;
  u.delta_1 = 0.2;
  u.delta_2 = 0.7;
  u.H = 2.0;
  u.lambda = 0.5;
  u.phi = 0.1;
  return u;
}
}  // namespace

TEST_CASE("Unit conversion of gains is exact for the documented formulas and rejects unknown unit names", "[control]") {
  const Gains u = paper_numbers();
  const GainUnits units = GainUnits::from_names("motor_deg", "motor_Nm", 12.0);
  const double se = 12.0 * 180.0 / M_PI, so = 12.0;
  const Gains g = to_si(u, units);
  CHECK(g.K_p0 == Approx(so * std::pow(se, 0.4) * 2.2).epsilon(1e-14));
  CHECK(g.K_d0 == Approx(so * std::pow(se, 0.6) * 0.5).epsilon(1e-14));
  CHECK(g.K_pmin == Approx(so * se * 1.2).epsilon(1e-14));
  CHECK(g.K_pmax == Approx(so * se * 3.0).epsilon(1e-14));
  CHECK(g.K_dmin == Approx(so * se * 0.3).epsilon(1e-14));
  CHECK(g.K_dmax == Approx(so * se * 0.7).epsilon(1e-14));
  CHECK(g.delta_1 == Approx(0.2 / se).epsilon(1e-14));
  CHECK(g.delta_2 == Approx(0.7 / se).epsilon(1e-14));
  CHECK(g.H == Approx(so * 2.0).epsilon(1e-14));
  CHECK(g.phi == Approx(0.1 / se).epsilon(1e-14));
  CHECK(g.lambda == 0.5);
  CHECK(g.alpha_1 == 0.4);
  CHECK(g.alpha_2 == 0.6);
  CHECK_THROWS_WITH(GainUnits::from_names("joint_grad", "joint_Nm", 12.0),
                    Contains("units.position") && Contains("joint_grad"));
  CHECK_THROWS_WITH(GainUnits::from_names("joint_rad", "kgf_m", 12.0), Contains("units.torque") && Contains("kgf_m"));
}

TEST_CASE("With a separate velocity unit the SI law gives the user-unit law's torque for random errors", "[control]") {
  // Every position unit x every velocity unit x both torque units, sgn and sat. The user-unit law, by hand from
  // the user-unit gains, with s_e, s_v, s_o derived here from the unit names (independently of GainUnits):
  //   e_u = s_e e,  ed_u = s_v ed,  s_u = ed_u + lambda (s_v e)   (s is formed in the velocity channel's angle unit)
  //   tau_u = K_p(e_u) e_u + K_d(ed_u) ed_u + H sw(s_u),  tau_SI = s_o tau_u
  Gains user;
  user.K_p0 = 2.2;
  user.K_d0 = 0.5;
  user.K_pmin = 1.2;
  user.K_pmax = 3.0;
  user.K_dmin = 0.3;
  user.K_dmax = 0.55;  // below K_d0 delta_2^(alpha_2 - 1) = 0.577, so the upper clamp of (14) binds too
  user.lambda = 0.5;
  user.alpha_1 = 0.4;
  user.alpha_2 = 0.6;
  user.delta_1 = 0.2;
  user.delta_2 = 0.7;
  user.H = 2.0;
  const double r_g = 12.0, deg = 180.0 / M_PI;
  struct Unit {
    const char* name;
    double scale;
  };
  const Unit positions[] = {{"joint_rad", 1.0}, {"joint_deg", deg}, {"motor_rad", r_g}, {"motor_deg", r_g * deg}};
  const Unit velocities[] = {
      {"joint_rad_s", 1.0}, {"joint_deg_s", deg}, {"motor_rad_s", r_g}, {"motor_deg_s", r_g * deg}};
  const Unit torques[] = {{"joint_Nm", 1.0}, {"motor_Nm", r_g}};
  for (Switching sw : {Switching::sgn, Switching::sat}) {
    Gains u = user;
    u.switching = sw;
    u.phi = 0.8;  // velocity units; unused with sgn
    for (const Unit& p : positions)
      for (const Unit& v : velocities)
        for (const Unit& t : torques) {
          INFO(p.name << " / " << v.name << " / " << t.name << (sw == Switching::sat ? ", sat" : ", sgn"));
          const GainUnits units = GainUnits::from_names(p.name, t.name, r_g, v.name);
          CHECK(units.velocity == v.name);
          CHECK(units.velocity_scale == Approx(v.scale).epsilon(1e-15));
          const Gains si = to_si(u, units);
          CHECK(si.lambda == u.lambda);  // lambda keeps its value in 1/s
          std::mt19937 rng(7);
          std::uniform_real_distribution<double> le(std::log(1e-5), std::log(4.0)), led(std::log(1e-5), std::log(10.0)),
              coin(0.0, 1.0);
          int d_below = 0, d_min = 0, d_max = 0, sat_linear = 0;
          for (int k = 0; k < 200; ++k) {
            Vec3 e, ed;
            for (int i = 0; i < 3; ++i) {
              e[i] = std::exp(le(rng)) * (coin(rng) < 0.5 ? -1 : 1);
              ed[i] = std::exp(led(rng)) * (coin(rng) < 0.5 ? -1 : 1);
            }
            const Vec3 tau_si = control_torque(ControllerType::npdsmc, si, e, ed);
            for (int i = 0; i < 3; ++i) {
              const double eu = p.scale * e[i], edu = v.scale * ed[i];
              const double Kp =
                  std::clamp(u.K_p0 * std::pow(std::max(std::abs(eu), u.delta_1), u.alpha_1 - 1), u.K_pmin, u.K_pmax);
              const double kd_raw = u.K_d0 * std::pow(std::max(std::abs(edu), u.delta_2), u.alpha_2 - 1);
              const double Kd = std::clamp(kd_raw, u.K_dmin, u.K_dmax);
              const double su = edu + u.lambda * v.scale * e[i];
              const double swu = sw == Switching::sat ? std::clamp(su / u.phi, -1.0, 1.0) : sgn(su);
              const double tau_u = Kp * eu + Kd * edu + u.H * swu;
              d_below += std::abs(edu) < u.delta_2;
              d_min += kd_raw < u.K_dmin;
              d_max += kd_raw > u.K_dmax;
              sat_linear += std::abs(su) < u.phi;
              // 1e-12 relative + 1e-14 N m: the two routes differ only by rounding in pow and the scalings.
              CHECK(tau_si[i] == Approx(t.scale * tau_u).epsilon(1e-12).margin(1e-14));
            }
          }
          // The sample exercised every branch of (14) and, with sat, the linear part of the boundary layer.
          CHECK(d_below > 0);
          CHECK(d_min > 0);
          CHECK(d_max > 0);
          if (sw == Switching::sat) CHECK(sat_linear > 0);
        }
  }
}

TEST_CASE(
    "A velocity unit converts the derivative channel and phi by s_v, and defaults to the position unit per second",
    "[control]") {
  const Gains u = paper_numbers();
  const double deg = 180.0 / M_PI, r_g = 12.0;
  // The paper files' reading: proportional channel per joint degree, derivative channel per joint rad/s.
  const GainUnits paper = GainUnits::from_names("joint_deg", "joint_Nm", r_g, "joint_rad_s");
  const Gains g = to_si(u, paper);
  CHECK(g.K_p0 == Approx(std::pow(deg, 0.4) * 2.2).epsilon(1e-14));
  CHECK(g.K_pmin == Approx(deg * 1.2).epsilon(1e-14));
  CHECK(g.K_pmax == Approx(deg * 3.0).epsilon(1e-14));
  CHECK(g.delta_1 == Approx(0.2 / deg).epsilon(1e-14));
  CHECK(g.K_d0 == 0.5);  // SI as written
  CHECK(g.K_dmin == 0.3);
  CHECK(g.K_dmax == 0.7);
  CHECK(g.delta_2 == 0.7);
  CHECK(g.phi == 0.1);
  CHECK(g.lambda == 0.5);
  CHECK(g.H == 2.0);
  // Motor degrees per second for velocities, motor N m: s_v = r_g 180/pi, s_o = r_g.
  const GainUnits mm = GainUnits::from_names("joint_rad", "motor_Nm", r_g, "motor_deg_s");
  const double sv = r_g * deg, so = r_g;
  const Gains h = to_si(u, mm);
  CHECK(h.K_p0 == Approx(so * 2.2).epsilon(1e-14));
  CHECK(h.K_d0 == Approx(so * std::pow(sv, 0.6) * 0.5).epsilon(1e-14));
  CHECK(h.K_dmin == Approx(so * sv * 0.3).epsilon(1e-14));
  CHECK(h.K_dmax == Approx(so * sv * 0.7).epsilon(1e-14));
  CHECK(h.delta_2 == Approx(0.7 / sv).epsilon(1e-14));
  CHECK(h.phi == Approx(0.1 / sv).epsilon(1e-14));
  // Default: the position unit per second.
  for (const char* pos : {"joint_rad", "joint_deg", "motor_rad", "motor_deg"}) {
    const GainUnits d = GainUnits::from_names(pos, "joint_Nm", r_g);
    CHECK(d.velocity == std::string(pos) + "_s");
    CHECK(d.velocity_scale == d.position_scale);
  }
  CHECK_THROWS_WITH(GainUnits::from_names("joint_deg", "joint_Nm", r_g, "joint_deg"),
                    Contains("units.velocity") && Contains("'joint_deg'"));
  CHECK_THROWS_WITH(GainUnits::from_names("joint_deg", "joint_Nm", r_g, "rpm"),
                    Contains("units.velocity") && Contains("rpm"));
}

TEST_CASE("Name tables: every enum's names read back to their values, and an unknown name lists them all",
          "[control]") {
  for (ControllerType c : {ControllerType::pd, ControllerType::npd, ControllerType::pdsmc, ControllerType::npdsmc})
    CHECK(parse_controller(to_string(c)) == c);
  for (Switching s : {Switching::sgn, Switching::sat}) CHECK(parse_switching(to_string(s)) == s);
  CHECK(std::string(to_string(ControllerType::npdsmc)) == "npdsmc");
  CHECK(std::string(to_string(Switching::sat)) == "sat");
  // The messages the hand-written parsers gave, byte for byte.
  CHECK_THROWS_WITH(parse_controller("pid"), "unknown controller 'pid': expected one of npdsmc, npd, pdsmc, pd");
  CHECK_THROWS_WITH(parse_switching("tanh"), "unknown switching 'tanh': expected sgn or sat");
  // The table helpers themselves.
  enum class Three { a, b, c };
  constexpr NameOf<Three> kThree[] = {{Three::a, "a"}, {Three::b, "b"}, {Three::c, "c"}};
  CHECK(names_in(kThree, ", ", " or ") == "a, b or c");
  CHECK(names_in(kThree, ", ", ", ") == "a, b, c");
  CHECK(value_in(kThree, "d") == nullptr);
  CHECK(*value_in(kThree, "b") == Three::b);
  CHECK(std::string(name_in(kThree, static_cast<Three>(7))) == "?");
}
