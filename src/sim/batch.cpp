#include <deltatune/sim/batch.hpp>
#include <deltatune/base/check.hpp>

#include "batch_kernel.hpp"

#include <algorithm>
#include <stdexcept>

namespace deltatune {

int batch_lanes(int width) { return detail::batch_kernel_lanes(width == 0 ? 8 : width); }

const char* batch_target() { return detail::batch_kernel_target(); }
bool batch_vectorised_tanh() { return detail::batch_kernel_vector_tanh(); }

std::vector<SimResult> simulate_batch(const DeltaModel& nominal, const Trajectory& traj, ControllerType type,
                                      const Gains& gains_si, std::span<const Scenario* const> scenarios,
                                      const SimOptions& options, int width) {
  const std::vector<const Gains*> gains(scenarios.size(), &gains_si);
  return simulate_batch(nominal, traj, type, gains, scenarios, options, width);
}

std::vector<SimResult> simulate_batch(const DeltaModel& nominal, const Trajectory& traj, ControllerType type,
                                      std::span<const Gains* const> gains, std::span<const Scenario* const> scenarios,
                                      const SimOptions& options, int width) {
  if (width == 0) width = 8;
  if (width != 1 && width != 4 && width != 8)
    throw std::invalid_argument("simulate_batch: width must be 1, 4 or 8 (0: 8)");
  if (gains.size() != scenarios.size())
    throw std::invalid_argument("simulate_batch: one gain set per scenario expected");
  for (const Scenario* s : scenarios) {
    const double T = s->plant.loop.period;
    DELTATUNE_DEMAND(std::abs(traj.period() - T) <= 1e-12 * T,
                     "the trajectory was sampled at another period than the loop's (PlantSpec::loop.period)");
    DELTATUNE_DEMAND(T == scenarios.front()->plant.loop.period,
                     "the runs of a batch share one loop period (the kernel steps every lane with the first's)");
  }
  std::vector<SimResult> out(scenarios.size());
  if (width == 1) {
    for (std::size_t i = 0; i < scenarios.size(); ++i)
      out[i] = simulate(nominal, traj, type, *gains[i], *scenarios[i], options);
    return out;
  }
  const std::size_t lanes = static_cast<std::size_t>(detail::batch_kernel_lanes(width));
  for (std::size_t first = 0; first < scenarios.size(); first += lanes) {
    detail::BatchJob job;
    job.nominal = &nominal;
    job.trajectory = &traj;
    job.type = type;
    job.options = &options;
    job.lanes = static_cast<int>(std::min(lanes, scenarios.size() - first));
    for (int l = 0; l < job.lanes; ++l) {
      job.scenarios[l] = scenarios[first + l];
      job.gains[l] = gains[first + l];
    }
    detail::run_batch_kernel(job, width, out.data() + first);
  }
  return out;
}

}  // namespace deltatune
