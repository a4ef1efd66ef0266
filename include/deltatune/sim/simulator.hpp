#pragma once
// Closed-loop simulation of the actual robot (nominal model plus deviations) under a model-free controller
// (docs/design.md §7), optionally with model-based feedforward (sim/feedforward.hpp, SimOptions::feedforward), in
// the scenario plant's loop (PlantSpec::loop, control/loop.hpp: control period T_s with zero-order hold, sensors with
// encoder quantisation and delay, torque saturation of the sum of feedback and feedforward), with fixed-step
// integration sub-steps on the plant. The lumped disturbance d(t) of (3) is known exactly:
//   d = tau - (M_n qddot + C_n qdot + G_n)  with qddot the plant's true acceleration under the applied tau.
// A simulation owns its model data (DeltaData), controller state and trace, all made before the first step; a control
// step allocates nothing (tests/test_sim.cpp counts the allocations).

#include <deltatune/control/controller.hpp>
#include <deltatune/control/loop.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/sim/feedforward.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace deltatune {

enum class DisturbanceKind { none, step, sine, noise };
const char* to_string(DisturbanceKind k);
/// Parses "none", "step", "sine", "noise"; throws std::invalid_argument listing the valid names.
DisturbanceKind parse_disturbance_kind(std::string_view name);

/// External joint disturbance w(t) of (1), joint side [N m].
struct Disturbance {
  DisturbanceKind kind = DisturbanceKind::none;
  Vec3 amplitude = Vec3::Zero();  ///< step value, sine amplitude, or noise standard deviation [N m]
  double start = 0.0;             ///< onset time [s]
  double frequency = 1.0;         ///< sine frequency [Hz], > 0
  double phase = 0.0;             ///< sine phase [rad]: w = a sin(2 pi f (t - start) + phase) from the onset on
  double bandwidth = 20.0;        ///< noise: first-order low-pass corner [Hz], > 0
  std::uint64_t seed = 1;         ///< noise: random seed (printed and stored in every output)
};

/// How the actual robot differs from the nominal model (docs/design.md §7).
struct PlantSpec {
  double payload = 0.0;            ///< extra plate mass [kg], >= 0
  double plate_mass_scale = 1.0;   ///< multiplies m_n [-], > 0
  double arm_mass_scale = 1.0;     ///< multiplies m_br, m_c [-], > 0
  double forearm_mass_scale = 1.0; ///< multiplies m_fb [-], > 0
  double motor_inertia_scale = 1.0;///< multiplies I_m [-], > 0
  Vec3 viscous = Vec3::Zero();     ///< viscous friction [N m s/rad], >= 0
  Vec3 coulomb = Vec3::Zero();     ///< Coulomb friction [N m], >= 0
  double coulomb_velocity = 0.05;  ///< Coulomb smoothing: tanh(qdot / v) [rad/s], > 0
  Disturbance disturbance;
  /// The loop this plant runs in: its period (the problem's control.period), delay and its kind, torque limit and
  /// encoder (control/loop.hpp).
  LoopOptions loop;
  Vec3 initial_error = Vec3::Zero();///< q(0) - q_d(0) [rad], each |.| <= 0.5; the robot starts at rest
};

struct Scenario {
  std::string name = "nominal";
  PlantSpec plant;
  bool sampled = false;  ///< drawn by a `monte_carlo:` block (tables summarise these instead of listing each)
};

/// Plant integrators (fixed step). verlet: velocity Verlet with a predicted velocity, one dynamics evaluation per
/// step, second order. rk2: explicit midpoint (2 evaluations). rk4: classic (4). semi_implicit_euler: first order (1).
enum class Integrator { verlet, rk2, rk4, semi_implicit_euler };
const char* to_string(Integrator i);
Integrator parse_integrator(const std::string& name);  ///< throws listing valid names

struct SimOptions {
  int substeps = 1;                      ///< integration steps per control period, >= 1
  Integrator integrator = Integrator::rk4;
  double max_joint_speed = 200.0;        ///< |qdot| beyond this counts as divergence [rad/s]
  double max_tracking_error = 0.5;       ///< |q~| beyond this (any joint) counts as divergence [rad]
  bool record_trace = false;
  bool compute_disturbance = true;       ///< evaluate d(t) of (3) each control step (one extra dynamics call)
  double settle_time = 0.0;              ///< Metrics::max_settled_error counts samples from this time on [s], >= 0
  /// Model-based feedforward added to the law's torque (sim/feedforward.hpp); none by default. Its model's
  /// geometry is the nominal model's. It costs one kinematic evaluation at the reference per control step.
  Feedforward feedforward;
};

enum class SimStatus { ok, diverged, singular, left_workspace };
const char* to_string(SimStatus s);

/// Metrics per docs/design.md §7; RMSEs follow (34)-(35) over every control sample of the run.
struct Metrics {
  double rmse_x = 0, rmse_y = 0, rmse_z = 0, rmse = 0;  ///< [m]
  double max_error = 0;            ///< max |x - x_d| [m]
  double max_settled_error = 0;    ///< max |x - x_d| over the samples at t >= SimOptions::settle_time [m]
  double rms_torque = 0;           ///< sqrt(mean over samples and joints tau_i^2) [N m]
  double peak_torque = 0;          ///< max |tau_i| [N m]
  double chattering = 0;           ///< mean over steps and joints |tau_k - tau_(k-1)| [N m]
  double saturated_fraction = 0;   ///< fraction of control steps with any joint at the limit [-]
  double max_qdot_norm = 0;        ///< max ||qdot|| along the run [rad/s] (Assumption 1 evidence)
  double max_d_norm = 0;           ///< max ||d(t)|| along the run [N m] (Assumption 2 evidence)
  double final_error = 0;          ///< |x - x_d| at the end [m]
};

/// Column-wise trace, one row per control step.
struct Trace {
  std::vector<double> t;
  std::vector<Vec3> x_d, x, q_d, qdot_d, qddot_d, q, qdot, tau, d, s;
  std::vector<Vec3> tau_ff;  ///< the feedforward part of tau (before saturation) [N m]; empty without feedforward
  void reserve(std::size_t n, bool feedforward = false);
};

struct SimResult {
  SimStatus status = SimStatus::ok;
  std::string message;   ///< human-readable reason when status != ok
  double end_time = 0;   ///< [s]
  std::size_t steps = 0;
  Metrics metrics;
  std::optional<Trace> trace;
  /// Finite cost for optimisers: the RMSE when ok, otherwise 1 m plus the unfinished fraction.
  double rmse_or_penalty(double duration) const;
};

/// The plant's own model: nominal parameters with the spec's masses and payload applied.
DeltaParams plant_params(const DeltaParams& nominal, const PlantSpec& plant);
/// Throws std::invalid_argument naming the key (prefixed by `where`) when a plant value is out of range.
void validate_plant(const PlantSpec& plant, const std::string& where);

/// Runs the closed loop along the whole trajectory, in the loop of scenario.plant.loop. The trajectory must be sampled
/// at that loop's period (a developer's error otherwise: DELTATUNE_DEMAND). Never throws for a run that goes wrong:
/// it returns a status.
SimResult simulate(const DeltaModel& nominal, const Trajectory& traj, ControllerType type, const Gains& gains_si,
                   const Scenario& scenario, const SimOptions& options);

}  // namespace deltatune
