#pragma once
// Advice that can be followed, each piece measured or checked with the code that judged the gains.
//
// Margins: when the sampled-data margins (theorem/margins.hpp) miss their targets, the nearest gain changes that
// meet them, each found and then checked by analyse_margins itself:
//   gain scales  (13) and (14) scaled as whole functions, K_p(e) -> a K_p(e) (K_p0, K_pmin, K_pmax times a) and
//                K_d(e') -> b K_d(e') (K_d0, K_dmin, K_dmax times b), with (a, b) on a log grid over
//                [1/8, 8]^2; the pair nearest to (1, 1) in |log a| + |log b| whose margins hold;
//   boundary layer (sat switching with H > 0) phi -> c phi on a log grid over [1/8, 8], the c nearest to 1:
//                the linearised gains k_p = K_p + lambda H/phi, k_d = K_d + H/phi move with H/phi alone.
// A candidate is screened with the tuner's corner search (MarginSearch{2}) and accepted only when the caller's
// search (certify's grid) also holds. Only the margins are checked: (15)-(17) must be re-certified for the new gains.
//
// Theorem: for each failing inequality of (15)-(17) its dominant right-side term (e.g. alpha_traj beta_2 = 2.14 N m)
// and, for (15), the knobs that move its right side, each with its effect measured by theorem_margins() on
// recomputed terms:
//   a_max    the trajectory resampled with a_max x f (f = 0.8 and the largest f in (0, 1] that meets (15), by
//            bisection): alpha_traj from the new samples, V_m scaled with max ||qdot_d|| when it was estimated from
//            the trajectory (a given or fitted V_m is kept), beta_2, K_c, K_G kept (the path is the same);
//   lambda   lambda x 0.5: alpha_traj(lambda) recomputed, (16)-(17) too (they also fall with lambda);
// and the H that (15) needs flagged when it is at or above the plant's torque limit (no torque can deliver it).

#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/theorem/margins.hpp>

#include <array>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

enum class MarginAdviceKind { gain_scales, boundary_layer };

struct MarginAdvice {
  MarginAdviceKind kind = MarginAdviceKind::gain_scales;
  double kp_scale = 1, kd_scale = 1, phi_scale = 1;  ///< a, b, c above [-]
  Gains gains;                                       ///< the changed SI gains
  MarginAnalysis check;                              ///< analyse_margins of `gains` with the caller's search: holds
  std::string change;                                ///< one line: what to change, with the new values
};

/// The advice for gains whose analysis `a` (of analyse_margins(type, si, a.J_lo, a.J_hi, a.loop, a.targets, search))
/// missed its targets: at most one of each kind, gain scales first; empty when `a` holds or nothing on the grids
/// meets the targets.
std::vector<MarginAdvice> margin_advice(const MarginAnalysis& a, ControllerType type, const Gains& si,
                                        const MarginSearch& search);

/// margin_advice() of certify's or tune's analysis, when there is one; empty when it holds.
std::vector<MarginAdvice> margin_advice(const std::optional<MarginAnalysis>& a, ControllerType type, const Gains& si,
                                        const MarginSearch& search);

/// The console's lines: none when `a` is empty or holds; else one per advice ("  advice: ... -> worst PM ...,
/// GM ..., M_s ...: targets met"), or one line saying that no scale on the grids meets the targets.
std::vector<std::string> margin_advice_lines(const std::optional<MarginAnalysis>& a,
                                             const std::vector<MarginAdvice>& advice);

/// One knob of (15) and its measured effect.
struct TheoremKnob {
  std::string knob;            ///< "a_max x 0.8 (12 m/s^2)", "lambda x 0.5 (0.739 1/s)"
  double margin_15 = 0;        ///< (15)'s margin H - right side with the knob turned [N m]
  std::array<double, 3> margins{};  ///< (15), (16), (17) with the knob turned [their units]
  std::string text;            ///< one line
};

struct TheoremAdvice {
  /// Per failing inequality: "(15) short by 0.3754 N m: dominant term alpha_traj beta_2 = 2.14 N m (57 % of the
  /// right side)".
  std::vector<std::string> dominant;
  bool h_above_limit = false;  ///< (15) needs H at or above the torque limit
  std::string h_limit_text;    ///< the line saying so
  std::vector<TheoremKnob> knobs;  ///< (15)'s knobs (when (15) fails), measured
  std::optional<double> a_max_meeting_15;  ///< the largest a_max [m/s^2] with which (15) holds, when one <= a_max
};

/// The advice on a certificate `c` of gains `si` (the theorem's gains) on the bounds `b`, for the problem `setup`
/// (its trajectory spec and period, the torque limit of its base plant). Empty when (15)-(17) hold.
TheoremAdvice theorem_advice(const ProblemSetup& setup, const Gains& si, const Certificate& c, const TheoremBounds& b);

/// The console's lines ("  dominant: ...", "  knob: ...", "  torque limit: ..."); none when the advice is empty.
std::vector<std::string> theorem_advice_lines(const TheoremAdvice& advice);

}  // namespace deltatune
