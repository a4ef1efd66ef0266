#pragma once
// Model-based feedforward beside the model-free law (10). The law in control/ stays model-free; the feedforward
// reads a dynamic model, so it sits with the closed loop here in sim/:
//   tau(k) = sat( tau_ff(k) + tau_fb(k) ),   tau_fb(k) the law (10) on the (possibly delayed) measurement,
//   tau_ff = M^(q_d) qddot_d + C^(q_d, qdot_d) qdot_d + G^(q_d) [+ friction^(qdot_d)]   (inverse_dynamics)
//   tau_ff = G^(q_d)                                                                   (gravity)
// with M^, C^, G^ Codourey's model (docs/design.md §4) in its lumped form (R1) of fit/fit.hpp: the robot's geometry
// with the three lumped parameters I_b, m_nt, k_b (the nominal model's, or those `fit` identified) and, when
// identified, viscous and Coulomb joint friction. The reference is known ahead, so the feedforward is evaluated for the
// period its torque acts over, [kT, (k+1)T], whatever the computation delay of the feedback: see FeedforwardTiming.
// Feedforward does not change the loop (its margins are those of the feedback alone); saturation applies to the sum.

#include <deltatune/robot/delta_model.hpp>

#include <optional>
#include <string>

namespace deltatune {

enum class FeedforwardKind { none, gravity, inverse_dynamics };
const char* to_string(FeedforwardKind k);
/// "none", "gravity", "inverse_dynamics"; throws std::invalid_argument listing the valid names.
FeedforwardKind parse_feedforward_kind(const std::string& name);

/// Which reference instant the torque held over [kT, (k+1)T] is computed for.
///   sample:   tau_ff(q_d(kT), qdot_d(kT), qddot_d(kT)), the start of the hold;
///   midpoint: (tau_ff(kT) + tau_ff((k+1)T)) / 2, the mean over the hold to O(T^2): it accounts for the
///             zero-order hold's half-period. The default (measured: simulator.cpp, tests/test_sim.cpp).
enum class FeedforwardTiming { sample, midpoint };
const char* to_string(FeedforwardTiming t);

/// The dynamic model a feedforward evaluates: (R1) of fit/fit.hpp on the geometry of the model simulate() is given.
struct FeedforwardModel {
  double I_b = 0;                  ///< [kg m^2], >= 0
  double m_nt = 0;                 ///< [kg], >= 0
  double k_b = 0;                  ///< arm gravity lever [N m]: G_b,i = -k_b cos q_i
  Vec3 viscous = Vec3::Zero();     ///< f_v [N m s/rad], >= 0
  Vec3 coulomb = Vec3::Zero();     ///< f_c [N m], >= 0, as f_c tanh(qdot / coulomb_velocity)
  double coulomb_velocity = 0.05;  ///< [rad/s], > 0
  /// A model's lumped parameters, without friction (the nominal model has none).
  static FeedforwardModel of(const DeltaModel& model);
  bool has_friction() const { return viscous != Vec3::Zero() || coulomb != Vec3::Zero(); }
};

struct Feedforward {
  FeedforwardKind kind = FeedforwardKind::none;
  /// nullopt: the nominal model simulate() is given (the problem's robot); otherwise e.g. identified by `fit`.
  std::optional<FeedforwardModel> model;
  /// "nominal", or the bounds file the model came from (as the user gave it, resolved).
  std::string source = "nominal";
  FeedforwardTiming timing = FeedforwardTiming::midpoint;

  bool enabled() const { return kind != FeedforwardKind::none; }
  /// One line for the console: "none", or "inverse_dynamics from the nominal model", or
  /// "inverse_dynamics from FILE (I_b = ... kg m^2, m_nt = ... kg, k_b = ... N m, ...)".
  std::string describe() const;
};

/// tau_ff at one reference sample, from terms evaluated by dynamics_terms(geometry, q_d, qdot_d) (any model with
/// the robot's geometry). gravity: the g of the geometry's model [m/s^2]. kind none gives zero.
Vec3 feedforward_torque(FeedforwardKind kind, const FeedforwardModel& m, double gravity, const DynamicsTerms& terms,
                        const Vec3& qdot_d, const Vec3& qddot_d);

}  // namespace deltatune
