#pragma once
// The model-free control laws of the paper and its baselines (docs/design.md §5).
//
// NPD-SMC (10):  tau = K_p(q~) q~ + K_d(q~') q~' + H sgn(q~' + lambda q~),   q~ = q_d - q,  s = q~' + lambda q~
// Gain functions (13)-(14), per joint, read as
//   K_pi = clamp(K_p0 max(|q~_i|, delta_1)^(alpha_1 - 1), K_pmin, K_pmax)
//   K_di = clamp(K_d0 max(|q~'_i|, delta_2)^(alpha_2 - 1), K_dmin, K_dmax)
// Note (docs/design.md §5): with alpha < 1 the formula gives the LARGEST gain at small errors (capped at
// K_p0 delta^(alpha-1)), the opposite of the paper's Remark 3. We implement the formula.
// NPD = (10) without H; PD-SMC = (10) with K_p = K_p0, K_d = K_d0; PD = K_p0 q~ + K_d0 q~'.
// Remark 5: Switching::sat replaces sgn(s) by sat(s / phi).

#include <deltatune/robot/delta_model.hpp>

#include <cmath>
#include <string>
#include <string_view>

namespace deltatune {

enum class ControllerType { pd, npd, pdsmc, npdsmc };
enum class Switching { sgn, sat };
const char* to_string(Switching s);
/// Parses "sgn", "sat"; throws std::invalid_argument listing the valid names.
Switching parse_switching(std::string_view name);

const char* to_string(ControllerType c);
/// Parses "pd", "npd", "pdsmc", "npdsmc"; throws std::invalid_argument listing the valid names.
ControllerType parse_controller(std::string_view name);

/// Gains of (10), (13), (14). In SI joint-side units unless stated otherwise.
struct Gains {
  double K_p0 = 0;     ///< [N m / rad^alpha_1]
  double K_d0 = 0;     ///< [N m s^alpha_2 / rad^alpha_2]
  double K_pmin = 0;   ///< [N m / rad]
  double K_pmax = 0;   ///< [N m / rad]
  double K_dmin = 0;   ///< [N m s / rad]
  double K_dmax = 0;   ///< [N m s / rad]
  double lambda = 0;   ///< [1/s], > 0
  double alpha_1 = 1;  ///< [-], > 0
  double alpha_2 = 1;  ///< [-], > 0
  double delta_1 = 0;  ///< [rad], > 0
  double delta_2 = 0;  ///< [rad/s], > 0
  double H = 0;        ///< [N m], >= 0
  Switching switching = Switching::sgn;
  double phi = 0;      ///< boundary layer of s [rad/s], > 0 when switching = sat

