#pragma once
// Simulations spread over a Cluster's ranks and each rank's threads, consecutive runs together in SIMD lanes
// (sim/batch.hpp). Header-only, internal; the generic spread is parallel/spread.hpp.
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/simulator.hpp>

#include "../parallel/spread.hpp"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace deltatune {

/// A SimResult as bytes, without its trace (the batches run without one).
inline void encode(std::string& out, const SimResult& r) {
  using detail::encode;
  static_assert(std::is_trivially_copyable_v<Metrics>);
  encode(out, static_cast<std::int32_t>(r.status));
  encode(out, r.end_time);
  encode(out, static_cast<std::uint64_t>(r.steps));
  encode(out, r.metrics);
  encode(out, static_cast<std::uint64_t>(r.message.size()));
  out += r.message;
}
inline void decode(const std::string& in, std::size_t& pos, SimResult& r) {
  using detail::decode;
  std::int32_t status = 0;
  std::uint64_t steps = 0, len = 0;
  decode(in, pos, status);
  decode(in, pos, r.end_time);
  decode(in, pos, steps);
  decode(in, pos, r.metrics);
  decode(in, pos, len);
  if (pos + len > in.size()) throw std::runtime_error("MPI: a result message ended early");
  r.status = static_cast<SimStatus>(status);
  r.steps = static_cast<std::size_t>(steps);
  r.message.assign(in, pos, static_cast<std::size_t>(len));
  pos += static_cast<std::size_t>(len);
}

}  // namespace deltatune

namespace deltatune::detail {

/// What a batched spread simulates: the law, trajectory and options its runs share.
struct SimCall {
  const DeltaModel* nominal = nullptr;
  const Trajectory* trajectory = nullptr;
  ControllerType type = ControllerType::npdsmc;
  const SimOptions* options = nullptr;
  int width = 0;  ///< simulate_batch's width: 0 = the widest, 1 = simulate() one run at a time, 4 or 8
};
/// One run of a batched spread: its gains and its scenario.
struct SimRun {
  const Gains* gains = nullptr;
  const Scenario* scenario = nullptr;
};

/// Consecutive runs cut into batches of `lanes` runs and a last, smaller one (a batch may mix candidates: each lane
/// has its own gains; with AVX-512, a last batch of up to 4 runs goes to the 4-lane kernel), or, when that gives
/// fewer batches than `workers`, into min(workers, runs) batches of near-equal sizes, so that every thread has one
/// while runs last. [first, last) each.
inline std::vector<std::pair<std::size_t, std::size_t>> plan_batches(const std::vector<SimRun>& runs,
                                                                     std::size_t workers, std::size_t lanes) {
  lanes = std::max<std::size_t>(lanes, 1);
  const std::size_t n = runs.size();
  std::vector<std::pair<std::size_t, std::size_t>> plan;
  if ((n + lanes - 1) / lanes >= workers) {
    for (std::size_t first = 0; first < n; first += lanes) plan.emplace_back(first, std::min(n, first + lanes));
    return plan;
  }
  const std::size_t batches = std::min(n, workers);
  for (std::size_t b = 0, first = 0; b < batches; ++b) {  // sizes differ by at most one, the larger first
    const std::size_t size = n / batches + (b < n % batches ? 1 : 0);
    plan.emplace_back(first, first + size);
    first += size;
  }
  return plan;
}

/// results[i] = finish(i, simulate(call, runs[i])) for every run, as spread() would give them, with consecutive
/// runs simulated together in SIMD lanes (sim/batch.hpp, bit-identical to simulate()) and the batches spread over the
/// cluster's ranks and the pool's threads. A stop abandons the batch as in spread().
template <class T>
std::optional<std::vector<T>> spread_simulations(const Cluster* cluster, WorkerPool& pool, const SimCall& call,
                                                 const std::vector<SimRun>& runs,
                                                 const std::function<T(std::size_t, SimResult&&)>& finish,
                                                 std::uint64_t fingerprint, const std::atomic<bool>* stop = nullptr) {
  const std::size_t workers = pool.threads() * static_cast<std::size_t>(cluster ? cluster->size() : 1);
  const std::size_t lanes = call.width == 1 ? 1 : static_cast<std::size_t>(batch_lanes(call.width));
  const auto plan = plan_batches(runs, workers, lanes);
  auto batches = spread<std::vector<T>>(
      cluster, pool, plan.size(),
      [&](std::size_t b) {
        const auto [first, last] = plan[b];
        std::vector<const Scenario*> scenarios;
        std::vector<const Gains*> gains;
        for (std::size_t i = first; i < last; ++i) {
          scenarios.push_back(runs[i].scenario);
          gains.push_back(runs[i].gains);
        }
        // One run alone: simulate() itself (the same bits; a kernel with one lane in use is no faster and pays for
        // its set-up). A few: the 4-lane kernel; more: the 8-lane one.
        const std::size_t n = last - first;
        const int width = call.width == 1 || n == 1 ? 1 : n <= static_cast<std::size_t>(batch_lanes(4)) ? 4 : 8;
        std::vector<SimResult> sims = simulate_batch(*call.nominal, *call.trajectory, call.type, gains, scenarios,
                                                     *call.options, width);
        std::vector<T> out;
        out.reserve(sims.size());
        for (std::size_t i = first; i < last; ++i) out.push_back(finish(i, std::move(sims[i - first])));
        return out;
      },
      fingerprint, stop);
  if (!batches) return std::nullopt;
  std::vector<T> results;
  results.reserve(runs.size());
  for (auto& b : *batches)
    for (T& r : b) results.push_back(std::move(r));
  return results;
}

}  // namespace deltatune::detail
