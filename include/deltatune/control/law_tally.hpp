#pragma once
// Which part of the NPD-SMC law (10), (13)-(14) acted at each control sample: the tally behind the effective law
// (sim/effective_law.hpp). Per joint and sample, with x = |q~_i| (or |q~'_i|), a gain function of (13)-(14),
//   K(x) = clamp(K_0 max(x, delta)^(alpha - 1), K_min, K_max),
// is in one of four regions:
//   at_min  the clamp at K_min binds            (K_0, alpha, delta, K_max do not enter the torque)
//   at_max  the clamp at K_max binds            (K_0, alpha, delta, K_min do not enter)
//   floor   x <= delta and no clamp binds: K_0 delta^(alpha - 1)   (K_min, K_max do not enter)
//   power   x > delta and no clamp binds: K_0 x^(alpha - 1)        (K_min, K_max, delta do not enter; with
//           alpha = 1 the gain is K_0 for every x)
// and the switching term H sat(s / phi) is linear, (H / phi) s, while |s| < phi (the boundary layer).
// The regions follow GainSchedule's thresholds, so they name the branch GainSchedule::Piece::gain takes.
// Counting is a few comparisons per joint and allocates nothing (simulate() tallies every run).

#include <deltatune/control/controller.hpp>

#include <array>
#include <cstddef>

namespace deltatune {

enum class GainRegion { at_min = 0, at_max = 1, floor = 2, power = 3 };
const char* to_string(GainRegion r);  ///< "at_min", "at_max", "floor", "power"

/// Counts of joint samples (one per joint and control step) by region, and the extremes seen.
struct LawCounts {
  std::size_t samples = 0;                 ///< joint samples counted (3 per control step)
  std::size_t steps = 0;                   ///< control steps counted
  std::array<std::size_t, 4> kp{}, kd{};   ///< by GainRegion, (13) and (14)
  std::size_t s_inside = 0;                ///< joint samples with |s| < phi (with switching sat; else 0)
  std::size_t saturated_steps = 0;         ///< control steps with any joint at the torque limit
  double max_abs_e = 0, max_abs_ed = 0;    ///< max |q~_i| [rad], max |q~'_i| [rad/s] as the law saw them
  double max_abs_s = 0;                    ///< max |s_i| [rad/s]
  /// The smallest and largest |q~_i| (|q~'_i|) met in the power region (for the range of the gain there);
  /// +inf / 0 when none.
  double power_e_lo = HUGE_VAL, power_e_hi = 0, power_ed_lo = HUGE_VAL, power_ed_hi = 0;

  void merge(const LawCounts& o);
};

/// The classifier of one gain set, made once per run (it keeps what the constant case needs).
class LawCounter {
 public:
  LawCounter(const Gains& g, const GainSchedule& schedule);
  /// The region of one gain function at x = |e| (or |e'|).
  GainRegion kp_region(double abs_e) const { return region(p_, p_const_, abs_e); }
  GainRegion kd_region(double abs_ed) const { return region(d_, d_const_, abs_ed); }
  /// Adds one control step: the errors the law saw and whether the torque limit clamped.
  void add(LawCounts& c, const Vec3& e, const Vec3& ed, bool saturated) const;

 private:
  static GainRegion constant_region(const GainSchedule::Piece& p);
  static GainRegion region(const GainSchedule::Piece& p, GainRegion constant, double x);
  const Gains& g_;
  const GainSchedule::Piece& p_;
  const GainSchedule::Piece& d_;
  const GainRegion p_const_, d_const_;
  const bool sat_;
};

}  // namespace deltatune
