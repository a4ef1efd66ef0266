// RealtimeController (control/realtime.hpp): the law of control_torque with the simulator's clamp, saturate().
#include <deltatune/control/realtime.hpp>

#include <limits>
#include <stdexcept>

namespace deltatune {

namespace {
const Gains& checked(const Gains& g) {
  std::string err;
  if (!g.is_valid(&err)) throw std::invalid_argument("RealtimeController: " + err);
  return g;
}
double checked_limit(const LoopOptions& loop) {
  std::string err;
  if (!loop.IsValid(&err)) throw std::invalid_argument("RealtimeController: " + err);
  return loop.torque_limit;
}
}  // namespace

RealtimeController::RealtimeController(ControllerType type, const Gains& gains_si)
    : type_(type), gains_(checked(gains_si)), schedule_(gains_),
      torque_limit_(std::numeric_limits<double>::infinity()) {}

RealtimeController::RealtimeController(ControllerType type, const Gains& gains_si, const LoopOptions& loop)
    : type_(type), gains_(checked(gains_si)), schedule_(gains_), torque_limit_(checked_limit(loop)) {}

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
