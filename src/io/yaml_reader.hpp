#pragma once
// Private to the io module: typed YAML reading whose every failure names the file, line and dotted key.
#include <deltatune/io/problem_io.hpp>

#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <fmt/format.h>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <optional>
#include <sstream>
#include <string>

namespace deltatune::io_detail {

// Reads typed values out of a YAML tree; every failure names file, line and dotted key.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const YAML::Node& at, const std::string& key, const std::string& msg) const {
    const int line = at.IsDefined() ? at.Mark().line + 1 : 0;
    if (line > 0) throw InputError(fmt::format("{}:{}: {}: {}", file_, line, key, msg));
    throw InputError(fmt::format("{}: {}: {}", file_, key, msg));
  }
  [[noreturn]] void fail_msg(const std::string& msg) const { throw InputError(fmt::format("{}: {}", file_, msg)); }

  void require_map(const YAML::Node& n, const std::string& key) const {
    if (!n.IsMap()) fail(n, key, "expected a mapping of keys");
  }
  void check_keys(const YAML::Node& map, const std::string& prefix, std::initializer_list<const char*> allowed) const {
    require_map(map, prefix.empty() ? "(top level)" : prefix);
    for (const auto& kv : map) {
      const std::string k = kv.first.as<std::string>();
      bool ok = false;
      for (const char* a : allowed) ok = ok || k == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(kv.first, join(prefix, k), "unknown key: expected one of " + list);
      }
    }
  }
  static std::string join(const std::string& p, const std::string& k) { return p.empty() ? k : p + "." + k; }

  YAML::Node child(const YAML::Node& map, const char* key, const std::string& prefix, bool required) const {
    YAML::Node c = map[key];
    if (!c.IsDefined() && required) fail(map, join(prefix, key), "missing required key");
    return c;
  }
  double number(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(n, key, "expected a number");
    double v;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(n, key, fmt::format("expected a number, got '{}'", n.Scalar()));
    }
    if (!std::isfinite(v)) fail(n, key, "expected a finite number");
    return v;
  }
  double num(const YAML::Node& map, const char* key, const std::string& prefix, std::optional<double> def) const {
    YAML::Node c = child(map, key, prefix, !def.has_value());
    if (!c.IsDefined()) return *def;
    return number(c, join(prefix, key));
  }
  double positive(const YAML::Node& map, const char* key, const std::string& prefix, std::optional<double> def,
                  const char* what) const {
    const double v = num(map, key, prefix, def);
    if (!(v > 0)) fail(map[key].IsDefined() ? map[key] : map, join(prefix, key), fmt::format("{} must be > 0, got {}", what, v));
    return v;
  }
  double non_negative(const YAML::Node& map, const char* key, const std::string& prefix, std::optional<double> def,
                      const char* what) const {
    const double v = num(map, key, prefix, def);
    if (!(v >= 0)) fail(map[key].IsDefined() ? map[key] : map, join(prefix, key), fmt::format("{} must be >= 0, got {}", what, v));
    return v;
  }
  // A whole number in [lo, hi] (check before any cast to a narrower or unsigned type). Digit strings are read
  // exactly; other number forms (3e9, 4.0) go through double. Failures name the key and the value as written.
  std::int64_t integer(const YAML::Node& map, const char* key, const std::string& prefix, std::int64_t def,
                       std::int64_t lo, std::int64_t hi) const {
    YAML::Node c = child(map, key, prefix, false);
    if (!c.IsDefined()) return def;
    const std::string k = join(prefix, key);
    auto out_of_range = [&] { fail(c, k, fmt::format("expected an integer in {}..{}, got {}", lo, hi, c.Scalar())); };
    if (!c.IsScalar()) fail(c, k, "expected an integer");
    const std::string& text = c.Scalar();
    const char* b = text.data();
    const char* e = b + text.size();
    if (b != e && *b == '+') ++b;
    std::int64_t exact = 0;
    const auto [ptr, ec] = std::from_chars(b, e, exact);
    if (ptr == e && b != e && ec == std::errc::result_out_of_range) out_of_range();
    if (ptr == e && b != e && ec == std::errc()) {
      if (exact < lo || exact > hi) out_of_range();
      return exact;
    }
    const double v = number(c, k);
    if (v != std::floor(v)) fail(c, k, fmt::format("expected an integer, got {}", text));
    // 2^63 is exact in double; anything at or past it (either sign) cannot be an int64.
    if (!(v >= -9223372036854775808.0 && v < 9223372036854775808.0)) out_of_range();
    const auto iv = static_cast<std::int64_t>(v);
    if (iv < lo || iv > hi) out_of_range();
    return iv;
  }
  // An integer key stored in an int field: [lo, hi] defaults to everything an int holds.
  int int_in(const YAML::Node& map, const char* key, const std::string& prefix, int def,
             int lo = std::numeric_limits<int>::min(), int hi = std::numeric_limits<int>::max()) const {
    return static_cast<int>(integer(map, key, prefix, def, lo, hi));
  }
  std::string str(const YAML::Node& map, const char* key, const std::string& prefix, std::optional<std::string> def) const {
    YAML::Node c = child(map, key, prefix, !def.has_value());
    if (!c.IsDefined()) return *def;
    if (!c.IsScalar()) fail(c, join(prefix, key), "expected a string");
    return c.Scalar();
  }
  // A 3-vector, or a scalar broadcast to all three joints / axes.
  Vec3 vec3(const YAML::Node& map, const char* key, const std::string& prefix, std::optional<Vec3> def,
            bool allow_scalar) const {
    YAML::Node c = child(map, key, prefix, !def.has_value());
    if (!c.IsDefined()) return *def;
    const std::string k = join(prefix, key);
    if (c.IsScalar() && allow_scalar) {
      const double v = number(c, k);
      return Vec3::Constant(v);
    }
    if (!c.IsSequence() || c.size() != 3) fail(c, k, allow_scalar ? "expected a number or a list of 3 numbers" : "expected a list of 3 numbers");
    Vec3 v;
    for (int i = 0; i < 3; ++i) v[i] = number(c[i], fmt::format("{}[{}]", k, i));
    return v;
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

inline YAML::Node load_yaml(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open file for reading", path));
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    YAML::Node root = YAML::Load(ss.str());
    if (!root.IsMap()) throw InputError(fmt::format("{}: expected a YAML mapping at the top level", path));
    return root;
  } catch (const YAML::ParserException& e) {
    throw InputError(fmt::format("{}:{}: malformed YAML: {}", path, e.mark.line + 1, e.msg));
  }
}


/// `feedforward:` and `feedforward_model:` of a mapping (a gains file or a tune config) in the file `path`:
/// the kind (default none) and the model (nominal, or a bounds file from `fit --out` relative to the file).
Feedforward read_feedforward_keys(const Reader& r, const YAML::Node& root, const std::string& path);

}  // namespace deltatune::io_detail
