// The problem file's `monte_carlo:` block (problems/README.md, "Monte Carlo scenarios").
#include <deltatune/io/problem_io.hpp>

#include "yaml_reader.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <set>
#include <tuple>

namespace deltatune::io_detail {

namespace {

// Where a key's draws must stay: the plant's own range for that key.
struct McKey {
  const char* key;
  McParam param;
  double lo, hi;
  bool lo_open;       // lo itself not allowed (a scale or frequency > 0)
  bool integer;       // choice of whole numbers only
  const char* what;   // "masses >= 0 kg"
};


const std::string kDelayStepsWhat = fmt::format("whole numbers of periods in 0..{}", kMaxDelaySteps);
const McKey kPlantKeys[] = {
    {"payload", McParam::payload, 0, 1e3, false, false, "masses in 0..1000 kg"},
    {"plate_mass_scale", McParam::plate_mass_scale, 0, 1e6, true, false, "factors > 0"},
    {"arm_mass_scale", McParam::arm_mass_scale, 0, 1e6, true, false, "factors > 0"},
    {"forearm_mass_scale", McParam::forearm_mass_scale, 0, 1e6, true, false, "factors > 0"},
    {"motor_inertia_scale", McParam::motor_inertia_scale, 0, 1e6, true, false, "factors > 0"},
    {"viscous", McParam::viscous, 0, 1e12, false, false, "viscous coefficients >= 0 N m s/rad"},
    {"coulomb", McParam::coulomb, 0, 1e12, false, false, "Coulomb torques >= 0 N m"},
    {"torque_limit", McParam::torque_limit, 0, 1e12, true, false, "torques > 0 N m"},
    {"delay_steps", McParam::delay_steps, 0, kMaxDelaySteps, false, true, kDelayStepsWhat.c_str()},
    {"encoder_counts", McParam::encoder_counts, 0, 1e9, false, true, "whole counts in 0..1e9"},
    {"initial_error", McParam::initial_error, -0.5, 0.5, false, false, "angles within +-0.5 rad"},
};
const McKey kDisturbanceKeys[] = {
    {"amplitude", McParam::disturbance_amplitude, -1e12, 1e12, false, false, "torques [N m]"},
    {"frequency", McParam::disturbance_frequency, 0, 1e6, true, false, "frequencies > 0 Hz (at most 1 MHz)"},
    {"phase", McParam::disturbance_phase, -1e12, 1e12, false, false, "angles [rad]"},
    {"start", McParam::disturbance_start, 0, 1e12, false, false, "times >= 0 s"},
    {"bandwidth", McParam::disturbance_bandwidth, 0, 1e6, true, false, "frequencies > 0 Hz (at most 1 MHz)"},
};

std::pair<double, double> pair_of(const Reader& r, const YAML::Node& n, const std::string& k, const char* expected) {
  if (!n.IsSequence() || n.size() != 2) r.fail(n, k, expected);
  return {r.number(n[0], k + "[0]"), r.number(n[1], k + "[1]")};
}

Distribution read_distribution(const Reader& r, const YAML::Node& n, const std::string& k, const McKey& key) {
  r.check_keys(n, k, {"uniform", "normal", "truncate", "choice", "weights"});
  const int kinds =
      (n["uniform"].IsDefined() ? 1 : 0) + (n["normal"].IsDefined() ? 1 : 0) + (n["choice"].IsDefined() ? 1 : 0);
  if (kinds != 1)
    r.fail(n, k,
           "expected exactly one distribution: {uniform: [lo, hi]}, {normal: [mean, sd], truncate: [lo, hi]} or "
           "{choice: [...]}");
  Distribution d;
  if (n["truncate"].IsDefined() && !n["normal"].IsDefined())
    r.fail(n["truncate"], k + ".truncate", "applies to normal only");
  if (n["weights"].IsDefined() && !n["choice"].IsDefined())
    r.fail(n["weights"], k + ".weights", "applies to choice only");
  if (key.integer && !n["choice"].IsDefined())
    r.fail(n, k, fmt::format("expected {{choice: [...]}} of {} (an integer key)", key.what));
  if (const YAML::Node u = n["uniform"]; u.IsDefined()) {
    d.kind = DistributionKind::uniform;
    std::tie(d.a, d.b) = pair_of(r, u, k + ".uniform", "expected [lo, hi]");
    if (!(d.a <= d.b)) r.fail(u, k + ".uniform", fmt::format("expected lo <= hi, got [{}, {}]", d.a, d.b));
  } else if (const YAML::Node m = n["normal"]; m.IsDefined()) {
    d.kind = DistributionKind::normal;
    std::tie(d.a, d.b) = pair_of(r, m, k + ".normal", "expected [mean, sd]");
    if (!(d.b > 0)) r.fail(m, k + ".normal", fmt::format("expected a standard deviation > 0, got {}", d.b));
    if (const YAML::Node t = n["truncate"]; t.IsDefined()) {
      const auto w = pair_of(r, t, k + ".truncate", "expected [lo, hi]");
      if (!(w.first < w.second))
        r.fail(t, k + ".truncate", fmt::format("expected lo < hi, got [{}, {}]", w.first, w.second));
      const double mass = normal_mass(d.a, d.b, w.first, w.second);
      if (!(mass >= kMinTruncatedMass))
        r.fail(t, k + ".truncate",
               fmt::format("keeps {:.2g} of the normal's probability: expected at least {}", mass, kMinTruncatedMass));
      d.truncate = w;
    }
  } else {
    const YAML::Node c = n["choice"];
    d.kind = DistributionKind::choice;
    if (!c.IsSequence() || c.size() == 0 || c.size() > 1000)
      r.fail(c, k + ".choice", "expected a list of 1 to 1000 values");
    std::set<double> seen;
    for (std::size_t i = 0; i < c.size(); ++i) {
      const std::string ki = fmt::format("{}.choice[{}]", k, i);
      const double v = r.number(c[i], ki);
      if (key.integer && v != std::floor(v))
        r.fail(c[i], ki, fmt::format("expected a whole number, got {}", c[i].Scalar()));
      if (!seen.insert(v).second) r.fail(c[i], ki, fmt::format("{} is listed twice", v));
      d.choices.push_back(v);
    }
    if (const YAML::Node w = n["weights"]; w.IsDefined()) {
      if (!w.IsSequence() || w.size() != c.size())
        r.fail(w, k + ".weights", fmt::format("expected {} relative weights, one per choice", c.size()));
      for (std::size_t i = 0; i < w.size(); ++i) {
        const std::string ki = fmt::format("{}.weights[{}]", k, i);
        const double v = r.number(w[i], ki);
        if (!(v > 0)) r.fail(w[i], ki, fmt::format("expected a weight > 0, got {}", w[i].Scalar()));
        d.weights.push_back(v);
      }
    }
  }
  const double lo = d.min_value(), hi = d.max_value();
  const bool below = key.lo_open ? !(lo > key.lo) : !(lo >= key.lo);
  if (below || !(hi <= key.hi))
    r.fail(n, k, fmt::format("draws must be {}: this distribution reaches [{:.6g}, {:.6g}]{}", key.what, lo, hi,
                             d.kind == DistributionKind::normal && !d.truncate ? " (give truncate: [lo, hi])" : ""));
  return d;
}

}  // namespace

MonteCarloSpec read_monte_carlo(const Reader& r, const YAML::Node& n) {
  const std::string p = "monte_carlo";
  r.check_keys(
      n, p,
      {"count", "seed", "payload", "plate_mass_scale", "arm_mass_scale", "forearm_mass_scale", "motor_inertia_scale",
       "viscous", "coulomb", "torque_limit", "delay_steps", "encoder_counts", "initial_error", "disturbance"});
  MonteCarloSpec mc;
  if (!n["count"].IsDefined()) r.fail(n, p + ".count", "missing required key");
  mc.count = r.int_in(n, "count", p, 0, 1, kMaxMonteCarloCount);
  mc.seed = static_cast<std::uint64_t>(r.integer(n, "seed", p, 1, 0, std::numeric_limits<std::int64_t>::max()));
  for (const McKey& key : kPlantKeys)
    if (const YAML::Node d = n[key.key]; d.IsDefined())
      mc.entries.push_back({key.param, key.key, read_distribution(r, d, p + "." + key.key, key)});
  if (const YAML::Node d = n["disturbance"]; d.IsDefined()) {
    const std::string dp = p + ".disturbance";
    r.check_keys(d, dp, {"kind", "amplitude", "frequency", "phase", "start", "bandwidth"});
    const std::string kind = r.str(d, "kind", dp, std::nullopt);
    DisturbanceKind k = DisturbanceKind::none;
    try {
      k = parse_disturbance_kind(kind);
    } catch (const std::invalid_argument&) {  // named below with the kinds a sample may have
    }
    if (k == DisturbanceKind::none)  // unknown, or none: a sampled disturbance has a kind
      r.fail(d["kind"], dp + ".kind", fmt::format("unknown kind '{}': expected step, sine or noise", kind));
    mc.disturbance_kind = k;
    for (const McKey& key : kDisturbanceKeys)
      if (const YAML::Node e = d[key.key]; e.IsDefined())
        mc.entries.push_back(
            {key.param, std::string("disturbance.") + key.key, read_distribution(r, e, dp + "." + key.key, key)});
  }
  std::stable_sort(mc.entries.begin(), mc.entries.end(),
                   [](const McEntry& a, const McEntry& b) { return a.param < b.param; });
  return mc;
}

}  // namespace deltatune::io_detail
