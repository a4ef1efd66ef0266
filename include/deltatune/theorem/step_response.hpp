#pragma once
// Time responses of the linearised sampled loop of margins.hpp beside the nonlinear simulation's (docs/design.md
// §11, "Step responses").
//
// Linear: one scalar loop (J, k_p, k_d), period T, delay d, simulated as its discrete recursion, exactly:
//   x = (q, qdot),  x(k+1) = A x(k) + B (u(k) + w),  A = [[1, T], [0, 1]],  B = [T^2/(2J), T/J]   (ZOH, exact)
//   q_m(k) = q(max(k - d, 0))                        the delay line, holding the rest state q(0) before the start
//   v_m(k) = qdot(max(k - d, 0))  (measured),  or  (q_m(k) - q_m(k - 1)) / T with v_m(0) = 0  (backward difference)
//   u(k) = k_p (r - q_m(k)) - k_d v_m(k)            (the reference is constant: no derivative of it)
//   y(k) = q(k) at t = k T, from rest at q(0) = 0, for k = 0 .. n-1.
// These are the simulator's sensors and delay line (sim/simulator.cpp) with the law linearised as margins.hpp does.
//   reference step:     r = 1, w = 0; y is q / q_step [-]. The controller sees the new setpoint at once, as the
//                       simulator's initial error q(0) = q_d - q_step does (so with d > 0 the torque acts from k = 0).
//                       Final value 1 (a type-1 loop: J s^2 has two integrators).
//   input disturbance:  r = 0, w = 1 N m from k = 0; y is q per N m [rad/(N m)]. At rest k_p q = w: final value
//                       1/k_p (a PD has no integral to remove it). The delay line holds 0, so y is exactly the
//                       impulse response of T^2 (z + 1) z^s / P(z) summed, P = characteristic_polynomial and
//                       s = d (+1 with the backward difference, whose numerator gets a factor z too).
// A stable loop's |y(k) - y(inf)| decays as rho^k, rho its spectral radius.
//
// Summary figures of a response y over t_k = k T (step_summary): final value y(n-1); peak: the extreme of y on the
// final value's side (max y when final >= 0); overshoot 100 (peak - final) / |final| [%] when the peak passes the
// final value, else 0; settling time: the first t_k from which |y - final| <= 2 % |final| up to the horizon, when
// that holds over the last tenth of the horizon at least (settled; else NaN: still moving, or growing).
//
// Nonlinear (nonlinear_step_response): the simulator (sim/simulator.hpp, no other physics) with the problem's robot,
// base plant and control options, the gains' law, at rest on the trajectory's first point (a trajectory that rests
// there for the horizon), gravity fed forward from the nominal model so that the rest state is an equilibrium; one
// joint gets a small initial error -q_step (reference step) or a step torque w at the plant input (disturbance step:
// Disturbance{step} of amplitude -w from t = 0, since the w of (1) opposes the drive's torque), and the same run
// without it is subtracted: y(k) = 1 + (q_j(k) - q_j,0(k)) / q_step, or
// (q_j(k) - q_j,0(k)) / w. Where the law is nonlinear (K_p(e), K_d(e'), the sliding term H sgn(s) or H sat(s/phi),
// the drives' limit) and where the Delta's joints couple (M(q) is not diagonal), it differs from the linear loops.

#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/margins.hpp>

#include <string>
#include <vector>

