#pragma once
// The theorem's three conditions on the gains (paper §3.2, docs/design.md §8), with every term, margins and the
// smallest single-gain change that would make a failing one hold; and the simulation evidence behind Assumptions 1 and
// 2 and the Lyapunov function (18). All quantities SI, joint side; lambda, K_pmin, K_dmin, K_dmax and H from the gains.
//
//   (15)  H           > alpha_traj beta_2 + K_c V_m^2 + lambda beta_2 V_m + K_G + l_d
//   (16)  2 lambda K_pmin > 2 lambda mu + 2 lambda^2 mu + lambda K_dmax
//   (17)  2 K_dmin    > 2 lambda mu + 2 mu + lambda K_dmax
//
// alpha_traj is the paper's alpha of (9) (a trajectory bound), not the exponents alpha_1, alpha_2.
// (16) and (17) come from Young's inequality (28) applied with weight 1 to ||q~|| ||q~'||, which adds rad^2 and
// rad^2/s^2: their terms are not of one physical unit, and the conditions hold as numbers in SI (seconds).
// l_d missing: (15) cannot be checked. It is then reported with holds = false and checkable = false; its rhs and
// terms leave l_d out, so its margin is the largest l_d for which (15) would hold (the "l_d budget").
//
// Lyapunov function (18), per joint sum:  V = 1/2 s^T M_n(q) s + sum_i int_0^{q~_i} sigma K_pi(sigma) d sigma,
// with s = q~' + lambda q~ and K_pi of (13). The integral is computed in closed form (kp_integral).
//
// `certify --json` schema (deltatune-certificate/1), top-level keys:
//   schema, problem, problem_file, gains_file, controller, gains_units,
//   gains_si {K_p0 ... H, switching, boundary_layer}  (the SI values that were checked),
//   bounds {beta_1, beta_2, K_c, K_G, V_m, mu, l_d (null when unknown), alpha_traj}, each
//          {value, unit, source, method, samples, safety, raw, argmax_q ([rad] or null), argmax_t ([s] or null)},
//   region {kind, tube_margin_rad, box_lo_rad, box_hi_rad, joint_lo_rad, joint_hi_rad},
//   inequalities [ {id, expression, unit, lhs_name, lhs, rhs, terms [{name, value}], margin, relative_margin,
//                   holds, checkable, suggestion, changes [{gain, relation, threshold, current, unit,
//                   relative_change, valid_alone, note}]} ],
//   algebra_holds, assumptions (only with --simulate: {scenarios [...], assumption_1_holds, assumption_2_holds
//   (null when l_d unknown), all_finished, inside_region, max_qdot_norm, max_d_norm, holds}), margins, delay_sweep,
//   sampled_plants, holds (the verdict's), verdict (verdict/verdict.hpp: {holds, parts {theorem, margins,
//   simulation, spec}}, io/json_io.hpp verdict_json), verdict_text, l_d_origin {kind (none | given | bounds_file |
//   recorded | simulated), text}, notes, feedforward. The job behind it: verdict/verdict.hpp around
//   theorem/certify.hpp.
// Exit code 0 needs the verdict to hold: algebra_holds, the margins and, with --simulate, assumptions.holds (every
// run finished, Assumptions 1 and 2 held), the delay sweep and the spec part. The Vdot > 0 fraction and inside_region
// are evidence to read, not pass/fail: with sgn at 1 ms, Vdot > 0 on many steps is expected (chattering) even when the
// theorem's conditions hold.

