#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fmt/format.h>
#include <fstream>
#include <sstream>

namespace deltatune {

const char* to_string(BoundSource s) {
  switch (s) {
    case BoundSource::estimated: return "estimated";
    case BoundSource::fitted: return "fitted";
    case BoundSource::given: return "given";
  }
  return "?";
}

const char* bound_unit(const std::string& name) {
  for (int i = 0; i < 7; ++i)
    if (name == kBoundNames[i]) return kBoundUnits[i];
  return nullptr;
}

std::optional<BoundValue> BoundsFile::get(const std::string& name) const {
  auto it = values.find(name);
  if (it == values.end()) return std::nullopt;
  return it->second;
}

BoundsFile load_bounds(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open bounds file for reading", path));
  std::stringstream ss;
  ss << in.rdbuf();
  YAML::Node root;
  try {
    root = YAML::Load(ss.str());
  } catch (const YAML::ParserException& e) {
    throw InputError(fmt::format("{}:{}: malformed YAML: {}", path, e.mark.line + 1, e.msg));
  }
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
  if (!b.IsDefined() || !b.IsMap() || b.size() == 0) fail(b.IsDefined() ? b : root, "bounds", "expected a non-empty mapping of bounds");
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
    if (v.value < 0) fail(val, key + ".value", fmt::format("expected a bound >= 0, got {}", v.value));
    if (e["unit"].IsDefined() && e["unit"].Scalar() != unit)
      fail(e["unit"], key + ".unit", fmt::format("expected '{}' (SI, joint side), got '{}'", unit, e["unit"].Scalar()));
    const std::string src = e["source"].IsDefined() ? e["source"].Scalar() : "given";
    if (src == "estimated") v.source = BoundSource::estimated;
    else if (src == "fitted") v.source = BoundSource::fitted;
    else if (src == "given") v.source = BoundSource::given;
    else fail(e["source"], key + ".source", fmt::format("unknown source '{}': expected estimated, fitted or given", src));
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

}  // namespace deltatune
