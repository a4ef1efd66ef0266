#pragma once
// Sampled-data robustness margins of the linearised loop (docs/design.md §11).
//
// The theorem (15)-(17) is continuous-time; the controller runs every T behind a zero-order hold and its torque
// takes effect d = `delay_steps` periods after the sample it was computed from. Near the trajectory (small errors)
// the gain functions are constant, sat(s/phi) = s/phi, and with the same gains on every joint the loop decouples
// along the eigenvectors of M into three scalar loops of inertia J in [beta_1, beta_2]. One scalar loop, broken at
// the plant input:
//   plant under ZOH, exactly:  x = (q, qdot),  x+ = A x + B u,  A = [[1, T], [0, 1]],  B = [T^2/(2J), T/J]
//   law:                       u_k = k_p e_(k-d) + k_d v_(k-d)   (v: measured velocity, or (q_k - q_(k-1))/T)
//   loop:                      L(z) = z^-d [k_p  k_d] (zI - A)^-1 B,   z = exp(j w T), 0 < w <= pi/T
// With measured velocity L(z) = z^-d (k_p T^2 (z+1) + 2 k_d T (z-1)) / (2 J (z-1)^2); with the backward
// difference L(z) = z^-d T (z+1) (k_p T z + k_d (z-1)) / (2 J z (z-1)^2). L depends on k_p/J and k_d/J only.
// Linearised gains: k_p = K_p + lambda H/phi, k_d = K_d + H/phi for a boundary-layer law (H = 0 for NPD, PD).
// The incremental gains of (13)-(14) range over [min(1, alpha_1) K_pmin, max(1, alpha_1) K_pmax] (K_d likewise);
// at the operating point (|e| < delta) they are K_delta = clamp(K_0 delta^(alpha - 1)).
//
// Figures per loop: gain margins GM up and down [dB] (where the Nyquist curve crosses the negative real axis),
// phase margin PM [deg] at the gain crossover w_c, delay margin PM / w_c [s, periods], peak sensitivity
// M_s = max |1/(1+L)|, symmetric disk margin alpha = 1 / max |(1 - L) / (2 (1 + L))| with its guaranteed gain
// range [(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)] and phase +-2 atan(alpha/2) (Seiler, Packard, Gahinet,
// "An introduction to disk margins", IEEE Control Systems Magazine, 2020), and the closed-loop spectral radius
// (largest root modulus of the characteristic polynomial, < 1 stable), also with `extra_delay` more periods.

#include <deltatune/control/controller.hpp>
#include <deltatune/control/loop.hpp>
#include <deltatune/sim/simulator.hpp>

#include <complex>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

// The loop the margins are computed for is a LoopOptions (control/loop.hpp): its period T, its delay d =
// delay_steps, and the backward difference when it has an encoder (backward_difference()); its torque limit does
// not enter the linearised loop.
//
// The delay's kind does not change the margins, on purpose. A measurement delay compares q(k - d) with q_d(k)
// instead of q_d(k - d): its error is the computation kind's plus q_d(k) - q_d(k - d), a function of the reference
// alone. That term enters the loop as an input beside the reference; it moves the tracking error, not L(z), whose
// feedback path is z^-d for both kinds. So every figure here is the same for both (tests/test_margins.cpp), and
// `delay_kind` is carried for the reports and for a caller that judges tracking.

/// Targets (defaults after MATLAB looptune and servo practice): PM >= 45 deg, GM >= 7.6 dB, M_s <= 2, and stable
/// with `extra_delay` more periods of delay than the plant has.
struct MarginTargets {
  double pm_deg = 45.0;   ///< > 0
  double gm_db = 7.6;     ///< >= 0
  double ms = 2.0;        ///< >= 1
  int extra_delay = 1;    ///< >= 0
  /// Fills *error naming the key (prefixed by `where`, e.g. "constraints.margins") when out of range.
  bool is_valid(std::string* error, const std::string& where) const;
};

/// The figures of one scalar loop (J, k_p, k_d).
struct LoopMargins {
  double J = 0, k_p = 0, k_d = 0;   ///< [kg m^2], [N m/rad], [N m s/rad]
  double gm_up_db = 0;              ///< gain increase to instability [dB], +inf when none below Nyquist
  double gm_down_db = 0;            ///< gain decrease to instability [dB] (<= 0), -inf when none
  double gm_db = 0;                 ///< min(gm_up_db, -gm_down_db) [dB]
  double gm_factor = 1;             ///< the gain scale of the binding direction (10^(+-gm_db/20)) [-]
  double w_gm = 0;                  ///< phase-crossover frequency of the binding direction [rad/s]
  double pm_deg = 0;                ///< min over gain crossovers of 180 + arg L [deg]; -180 when none
  double wc = 0;                    ///< gain crossover of the PM [rad/s]
  double delay_margin_s = 0;        ///< min over crossovers of PM / w_c [s], 0 when PM <= 0
  double delay_margin_periods = 0;  ///< delay_margin_s / T [-]
  double ms = 0;                    ///< max |S| [-]
  double w_ms = 0;                  ///< where [rad/s]
  double disk_alpha = 0;            ///< symmetric disk margin [-]
  double disk_gain_lo = 0, disk_gain_hi = 0;  ///< guaranteed simultaneous gain range [-]
  double disk_phase_deg = 0;        ///< guaranteed phase variation +- [deg]
  double spectral_radius = 0;       ///< closed loop at the loop's delay [-]
  double spectral_radius_extra = 0; ///< closed loop with the targets' extra delay [-]
  bool stable() const { return spectral_radius < 1.0; }
};

