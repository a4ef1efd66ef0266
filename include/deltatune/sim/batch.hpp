#pragma once
// Many runs under one law, simulated together in SIMD lanes (structure of arrays): the scenarios of a tune
// candidate, a Monte Carlo sample, a certificate's evidence differ only in the plant, and a tune's sampled candidates
// only in the gains; all run in lockstep over the same trajectory, so one vector instruction advances several of
// them. Each lane has its own plant (masses, friction, disturbance, encoder, delay, torque limit, initial error), its
// own gains and its own status: a lane that diverges stops contributing and the others go on.
//
// The lanes compute exactly what simulate() computes (the same operations in the same order, no fused
// multiply-add): every result equals simulate()'s for that scenario and gains bit for bit; simulate() stays the
// reference.
// The instruction set is chosen at run time (Google Highway): AVX-512 holds 8 doubles, AVX2 4, SSE4 2.

#include <deltatune/sim/simulator.hpp>

#include <span>
#include <vector>

namespace deltatune {

/// Scenarios one batched run takes on this machine with a kernel of the given width (4 or 8 doubles; 0 = 8):
/// min(width, doubles per vector register of the best instruction set the processor has).
int batch_lanes(int width = 0);
/// The instruction set the batched runs use on this machine, in Highway's names ("AVX3" is AVX-512).
const char* batch_target();
/// Whether the batched runs compute Coulomb friction's tanh with their own vectorised copy of the C library's
/// (used only where it gave the library's bits in a check at start-up; otherwise the library, lane by lane).
bool batch_vectorised_tanh();

/// simulate() of every scenario with the same law, gains, trajectory and options; scenarios are taken
/// batch_lanes(width) at a time and each group is one vectorised run. width 1 runs simulate() one scenario at a
/// time (the reference); 4 or 8 pick the kernel; 0 is 8. Results are in the scenarios' order.
std::vector<SimResult> simulate_batch(const DeltaModel& nominal, const Trajectory& traj, ControllerType type,
                                      const Gains& gains_si, std::span<const Scenario* const> scenarios,
                                      const SimOptions& options, int width = 0);
/// The same with each run's own gains, gains[i] for scenarios[i] (equal sizes): a batch may hold the runs of several
/// candidates, so that a tune's sample of candidates fills every lane.
std::vector<SimResult> simulate_batch(const DeltaModel& nominal, const Trajectory& traj, ControllerType type,
                                      std::span<const Gains* const> gains, std::span<const Scenario* const> scenarios,
                                      const SimOptions& options, int width = 0);

}  // namespace deltatune
