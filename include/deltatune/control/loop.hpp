#pragma once
// The control loop around the law (docs/design.md §7, §11): one value, LoopOptions, owns its constants. The
// simulator and the batched simulator run it, the margins analyse it, export writes it for the robot's controller.
//
// What one period of the loop does, k = 0, 1, ... at t = k T (T = period):
//   measure:   q_m(k) = encoder(q(k)),  qdot_m(k) = (q_m(k) - q_m(k - 1)) / T with an encoder, qdot(k) without
//   control:   tau(k) = law(q_d(j) - q_m(k - d), qdot_d(j) - qdot_m(k - d)),  d = delay_steps,
//              j = k - d (computation delay) or j = k (measurement delay)
//   saturate:  tau_i(k) <- sgn(tau_i(k)) torque_limit where |tau_i(k)| >= torque_limit
//   hold:      tau(k) acts on the plant over [k T, (k + 1) T] (zero-order hold)
// with encoder(q) = the joint angle rounded to the motor encoder's resolution 2 pi / (encoder_counts r_g) (r_g the
// gear ratio), or q itself for an ideal sensor (encoder_counts = 0).

#include <deltatune/robot/delta_model.hpp>

#include <cmath>
#include <string>
#include <string_view>

namespace deltatune {

/// What a delay of d periods means (docs/design.md §7, "Delay kinds"). computation: the law compares q(k - d) with
/// the reference of that same sample, q_d(k - d), and its torque takes effect d periods later (a controller that
/// knows when it sampled). measurement: the law compares q(k - d) with q_d(k), a late measurement without a time
/// stamp, which adds a phantom error qdot_d d T. Both put z^-d in the loop: the margins are the same.
enum class DelayKind { computation, measurement };
const char* to_string(DelayKind k);
/// Parses "computation", "measurement"; throws std::invalid_argument listing the valid names.
DelayKind parse_delay_kind(std::string_view name);

/// The longest loop delay [control periods]: LoopOptions::delay_steps, the uncertainty and Monte Carlo ranges, the
/// margins' extra delay and the delay sweep all stop here. The simulator's delay lines hold kMaxDelaySteps + 1
/// samples (the current one and the kMaxDelaySteps before it).
inline constexpr int kMaxDelaySteps = 15;

/// The loop's constants, read from a problem's `control.period` and its plant's `torque_limit`, `encoder_counts`,
/// `delay_steps` and `delay_kind` (problems/README.md). Each scenario's plant holds its own copy (a scenario may
/// change the delay, the encoder or the torque limit; the period is the problem's for every scenario).
struct LoopOptions {
  double period = 1e-3;        ///< control period T [s], finite and > 0
  int delay_steps = 0;         ///< d: periods between a sample and its torque taking effect, 0..kMaxDelaySteps
  DelayKind delay_kind = DelayKind::computation;  ///< which reference the delayed sample is compared with (above)
  double torque_limit = 3.4;   ///< joint-side saturation [N m], > 0 (docs/design.md §4: 0.29 N m peak x r_g 12)
  int encoder_counts = 0;      ///< motor-side counts per revolution, >= 0; 0 = ideal position sensor

  /// Whether the velocity is the backward difference of encoder positions, (q_m(k) - q_m(k - 1)) / T (a loop with an
  /// encoder), rather than measured.
  bool backward_difference() const { return encoder_counts > 0; }
  /// The encoder's resolution at the joint, 2 pi / (encoder_counts gear_ratio) [rad], 0 for an ideal sensor.
  double encoder_resolution(double gear_ratio) const {
    return encoder_counts > 0 ? 2.0 * M_PI / (encoder_counts * gear_ratio) : 0.0;
  }

  /// One field out of range: its name (the problem file's key), its value and the range expected.
  struct Fault {
    const char* key = "";
    double value = 0;
    std::string expected;
  };
  /// The first field out of range, in the order period, torque_limit, encoder_counts, delay_steps; false when
  /// none is.
  bool first_fault(Fault* fault) const;
  /// Fills *why (when not null) with the first field out of range and its value, e.g.
  /// "loop.delay_steps = 17: expected an integer in 0..15".
  bool IsValid(std::string* why) const;
};

/// The drives' torque limit, joint by joint:
///   tau_i <- sgn(tau_i) limit  where |tau_i| >= limit,  tau_i unchanged otherwise
/// (std::copysign, so the clamped torque keeps the sign of tau_i, also of a -0 limit crossing; a NaN is not clamped).
/// Returns whether any joint was clamped. simulate() and RealtimeController apply it to the sum of the law's torque
/// and the feedforward; the batched simulator's SIMD copy (Saturate in src/sim/batch_law-inl.h) computes the same
/// bits (tests/test_batch.cpp compares them).
inline bool saturate(Vec3& tau, double limit) {
  bool clamped = false;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(tau[i]) >= limit) {
      tau[i] = std::copysign(limit, tau[i]);
      clamped = true;
    }
  }
  return clamped;
}

}  // namespace deltatune
