#pragma once
// The SIMD kernel behind simulate_batch (sim/batch.hpp): one closed-loop run per vector lane, compiled for every
// x86 instruction set Google Highway targets (batch_kernel.cpp) and chosen at run time. Internal.
#include <deltatune/control/controller.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <cstddef>
#include <string>
#include <vector>

namespace deltatune::detail {

inline constexpr int kMaxBatchLanes = 8;

/// One batch: the shared law, trajectory and options, and up to the kernel's width of runs, each with its
/// scenario and its gains. The scenarios' loops share the trajectory's period (simulate_batch checks it); each lane
/// has its own delay, delay kind, encoder and torque limit.
struct BatchJob {
  const DeltaModel* nominal = nullptr;
  const Trajectory* trajectory = nullptr;
  ControllerType type = ControllerType::npdsmc;
  const SimOptions* options = nullptr;
  int lanes = 0;  ///< runs in use, 1..width
  const Scenario* scenarios[kMaxBatchLanes] = {};
  const Gains* gains[kMaxBatchLanes] = {};
};

/// Lanes of the kernel of the given width (4 or 8) on this machine: min(width, doubles per vector register).
int batch_kernel_lanes(int width);
/// Name of the instruction set the kernels run with here (e.g. "AVX3", "AVX2", "SSE4", "EMU128").
const char* batch_kernel_target();
/// The instruction sets this build has kernels for and this processor runs, best first (Highway's names).
std::vector<std::string> batch_kernel_targets();
/// Whether the kernels here compute Coulomb friction's tanh with their copy of the C library's (libm_tanh-inl.h):
/// true where that copy gave the library's bits on every argument of its check (this process, this instruction set).
bool batch_kernel_vector_tanh();
/// Tests: the kernels' copy of the C library's tanh on x[0 .. n); NaN where an argument is outside its domain.
void batch_kernel_tanh_for_test(const double* x, double* out, std::size_t n);
/// Tests: the kernels' torque clamp (Saturate, batch_law-inl.h) on n torques tau[3i .. 3i + 3) with limits limit[i]:
/// the clamped torques into out[3i .. 3i + 3), and whether any joint of torque i was clamped into clamped[i].
void batch_kernel_saturate_for_test(const double* tau, const double* limit, double* out, bool* clamped, std::size_t n);
/// Tests: restricts the kernels to batch_kernel_targets()[index], or lifts the restriction (index -1).
void restrict_batch_kernel_target_for_test(int index);
/// Runs job (job.lanes <= batch_kernel_lanes(width)) and writes one SimResult per lane into out[0 .. lanes).
void run_batch_kernel(const BatchJob& job, int width, SimResult* out);

}  // namespace deltatune::detail
