#include <deltatune/control/controller.hpp>
#include <deltatune/base/name_table.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr NameOf<ControllerType> kControllerNames[] = {{ControllerType::npdsmc, "npdsmc"},
                                                       {ControllerType::npd, "npd"},
                                                       {ControllerType::pdsmc, "pdsmc"},
                                                       {ControllerType::pd, "pd"}};

constexpr NameOf<Switching> kSwitchingNames[] = {{Switching::sgn, "sgn"}, {Switching::sat, "sat"}};
}  // namespace

const char* to_string(Switching s) { return name_in(kSwitchingNames, s); }

Switching parse_switching(std::string_view name) {
  if (const Switching* s = value_in(kSwitchingNames, name)) return *s;
  throw std::invalid_argument(
      fmt::format("unknown switching '{}': expected {}", name, names_in(kSwitchingNames, ", ", " or ")));
}

const char* to_string(ControllerType c) { return name_in(kControllerNames, c); }

ControllerType parse_controller(std::string_view name) {
  if (const ControllerType* c = value_in(kControllerNames, name)) return *c;
  throw std::invalid_argument(
      fmt::format("unknown controller '{}': expected one of {}", name, names_in(kControllerNames, ", ", ", ")));
}

double& gain_ref(Gains& g, int i) {
  double* p[13] = {&g.K_p0, &g.K_d0, &g.K_pmin, &g.K_pmax, &g.K_dmin, &g.K_dmax,
                   &g.lambda, &g.alpha_1, &g.alpha_2, &g.delta_1, &g.delta_2, &g.H, &g.phi};
  return *p[i];
}
double gain_value(const Gains& g, int i) { return gain_ref(const_cast<Gains&>(g), i); }
const char* tunable_name(int index) { return index == kPhiIndex ? "phi" : kGainNames[index]; }
int gain_index(std::string_view name) {
  for (int i = 0; i < 12; ++i)
    if (name == kGainNames[i]) return i;
  if (name == "phi") return kPhiIndex;
  return -1;
}

bool Gains::is_valid(std::string* error) const {
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  for (int i = 0; i < 12; ++i)
    if (!std::isfinite(gain_value(*this, i))) return fail(fmt::format("{}: expected a finite number", kGainNames[i]));
  const char* nonneg[] = {"K_p0", "K_d0", "K_pmin", "K_pmax", "K_dmin", "K_dmax", "H"};
  for (const char* n : nonneg)
    if (gain_value(*this, gain_index(n)) < 0)
      return fail(fmt::format("{} = {}: expected a gain >= 0", n, gain_value(*this, gain_index(n))));
  if (!(lambda > 0)) return fail(fmt::format("lambda = {}: expected lambda > 0 1/s", lambda));
  if (!(alpha_1 > 0)) return fail(fmt::format("alpha_1 = {}: expected an exponent > 0", alpha_1));
  if (!(alpha_2 > 0)) return fail(fmt::format("alpha_2 = {}: expected an exponent > 0", alpha_2));
  if (!(delta_1 > 0)) return fail(fmt::format("delta_1 = {}: expected a threshold > 0", delta_1));
  if (!(delta_2 > 0)) return fail(fmt::format("delta_2 = {}: expected a threshold > 0", delta_2));
  if (K_pmin > K_pmax) return fail(fmt::format("K_pmin = {} > K_pmax = {}: expected K_pmin <= K_pmax", K_pmin, K_pmax));
  if (K_dmin > K_dmax) return fail(fmt::format("K_dmin = {} > K_dmax = {}: expected K_dmin <= K_dmax", K_dmin, K_dmax));
  if (switching == Switching::sat && !(phi > 0))
    return fail(fmt::format("boundary_layer = {}: expected phi > 0 with switching: sat", phi));
  return true;
}

namespace {
// User angle units per joint rad for an angle unit name (without the "_s" of a velocity unit); false if unknown.
bool angle_scale(const std::string& name, double gear_ratio, double* scale) {
  const double deg = 180.0 / M_PI;
  if (name == "joint_rad") *scale = 1.0;
  else if (name == "joint_deg") *scale = deg;
  else if (name == "motor_rad") *scale = gear_ratio;
  else if (name == "motor_deg") *scale = gear_ratio * deg;
  else return false;
  return true;
}
}  // namespace

GainUnits GainUnits::from_names(const std::string& position, const std::string& torque, double gear_ratio,
                                const std::string& velocity) {
  GainUnits u;
  u.position = position;
  u.torque = torque;
  if (!angle_scale(position, gear_ratio, &u.position_scale))
    throw std::invalid_argument(fmt::format(
        "units.position: unknown unit '{}': expected joint_rad, joint_deg, motor_rad or motor_deg", position));
  u.velocity = velocity.empty() ? position + "_s" : velocity;
  const bool per_s = u.velocity.size() > 2 && u.velocity.compare(u.velocity.size() - 2, 2, "_s") == 0;
  if (!per_s || !angle_scale(u.velocity.substr(0, u.velocity.size() - 2), gear_ratio, &u.velocity_scale))
    throw std::invalid_argument(
        fmt::format("units.velocity: unknown unit '{}': expected joint_rad_s, joint_deg_s, motor_rad_s or motor_deg_s",
                    u.velocity));
  if (torque == "joint_Nm") u.torque_scale = 1.0;
  else if (torque == "motor_Nm") u.torque_scale = gear_ratio;
  else
    throw std::invalid_argument(fmt::format("units.torque: unknown unit '{}': expected joint_Nm or motor_Nm", torque));
  return u;
}

