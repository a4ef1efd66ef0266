// RealtimeController (control/realtime.hpp): the law of control_torque with the simulator's clamp, saturate().
#include <deltatune/control/realtime.hpp>

#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {
const Gains& checked(const Gains& g) {
  std::string err;
  if (!g.is_valid(&err)) throw std::invalid_argument("RealtimeController: " + err);
  return g;
}
}  // namespace

RealtimeController::RealtimeController(ControllerType type, const Gains& gains_si, double torque_limit)
    : type_(type), gains_(checked(gains_si)), schedule_(gains_), torque_limit_(torque_limit) {
  if (!(torque_limit > 0))
    throw std::invalid_argument(
        fmt::format("RealtimeController: torque_limit {}: expected a limit > 0 N m", torque_limit));
}

Vec3 RealtimeController::update(const Vec3& q_d, const Vec3& qd_d, const Vec3& q, const Vec3& qd) const noexcept {
  return update(q_d, qd_d, q, qd, Vec3::Zero());
}

Vec3 RealtimeController::update(const Vec3& q_d, const Vec3& qd_d, const Vec3& q, const Vec3& qd,
                                const Vec3& tau_ff) const noexcept {
  Vec3 tau = control_torque(type_, gains_, schedule_, q_d - q, qd_d - qd) + tau_ff;
  saturated_ = false;
  fault_ = !tau.allFinite();
  if (fault_) return Vec3::Zero();
  saturated_ = saturate(tau, torque_limit_);  // the simulator's clamp
  return tau;
}

}  // namespace deltatune
