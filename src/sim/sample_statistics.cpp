#include <deltatune/sim/sample_statistics.hpp>

#include <deltatune/sim/monte_carlo.hpp>

#include "spread_simulations.hpp"

#include <cmath>
#include <limits>
#include <tuple>

namespace deltatune {

std::pair<double, double> wilson_interval(std::size_t k, std::size_t n, double z) {
  if (n == 0) return {0.0, 1.0};
  const double nn = static_cast<double>(n), p = static_cast<double>(k) / nn, z2 = z * z;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z / (1 + z2 / nn) * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

double rmse_quantile(const SampleStatistics& st, double q) {
  std::vector<double> v;
  for (const SampledOutcome& o : st.runs) v.push_back(o.rmse);
  return rank_quantile(std::move(v), q);
}

SampleStatistics sample_statistics(const ProblemSetup& setup, ControllerType type, const Gains& g,
                                   const Feedforward& ff, const Spec& spec, const Cluster* cluster) {
  SampleStatistics st;
  st.has_spec = !spec.empty();
  SimOptions o = setup.problem.sim;
  o.feedforward = ff;
  o.settle_time = spec.settle_time;
  const double duration = setup.trajectory.duration();
  std::vector<const Scenario*> sampled;
  for (const Scenario& sc : setup.problem.scenarios)
    if (sc.sampled) sampled.push_back(&sc);
  detail::WorkerPool pool(1);
  detail::Fingerprint fp;
  for (int i = 0; i <= kPhiIndex; ++i) fp.add(gain_value(g, i));
  std::vector<detail::SimRun> sim_runs;
  for (const Scenario* sc : sampled) sim_runs.push_back({&g, sc});
  const detail::SimCall call{&setup.model, &setup.trajectory, type, &o};
  const auto runs = detail::spread_simulations<SimResult>(
      cluster, pool, call, sim_runs, [](std::size_t, SimResult&& r) { return std::move(r); }, fp.value());
  for (std::size_t i = 0; i < sampled.size(); ++i) {
    const Scenario& sc = *sampled[i];
    const SimResult& r = (*runs)[i];
    SampledOutcome out{
        sc.name, r.status, r.metrics.rmse, r.metrics.peak_torque, std::numeric_limits<double>::infinity(), ""};
    if (st.has_spec) out.rho = robustness(evaluate_spec(spec, r, duration), &out.binding);
    const bool meets = st.has_spec ? out.rho >= 0 : r.status == SimStatus::ok;
    st.meeting += meets ? 1 : 0;
    st.runs.push_back(out);
  }
  if (!st.runs.empty()) {
    st.fraction = static_cast<double>(st.meeting) / static_cast<double>(st.runs.size());
    std::tie(st.ci_lo, st.ci_hi) = wilson_interval(st.meeting, st.runs.size());
  }
  return st;
}

}  // namespace deltatune