Gains to_si(const Gains& u, const GainUnits& un) {
  // tau_SI = s_o tau_user, e_user = s_e e_SI, edot_user = s_v edot_SI, so K_user e_user^alpha = (s_o s_e^alpha K_user)
  // e_SI^alpha and likewise with s_v. s_user = s_v s_SI (s is formed in the velocity channel's angle unit), so
  // sgn(s) is unit-free and sat(s_user / phi_user) = sat(s_SI / (phi_user / s_v)).
  const double se = un.position_scale, sv = un.velocity_scale, so = un.torque_scale;
  Gains g = u;
  g.K_p0 = so * std::pow(se, u.alpha_1) * u.K_p0;
  g.K_d0 = so * std::pow(sv, u.alpha_2) * u.K_d0;
  g.K_pmin = so * se * u.K_pmin;
  g.K_pmax = so * se * u.K_pmax;
  g.K_dmin = so * sv * u.K_dmin;
  g.K_dmax = so * sv * u.K_dmax;
  g.delta_1 = u.delta_1 / se;
  g.delta_2 = u.delta_2 / sv;
  g.H = so * u.H;
  g.phi = u.phi / sv;
  return g;
}

double kp_gain(const Gains& g, double e) {
  // (13): K_p0 |e|^(alpha_1 - 1) above delta_1, K_p0 delta_1^(alpha_1 - 1) below, clamped to [K_pmin, K_pmax].
  const double k = g.K_p0 * std::pow(std::max(std::abs(e), g.delta_1), g.alpha_1 - 1.0);
  return std::clamp(k, g.K_pmin, g.K_pmax);
}

double kd_gain(const Gains& g, double ed) {
  // (14), same shape with K_d0, alpha_2, delta_2, K_dmin, K_dmax.
  const double k = g.K_d0 * std::pow(std::max(std::abs(ed), g.delta_2), g.alpha_2 - 1.0);
  return std::clamp(k, g.K_dmin, g.K_dmax);
}

double switching_term(const Gains& g, double s) {
  if (g.switching == Switching::sat) return std::clamp(s / g.phi, -1.0, 1.0);
  return (s > 0.0) ? 1.0 : (s < 0.0 ? -1.0 : 0.0);
}

GainSchedule::Piece GainSchedule::make(double K0, double alpha, double delta, double kmin, double kmax) {
  Piece p;
  p.K0 = K0; p.alpha = alpha; p.delta = delta; p.kmin = kmin; p.kmax = kmax;
  // The unclamped gain at x = max(|e|, delta) is K0 x^(alpha - 1): constant when alpha = 1 or K0 = 0, else monotone.
  if (alpha == 1.0 || K0 == 0.0) {
    p.constant = true;
    p.k_below = p.k_above = std::clamp(K0 * std::pow(delta, alpha - 1.0), kmin, kmax);
    return p;
  }
  const double e = 1.0 / (alpha - 1.0);
  // Where the unclamped gain crosses each clamp: K0 x^(alpha-1) = k  <=>  x = (k / K0)^(1/(alpha-1)).
  const double x_at_max = kmax > 0 ? std::pow(kmax / K0, e) : (alpha < 1 ? HUGE_VAL : 0.0);
  const double x_at_min = kmin > 0 ? std::pow(kmin / K0, e) : (alpha < 1 ? HUGE_VAL : 0.0);
  if (alpha < 1.0) {  // decreasing in x: K_max for small x, K_min for large x
    p.x_lo = x_at_max; p.k_below = kmax;
    p.x_hi = x_at_min; p.k_above = kmin;
  } else {            // increasing in x
    p.x_lo = x_at_min; p.k_below = kmin;
    p.x_hi = x_at_max; p.k_above = kmax;
  }
  return p;
}

double GainSchedule::Piece::gain(double x) const {
  if (constant) return k_below;
  x = std::max(x, delta);
  if (x <= x_lo) return k_below;
  if (x >= x_hi) return k_above;
  return std::clamp(K0 * std::pow(x, alpha - 1.0), kmin, kmax);
}

GainSchedule::GainSchedule(const Gains& g)
    : p_(make(g.K_p0, g.alpha_1, g.delta_1, g.K_pmin, g.K_pmax)),
      d_(make(g.K_d0, g.alpha_2, g.delta_2, g.K_dmin, g.K_dmax)) {}

Vec3 control_torque(ControllerType type, const Gains& g, const GainSchedule& sched, const Vec3& e, const Vec3& ed) {
  Vec3 tau;
  const bool nonlinear = (type == ControllerType::npd || type == ControllerType::npdsmc);
  const bool smc = (type == ControllerType::pdsmc || type == ControllerType::npdsmc);
  for (int i = 0; i < 3; ++i) {
    const double kp = nonlinear ? sched.kp(e[i]) : g.K_p0;
    const double kd = nonlinear ? sched.kd(ed[i]) : g.K_d0;
    tau[i] = kp * e[i] + kd * ed[i];
    if (smc) tau[i] += g.H * switching_term(g, ed[i] + g.lambda * e[i]);
  }
  return tau;
}

Vec3 control_torque(ControllerType type, const Gains& g, const Vec3& e, const Vec3& ed) {
  return control_torque(type, g, GainSchedule(g), e, ed);
}

}  // namespace deltatune
