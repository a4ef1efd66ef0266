#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fmt/format.h>

#include "yaml_reader.hpp"

namespace deltatune {

BoundsFile load_bounds(const std::string& path) {
  const YAML::Node root = io_detail::parse_yaml_file(path);
  auto fail = [&](const YAML::Node& at, const std::string& key, const std::string& msg) {
    if (at.IsDefined()) throw InputError(fmt::format("{}:{}: {}: {}", path, at.Mark().line + 1, key, msg));
    throw InputError(fmt::format("{}: {}: {}", path, key, msg));
  };
  if (!root.IsMap()) fail(root, "(top level)", "expected a mapping with kind: deltatune-bounds");
  for (const auto& kv : root) {
    const std::string k = kv.first.as<std::string>();
    if (k != "kind" && k != "bounds" && k != "provenance")
      fail(kv.first, k, "unknown key: expected kind, bounds or provenance");
  }
  if (!root["kind"].IsDefined() || !root["kind"].IsScalar() || root["kind"].Scalar() != "deltatune-bounds")
    fail(root["kind"].IsDefined() ? root["kind"] : root, "kind", "expected 'kind: deltatune-bounds'");
  const YAML::Node b = root["bounds"];
  if (!b.IsDefined() || !b.IsMap() || b.size() == 0)
    fail(b.IsDefined() ? b : root, "bounds", "expected a non-empty mapping of bounds");
  BoundsFile bf;
  bf.path = path;
  for (const auto& kv : b) {
    const std::string name = kv.first.as<std::string>();
    const std::string key = "bounds." + name;
    const char* unit = bound_unit(name);
    if (!unit) fail(kv.first, key, "unknown bound: expected one of beta_1, beta_2, K_c, K_G, V_m, mu, l_d");
    const YAML::Node e = kv.second;
    if (!e.IsMap()) fail(e, key, "expected {value, unit, source}");
    for (const auto& f : e) {
      const std::string fk = f.first.as<std::string>();
      if (fk != "value" && fk != "unit" && fk != "source" && fk != "note")
        fail(f.first, key + "." + fk, "unknown key: expected value, unit, source or note");
    }
    BoundValue v;
    const YAML::Node val = e["value"];
    if (!val.IsDefined()) fail(e, key + ".value", "missing required key");
    try {
      v.value = val.as<double>();
    } catch (const YAML::Exception&) {
      fail(val, key + ".value", fmt::format("expected a number, got '{}'", val.IsScalar() ? val.Scalar() : "?"));
    }
    if (!std::isfinite(v.value)) fail(val, key + ".value", "expected a finite number");
    // kMaxBoundValue: far above any Delta robot's constants in SI, and low enough that the products of (15)-(17)
    // (at most three factors) stay finite. beta_1 bounds the mass matrix's eigenvalues from below: M is positive
    // definite.
    const bool positive = name == "beta_1";
    if (!(v.value >= 0 && v.value <= kMaxBoundValue) || (positive && v.value == 0))
      fail(val, key + ".value", fmt::format("expected a bound {} {} and <= {:g} {} (SI, joint side), got {}",
                                            positive ? ">" : ">=", 0, kMaxBoundValue, unit, val.Scalar()));
    if (e["unit"].IsDefined() && e["unit"].Scalar() != unit)
      fail(e["unit"], key + ".unit", fmt::format("expected '{}' (SI, joint side), got '{}'", unit, e["unit"].Scalar()));
    const std::string src = e["source"].IsDefined() ? e["source"].Scalar() : "given";
    if (src == "estimated") v.source = BoundSource::estimated;
    else if (src == "fitted") v.source = BoundSource::fitted;
    else if (src == "given") v.source = BoundSource::given;
    else
      fail(e["source"], key + ".source", fmt::format("unknown source '{}': expected estimated, fitted or given", src));
    if (e["note"].IsDefined()) v.note = e["note"].Scalar();
    bf.values[name] = v;
  }
  if (root["provenance"].IsDefined()) {
    YAML::Emitter em;
    em << root["provenance"];
    bf.provenance_yaml = em.c_str();
  }
  return bf;
}

FeedforwardModel load_feedforward_model(const std::string& path) {
  load_bounds(path);  // the format as a whole (kind, bounds, units); throws InputError naming the key
  const YAML::Node root = io_detail::parse_yaml_file(path);
  auto fail = [&](const YAML::Node& at, const std::string& key, const std::string& msg) {
    if (at.IsDefined()) throw InputError(fmt::format("{}:{}: {}: {}", path, at.Mark().line + 1, key, msg));
    throw InputError(fmt::format("{}: {}: {}", path, key, msg));
  };
  // A missing key of a const node is an invalid node, whose IsMap() throws: ask IsDefined() first.
  auto is_map = [](const YAML::Node& n) { return n.IsDefined() && n.IsMap(); };
  const YAML::Node prov = root["provenance"];
  const YAML::Node params = is_map(prov) && is_map(prov["identification"]) ? prov["identification"]["parameters"]
                                                                           : YAML::Node(YAML::NodeType::Undefined);
  if (!is_map(params))
    fail(prov.IsDefined() ? prov : root, "provenance.identification.parameters",
         "no model parameters in this bounds file: feedforward needs a file written by `deltatune fit --out`");
  const std::string pp = "provenance.identification.parameters.";
  // One parameter's value in its SI unit; std::nullopt when absent and not required.
  auto param = [&](const char* name, const char* unit, bool required) -> std::optional<double> {
    const YAML::Node e = params[name];
    if (!e.IsDefined()) {
      if (required) fail(params, pp + name, "missing required parameter");
      return std::nullopt;
    }
    if (!e.IsMap() || !e["value"].IsDefined())
      fail(e, pp + name, fmt::format("expected {{value, unit}} with unit '{}'", unit));
    if (e["unit"].IsDefined() && (!e["unit"].IsScalar() || e["unit"].Scalar() != unit))
      fail(e["unit"], pp + name + ".unit",
           fmt::format("expected '{}' (SI, joint side), got '{}'", unit,
                       e["unit"].IsScalar() ? e["unit"].Scalar() : "?"));
    double v = 0;
    try {
      v = e["value"].as<double>();
    } catch (const YAML::Exception&) {
      fail(e["value"], pp + name + ".value", "expected a number");
    }
    if (!std::isfinite(v) || v < 0)
      fail(e["value"], pp + name + ".value", fmt::format("expected a finite value >= 0 {}, got {}", unit, v));
    return v;
  };
  FeedforwardModel m;
  m.I_b = *param("I_b", "kg m^2", true);
  m.m_nt = *param("m_nt", "kg", true);
  m.k_b = *param("k_b", "N m", true);
  const char* vn[3] = {"viscous1", "viscous2", "viscous3"};
  const char* cn[3] = {"coulomb1", "coulomb2", "coulomb3"};
  for (int i = 0; i < 3; ++i) {
    m.viscous[i] = param(vn[i], "N m s/rad", false).value_or(0.0);
    m.coulomb[i] = param(cn[i], "N m", false).value_or(0.0);
  }
  if (m.coulomb != Vec3::Zero()) {
    const YAML::Node opts = prov["options"];
    const YAML::Node vc = is_map(opts) ? opts["coulomb_velocity_rad_s"] : YAML::Node(YAML::NodeType::Undefined);
    if (!vc.IsDefined()) fail(opts.IsDefined() ? opts : prov, "provenance.options.coulomb_velocity_rad_s",
                              "missing: the Coulomb smoothing speed of f_c tanh(qdot / v_c) [rad/s]");
    try {
      m.coulomb_velocity = vc.as<double>();
    } catch (const YAML::Exception&) {
      fail(vc, "provenance.options.coulomb_velocity_rad_s", "expected a speed [rad/s]");
    }
    if (!(std::isfinite(m.coulomb_velocity) && m.coulomb_velocity > 0))
      fail(vc, "provenance.options.coulomb_velocity_rad_s",
           fmt::format("expected a speed > 0 rad/s, got {}", m.coulomb_velocity));
  }
  return m;
}

std::string bounds_to_yaml(const BoundsFile& b) {
  YAML::Emitter em;
  em << YAML::BeginMap << YAML::Key << "kind" << YAML::Value << "deltatune-bounds";
  em << YAML::Key << "bounds" << YAML::Value << YAML::BeginMap;
  for (const char* name : kBoundNames) {
    auto it = b.values.find(name);
    if (it == b.values.end()) continue;
    em << YAML::Key << name << YAML::Value << YAML::Flow << YAML::BeginMap;
    em << YAML::Key << "value" << YAML::Value << YAML::Precision(17) << it->second.value;
    em << YAML::Key << "unit" << YAML::Value << bound_unit(name);
    em << YAML::Key << "source" << YAML::Value << to_string(it->second.source);
    if (!it->second.note.empty()) em << YAML::Key << "note" << YAML::Value << it->second.note;
    em << YAML::EndMap;
  }
  em << YAML::EndMap;
  if (!b.provenance_yaml.empty()) {
    em << YAML::Key << "provenance" << YAML::Value << YAML::Load(b.provenance_yaml);
  }
  em << YAML::EndMap;
  return std::string(em.c_str()) + "\n";
}

std::string estimated_bounds_yaml(const TheoremBounds& b, const std::string& problem, int samples, double safety) {
  YAML::Emitter em;
  em << YAML::BeginMap << YAML::Key << "command" << YAML::Value << "deltatune bounds";
  em << YAML::Key << "problem" << YAML::Value << problem;
  em << YAML::Key << "region" << YAML::Value << to_string(b.region);
  if (b.region == Region::tube) em << YAML::Key << "tube_margin_rad" << YAML::Value << b.tube_margin;
  em << YAML::Key << "velocity_margin" << YAML::Value << b.velocity_margin;
  em << YAML::Key << "samples" << YAML::Value << samples;
  em << YAML::Key << "values" << YAML::Value << "raw, before any safety factor";
  if (safety != 1.0) em << YAML::Key << "safety_not_applied" << YAML::Value << safety;
  em << YAML::EndMap;
  return bounds_to_yaml(to_bounds_file(b, em.c_str()));
}

}  // namespace deltatune
