#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/tune/tune_job.hpp>

#include <filesystem>

#include "yaml_reader.hpp"

namespace deltatune {

using io_detail::load_yaml;
using io_detail::Reader;

namespace {

// constraints.margins: `off`, or a mapping of targets (missing keys keep the defaults of MarginTargets).
std::optional<MarginTargets> read_margins(const Reader& r, const YAML::Node& mg, const std::string& p) {
  if (mg.IsScalar() && mg.Scalar() == "off") return std::nullopt;
  if (!mg.IsMap()) r.fail(mg, p, "expected off or a mapping with pm_deg, gm_db, ms, extra_delay");
  r.check_keys(mg, p, {"pm_deg", "gm_db", "ms", "extra_delay"});
  MarginTargets t;
  t.pm_deg = r.num(mg, "pm_deg", p, t.pm_deg);
  t.gm_db = r.num(mg, "gm_db", p, t.gm_db);
  t.ms = r.num(mg, "ms", p, t.ms);
  t.extra_delay = r.int_in(mg, "extra_delay", p, t.extra_delay);
  std::string err;
  if (!t.is_valid(&err, p)) {
    // err: "<p>.<key> = <value>: expected ..."; point at that key's line.
    const std::string key = err.substr(0, err.find(' '));
    const YAML::Node at = mg[key.substr(p.size() + 1)];
    r.fail(at, key,
           fmt::format("{}, got {}", err.substr(err.find(": ") + 2), at.IsDefined() ? at.Scalar() : std::string("?")));
  }
  return t;
}

// controller, start (a gains file), feedforward, switching, boundary_layer: the law and the start point.
void read_law(const Reader& r, const YAML::Node& root, const std::string& path, double gear_ratio, TuneConfig& c) {
  try {
    c.controller = parse_controller(r.str(root, "controller", "", std::string("npdsmc")));
  } catch (const std::invalid_argument& e) {
    r.fail(root["controller"], "controller", e.what());
  }
  // Start point: a gains file (any units; converted to SI).
  const std::string start = r.str(root, "start", "", std::nullopt);
  std::filesystem::path sp(start);
  if (sp.is_relative()) sp = std::filesystem::path(path).parent_path() / sp;
  try {
    const GainsFile start_file = load_gains(sp.string(), gear_ratio);
    c.start = start_file.si;
    c.feedforward = start_file.feedforward;  // the start file's feedforward, unless the config names its own
  } catch (const InputError& e) {
    r.fail(root["start"], "start", std::string("cannot use the start gains: ") + e.what());
  }
  c.start_source = sp.string();
  if (root["feedforward"].IsDefined() || root["feedforward_model"].IsDefined())
    c.feedforward = io_detail::read_feedforward_keys(r, root, path);
  if (root["switching"].IsDefined()) {
    const std::string sw = r.str(root, "switching", "", std::nullopt);
    try {
      c.start.switching = parse_switching(sw);
    } catch (const std::invalid_argument& e) {
      r.fail(root["switching"], "switching", e.what());
    }
  }
  c.start.phi = r.num(root, "boundary_layer", "", c.start.phi);
  if (c.start.switching == Switching::sat && !(c.start.phi > 0))
    r.fail(root["boundary_layer"].IsDefined() ? root["boundary_layer"] : root, "boundary_layer",
           "expected phi > 0 rad/s with switching: sat");
}

// free: the free gains and their ranges.
std::vector<FreeGain> read_free(const Reader& r, const YAML::Node& root) {
  std::vector<FreeGain> free;
  const YAML::Node fr = r.child(root, "free", "", true);
  r.require_map(fr, "free");
  for (const auto& kv : fr) {
    const std::string name = kv.first.as<std::string>();
    const std::string key = "free." + name;
    const int idx = gain_index(name);
    if (idx < 0)
      r.fail(kv.first, key,
             "unknown gain: expected one of K_p0, K_d0, K_pmin, K_pmax, K_dmin, K_dmax, lambda, alpha_1, "
             "alpha_2, delta_1, delta_2, H, phi");
    r.check_keys(kv.second, key, {"range", "scale"});
    const YAML::Node rg = r.child(kv.second, "range", key, true);
    if (!rg.IsSequence() || rg.size() != 2) r.fail(rg, key + ".range", "expected [lower, upper] in SI units");
    FreeGain f;
    f.index = idx;
    f.lo = r.number(rg[0], key + ".range[0]");
    f.hi = r.number(rg[1], key + ".range[1]");
    if (!(f.lo < f.hi))
      r.fail(rg, key + ".range", fmt::format("lower {} > upper {}: expected lower < upper", f.lo, f.hi));
    const std::string scale = r.str(kv.second, "scale", key, std::string("log"));
    if (scale == "log") f.log_scale = true;
    else if (scale == "linear") f.log_scale = false;
    else r.fail(kv.second["scale"], key + ".scale", fmt::format("unknown scale '{}': expected log or linear", scale));
    if (f.log_scale && !(f.lo > 0)) r.fail(rg, key + ".range", "a log-scale range needs a lower bound > 0");
    free.push_back(f);
  }
  return free;
}

// objective: weights, aggregation and scenarios.
void read_objective(const Reader& r, const YAML::Node& ob, TuneConfig& c) {
  const std::string p = "objective";
  r.check_keys(ob, p, {"torque_weight", "chattering_weight", "aggregation", "cvar_fraction", "quantile", "scenarios"});
  c.torque_weight = r.non_negative(ob, "torque_weight", p, c.torque_weight, "a weight [m per N m]");
  c.chattering_weight = r.non_negative(ob, "chattering_weight", p, c.chattering_weight, "a weight [m per N m]");
  const std::string ag = r.str(ob, "aggregation", p, std::string("mean"));
  if (ag == "mean") c.aggregation = Aggregation::mean;
  else if (ag == "max") c.aggregation = Aggregation::max;
  else if (ag == "cvar") c.aggregation = Aggregation::cvar;
  else if (ag == "quantile") c.aggregation = Aggregation::quantile;
  else r.fail(ob["aggregation"], p + ".aggregation",
              fmt::format("unknown aggregation '{}': expected mean, max, cvar or quantile", ag));
  c.cvar_fraction = r.positive(ob, "cvar_fraction", p, c.cvar_fraction, "a fraction");
  if (c.cvar_fraction > 1) r.fail(ob["cvar_fraction"], p + ".cvar_fraction", "expected a fraction in (0, 1]");
  c.quantile = r.positive(ob, "quantile", p, c.quantile, "a fraction");
  if (c.quantile > 1) r.fail(ob["quantile"], p + ".quantile", "expected a fraction in (0, 1]");
  if (YAML::Node sc = ob["scenarios"]; sc.IsDefined()) {
    if (!sc.IsSequence()) r.fail(sc, p + ".scenarios", "expected a list of scenario names");
    for (std::size_t i = 0; i < sc.size(); ++i) {
      if (!sc[i].IsScalar()) r.fail(sc[i], fmt::format("{}.scenarios[{}]", p, i), "expected a scenario name");
      c.scenarios.push_back(sc[i].Scalar());
    }
  }
}

// constraints: mode, saturation, Assumption 1, l_d, margins.
void read_constraints(const Reader& r, const YAML::Node& cn, TuneConfig& c) {
  const std::string p = "constraints";
  r.check_keys(cn, p, {"mode", "max_saturated_fraction", "assumption_1", "l_d", "l_d_safety", "margins"});
  const std::string mode = r.str(cn, "mode", p, std::string("theorem"));
  if (mode == "theorem") c.constraints = ConstraintMode::theorem;
  else if (mode == "off") c.constraints = ConstraintMode::off;
  else r.fail(cn["mode"], p + ".mode", fmt::format("unknown mode '{}': expected theorem or off", mode));
  c.max_saturated_fraction = r.non_negative(cn, "max_saturated_fraction", p, c.max_saturated_fraction, "a fraction");
  if (cn["assumption_1"].IsDefined()) {
    try {
      c.assumption_1 = cn["assumption_1"].as<bool>();
    } catch (const YAML::Exception&) {
      r.fail(cn["assumption_1"], p + ".assumption_1", "expected true or false");
    }
  }
  if (YAML::Node ld = cn["l_d"]; ld.IsDefined()) {
    if (!(ld.IsScalar() && ld.Scalar() == "simulated"))
      c.l_d = r.non_negative(cn, "l_d", p, std::nullopt, "a torque [N m]");
  }
  c.l_d_safety = r.positive(cn, "l_d_safety", p, c.l_d_safety, "a factor");
  if (YAML::Node mg = cn["margins"]; mg.IsDefined()) c.margins = read_margins(r, mg, p + ".margins");
}

// bounds: how beta, K_c, K_G, V_m are estimated.
void read_bounds_options(const Reader& r, const YAML::Node& b, BoundsOptions& o) {
  const std::string p = "bounds";
  r.check_keys(b, p, {"region", "tube_margin", "velocity_margin", "safety", "samples", "directions", "refine_starts"});
  const std::string reg = r.str(b, "region", p, std::string("tube"));
  try {
    o.region = parse_region(reg);
  } catch (const std::invalid_argument& e) {
    r.fail(b["region"], p + ".region", e.what());
  }
  o.tube_margin = r.non_negative(b, "tube_margin", p, o.tube_margin, "an angle [rad]");
  o.velocity_margin = r.positive(b, "velocity_margin", p, o.velocity_margin, "a factor");
  o.safety = r.positive(b, "safety", p, o.safety, "a factor");
  o.samples = r.int_in(b, "samples", p, o.samples);
  o.directions = r.int_in(b, "directions", p, o.directions);
  o.refine_starts = r.int_in(b, "refine_starts", p, o.refine_starts);
}

// algorithm: the search's algorithms, budget and batch.
void read_algorithm(const Reader& r, const YAML::Node& a, TuneConfig& c) {
  const std::string p = "algorithm";
  r.check_keys(a, p, {"global", "local", "budget", "global_fraction", "time_limit", "batch"});
  c.global_algorithm = r.str(a, "global", p, c.global_algorithm);
  c.local_algorithm = r.str(a, "local", p, c.local_algorithm);
  c.budget = r.int_in(a, "budget", p, c.budget, 1, kMaxTuneBudget);
  c.global_fraction = r.non_negative(a, "global_fraction", p, c.global_fraction, "a fraction");
  c.time_limit = r.non_negative(a, "time_limit", p, c.time_limit, "a time [s]");
  c.batch = r.int_in(a, "batch", p, c.batch, 1);
}

// TuneConfig::is_valid's complaint, pointed at the key it names where the file has it.
void fail_at_key(const Reader& r, const YAML::Node& root, const std::string& err) {
  // Point at the key the message names where we can.
  const std::string key = err.substr(0, err.find(':'));
  YAML::Node at = root;
  std::size_t pos = 0;
  std::string rest = key;
  while (!rest.empty()) {
    pos = rest.find('.');
    const std::string part = rest.substr(0, pos);
    if (at.IsMap() && at[part].IsDefined()) at = at[part];
    else break;
    rest = pos == std::string::npos ? "" : rest.substr(pos + 1);
  }
  r.fail(at, key, err.substr(err.find(':') + 2));
}

}  // namespace

TuneConfig load_tune_config(const std::string& path, double gear_ratio) {
  const YAML::Node root = load_yaml(path);
  const Reader r(path);
  r.check_keys(root, "", {"controller", "start", "switching", "boundary_layer", "feedforward", "feedforward_model",
                          "free", "objective", "constraints", "bounds", "algorithm"});
  TuneConfig c;
  read_law(r, root, path, gear_ratio, c);
  c.free = read_free(r, root);
  if (YAML::Node ob = root["objective"]; ob.IsDefined()) read_objective(r, ob, c);
  if (YAML::Node cn = root["constraints"]; cn.IsDefined()) read_constraints(r, cn, c);
  if (YAML::Node b = root["bounds"]; b.IsDefined()) read_bounds_options(r, b, c.bounds);
  if (YAML::Node a = root["algorithm"]; a.IsDefined()) read_algorithm(r, a, c);
  if (std::string err; !c.is_valid(&err)) fail_at_key(r, root, err);
  return c;
}

std::string tune_history_csv(const TuneSummary& s, const TuneConfig& cfg) {
  std::string out = "eval,phase";
  for (const FreeGain& f : cfg.free) out += fmt::format(",{}", tunable_name(f.index));
  out += ",cost";
  for (const auto& n : s.constraint_names) out += "," + n;
  out += ",feasible,skipped,wall_s\n";
  for (const Evaluation& e : s.history) {
    out += fmt::format("{},{}", e.index, e.phase);
    for (double v : e.values) out += fmt::format(",{:.10g}", v);
    out += fmt::format(",{:.10g}", e.cost);
    for (double c : e.constraints) out += fmt::format(",{:.6g}", c);
    out += fmt::format(",{},{},{:.4f}\n", e.feasible ? 1 : 0, e.skipped ? 1 : 0, e.wall_s);
  }
  return out;
}

std::string tuned_gains_note(const std::string& problem, const TuneSummary& s, std::size_t rounds, bool falsified) {
  return fmt::format("tuned by deltatune tune on {} (seed {}, {} evaluations, {} thread(s), {}, termination {})",
                     problem, s.seed, s.evaluations, s.threads, tuned_l_d_note(s), to_string(s.termination)) +
         (rounds == 0 ? "" : fmt::format("; round {} of counterexample-guided tuning, {}", rounds,
                                         falsified ? "still falsified" : "no counterexample in the last falsify"));
}

}  // namespace deltatune
