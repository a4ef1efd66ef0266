#pragma once
// The tuned law for a robot's real-time loop: construct outside the loop, then one update() per control tick.
//
// What a tick computes (the paper's (10) with (13)-(14), the same code the simulator runs):
//   q~ = q_d - q,  q~dot = qdot_d - qdot,  s = q~dot + lambda q~
//   tau = K_p(q~) q~ + K_d(q~dot) q~dot + H sw(s)  [+ tau_ff],  each joint clamped to +-torque_limit
// with sw = sgn or sat(s / phi) as the gains say. Everything is joint side and SI: q in rad, qdot in rad/s, tau in
// N m (divide by the gear ratio for the motor's torque). update() allocates nothing, throws nothing, does no I/O,
// and takes a bounded time (a fixed number of operations per joint, at most two std::pow each).
//
// The discrete-time conventions the tune's margins and the certificate assumed, which the loop must match:
//   - the tick period is the loop's period, the problem's `control.period` (1 ms for the shipped problems);
//   - the measurement is the loop's delay_steps (`plant.delay_steps`) ticks old when the torque is applied (1 for
//     the shipped problems: the torque computed from the samples of tick k acts during tick k + 1), held constant
//     over the tick;
//   - qdot is the measured joint velocity (with an encoder, the backward difference of positions over one tick).
// A loop that is slower, or whose delay is longer than the plant's delay plus the margin's extra delay, is not
// the loop that was certified: re-run `deltatune certify` with its period and delay.

#include <deltatune/control/controller.hpp>
#include <deltatune/control/loop.hpp>

namespace deltatune {

class RealtimeController {
 public:
  /// `gains_si` must be valid (Gains::is_valid): throws std::invalid_argument naming the gain otherwise. Builds the
  /// gain schedule once. No torque limit: update() never clamps.
  RealtimeController(ControllerType type, const Gains& gains_si);
  /// The same in a loop: update() clamps at loop.torque_limit. `loop` must be valid (LoopOptions::IsValid): throws
  /// std::invalid_argument naming the field otherwise.
  RealtimeController(ControllerType type, const Gains& gains_si, const LoopOptions& loop);

  /// One tick: the torque [N m] for the reference (q_d [rad], qd_d [rad/s]) and the measurement (q, qd).
  Vec3 update(const Vec3& q_d, const Vec3& qd_d, const Vec3& q, const Vec3& qd) const noexcept;
  /// The same with a feedforward torque tau_ff [N m] added before the clamp (as the simulator adds it).
  Vec3 update(const Vec3& q_d, const Vec3& qd_d, const Vec3& q, const Vec3& qd, const Vec3& tau_ff) const noexcept;
  /// Whether the last update() clamped a joint (diagnostics; one object per loop thread).
  bool saturated() const noexcept { return saturated_; }
  /// Whether the last update() met a non-finite input (a NaN or infinite measurement or reference): it then
  /// returned zero torque rather than pass a NaN to the drives.
  bool fault() const noexcept { return fault_; }

  ControllerType type() const noexcept { return type_; }
  const Gains& gains() const noexcept { return gains_; }
  double torque_limit() const noexcept { return torque_limit_; }  ///< [N m], +inf without a loop

 private:
  ControllerType type_;
  Gains gains_;
  GainSchedule schedule_;
  double torque_limit_;
  mutable bool saturated_ = false, fault_ = false;
};

}  // namespace deltatune
