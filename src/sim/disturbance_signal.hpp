// The time-only parts of a scenario's disturbance w(t) of (1), made once and shared by every run that needs them.
//
// A noise disturbance is a first-order AR(1) driven by normal draws from the scenario's seed, held per control
// period; a sine disturbance is sin(2 pi f (t - start) + phase) at the instants the integrator evaluates the plant.
// Neither depends on the robot's state or on the gains, so a tune, which simulates the same scenarios for every
// candidate, would otherwise draw the same numbers and evaluate the same sines hundreds of times (a normal draw costs
// about as much as a tenth of a whole control step). Both simulators read them from here; the values are the ones
// simulate() computed before, bit for bit (tests/test_disturbance_signal.cpp).
//
// Kept in a process-wide memo bounded in memory (oldest first out): a result never depends on whether a signal
// was made for it or found.
#pragma once

#include <deltatune/sim/simulator.hpp>

#include <cstddef>
#include <memory>
#include <vector>

namespace deltatune::detail {

/// The noise kind's w at control samples 0 .. samples - 1: w_0 = a z_0, w_(k+1) = e w_k + sqrt(1 - e^2) a z_(k+1)
/// with e = exp(-2 pi bandwidth period), z the draws of std::normal_distribution on std::mt19937_64(seed), a the
/// amplitude per joint. Requires d.kind == noise.
std::shared_ptr<const std::vector<Vec3>> noise_realisation(const Disturbance& d, double period, std::size_t samples);

/// sin(2 pi f (t - start) + phase) at every instant a run of `samples` control periods evaluates the plant with
/// this integrator and number of sub-steps: t = k T and, within the period, t + j h, t + j h + h / 2, t + j h + h
/// (h = T / substeps), each computed as the simulators compute it. `at` falls back to the C library's sin for an
/// instant it does not hold, so it is exact for any t. Requires d.kind == sine.
class SineSignal {
 public:
  SineSignal(const Disturbance& d, double period, int substeps, Integrator integrator, std::size_t samples);
  /// sin(2 pi f (t - start) + phase); `cursor` (start at 0, one per run) makes a run's nondecreasing instants O(1).
  /// Inline: an out-of-line call inside the batched step would spill every live vector register around it.
  double at(double t, std::size_t& cursor) const {
    const std::size_t n = t_.size();
    if (n == 0) return library_sin(t);
    std::size_t c = cursor < n ? cursor : n - 1;
    while (c + 1 < n && t_[c] < t) ++c;
    while (c > 0 && t_[c - 1] >= t) --c;
    if (t_[c] != t) return library_sin(t);
    cursor = c;
    return value_[c];
  }
  std::size_t bytes() const { return sizeof(*this) + (t_.capacity() + value_.capacity()) * sizeof(double); }

 private:
  double library_sin(double t) const;  // an instant the table does not hold
  double omega_, start_, phase_;
  std::vector<double> t_, value_;  // increasing instants and their sines
};
std::shared_ptr<const SineSignal> sine_signal(const Disturbance& d, double period, int substeps, Integrator integrator,
                                              std::size_t samples);

/// Empties the memo (tests: a signal made afresh equals one found).
void clear_disturbance_signals();
/// Bytes the memo holds now, and the most it holds (tests).
std::size_t disturbance_signals_bytes();
inline constexpr std::size_t kDisturbanceSignalsBudget = std::size_t{64} << 20;

}  // namespace deltatune::detail