namespace deltatune {

enum class StepInput { reference, disturbance };
const char* to_string(StepInput s);  ///< "reference", "disturbance"

/// Summary figures of one step response (see the top of this file).
struct StepSummary {
  double final_value = 0;      ///< y at the horizon's end
  double peak = 0;             ///< extreme of y on the final value's side
  double peak_time_s = 0;      ///< where [s]
  double overshoot_pct = 0;    ///< [%], >= 0
  double settling_time_s = 0;  ///< 2 % band [s]; NaN when not settled within the horizon
  bool settled = false;        ///< in the 2 % band over the last tenth of the horizon at least, and finite
};
/// The summary of y sampled every `period` seconds (y non-empty).
StepSummary step_summary(const std::vector<double>& y, double period);

/// One response: y[k] at t = k T.
struct StepResponse {
  StepInput input = StepInput::reference;
  double period = 0;       ///< T [s]
  std::vector<double> y;   ///< reference: q / q_step [-]; disturbance: q per N m [rad/(N m)]
  StepSummary summary;
};

/// The linear loop's response over n >= 1 samples. J > 0, k_p, k_d >= 0.
StepResponse linear_step_response(const LoopOptions& loop, double J, double k_p, double k_d, StepInput input, int n);

/// Samples that cover a few settling times of every stable loop: the n with rho^n <= 1e-6 (3.5 times the 2 %
/// settling estimate ln 0.02 / ln rho) for the slowest stable loop, within [50, 20000]; 200 when none is stable.
int step_horizon(const std::vector<double>& spectral_radii);

/// The nonlinear counterpart (see the top of this file). `size` > 0: q_step [rad] or w [N m].
struct NonlinearStepOptions {
  ControllerType type = ControllerType::npdsmc;
  Gains si;                 ///< SI gains
  StepInput input = StepInput::reference;
  double size = 0;          ///< q_step [rad] (<= 0.5) or w [N m] (below the torque limit)
  int joint = 0;            ///< 0..2
  int n = 100;              ///< samples, >= 2
};
struct NonlinearStep {
  StepResponse response;    ///< y as the linear one's (normalised the same way)
  double size = 0;          ///< as given
  int joint = 0;
  SimStatus status = SimStatus::ok;  ///< of the perturbed run (or the unperturbed one when that failed)
  std::string message;      ///< why a run ended early; y then stops there
};
NonlinearStep nonlinear_step_response(const ProblemSetup& setup, const NonlinearStepOptions& options);

/// The linear responses of one loop.
struct LoopStepResponses {
  std::string role;         ///< "operating lo", "operating hi", the shown loop's role (margins_report's names)
  LoopMargins loop;
  StepResponse reference, disturbance;
};

/// The robot linearised at rest on the trajectory's first point, seen on one joint: with the same k_p, k_d on every
/// joint and M(q_0) = V diag(lambda) V^T (the plant's model), the loop decouples into scalar loops of inertia
/// lambda_i, and a step on joint j is seen on joint j as  y(k) = sum_i V_ji^2 y_i(k)  (reference and disturbance
/// alike: the modal input is V_ji and the joint reads V_ji of each mode). The gravity torque's slope is left out.
struct RestLinearisation {
  Vec3 inertia = Vec3::Zero();   ///< lambda_i [kg m^2], increasing
  Vec3 weight = Vec3::Zero();    ///< V_ji^2 [-], summing to 1
  StepResponse reference, disturbance;
  bool ok = false;               ///< false when the pose's kinematics failed (then the responses are empty)
};
RestLinearisation rest_linearisation(const ProblemSetup& setup, const LoopOptions& loop, double k_p, double k_d,
                                     int joint, int n);

/// What the margins job draws: the linear loops the Bode figure and the operating point show, and the nonlinear runs.
struct StepResponses {
  int n = 0;                                ///< samples of every response
  double period = 0;                        ///< T [s]
  std::vector<LoopStepResponses> loops;     ///< the operating point (J_lo, J_hi), then the shown loop when another
  RestLinearisation at_rest;                ///< the robot at rest, operating-point gains, joint 1
  NonlinearStep reference, disturbance;     ///< on joint 1
  ControllerType type = ControllerType::npdsmc;  ///< the nonlinear runs' law
  Gains si;                                 ///< and its SI gains
  bool relay = false;                       ///< sgn switching: the sliding term has no linear slope
};

/// The sizes of the nonlinear steps, small enough to stay linear: a step whose first torque k_p q_step is 10 % of the
/// torque limit, and a disturbance of 10 % of the torque limit.
double reference_step_size(double k_p, double torque_limit);
double disturbance_step_size(double torque_limit);

/// The role of loop_to_show(a) in the figures: "binding " + a.binding, or "unstable".
std::string shown_loop_role(const MarginAnalysis& a);

/// The responses for an analysis: linear for the operating point at J_lo and J_hi and for loop_to_show (its role
/// shown_loop_role) when it is another, of the robot linearised at rest, and nonlinear, on joint 1 at the sizes
/// above, all over step_horizon samples.
StepResponses step_responses(const ProblemSetup& setup, ControllerType type, const Gains& si, const MarginAnalysis& a);

}  // namespace deltatune