  /// Checks signs and orderings (K_pmin <= K_pmax, K_dmin <= K_dmax). Names the key in *error.
  bool is_valid(std::string* error) const;
};

/// Names of the twelve tunable gains, in the order of Gains' members.
inline constexpr const char* kGainNames[12] = {"K_p0", "K_d0", "K_pmin", "K_pmax", "K_dmin", "K_dmax",
                                               "lambda", "alpha_1", "alpha_2", "delta_1", "delta_2", "H"};
/// Their SI joint-side units, in the same order (the comments of gains files, exported headers and tables).
inline constexpr const char* kGainUnits[12] = {"N m/rad^alpha_1", "N m s^alpha_2/rad^alpha_2", "N m/rad", "N m/rad",
                                               "N m s/rad", "N m s/rad", "1/s", "-", "-", "rad", "rad/s", "N m"};
/// The boundary layer phi is tunable too: index 12 (after the twelve gains of (10), (13), (14)).
inline constexpr int kPhiIndex = 12;
/// Index 0..11: the gain of kGainNames; kPhiIndex: phi.
double& gain_ref(Gains& g, int index);
double gain_value(const Gains& g, int index);
/// kGainNames[index], or "phi" for kPhiIndex.
const char* tunable_name(int index);
/// Index in kGainNames, kPhiIndex for "phi", or -1.
int gain_index(std::string_view name);

/// Units of a gains file (docs/design.md §5). Two angle channels and a torque unit:
///   e_user = position_scale * e_SI         (user position units per joint rad: K_p0, K_pmin, K_pmax, delta_1)
///   edot_user = velocity_scale * edot_SI    (user velocity units per joint rad/s: K_d0, K_dmin, K_dmax, delta_2)
///   tau_SI = torque_scale * tau_user         (joint N m per user torque unit)
/// The sliding variable is formed in the velocity channel's angle unit, s_user = edot_user + lambda e_v with
/// e_v = velocity_scale * e_SI, so s_user = velocity_scale * s_SI: lambda keeps its value in 1/s and phi is in the
/// velocity unit. By default the velocity unit is the position unit per second (velocity_scale = position_scale).
struct GainUnits {
  std::string position = "joint_rad";  ///< joint_rad | joint_deg | motor_rad | motor_deg
  std::string velocity = "joint_rad_s";  ///< joint_rad_s | joint_deg_s | motor_rad_s | motor_deg_s (angle unit per s)
  std::string torque = "joint_Nm";     ///< joint_Nm | motor_Nm
  double position_scale = 1.0;         ///< s_e
  double velocity_scale = 1.0;         ///< s_v
  double torque_scale = 1.0;           ///< s_o
  /// Builds the scales from unit names and the gear ratio; an empty velocity means the position unit per second
  /// (position + "_s"). Throws std::invalid_argument naming units.position, units.velocity or units.torque on an
  /// unknown name.
  static GainUnits from_names(const std::string& position, const std::string& torque, double gear_ratio,
                              const std::string& velocity = "");
};

/// Exact conversion of user-unit gains to SI joint side (docs/design.md §5), s_e, s_v, s_o as in GainUnits:
/// K_p0 -> s_o s_e^alpha_1 K_p0, K_pmin/max -> s_o s_e K, delta_1 -> delta_1 / s_e;
/// K_d0 -> s_o s_v^alpha_2 K_d0, K_dmin/max -> s_o s_v K, delta_2 -> delta_2 / s_v;
/// H -> s_o H; phi -> phi / s_v; lambda, alpha unchanged.
Gains to_si(const Gains& user, const GainUnits& units);

/// (13) and (14) for one joint.
double kp_gain(const Gains& g, double q_tilde);
double kd_gain(const Gains& g, double qdot_tilde);
/// sgn(s) or sat(s / phi) per the gains' switching option.
double switching_term(const Gains& g, double s);

/// The control law of the given type. Allocation-free, model-free. Builds the GainSchedule of g on each call: for
/// repeated calls with the same gains use the overload below.
Vec3 control_torque(ControllerType type, const Gains& g, const Vec3& q_tilde, const Vec3& qdot_tilde);

/// (13)-(14) with the clamp thresholds worked out once: for |e| beyond a threshold a clamp binds and no power is
/// computed. Gives kp_gain/kd_gain's values (to rounding at the thresholds). Built once per simulation.
class GainSchedule {
 public:
  explicit GainSchedule(const Gains& g);
  double kp(double e) const { return p_.gain(std::abs(e)); }
  double kd(double ed) const { return d_.gain(std::abs(ed)); }

  /// One gain function, x = |e| (or |e'|): gain(x) below.
  struct Piece {
    double K0 = 0, alpha = 1, delta = 0, kmin = 0, kmax = 0;
    double x_lo = 0, x_hi = 0;       ///< for max(x, delta) <= x_lo the gain is k_below, >= x_hi it is k_above
    double k_below = 0, k_above = 0;
    bool constant = false;           ///< the gain is k_below for every x
    /// constant: k_below; else with x' = max(x, delta): k_below, k_above, or clamp(K0 x'^(alpha - 1), kmin, kmax).
    double gain(double x) const;
  };
  const Piece& proportional() const { return p_; }  ///< (13)
  const Piece& derivative() const { return d_; }    ///< (14)

 private:
  static Piece make(double K0, double alpha, double delta, double kmin, double kmax);
  Piece p_, d_;
};

/// control_torque using a prepared schedule (the simulator's hot path).
Vec3 control_torque(ControllerType type, const Gains& g, const GainSchedule& sched, const Vec3& q_tilde,
                    const Vec3& qdot_tilde);

}  // namespace deltatune