#include <deltatune/control/controller.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/margins.hpp>

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace deltatune {

class Cluster;  // parallel/cluster.hpp

/// One single-gain change that makes one inequality hold, all other gains and bounds unchanged.
struct GainChange {
  std::string gain;            ///< "H", "K_pmin", "K_dmin", "K_dmax" or "lambda"
  std::string relation;        ///< ">" or "<": the gain must be strictly above / below threshold
  double threshold = 0;        ///< SI, unit below
  double current = 0;          ///< the gain's present SI value
  std::string unit;            ///< "N m", "N m/rad", "N m s/rad", "1/s"
  double relative_change = 0;  ///< |threshold - current| / current (1 when current = 0) [-]
  bool valid_alone = true;     ///< false when the change alone breaks K_pmin <= K_pmax or K_dmin <= K_dmax
  std::string note;            ///< side effects on the other inequalities
};

struct InequalityCheck {
  std::string id;          ///< "15", "16", "17"
  std::string expression;  ///< the inequality as text
  std::string unit;        ///< unit of the left side (SI numbers; see the header comment for (16), (17))
  std::string lhs_name;    ///< "H", "2 lambda K_pmin", "2 K_dmin"
  double lhs = 0, rhs = 0;
  std::vector<std::pair<std::string, double>> terms;  ///< right-side terms in the paper's order; sum = rhs
  double margin = 0;            ///< lhs - rhs
  double relative_margin = 0;   ///< margin / rhs (margin / |lhs| when rhs = 0; 0 when both are 0) [-]
  bool holds = false;           ///< checkable and margin > 0 (strict, as in the paper)
  bool checkable = true;        ///< false for (15) when l_d is unknown
  std::string suggestion;       ///< one line for the user when it fails, e.g. "H > 3.41 N m (now 2 N m, +70.5 %)"
  std::vector<GainChange> changes;  ///< every single-gain fix, valid ones first, smallest relative change first
};

/// Assumption and Lyapunov evidence of one simulated scenario (certify --simulate).
struct ScenarioEvidence {
  std::string scenario;
  bool sampled = false;  ///< a `monte_carlo:` scenario (the console summarises these)
  SimStatus status = SimStatus::ok;
  std::string message;
  long steps = 0;
  double max_qdot_norm = 0, t_max_qdot = 0;  ///< max ||qdot(t)|| [rad/s] and when [s] (Assumption 1)
  bool assumption_1 = true;                  ///< max ||qdot|| <= V_m
  double max_d_norm = 0, t_max_d = 0;        ///< max ||d(t)|| [N m], d from (3) exactly (Assumption 2)
  std::optional<bool> assumption_2;          ///< max ||d|| <= l_d; empty when l_d is unknown
  double vdot_positive_fraction = 0;         ///< fraction of interior control steps with Vdot > 0, V from (18) [-]
  double max_vdot = 0, t_max_vdot = 0;       ///< largest central-difference Vdot [W] and when [s]
  double V_start = 0, V_max = 0, V_end = 0;  ///< V of (18) [J]
  double rmse_m = 0, final_error_m = 0;      ///< Cartesian RMSE (34) and final |x - x_d| [m]
  double rms_joint_error_rad = 0, final_joint_error_rad = 0;  ///< RMS and final ||q~|| [rad]
  double max_q_tilde_inf = 0;  ///< max_t ||q~(t)||_inf [rad]
  /// q(t) stayed in the region the bounds hold on (tube: ||q~||_inf <= margin, a sufficient test; box: q in the
  /// box). Informational: not part of holds(), since the region is the user's choice.
  bool inside_region = true;
  /// Finished, Assumption 1 held and Assumption 2 held (false when l_d is unknown).
  bool holds() const;
};

struct SimulationEvidence {
  std::vector<ScenarioEvidence> scenarios;
  bool all_finished = true;          ///< every run reached the end (no divergence or singularity)
  bool assumption_1 = true;          ///< on every scenario
  std::optional<bool> assumption_2;  ///< on every scenario; empty when l_d is unknown
  double max_qdot_norm = 0, max_d_norm = 0;
  std::string max_qdot_scenario, max_d_scenario;
  bool inside_region = true;  ///< on every scenario (informational)
  bool holds() const;  ///< all_finished && assumption_1 && assumption_2 == true
};

struct Certificate {
  std::array<InequalityCheck, 3> inequalities;  ///< (15), (16), (17)
  bool holds = false;        ///< the algebra: all three hold
  double alpha_traj = 0;     ///< the (9) bound used [rad/s^2]
  Gains gains_si;            ///< the SI gains that were checked
  std::vector<std::string> notes;               ///< situation-specific remarks (l_d unknown, boundary layer, ...)
  std::optional<SimulationEvidence> assumptions;  ///< set by certify --simulate
  std::optional<MarginAnalysis> margins;          ///< sampled-data margins (unless certify --margins off)
  std::optional<DelaySweep> delay_sweep;          ///< with margins and --simulate
  /// The verdict behind exit code 0: the algebra holds, the margins hold (when analysed) and, when simulated, the
  /// evidence holds and no scenario breaks down within the targets' extra delay.
  bool overall_holds() const {
    return holds && (!assumptions || assumptions->holds()) && (!margins || margins->holds) &&
           (!delay_sweep || delay_sweep->holds);
  }
};

/// Checks (15)-(17). Pure algebra; only the small vectors and, for failing inequalities, the suggestion strings
/// allocate. gains_si must be valid (Gains::is_valid).
Certificate check_theorem(const Gains& si, const TheoremBounds& b, double alpha_traj);

/// Rewrites the suggested changes of a certificate (each GainChange's threshold, current value and unit, and the
/// suggestion texts) in a gains file's units, for printing beside that file: H in the torque unit, K_pmin/K_pmax
/// per the position unit, K_dmin/K_dmax per the velocity unit, lambda unchanged. Notes keep their SI figures.
void express_changes_in(Certificate& cert, const GainUnits& units);

/// lhs - rhs of (15), (16), (17), allocation-free, for optimiser constraints (> 0 means it holds). (15) leaves out
/// l_d when it is unknown (the l_d budget): test b.l_d before trusting margins[0].
std::array<double, 3> theorem_margins(const Gains& si, const TheoremBounds& b, double alpha_traj);

/// The gains the theorem sees for a law: NPD-SMC as is; PD-SMC has K_p = K_p0 and K_d = K_d0 fixed, so
/// K_pmin = K_pmax = K_p0 and K_dmin = K_dmax = K_d0; NPD has H = 0; PD both.
Gains theorem_gains(ControllerType type, const Gains& si);

/// Standing notes every certificate should print (continuous time vs sampling and sgn, Assumption 1 along the
/// whole motion, the units of (16)-(17), what the bounds do not cover).
std::vector<std::string> standard_notes(const Gains& si, double period_s);

/// int_0^e sigma K_p(sigma) d sigma for one joint with K_p of (13), exact (piecewise closed form) [J].
double kp_integral(const Gains& g, double e);

/// (18): 1/2 s^T M_n s + sum_i kp_integral(g, q~_i) [J].
double lyapunov_V(const Mat3& M_n, const Vec3& s, const Gains& g, const Vec3& q_tilde);

/// Evidence from one recorded trace (Trace of simulate with record_trace): V of (18) with M_n at the true q,
/// Vdot by central differences at the control period, Assumptions 1 and 2 against b.V_m and b.l_d.
ScenarioEvidence evidence_from_trace(const DeltaModel& nominal, const Gains& theorem_si, const Trace& trace,
                                     double period_s, const TheoremBounds& b);

/// Runs every scenario with record_trace and the exact d(t), and collects the evidence. With a cluster of more
/// than one rank (every rank calling), scenario i is simulated on rank i mod size and every rank gets it all.
SimulationEvidence collect_evidence(const DeltaModel& nominal, const Trajectory& traj, ControllerType type,
                                    const Gains& si, const std::vector<Scenario>& scenarios, const TheoremBounds& b,
                                    SimOptions options, const Cluster* cluster = nullptr);

}  // namespace deltatune
