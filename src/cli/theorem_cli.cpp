#include "theorem_cli.hpp"

#include <fmt/format.h>

#include <cmath>
#include <deltatune/io/bounds_io.hpp>

#include "cli_common.hpp"

namespace deltatune {

namespace {

std::string qtext(const Vec3& q) { return fmt::format("({:.4f}, {:.4f}, {:.4f}) rad", q[0], q[1], q[2]); }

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

std::string region_text(const TheoremBounds& b) {
  if (b.region == Region::tube)
    return fmt::format("tube around q_d(t), margin {} rad (inf-norm); joints span {} to {}", num(b.tube_margin),
                       qtext(b.region_lo), qtext(b.region_hi));
  return fmt::format("joint box region.box from {} to {}", qtext(b.box->lo), qtext(b.box->hi));
}

}  // namespace

std::string num(double v, int prec) {
  if (!std::isfinite(v)) return "(non-finite)";
  return fmt::format("{:.{}g}", v, prec);
}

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

void print_bounds(const TheoremBounds& b, std::optional<double> alpha, double alpha_t, std::optional<double> lambda) {
  fmt::print("Region: {}\n", region_text(b));
  fmt::print(
      "Bounds (SI, joint side). Safety factor {} multiplies every upper bound and divides beta_1; not alpha_traj.\n",
      num(b.safety));
  fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  {}\n", "bound", "value", "unit", "source", "safety",
             "where found / how");
  for_each_bound(b, [](const char* name, const BoundEstimate* e) {
    if (!e) {
      fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  not estimable from the model: {}\n", name, "unknown", "N m",
                 "-", "-", kUnknownLdHint);
      return;
    }
    std::string where;
    if (e->has_argmax) {
      where = fmt::format("q = {}", qtext(e->argmax_q));
      if (e->argmax_t >= 0) where += fmt::format(", t = {:.3f} s", e->argmax_t);
    }
    fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  {}\n", name, num(e->value), e->unit, e->source, num(e->safety, 3),
               where);
    fmt::print("  {:<10} {:>13}  {}{}\n", "", "", e->method,
               e->samples > 0 ? fmt::format(" [{} evaluations]", e->samples) : "");
  });
  if (alpha)
    fmt::print(
        "  {:<10} {:>13}  {:<11} {:<10} {:>6}  max ||qddot_d + lambda qdot_d|| over the trajectory samples, "
        "lambda = {} 1/s, t = {:.3f} s\n",
        "alpha_traj", num(*alpha), "rad/s^2", "estimated", "1", num(*lambda), alpha_t);
  else
    fmt::print("  {:<10} {:>13}  {:<11} {:<10} {:>6}  depends on lambda: give --gains FILE or --lambda VALUE\n",
               "alpha_traj", "n/a", "rad/s^2", "-", "-");
  for (const auto& n : b.notes) fmt::print("  note: {}\n", n);
}

}  // namespace deltatune
