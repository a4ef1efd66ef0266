#pragma once
// Index-parallel loops spread over a Cluster's ranks and each rank's threads (tune's and falsify's batches).
// Header-only, internal. Run i goes to rank i mod size; every rank receives every result, in index order, so the
// reductions that follow see the same numbers in the same order on every rank and in a single process. The results
// cross ranks as bytes: a trivially copyable value as itself, others through encode/decode overloads found by
// argument-dependent lookup (sim/spread_simulations.hpp for SimResult, theorem/evidence_codec.hpp for the evidence).
#include <deltatune/parallel/cluster.hpp>

#include "worker_pool.hpp"

#include <atomic>
#include <cstdint>
#include <cstring>
#include <fmt/format.h>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace deltatune::detail {

// ---- byte codecs: a trivially copyable value as its bytes, strings and vectors. A type with fields of its own
// (a SimResult, a ScenarioEvidence) has its codec beside its module, in namespace deltatune, found by ADL.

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
  inline void encode(std::string& out, const std::optional<bool>& b) {
    encode(out, static_cast<std::int8_t>(b ? (*b ? 1 : 0) : -1));
  }
inline void decode(const std::string& in, std::size_t& pos, std::optional<bool>& b) {
  std::int8_t v = 0;
  decode(in, pos, v);
  b = v < 0 ? std::nullopt : std::optional<bool>(v == 1);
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
      throw std::runtime_error(
          fmt::format("MPI rank {} computed a different batch from rank {} ({} runs against {}): the "
                      "ranks must read the same files with the same deltatune build",
                      r, rank, their_n, n));
    any_abandoned = any_abandoned || their_abandoned != 0;
    for (std::size_t i = r; i < n; i += size) decode(all[r], pos, results[i]);
  }
  if (any_abandoned) return std::nullopt;
  return results;
}

}  // namespace deltatune::detail
