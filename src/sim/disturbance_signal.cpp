#include "disturbance_signal.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <mutex>
#include <random>
#include <unordered_map>

namespace deltatune::detail {
namespace {

// What a signal is a function of, as raw bits (two keys are equal when every number is the same double).
struct Key {
  std::int64_t kind = 0;  // 1 noise, 2 sine
  double a[3] = {}, start = 0, frequency = 0, phase = 0, bandwidth = 0, period = 0;
  std::uint64_t seed = 0, samples = 0;
  std::int32_t substeps = 0, integrator = 0;
  bool operator==(const Key& o) const { return std::memcmp(this, &o, sizeof(Key)) == 0; }
};
static_assert(sizeof(Key) == 12 * 8, "no padding: keys are compared and hashed as bytes");
struct KeyHash {
  std::size_t operator()(const Key& k) const {
    const auto* p = reinterpret_cast<const unsigned char*>(&k);
    std::uint64_t h = 1469598103934665603ull;  // FNV-1a over the bytes
    for (std::size_t i = 0; i < sizeof(Key); ++i) h = (h ^ p[i]) * 1099511628211ull;
    return static_cast<std::size_t>(h);
  }
};
Key key_of(int kind, const Disturbance& d, double period, std::size_t samples) {
  Key k;
  k.kind = kind;
  k.period = period;
  k.samples = samples;
  if (kind == 1) {
    for (int i = 0; i < 3; ++i) k.a[i] = d.amplitude[i];
    k.bandwidth = d.bandwidth;
    k.seed = d.seed;
  } else {
    k.start = d.start;
    k.frequency = d.frequency;
    k.phase = d.phase;
  }
  return k;
}

// The memo: at most kBudget bytes of signals; the oldest go first. Signals in use stay alive through their
// shared_ptr even when the memo lets them go.
class Memo {
 public:
  static constexpr std::size_t kBudget = kDisturbanceSignalsBudget;
  template <class T, class Make>
  std::shared_ptr<const T> get(const Key& key, Make make, std::size_t (*bytes)(const T&)) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (auto it = map_.find(key); it != map_.end()) return std::static_pointer_cast<const T>(it->second.value);
    }
    std::shared_ptr<const T> made = make();  // outside the lock: another thread may make the same one meanwhile
    const std::size_t size = bytes(*made);
    std::lock_guard<std::mutex> lock(mutex_);
    if (auto it = map_.find(key); it != map_.end()) return std::static_pointer_cast<const T>(it->second.value);
    if (size > kBudget) return made;
    while (used_ + size > kBudget && !order_.empty()) {
      auto it = map_.find(order_.front());
      used_ -= it->second.bytes;
      map_.erase(it);
      order_.pop_front();
    }
    map_.emplace(key, Entry{made, size});
    order_.push_back(key);
    used_ += size;
    return made;
  }
  std::size_t used() {
    std::lock_guard<std::mutex> lock(mutex_);
    return used_;
  }
  void clear() {
    std::lock_guard<std::mutex> lock(mutex_);
    map_.clear();
    order_.clear();
    used_ = 0;
  }

 private:
  struct Entry {
    std::shared_ptr<const void> value;
    std::size_t bytes;
  };
  std::mutex mutex_;
  std::unordered_map<Key, Entry, KeyHash> map_;
  std::deque<Key> order_;
  std::size_t used_ = 0;
};
Memo& memo() {
  static Memo m;
  return m;
}

std::size_t noise_bytes(const std::vector<Vec3>& v) { return v.capacity() * sizeof(Vec3) + 256; }
std::size_t sine_bytes(const SineSignal& s) { return s.bytes() + 256; }

}  // namespace

std::shared_ptr<const std::vector<Vec3>> noise_realisation(const Disturbance& d, double period, std::size_t samples) {
  auto make = [&] {
    auto w = std::make_shared<std::vector<Vec3>>(samples, Vec3::Zero());
    std::mt19937_64 rng(d.seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    const double a = std::exp(-2.0 * M_PI * d.bandwidth * period);
    const double b = std::sqrt(1.0 - a * a);
    Vec3 n;
    for (int i = 0; i < 3; ++i) n[i] = d.amplitude[i] * normal(rng);
    for (std::size_t k = 0; k < samples; ++k) {
      (*w)[k] = n;
      if (k + 1 < samples)
        for (int i = 0; i < 3; ++i) n[i] = a * n[i] + b * d.amplitude[i] * normal(rng);
    }
    return std::shared_ptr<const std::vector<Vec3>>(std::move(w));
  };
  return memo().get<std::vector<Vec3>>(key_of(1, d, period, samples), make, &noise_bytes);
}

SineSignal::SineSignal(const Disturbance& d, double period, int substeps, Integrator integrator, std::size_t samples)
    : omega_(2.0 * M_PI * d.frequency), start_(d.start), phase_(d.phase) {
  const int nsub = std::max(1, substeps);
  const double h = period / nsub;
  const bool midpoint = integrator == Integrator::rk2 || integrator == Integrator::rk4;
  t_.reserve(samples * (midpoint ? 3 * nsub : 2 * nsub));
  for (std::size_t k = 0; k < samples; ++k) {  // the instants of simulator.cpp's loop
    const double t = static_cast<double>(k) * period;
    t_.push_back(t);
    for (int jsub = 0; jsub < nsub; ++jsub) {
      const double ts = t + jsub * h;
      if (jsub > 0) t_.push_back(ts);
      if (midpoint) t_.push_back(ts + 0.5 * h);
      t_.push_back(ts + h);
    }
  }
  std::sort(t_.begin(), t_.end());
  t_.erase(std::unique(t_.begin(), t_.end()), t_.end());
  t_.shrink_to_fit();
  value_.reserve(t_.size());
  for (double t : t_) value_.push_back(library_sin(t));
}

double SineSignal::library_sin(double t) const { return std::sin(omega_ * (t - start_) + phase_); }

std::shared_ptr<const SineSignal> sine_signal(const Disturbance& d, double period, int substeps, Integrator integrator,
                                              std::size_t samples) {
  Key key = key_of(2, d, period, samples);
  key.substeps = substeps;
  key.integrator = static_cast<int>(integrator);
  auto make = [&] { return std::make_shared<const SineSignal>(d, period, substeps, integrator, samples); };
  return memo().get<SineSignal>(key, make, &sine_bytes);
}

void clear_disturbance_signals() { memo().clear(); }
std::size_t disturbance_signals_bytes() { return memo().used(); }

}  // namespace deltatune::detail
