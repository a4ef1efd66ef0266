#pragma once
// Index-parallel loops spread over a Cluster's ranks and each rank's threads (tune's and falsify's batches).
// Header-only, internal. Run i goes to rank i mod size; every rank receives every result, in index order, so the
// reductions that follow see the same numbers in the same order on every rank and in a single process.
#include <deltatune/parallel/cluster.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/theorem/margins.hpp>

#include "worker_pool.hpp"

#include <atomic>
#include <cstdint>
#include <optional>
#include <cstring>
#include <fmt/format.h>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace deltatune::detail {

// ---- byte codecs: a trivially copyable value as its bytes; a SimResult without its trace

template <class T>
  requires std::is_trivially_copyable_v<T>
void encode(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <class T>
  requires std::is_trivially_copyable_v<T>
void decode(const std::string& in, std::size_t& pos, T& v) {
  if (pos + sizeof(T) > in.size()) throw std::runtime_error("MPI: a result message ended early");
  std::memcpy(&v, in.data() + pos, sizeof(T));
  pos += sizeof(T);
}

inline void encode(std::string& out, const std::string& s) {
  encode(out, static_cast<std::uint64_t>(s.size()));
  out += s;
}
inline void decode(const std::string& in, std::size_t& pos, std::string& s) {
  std::uint64_t len = 0;
  decode(in, pos, len);
  if (pos + len > in.size()) throw std::runtime_error("MPI: a result message ended early");
  s.assign(in, pos, static_cast<std::size_t>(len));
  pos += static_cast<std::size_t>(len);
}
template <class T>
  requires std::is_trivially_copyable_v<T>
void encode(std::string& out, const std::vector<T>& v) {
  encode(out, static_cast<std::uint64_t>(v.size()));
  if (!v.empty()) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}
template <class T>
  requires std::is_trivially_copyable_v<T>
void decode(const std::string& in, std::size_t& pos, std::vector<T>& v) {
  std::uint64_t n = 0;
  decode(in, pos, n);
  if (n > (in.size() - pos) / sizeof(T)) throw std::runtime_error("MPI: a result message ended early");
  v.resize(static_cast<std::size_t>(n));
  if (n) std::memcpy(v.data(), in.data() + pos, static_cast<std::size_t>(n) * sizeof(T));
  pos += static_cast<std::size_t>(n) * sizeof(T);
}
template <class T>
  requires(!std::is_trivially_copyable_v<T>)
void encode(std::string& out, const std::vector<T>& v);
template <class T>
  requires(!std::is_trivially_copyable_v<T>)
void decode(const std::string& in, std::size_t& pos, std::vector<T>& v);
inline void encode(std::string& out, const std::optional<bool>& b) { encode(out, static_cast<std::int8_t>(b ? (*b ? 1 : 0) : -1)); }
inline void decode(const std::string& in, std::size_t& pos, std::optional<bool>& b) {
  std::int8_t v = 0;
  decode(in, pos, v);
  b = v < 0 ? std::nullopt : std::optional<bool>(v == 1);
}

inline void encode(std::string& out, const SimResult& r) {
  static_assert(std::is_trivially_copyable_v<Metrics>);
  encode(out, static_cast<std::int32_t>(r.status));
  encode(out, r.end_time);
  encode(out, static_cast<std::uint64_t>(r.steps));
  encode(out, r.metrics);
  encode(out, static_cast<std::uint64_t>(r.message.size()));
  out += r.message;
}
inline void decode(const std::string& in, std::size_t& pos, SimResult& r) {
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

// ScenarioEvidence and DelaySweepScenario field by field (they hold strings and vectors).
inline void encode(std::string& out, const ScenarioEvidence& e) {
  encode(out, e.scenario);
  encode(out, e.sampled);
  encode(out, e.status);
  encode(out, e.message);
  encode(out, e.steps);
  for (double v : {e.max_qdot_norm, e.t_max_qdot, e.max_d_norm, e.t_max_d, e.vdot_positive_fraction, e.max_vdot, e.t_max_vdot,
                   e.V_start, e.V_max, e.V_end, e.rmse_m, e.final_error_m, e.rms_joint_error_rad, e.final_joint_error_rad,
                   e.max_q_tilde_inf})
    encode(out, v);
  encode(out, e.assumption_1);
  encode(out, e.assumption_2);
  encode(out, e.inside_region);
}
inline void decode(const std::string& in, std::size_t& pos, ScenarioEvidence& e) {
  decode(in, pos, e.scenario);
  decode(in, pos, e.sampled);
  decode(in, pos, e.status);
  decode(in, pos, e.message);
  decode(in, pos, e.steps);
  for (double* v : {&e.max_qdot_norm, &e.t_max_qdot, &e.max_d_norm, &e.t_max_d, &e.vdot_positive_fraction, &e.max_vdot,
                    &e.t_max_vdot, &e.V_start, &e.V_max, &e.V_end, &e.rmse_m, &e.final_error_m, &e.rms_joint_error_rad,
                    &e.final_joint_error_rad, &e.max_q_tilde_inf})
    decode(in, pos, *v);
  decode(in, pos, e.assumption_1);
  decode(in, pos, e.assumption_2);
  decode(in, pos, e.inside_region);
}
inline void encode(std::string& out, const DelaySweepScenario& s) {
  encode(out, s.scenario);
  encode(out, s.sampled);
  encode(out, s.base_delay);
  encode(out, s.delays);
  encode(out, s.rmse);
  encode(out, s.saturated_fraction);
  encode(out, s.status);
  encode(out, s.first_event_delay);
  encode(out, s.event);
}
inline void decode(const std::string& in, std::size_t& pos, DelaySweepScenario& s) {
  decode(in, pos, s.scenario);
  decode(in, pos, s.sampled);
  decode(in, pos, s.base_delay);
  decode(in, pos, s.delays);
  decode(in, pos, s.rmse);
  decode(in, pos, s.saturated_fraction);
  decode(in, pos, s.status);
  decode(in, pos, s.first_event_delay);
  decode(in, pos, s.event);
}

// A vector of values with their own codecs (a batch's results), element by element.
template <class T>
  requires(!std::is_trivially_copyable_v<T>)
void encode(std::string& out, const std::vector<T>& v) {
  encode(out, static_cast<std::uint64_t>(v.size()));
  for (const T& x : v) encode(out, x);
}
template <class T>
  requires(!std::is_trivially_copyable_v<T>)
void decode(const std::string& in, std::size_t& pos, std::vector<T>& v) {
  std::uint64_t n = 0;
  decode(in, pos, n);
  if (n > in.size() - pos) throw std::runtime_error("MPI: a result message ended early");  // every element is >= 1 byte
  v.resize(static_cast<std::size_t>(n));
  for (T& x : v) decode(in, pos, x);
}

/// FNV-1a over the bytes of what a batch computes (the candidates' gains, the points): every rank must hash the
/// same, or its search has left rank 0's.
class Fingerprint {
 public:
  template <class T>
    requires std::is_trivially_copyable_v<T>
  Fingerprint& add(const T& v) {
    const auto* p = reinterpret_cast<const unsigned char*>(&v);
    for (std::size_t i = 0; i < sizeof(T); ++i) h_ = (h_ ^ p[i]) * 1099511628211ull;
    return *this;
  }
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = 14695981039346656037ull;
};

/// results[i] = f(i) for i in [0, n). On one process (cluster null or of size 1) every i runs on the pool. On a
/// cluster this rank runs its share (i = rank, rank + size, ...) on its pool and the shares are exchanged, so every
/// rank returns all n results in index order. `fingerprint` must be the same on every rank: a rank whose batch
/// differs (a search that left rank 0's) ends the command with an error rather than a wrong result. The byte
/// codecs drop a SimResult's trace: the batches run without one.
/// When `stop` is set while the batch runs, the runs not yet started are skipped and the batch is abandoned:
/// nullopt, on every rank (a rank that stopped tells the others in the exchange), so a Ctrl-C or the SIGTERM of
/// mpirun or a batch system is answered within one run instead of one batch.
template <class T>
std::optional<std::vector<T>> spread(const Cluster* cluster, WorkerPool& pool, std::size_t n,
                                     const std::function<T(std::size_t)>& f, std::uint64_t fingerprint,
                                     const std::atomic<bool>* stop = nullptr) {
  std::atomic<bool> abandoned{false};
  auto run = [&](std::size_t i) {
    if (stop && stop->load()) abandoned.store(true);
    return abandoned.load() ? T{} : f(i);
  };
  std::vector<T> results(n);
  if (!cluster || cluster->size() == 1) {
    pool.run(n, [&](std::size_t i) { results[i] = run(i); });
    if (abandoned.load()) return std::nullopt;
    return results;
  }
  const auto size = static_cast<std::size_t>(cluster->size()), rank = static_cast<std::size_t>(cluster->rank());
  const std::size_t mine = n > rank ? (n - rank + size - 1) / size : 0;
  std::vector<T> local(mine);
  pool.run(mine, [&](std::size_t j) { local[j] = run(rank + j * size); });
  std::string bytes;
  encode(bytes, fingerprint);
  encode(bytes, static_cast<std::uint64_t>(n));
  encode(bytes, static_cast<std::uint8_t>(abandoned.load()));
  for (const T& r : local) encode(bytes, r);
  const std::vector<std::string> all = cluster->allgather(bytes);
  bool any_abandoned = false;
  for (std::size_t r = 0; r < all.size(); ++r) {
    std::size_t pos = 0;
    std::uint64_t their_fp = 0, their_n = 0;
    std::uint8_t their_abandoned = 0;
    decode(all[r], pos, their_fp);
    decode(all[r], pos, their_n);
    decode(all[r], pos, their_abandoned);
    if (their_fp != fingerprint || their_n != n)
      throw std::runtime_error(fmt::format("MPI rank {} computed a different batch from rank {} ({} runs against {}): the "
                                           "ranks must read the same files with the same deltatune build",
                                           r, rank, their_n, n));
    any_abandoned = any_abandoned || their_abandoned != 0;
    for (std::size_t i = r; i < n; i += size) decode(all[r], pos, results[i]);
  }
  if (any_abandoned) return std::nullopt;
  return results;
}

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
inline std::vector<std::pair<std::size_t, std::size_t>> plan_batches(const std::vector<SimRun>& runs, std::size_t workers,
                                                                      std::size_t lanes) {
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