/// Evaluates one loop. `extra_delay` >= 0 sets spectral_radius_extra. k_p, k_d >= 0, J > 0.
LoopMargins loop_margins(const LoopOptions& loop, double J, double k_p, double k_d, int extra_delay);

/// L(exp(j w T)) of one loop, for plots and tests.
std::complex<double> loop_response(const LoopOptions& loop, double J, double k_p, double k_d, double w);

/// Closed-loop characteristic polynomial of one loop (coefficients, highest power first) and its roots' largest
/// modulus. For tests and reports.
std::vector<double> characteristic_polynomial(const LoopOptions& loop, double J, double k_p, double k_d);
double spectral_radius(const LoopOptions& loop, double J, double k_p, double k_d);

/// Relay (sgn) chattering predicted by the describing function N(a) = 4H/(pi a) (docs/design.md §11), from the
/// loop that the relay on s = e' + lambda e sees with the linear PD part closed.
struct ChatterPrediction {
  bool predicted = false;   ///< false when the relay loop never reaches -180 deg
  double frequency_hz = 0;  ///< oscillation frequency [Hz]
  double amplitude_s = 0;   ///< amplitude of s [rad/s]
  double amplitude_q = 0;   ///< amplitude of the joint error [rad]
  double torque_index = 0;  ///< predicted mean |delta tau| per step of the relay part, 4 H f T [N m]
};

/// The whole analysis of a gain set: the operating point at both inertia extremes, and the worst case over the
/// J x K_p x K_d box (its corners and a grid in (k_p/J, k_d/J), on which L depends).
struct MarginAnalysis {
  LoopOptions loop;
  MarginTargets targets;
  double J_lo = 0, J_hi = 0;          ///< [kg m^2] (beta_1, beta_2)
  double kp_lo = 0, kp_hi = 0;        ///< linearised proportional slope range [N m/rad]
  double kd_lo = 0, kd_hi = 0;        ///< linearised derivative slope range [N m s/rad]
  double kp_op = 0, kd_op = 0;        ///< at the operating point
  bool relay = false;                 ///< sgn switching: no linear slope for H, chattering predicted instead
  std::vector<LoopMargins> operating_point;  ///< at J_lo and J_hi
  /// Worst value of each figure over the box (each figure's own minimiser or maximiser).
  double worst_gm_db = 0, worst_pm_deg = 0, worst_wc = 0, worst_delay_margin_s = 0, worst_delay_margin_periods = 0;
  double worst_ms = 0, worst_disk_alpha = 0, worst_spectral_radius = 0, worst_spectral_radius_extra = 0;
  /// The loop of the binding figure (the one with the least margin relative to its target).
  LoopMargins where;
  std::string binding;                ///< "gm", "pm", "ms", "stability" or "extra_delay"
  /// The loop where each worst figure was found (the first loop of the search with that value; the operating point
  /// counts): the worst PM, GM, M_s, delay margin and the largest spectral radius.
  LoopMargins worst_pm_loop, worst_gm_loop, worst_ms_loop, worst_delay_margin_loop, worst_radius_loop;
  std::optional<ChatterPrediction> chatter;
  bool holds = false;                 ///< every target met by the worst case, and stable
  std::vector<std::string> failures;  ///< one line per target missed
};

/// How dense the box search is: corners only (the tuner) or corners plus an n x n grid (certify).
struct MarginSearch {
  int grid = 5;  ///< points per axis of the (k_p/J, k_d/J) grid, >= 2; corners are always included
};

/// The range of the incremental gain d(K(e) e)/de of (13) (or (14)) over every error e >= 0, exactly: K_delta
/// for |e| < delta, the clamp value where a clamp binds, alpha K(e) where it does not.
struct SlopeRange {
  double lo = 0, hi = 0, at_zero = 0;  ///< at_zero = K_delta = clamp(K_0 delta^(alpha - 1), K_min, K_max)
};
SlopeRange incremental_gain_range(double K0, double alpha, double delta, double kmin, double kmax);

