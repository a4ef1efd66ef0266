#pragma once
// Savitzky-Golay smoothing and differentiation of uniformly sampled signals (docs/design.md §10).
//
// For a window of n = 2m + 1 samples and polynomial order p, the filter fits
//   y(x) = sum_{j=0..p} a_j x^j   (x in samples, x = 0 at the window centre)
// by least squares and returns the k-th derivative at the evaluation point, y^(k)(x0) / h^k with h the sample
// period. Every output is a fixed linear combination of the window's samples (Savitzky & Golay 1964;
// Press et al., Numerical Recipes 3rd ed. §14.9). Near the ends, where a centred window does not fit, the
// first (last) n samples are used and the polynomial is evaluated off-centre at the wanted sample, so the output
// has the length of the input and no samples are dropped.

#include <string>
#include <vector>

namespace deltatune {

/// Window and order of one Savitzky-Golay filter.
struct SavGolSpec {
  int window = 25;  ///< n [samples], odd, >= order + 2 (so that the fit is over-determined)
  int order = 4;    ///< p [-], 1..8, and >= the highest derivative asked for

  /// Returns false and fills *error naming the field when the spec is unusable for derivatives up to max_deriv.
  bool IsValid(std::string* error, int max_deriv = 2) const;
};

/// Weights w_j (j = 0..n-1, over the window samples) such that sum_j w_j y_j = y^(deriv)(x0) with x0 in samples
/// relative to the window centre (|x0| <= m) and unit sample period. Throws std::invalid_argument on a bad spec.
std::vector<double> savgol_weights(const SavGolSpec& spec, int deriv, int x0);

/// The filtered signal (same length as y): k-th derivative [unit of y / s^k] for sample period period_s.
/// Requires y.size() >= spec.window; throws std::invalid_argument otherwise.
std::vector<double> savgol_filter(const std::vector<double>& y, const SavGolSpec& spec, int deriv, double period_s);

/// How a logged input (torque) relates to the sample instants.
enum class InputHold {
  zoh,    ///< u_k acts over [t_k, t_k+1) (zero-order hold, what `simulate` and digital drives do)
  sample  ///< u_k is an instantaneous sample of a smooth signal
};

/// The input-side companion of the second-derivative filter. The acceleration filter's weights annihilate
/// constants and ramps, so they factor as w = Delta^2 * K: y''_k = sum_i K_i (Delta^2 y)_(i+1) / h^2. Under a
/// zero-order hold the second difference is exact: Delta^2 q_c = h^2 (a_(c-1) + a_c) / 2 with a_c the acceleration
/// over [t_c, t_c+1), so the torque that matches the filtered acceleration in M qddot = tau - ... is
///   u_k = sum_i K_i (u_(i) + u_(i+1)) / 2   (zoh)   or   sum_i K_i u_(i+1)   (sample),
/// a smoother with unit gain at DC. Filtering the torque with the same kernel as the acceleration keeps the two
/// sides of (1) consistent even when the torque chatters at the sample rate, where any other smoother would not.
std::vector<double> savgol_matched_input(const std::vector<double>& u, const SavGolSpec& spec, InputHold hold);

/// K of savgol_matched_input at evaluation point x0 (length window - 2; sums to 1).
std::vector<double> savgol_accel_kernel(const SavGolSpec& spec, int x0);

}  // namespace deltatune
