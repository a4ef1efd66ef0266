#include <deltatune/sim/monte_carlo.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {

double phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }            // standard normal CDF
double pdf(double x) { return std::exp(-0.5 * x * x) / std::sqrt(2.0 * M_PI); }  // standard normal density

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace

double normal_mass(double mean, double sd, double lo, double hi) {
  return phi((hi - mean) / sd) - phi((lo - mean) / sd);
}

double Distribution::draw(std::mt19937_64& rng) const {
  switch (kind) {
    case DistributionKind::uniform: return std::uniform_real_distribution<double>(a, b)(rng);
    case DistributionKind::choice:
      if (!weights.empty())
        return choices[std::discrete_distribution<std::size_t>(weights.begin(), weights.end())(rng)];
      return choices[std::uniform_int_distribution<std::size_t>(0, choices.size() - 1)(rng)];
    case DistributionKind::normal: {
      std::normal_distribution<double> n(a, b);
      if (!truncate) return n(rng);
      // The window holds at least kMinTruncatedMass (checked when read): 100 tries on average at worst.
      for (int i = 0; i < 100000; ++i) {
        const double x = n(rng);
        if (x >= truncate->first && x <= truncate->second) return x;
      }
      return std::clamp(a, truncate->first, truncate->second);
    }
  }
  return a;
}

double Distribution::mean() const {
  switch (kind) {
    case DistributionKind::uniform: return 0.5 * (a + b);
    case DistributionKind::choice: {
      double s = 0, w = 0;
      for (std::size_t i = 0; i < choices.size(); ++i) {
        const double wi = weights.empty() ? 1.0 : weights[i];
        s += wi * choices[i];
        w += wi;
      }
      return s / w;
    }
    case DistributionKind::normal: {
      if (!truncate) return a;
      const double al = (truncate->first - a) / b, be = (truncate->second - a) / b;
      return a + b * (pdf(al) - pdf(be)) / (phi(be) - phi(al));
    }
  }
  return a;
}

double Distribution::stddev() const {
  switch (kind) {
    case DistributionKind::uniform: return (b - a) / std::sqrt(12.0);
    case DistributionKind::choice: {
      const double m = mean();
      double s = 0, w = 0;
      for (std::size_t i = 0; i < choices.size(); ++i) {
        const double wi = weights.empty() ? 1.0 : weights[i];
        s += wi * (choices[i] - m) * (choices[i] - m);
        w += wi;
      }
      return std::sqrt(s / w);
    }
    case DistributionKind::normal: {
      if (!truncate) return b;
      const double al = (truncate->first - a) / b, be = (truncate->second - a) / b, z = phi(be) - phi(al);
      const double t = (al * pdf(al) - be * pdf(be)) / z, u = (pdf(al) - pdf(be)) / z;
      return b * std::sqrt(1.0 + t - u * u);
    }
  }
  return 0;
}

double Distribution::min_value() const {
  if (kind == DistributionKind::uniform) return a;
  if (kind == DistributionKind::choice) return *std::min_element(choices.begin(), choices.end());
  return truncate ? truncate->first : -HUGE_VAL;
}

double Distribution::max_value() const {
  if (kind == DistributionKind::uniform) return b;
  if (kind == DistributionKind::choice) return *std::max_element(choices.begin(), choices.end());
  return truncate ? truncate->second : HUGE_VAL;
}

double rank_quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const double rank = std::ceil(q * static_cast<double>(v.size()) - 1e-12);
  const std::size_t k = std::clamp<std::size_t>(rank > 1 ? static_cast<std::size_t>(rank) : 1, 1, v.size());
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k - 1), v.end());
  return v[k - 1];
}

std::mt19937_64 scenario_rng(std::uint64_t seed, std::uint64_t i) {
  return std::mt19937_64(splitmix64(splitmix64(seed) ^ (i + 1) * 0xD1B54A32D192ED03ull));
}

Scenario MonteCarloSpec::scenario(const PlantSpec& base, int i) const {
  const int digits = std::max(1, static_cast<int>(std::to_string(std::max(1, count)).size()));
  Scenario s;
  s.name = fmt::format("mc{:0{}d}", i + 1, digits);
  s.sampled = true;
  s.plant = base;
  PlantSpec& p = s.plant;
  std::mt19937_64 rng = scenario_rng(seed, static_cast<std::uint64_t>(i));
  if (disturbance_kind) {
    p.disturbance.kind = *disturbance_kind;
    p.disturbance.seed = rng();  // the noise of scenario i: its own stream
  }
  for (const McEntry& e : entries) {
    auto per_joint = [&](Vec3& v) {
      for (int j = 0; j < 3; ++j) v[j] = e.dist.draw(rng);
    };
    switch (e.param) {
      case McParam::payload: p.payload = e.dist.draw(rng); break;
      case McParam::plate_mass_scale: p.plate_mass_scale = e.dist.draw(rng); break;
      case McParam::arm_mass_scale: p.arm_mass_scale = e.dist.draw(rng); break;
      case McParam::forearm_mass_scale: p.forearm_mass_scale = e.dist.draw(rng); break;
      case McParam::motor_inertia_scale: p.motor_inertia_scale = e.dist.draw(rng); break;
      case McParam::viscous: per_joint(p.viscous); break;
      case McParam::coulomb: per_joint(p.coulomb); break;
      case McParam::torque_limit: p.loop.torque_limit = e.dist.draw(rng); break;
      case McParam::delay_steps: p.loop.delay_steps = static_cast<int>(std::lround(e.dist.draw(rng))); break;
      case McParam::encoder_counts: p.loop.encoder_counts = static_cast<int>(std::lround(e.dist.draw(rng))); break;
      case McParam::initial_error: per_joint(p.initial_error); break;
      case McParam::disturbance_amplitude: p.disturbance.amplitude = Vec3::Constant(e.dist.draw(rng)); break;
      case McParam::disturbance_frequency: p.disturbance.frequency = e.dist.draw(rng); break;
      case McParam::disturbance_phase: p.disturbance.phase = e.dist.draw(rng); break;
      case McParam::disturbance_start: p.disturbance.start = e.dist.draw(rng); break;
      case McParam::disturbance_bandwidth: p.disturbance.bandwidth = e.dist.draw(rng); break;
    }
  }
  return s;
}

std::vector<Scenario> MonteCarloSpec::scenarios(const PlantSpec& base) const {
  std::vector<Scenario> out;
  out.reserve(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) out.push_back(scenario(base, i));
  return out;
}

}  // namespace deltatune