/// Runs the analysis for a law and its SI gains, with J in [beta_1, beta_2].
MarginAnalysis analyse_margins(ControllerType type, const Gains& si, double beta_1, double beta_2,
                               const LoopOptions& loop, const MarginTargets& targets, const MarginSearch& search);

/// One loop of an analysis with what it is the worst of: "unstable" (the largest spectral radius, when >= 1),
/// "pm", "gm", "ms" or "delay_margin".
struct WorstLoop {
  std::string role;
  LoopMargins loop;
};

/// The worst loop of each margin, the unstable loop first when there is one (spectral radius >= 1 at the plant's
/// delay), then PM, GM, M_s and delay margin. A loop worst in several figures is listed once per figure.
std::vector<WorstLoop> worst_loops(const MarginAnalysis& a);

/// The loop the figures draw first: the least stable loop when one is unstable (spectral radius >= 1), else the
/// binding loop `where`. (A loop that is unstable outright tells more than the figure that binds, e.g. an M_s.)
const LoopMargins& loop_to_show(const MarginAnalysis& a);

/// The frequency response of one loop on a grid of frequencies, for Bode, sensitivity and Nyquist views:
///   L[i]              = loop_response(loop, J, k_p, k_d, omega[i])   (L(exp(j w T)), see the top of this file)
///   mag_db[i]         = 20 log10 |L[i]| [dB] (-inf where L = 0: z = -1 with the backward difference)
///   phase_deg[i]      = arg L[i] [deg], unwrapped along the grid (steps of at most 180 deg), phase_deg[0] in (-360, 0]
///   sensitivity_db[i] = 20 log10 |1 / (1 + L[i])| [dB]
/// So PM = 180 + phase_deg (mod 360) where mag_db crosses 0, GM = -mag_db where phase_deg crosses -180 (mod 360), and
/// M_s = 10^(max sensitivity_db / 20), to the grid's resolution.
struct FrequencyResponse {
  std::vector<double> omega;  ///< [rad/s], as given
  std::vector<std::complex<double>> L;
  std::vector<double> mag_db, phase_deg, sensitivity_db;
};
/// omegas: increasing, in (0, pi/T]. The phase unwraps correctly when L turns less than 180 deg between neighbours.
FrequencyResponse frequency_response(const LoopOptions& loop, double J, double k_p, double k_d,
                                     const std::vector<double>& omegas);

/// n >= 2 log-spaced frequencies from w_lo to the Nyquist frequency pi/T (the last exactly pi/T), 0 < w_lo < pi/T.
std::vector<double> log_frequencies(const LoopOptions& loop, double w_lo, int n);

/// Graded constraints for the tuner, each <= 0 when met and about [-1, 1] in scale:
///   (pm_target - pm) / pm_target, (gm_target - gm) / max(gm_target, 1), (ms - ms_target) / ms_target,
///   worst spectral_radius - 1 and worst spectral_radius_extra - 1 (each + a 1e-9 strictness margin).
struct MarginConstraints {
  double pm = 0, gm = 0, ms = 0, stability = 0, extra_delay = 0;
};
MarginConstraints margin_constraints(const MarginAnalysis& a);

}  // namespace deltatune

namespace deltatune {

/// The nonlinear evidence beside the predicted delay margin: every scenario simulated with its delay raised one
/// period at a time, until its RMSE doubles against its own delay, a step reaches the torque limit (when none did
/// at its own delay), or it does not finish.
struct DelaySweepScenario {
  std::string scenario;
  bool sampled = false;                    ///< a `monte_carlo:` scenario
  int base_delay = 0;                      ///< the scenario's own delay_steps [periods]
  std::vector<int> delays;                 ///< simulated delays, base first [periods]
  std::vector<double> rmse;                ///< RMSE (34) at each [m]
  std::vector<double> saturated_fraction;  ///< at each [-]
  std::vector<SimStatus> status;
  int first_event_delay = -1;              ///< first delay with an event, -1 when none within the sweep
  std::string event;                       ///< "rmse doubled", "saturated", "diverged", ... or "" for none
};

struct DelaySweep {
  std::vector<DelaySweepScenario> scenarios;
  int predicted_first_unstable = -1;  ///< the plant's delay + ceil(worst delay margin in periods), linear analysis
  int required_delay = 0;             ///< the delay every scenario must survive (plant delay + extra_delay)
  bool holds = true;                  ///< no scenario has an event at or below required_delay
};

class Cluster;  // parallel/cluster.hpp

/// Runs the sweep up to `max_delay` (<= kMaxDelaySteps) or the first event of each scenario; with a cluster (every rank
/// calling) the scenarios are shared out as collect_evidence does.
DelaySweep delay_sweep(const DeltaModel& nominal, const Trajectory& traj, ControllerType type, const Gains& si,
                       const std::vector<Scenario>& scenarios, const SimOptions& options, const MarginAnalysis& margins,
                       int max_delay, const Cluster* cluster = nullptr);

}  // namespace deltatune
