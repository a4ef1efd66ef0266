// The problem file's `uncertainty:` and `spec:` blocks (problems/README.md, "Uncertainty set and specification").
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>

#include "yaml_reader.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <set>

namespace deltatune::io_detail {

namespace {

namespace fs = std::filesystem;

// A dimension's name: its key path below `uncertainty:` (errors still name the whole path).
std::string short_prefix(const std::string& prefix) {
  const std::string top = "uncertainty";
  if (prefix == top) return "";
  return prefix.rfind(top + ".", 0) == 0 ? prefix.substr(top.size() + 1) : prefix;
}

// The domain one range's values must lie in, and how an error says it.
struct Domain {
  double lo, hi;
  const char* what;  // e.g. "masses >= 0 kg"
};

// `key: [lo, hi]` with lo <= hi, both in the domain.
void read_range(const Reader& r, const YAML::Node& map, const char* key, const std::string& prefix, const Domain& dom,
                UncertainDimension& d) {
  const YAML::Node c = map[key];
  const std::string k = Reader::join(prefix, key);
  if (!c.IsSequence() || c.size() != 2) r.fail(c, k, fmt::format("expected a range [lo, hi] of {}", dom.what));
  d.lo = r.number(c[0], k + "[0]");
  d.hi = r.number(c[1], k + "[1]");
  if (!(d.lo <= d.hi)) r.fail(c, k, fmt::format("expected lo <= hi, got [{}, {}]", d.lo, d.hi));
  if (d.lo < dom.lo || d.hi > dom.hi) r.fail(c, k, fmt::format("expected {}, got [{}, {}]", dom.what, d.lo, d.hi));
}

void add_range(const Reader& r, const YAML::Node& map, const char* key, const std::string& prefix, UncertainParam param,
               const char* unit, const Domain& dom, UncertaintySet& set) {
  if (!map[key].IsDefined()) return;
  UncertainDimension d{param, Reader::join(short_prefix(prefix), key), unit, 0, 0, {}};
  read_range(r, map, key, prefix, dom, d);
  set.dims.push_back(d);
}

constexpr double kHuge = 1e12;  // a finite cap where the physics sets none: the value only has to stay finite

void read_disturbance_families(const Reader& r, const YAML::Node& n, UncertaintySet& set) {
  const std::string p = "uncertainty.disturbance";
  r.check_keys(n, p, {"sine", "step", "noise"});
  if (n.size() == 0) r.fail(n, p, "expected at least one family: sine, step or noise");
  if (n.size() > 1) {  // which family acts is itself a dimension (a set of kinds)
    UncertainDimension fam{UncertainParam::disturbance_family, "disturbance", "", 0, 0, {}};
    for (const char* k : {"sine", "step", "noise"}) {
      if (!n[k].IsDefined()) continue;
      const DisturbanceKind kind = std::string(k) == "sine" ? DisturbanceKind::sine
                                   : std::string(k) == "step" ? DisturbanceKind::step : DisturbanceKind::noise;
      fam.choices.push_back(static_cast<double>(kind));
    }
    set.dims.push_back(fam);
  }
  if (const YAML::Node s = n["sine"]; s.IsDefined()) {
    const std::string sp = p + ".sine";
    r.check_keys(s, sp, {"amplitude", "frequency", "phase"});
    for (const char* k : {"amplitude", "frequency"})
      if (!s[k].IsDefined()) r.fail(s, Reader::join(sp, k), "missing required key");
    add_range(r, s, "amplitude", sp, UncertainParam::sine_amplitude, "N m", {-kHuge, kHuge, "torques [N m]"}, set);
    add_range(r, s, "frequency", sp, UncertainParam::sine_frequency, "Hz",
              {1e-9, 1e6, "frequencies > 0 Hz (at most 1 MHz)"}, set);
    add_range(r, s, "phase", sp, UncertainParam::sine_phase, "rad", {-kHuge, kHuge, "angles [rad]"}, set);
  }
  if (const YAML::Node s = n["step"]; s.IsDefined()) {
    const std::string sp = p + ".step";
    r.check_keys(s, sp, {"amplitude", "onset"});
    if (!s["amplitude"].IsDefined()) r.fail(s, sp + ".amplitude", "missing required key");
    add_range(r, s, "amplitude", sp, UncertainParam::step_amplitude, "N m", {-kHuge, kHuge, "torques [N m]"}, set);
    add_range(r, s, "onset", sp, UncertainParam::step_onset, "s", {0, kHuge, "times >= 0 s"}, set);
  }
  if (const YAML::Node s = n["noise"]; s.IsDefined()) {
    const std::string sp = p + ".noise";
    r.check_keys(s, sp, {"amplitude", "bandwidth"});
    if (!s["amplitude"].IsDefined()) r.fail(s, sp + ".amplitude", "missing required key");
    add_range(r, s, "amplitude", sp, UncertainParam::noise_amplitude, "N m", {0, kHuge, "standard deviations >= 0 N m"},
              set);
    add_range(r, s, "bandwidth", sp, UncertainParam::noise_bandwidth, "Hz",
              {1e-9, 1e6, "frequencies > 0 Hz (at most 1 MHz)"}, set);
  }
}

}  // namespace

UncertaintySet read_uncertainty(const Reader& r, const YAML::Node& n) {
  const std::string p = "uncertainty";
  r.check_keys(n, p,
               {"payload", "plate_mass_scale", "arm_mass_scale", "motor_inertia_scale", "viscous", "coulomb",
                "delay_steps", "encoder_counts", "disturbance", "initial_error"});
  UncertaintySet set;
  add_range(r, n, "payload", p, UncertainParam::payload, "kg", {0, 1e3, "masses in 0..1000 kg"}, set);
  add_range(r, n, "plate_mass_scale", p, UncertainParam::plate_mass_scale, "-", {1e-6, 1e6, "factors > 0"}, set);
  add_range(r, n, "arm_mass_scale", p, UncertainParam::arm_mass_scale, "-", {1e-6, 1e6, "factors > 0"}, set);
  add_range(r, n, "motor_inertia_scale", p, UncertainParam::motor_inertia_scale, "-", {1e-6, 1e6, "factors > 0"}, set);
  add_range(r, n, "viscous", p, UncertainParam::viscous, "N m s/rad", {0, kHuge, "viscous coefficients >= 0 N m s/rad"},
            set);
  add_range(r, n, "coulomb", p, UncertainParam::coulomb, "N m", {0, kHuge, "Coulomb torques >= 0 N m"}, set);
  if (const YAML::Node c = n["delay_steps"]; c.IsDefined()) {
    UncertainDimension d{UncertainParam::delay_steps, "delay_steps", "periods", 0, 0, {}};
    const std::string what = fmt::format("whole numbers of periods in 0..{}", kMaxDelaySteps);
    read_range(r, n, "delay_steps", p, {0, kMaxDelaySteps, what.c_str()}, d);
    if (d.lo != std::floor(d.lo) || d.hi != std::floor(d.hi))
      r.fail(c, p + ".delay_steps",
             fmt::format("expected an integer range [lo, hi] in 0..{}, got [{}, {}]", kMaxDelaySteps, d.lo, d.hi));
    set.dims.push_back(d);
  }
  if (const YAML::Node c = n["encoder_counts"]; c.IsDefined()) {
    const std::string k = p + ".encoder_counts";
    if (!c.IsSequence() || c.size() == 0 || c.size() > 64)
      r.fail(c, k, "expected a list of 1 to 64 counts per revolution (0 = ideal sensor), e.g. [0, 4096]");
    UncertainDimension d{UncertainParam::encoder_counts, "encoder_counts", "counts/rev", 0, 0, {}};
    std::set<double> seen;
    for (std::size_t i = 0; i < c.size(); ++i) {
      const std::string ki = fmt::format("{}[{}]", k, i);
      const double v = r.number(c[i], ki);
      if (v != std::floor(v) || v < 0 || v > 1e9)
        r.fail(c[i], ki, fmt::format("expected a whole count in 0..1e9, got {}", c[i].Scalar()));
      if (!seen.insert(v).second) r.fail(c[i], ki, fmt::format("{} is listed twice", v));
      d.choices.push_back(v);
    }
    set.dims.push_back(d);
  }
  if (const YAML::Node d = n["disturbance"]; d.IsDefined()) read_disturbance_families(r, d, set);
  if (n["initial_error"].IsDefined()) {
    UncertainDimension d{UncertainParam::initial_error_1, "initial_error", "rad", 0, 0, {}};
    read_range(r, n, "initial_error", p, {-0.5, 0.5, "angles within +-0.5 rad (each joint independently)"}, d);
    for (UncertainParam q :
         {UncertainParam::initial_error_1, UncertainParam::initial_error_2, UncertainParam::initial_error_3}) {
      d.param = q;
      d.name =
          fmt::format("initial_error[{}]", static_cast<int>(q) - static_cast<int>(UncertainParam::initial_error_1) + 1);
      set.dims.push_back(d);
    }
  }
  if (set.empty()) r.fail(n, p, "expected at least one range (payload, delay_steps, disturbance, ...)");
  return set;
}

Spec read_spec(const Reader& r, const YAML::Node& n) {
  const std::string p = "spec";
  r.check_keys(n, p, {"max_error", "settle_time", "rmse", "max_saturated_fraction", "assumption_2"});
  Spec s;
  if (n["max_error"].IsDefined()) s.max_error = r.positive(n, "max_error", p, std::nullopt, "a distance [m]");
  if (n["settle_time"].IsDefined()) {
    if (!s.max_error) r.fail(n["settle_time"], p + ".settle_time", "applies to max_error, which is not given");
    s.settle_time = r.non_negative(n, "settle_time", p, std::nullopt, "a time [s]");
  }
  if (n["rmse"].IsDefined()) s.rmse = r.positive(n, "rmse", p, std::nullopt, "a distance [m]");
  if (n["max_saturated_fraction"].IsDefined()) {
    const double f = r.positive(n, "max_saturated_fraction", p, std::nullopt, "a fraction of the control steps");
    if (f > 1)
      r.fail(n["max_saturated_fraction"], p + ".max_saturated_fraction",
             fmt::format("expected a fraction in (0, 1], got {}", f));
    s.max_saturated_fraction = f;
  }
  if (const YAML::Node a = n["assumption_2"]; a.IsDefined()) {
    const std::string ap = p + ".assumption_2";
    r.check_keys(a, ap, {"l_d", "bounds"});
    if (a["l_d"].IsDefined() == a["bounds"].IsDefined())
      r.fail(a, ap, "expected exactly one of l_d (a torque [N m]) or bounds (a bounds file from `fit --out`)");
    if (a["l_d"].IsDefined()) {
      s.l_d = r.positive(a, "l_d", ap, std::nullopt, "a torque [N m]");
      s.l_d_source = "given";
    } else {
      const std::string written = r.str(a, "bounds", ap, std::nullopt);
      const fs::path wp(written);
      const std::string file =
          wp.is_absolute() ? written : (fs::path(r.file()).parent_path() / wp).lexically_normal().string();
      std::error_code ec;
      if (!fs::is_regular_file(file, ec))
        r.fail(a["bounds"], ap + ".bounds",
               fmt::format("no bounds file at {} (paths are relative to this file's folder)", file));
      BoundsFile bf;
      try {
        bf = load_bounds(file);
      } catch (const InputError& e) {
        r.fail(a["bounds"], ap + ".bounds", e.what());
      }
      const std::optional<BoundValue> ld = bf.get("l_d");
      if (!ld || !(ld->value > 0)) r.fail(a["bounds"], ap + ".bounds", fmt::format("{} gives no l_d > 0", file));
      s.l_d = ld->value;
      s.l_d_source = file;
    }
  }
  if (s.empty()) r.fail(n, p, "expected at least one clause: max_error, rmse, max_saturated_fraction or assumption_2");
  return s;
}

}  // namespace deltatune::io_detail
