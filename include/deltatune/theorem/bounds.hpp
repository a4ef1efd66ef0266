#pragma once
// The model and trajectory constants of the stability theorem (15)-(17) (docs/design.md §8), estimated over a region of
// joint space. All values SI, joint side.
//
//   beta_1 = min over the region of lambda_min(M_n(q))        (P1), (4)      [kg m^2]
//   beta_2 = max over the region of lambda_max(M_n(q))        (P1), (4)      [kg m^2]   (bounds ||M_n|| in (24))
//   K_c    = max over the region and unit qdot of ||C_n(q, qdot)||   (P2), (5)   [kg m^2/rad]
//            C_n is linear in qdot, so ||C_n(q, qdot)|| <= K_c ||qdot|| for every qdot.
//   K_G    = max over the region of ||G_n(q)||               (P2), (5)      [N m]
//   V_m    = velocity_margin * max_t ||qdot_d(t)||, or given / fitted   Assumption 1, (7)   [rad/s]
//   mu     = K_c V_m (a bound on max ||C_n(q, qdot)|| along the motion), or fitted   theorem   [N m s/rad]
//   l_d    = bound on ||d(t)||, only from `fit` or given                 Assumption 2, (8)   [N m]
//   alpha_traj(lambda) = max_t ||qddot_d + lambda qdot_d||               Assumption 3, (9)   [rad/s^2]
//
// Regions:
//   tube: { q_d(t) + delta : t in [0, T], ||delta||_inf <= tube_margin }, with q_d(t) interpolated linearly between
//         the trajectory's samples (1 ms apart, so the interpolation moves q_d by < 1e-5 rad on the paper's paths).
//   box:  the problem's `region: box: {lo, hi}` [rad].
// Method: a dense grid of the region (per-axis grids including the bounds, Fibonacci directions on the unit
// hemisphere for K_c since ||C(q, -v)|| = ||C(q, v)||), then local refinement with NLopt's derivative-free
// LN_BOBYQA from the best samples, inside the region's bounds. Each estimate is the value at a point actually
// evaluated (a lower bound of the true extremum that converges to it), records the method, the number of model
// evaluations and where the extremum was found. A region that contains a singular or unreachable configuration is
// rejected: the constants are unbounded there.
//
// The safety factor multiplies every upper bound (beta_2, K_c, K_G, V_m, mu, l_d) once, on its raw value, whatever
// its source, and divides beta_1. alpha_traj is not scaled: it is a property of the desired trajectory, known
// exactly at the control samples.

#include <deltatune/theorem/bound_values.hpp>
#include <deltatune/sim/problem.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace deltatune {

enum class Region { tube, box };
const char* to_string(Region r);
/// Parses "tube" or "box"; throws std::invalid_argument listing the valid names.
Region parse_region(std::string_view name);

struct BoundsOptions {
  Region region = Region::tube;   ///< where q ranges: the tube around q_d(t), or the problem's joint box
  double tube_margin = 0.05;      ///< [rad] half-width (inf-norm) of the tube around q_d(t), in [0, 1]
  double velocity_margin = 1.2;   ///< [-] V_m = velocity_margin * max ||qdot_d||, in [1, 100]
  int samples = 8000;             ///< [-] joint configurations of the dense sampling stage, in [8, 10^7]
  int directions = 48;            ///< [-] unit-qdot directions per configuration for K_c (hemisphere), in [3, 10^5]
  int refine_starts = 6;          ///< [-] best samples refined locally with LN_BOBYQA, in [0, 1000]
  int refine_max_evals = 600;     ///< [-] model evaluations per local refinement, in [10, 10^6]
  double refine_xtol = 1e-10;     ///< [-] relative tolerance on the refinement variables, in (0, 0.1]
  double safety = 1.0;            ///< [-] multiplies every upper bound, divides beta_1, in [1, 100]

  /// Returns false and fills *error ("tube_margin = -1: expected ...") when a field is out of its range.
  bool is_valid(std::string* error) const;
};

/// One constant of the theorem with its provenance.
struct BoundEstimate {
  double value = 0;         ///< the value the theorem uses: raw * safety (raw / safety for beta_1)
  std::string unit;         ///< SI, joint side (bound_unit() of theorem/bound_values.hpp)
  std::string source;       ///< "estimated" | "fitted" | "given"
  std::string method;       ///< how the number was obtained, e.g. "grid 8000 + LN_BOBYQA from 6 starts"
  long samples = 0;         ///< model (or trajectory) evaluations behind the number; 0 when given
  Vec3 argmax_q = Vec3::Zero();  ///< where the extremum was found [rad] (valid when has_argmax)
  double safety = 1.0;      ///< safety factor applied to this bound
  double raw = 0;           ///< the value before the safety factor
  bool has_argmax = false;  ///< argmax_q is meaningful (estimated over the region or along the trajectory)
  Vec3 argmax_qdot = Vec3::Zero();  ///< K_c: the unit qdot direction of the maximum; V_m: qdot_d there [rad/s]
  double argmax_t = -1;     ///< time along the trajectory of the extremum [s], -1 when not on the trajectory
};

