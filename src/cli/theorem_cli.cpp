#include "theorem_cli.hpp"

#include <fmt/format.h>

#include <cmath>
#include <deltatune/io/bounds_io.hpp>

#include "cli_common.hpp"

namespace deltatune {

namespace {


BoundsOptions bounds_options(const TheoremArgs& a) {
  BoundsOptions o;
  try {
    o.region = parse_region(a.region);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--region: ") + e.what());
  }
  o.tube_margin = a.tube_margin;
  o.velocity_margin = a.velocity_margin;
  o.samples = a.samples;
  o.safety = a.safety;
  std::string err;
  if (!o.is_valid(&err)) {
    std::string key = err.substr(0, err.find(' '));
    std::string opt = "--" + key;
    for (char& c : opt) c = c == '_' ? '-' : c;
    throw InputError(fmt::format("{}: {}", opt, err));
  }
  return o;
}

/// --vm or --ld: a finite bound in [0, kMaxBoundValue] (the range a bounds file may give).
std::optional<GivenBound> given_bound(const CLI::Option* opt, const char* name, double v, const char* unit) {
  if (!opt || opt->count() == 0) return std::nullopt;
  if (!(std::isfinite(v) && v >= 0 && v <= kMaxBoundValue))
    throw InputError(
        fmt::format("{} {}: expected a bound >= 0 and <= {:g} {} (SI, joint side)", name, v, kMaxBoundValue, unit));
  return GivenBound{v, name};
}


}  // namespace


void add_theorem_options(CLI::App* c, TheoremArgs& a) {
  c->add_option("problem", a.problem, "Problem file (YAML)")->required();
  c->add_option("--region", a.region, "tube (joint tube swept by q_d, widened) | box (problem's region.box)")
      ->capture_default_str();
  c->add_option("--tube-margin", a.tube_margin, "Tube half-width around q_d [rad]")->capture_default_str();
  c->add_option("--velocity-margin", a.velocity_margin, "V_m = margin x max ||qdot_d|| [-]")->capture_default_str();
  c->add_option("--samples", a.samples, "Configurations of the dense sampling stage")->capture_default_str();
  c->add_option("--safety", a.safety, "Safety factor >= 1: multiplies every upper bound, divides beta_1")
      ->capture_default_str();
  c->add_option("--bounds", a.bounds, "Bounds file (from `fit` or `bounds --out`): its values override the estimates");
  a.ld_opt = c->add_option("--ld", a.ld, "l_d, bound on the lumped disturbance ||d(t)|| (8) [N m]");
  a.vm_opt = c->add_option("--vm", a.vm, "V_m, bound on ||qdot|| (7) [rad/s] (instead of the trajectory estimate)");
  c->add_flag("--json", a.json, "Print JSON");
}

CertifyOptions certify_options(const TheoremArgs& a) {
  CertifyOptions o;
  o.bounds = bounds_options(a);
  o.tube_margin_key = "--tube-margin";
  if (!a.bounds.empty()) o.bounds_file = load_bounds(a.bounds);
  o.V_m = given_bound(a.vm_opt, "--vm", a.vm, "rad/s");
  o.l_d = given_bound(a.ld_opt, "--ld", a.ld, "N m");
  if (!a.controller.empty()) o.controller = parse_controller_option(a.controller);
  if (a.margins != "on" && a.margins != "off")
    throw InputError(fmt::format("--margins {}: expected on or off", a.margins));
  o.margins = a.margins == "on";
  if (o.margins) check_margin_options(a.targets);
  o.targets = a.targets;
  o.simulate = a.simulate;
  o.traces = a.simulate && a.report.given() && cli_cluster().leader();  // the report is written on rank 0
  o.cluster = spread_cluster();
  return o;
}


}  // namespace deltatune