struct TheoremBounds {
  BoundEstimate beta_1, beta_2, K_c, K_G, V_m, mu;
  std::optional<BoundEstimate> l_d;   ///< absent unless fitted or given: (15) then cannot be checked
  Region region = Region::tube;
  double tube_margin = 0;             ///< [rad], tube only
  std::optional<JointBox> box;        ///< box only
  Vec3 region_lo = Vec3::Zero(), region_hi = Vec3::Zero();  ///< joint range the region spans [rad]
  double max_qdot_d = 0;              ///< max ||qdot_d|| along the trajectory [rad/s]
  double velocity_margin = 1.0;       ///< [-] used for V_m when estimated
  double safety = 1.0;                ///< [-] applied to every bound (see the header comment)
  std::vector<std::string> notes;     ///< provenance remarks (bounds file overrides, rederived mu, ...)
};

/// What every bounds table says of an unknown l_d.
inline constexpr const char* kUnknownLdHint = "give --ld VALUE or --bounds FILE (from `fit`)";

/// Calls f(name, estimate) for each bound in report order (beta_1, beta_2, K_c, K_G, V_m, mu, l_d); the estimate is
/// nullptr for an unknown l_d. One list for every table that shows them (certify's console and report).
template <class F>
void for_each_bound(const TheoremBounds& b, F&& f) {
  f("beta_1", &b.beta_1);
  f("beta_2", &b.beta_2);
  f("K_c", &b.K_c);
  f("K_G", &b.K_G);
  f("V_m", &b.V_m);
  f("mu", &b.mu);
  f("l_d", b.l_d ? &*b.l_d : static_cast<const BoundEstimate*>(nullptr));
}

/// Estimates beta_1, beta_2, K_c, K_G over the region, V_m from the trajectory, mu = K_c V_m. l_d stays empty.
/// box is required for Region::box (pass the problem's joint_box). Throws std::invalid_argument with a one-line
/// message starting with the key ("region.box: ..." or "tube_margin: ...") for invalid options, a missing box, or
/// a region that contains a singular or unreachable configuration.
TheoremBounds estimate_bounds(const DeltaModel& model, const Trajectory& traj, const BoundsOptions& opt,
                              const std::optional<JointBox>& box);

/// Fitted or given values of a bounds file override the estimates (mu, l_d, V_m, K_c, ...). The file holds raw
/// values: b.safety is applied on top. mu, when still estimated, is rederived as K_c V_m from the new values.
void apply_bounds_file(TheoremBounds& b, const BoundsFile& f);

/// Sets one bound (a kBoundNames name) to a raw value with source "given" (e.g. --ld, --vm); rederives mu when it
/// is still estimated. Throws std::invalid_argument naming `key` for an unknown name or a negative/non-finite value.
void give_bound(TheoremBounds& b, const std::string& name, double raw_value, const std::string& key);

/// Assumption 1 (||qdot|| <= V_m) must hold along the reference itself, so a V_m below max ||qdot_d|| is not a
/// bound of this motion: certify would pass (15) by algebra only, and tune would search for gains no bound
/// certifies. `who` names where V_m came from ("--vm 2", "FILE: bounds.V_m.value 2"). Throws InputError.
void check_v_m_covers_reference(const TheoremBounds& b, const std::string& who);

/// max_k ||qddot_d(t_k) + lambda qdot_d(t_k)|| over the trajectory samples (9) [rad/s^2].
double alpha_traj(const Trajectory& traj, double lambda);
/// Same, also returning the time of the maximum [s].
double alpha_traj(const Trajectory& traj, double lambda, double* t_argmax);

/// The bounds as a bounds file (raw values, before the safety factor) for `bounds --out`; provenance_yaml is a
/// YAML mapping text (may be empty).
BoundsFile to_bounds_file(const TheoremBounds& b, const std::string& provenance_yaml);

/// Extreme values of M, C, G at one configuration (the functions the estimator maximises), for tests and tools.
/// Returns the model's status; the outputs are set only when it is ok.
struct PointConstants {
  double lambda_min_M = 0, lambda_max_M = 0;  ///< [kg m^2]
  double norm_G = 0;                          ///< [N m]
  KinStatus status = KinStatus::ok;
};
PointConstants point_constants(const DeltaModel& model, const Vec3& q);
/// ||C_n(q, v)|| for a direction v (normalised inside; v != 0) [kg m^2/rad per unit ||qdot||].
double coriolis_norm(const DeltaModel& model, const Vec3& q, const Vec3& v);

}  // namespace deltatune
