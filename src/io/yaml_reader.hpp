#pragma once
// Private to the io module: typed YAML reading whose every failure names the file, line and dotted key.
#include <deltatune/io/problem_io.hpp>

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>
#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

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
    if (!(v > 0))
      fail(map[key].IsDefined() ? map[key] : map, join(prefix, key), fmt::format("{} must be > 0, got {}", what, v));
    return v;
  }
  double non_negative(const YAML::Node& map, const char* key, const std::string& prefix, std::optional<double> def,
                      const char* what) const {
    const double v = num(map, key, prefix, def);
    if (!(v >= 0))
      fail(map[key].IsDefined() ? map[key] : map, join(prefix, key), fmt::format("{} must be >= 0, got {}", what, v));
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
  std::string str(const YAML::Node& map, const char* key, const std::string& prefix,
                  std::optional<std::string> def) const {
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
    if (!c.IsSequence() || c.size() != 3)
      fail(c, k, allow_scalar ? "expected a number or a list of 3 numbers" : "expected a list of 3 numbers");
    Vec3 v;
    for (int i = 0; i < 3; ++i) v[i] = number(c[i], fmt::format("{}[{}]", k, i));
    return v;
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

/// Largest input file read [bytes]: the shipped problems and configs are a few kB; a bigger "YAML file" is a wrong
/// path (a log, a device such as /dev/zero), and reading it whole would only exhaust memory.
inline constexpr std::size_t kMaxYamlBytes = std::size_t{16} << 20;

/// The text of an input file: a folder, an unreadable path or a file over kMaxYamlBytes is an InputError.
inline std::string read_input_text(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(fmt::format("{}: is a folder, expected a YAML file", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open file for reading", path));
  std::string text;
  char chunk[1 << 16];
  while (text.size() <= kMaxYamlBytes && in.read(chunk, sizeof chunk).gcount() > 0)
    text.append(chunk, static_cast<std::size_t>(in.gcount()));
  if (in.bad()) throw InputError(fmt::format("{}: cannot read the file", path));
  if (text.size() > kMaxYamlBytes)
    throw InputError(fmt::format("{}: larger than {} MiB, expected a deltatune YAML file", path, kMaxYamlBytes >> 20));
  return text;
}

/// Most YAML nodes a file may have, counting aliased nodes at each use: a bound on the work of walking the tree,
/// which alias chains (`b: [*a, *a]`, `c: [*b, *b]`, ...) would otherwise make exponential in the file size.
inline constexpr std::size_t kMaxYamlNodes = std::size_t{1} << 20;

/// Duplicate keys anywhere in the tree (yaml-cpp keeps both and lookups see the first): the second one is an
/// InputError at its line, naming the dotted key and the line of the first. A key that is not a name (a list,
/// a mapping, null) is an InputError too, so the readers can take every key as a string. `visited` counts nodes against
/// kMaxYamlNodes.
inline void reject_duplicate_keys(const Reader& r, const YAML::Node& n, const std::string& prefix,
                                  std::size_t& visited) {
  if (++visited > kMaxYamlNodes)
    r.fail_msg(
        fmt::format("more than {} YAML nodes (aliases counted at each use): expected a deltatune file", kMaxYamlNodes));
  if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i)
      reject_duplicate_keys(r, n[i], fmt::format("{}[{}]", prefix, i), visited);
    return;
  }
  if (!n.IsMap()) return;
  std::unordered_map<std::string, int> first_line;
  for (const auto& kv : n) {
    if (!kv.first.IsScalar())
      r.fail(kv.first, Reader::join(prefix, "?"), "expected a key name, got a list, mapping or null");
    const std::string& k = kv.first.Scalar();
    const std::string key = Reader::join(prefix, k);
    const auto [it, fresh] = first_line.emplace(k, kv.first.Mark().line + 1);
    if (!fresh) r.fail(kv.first, key, fmt::format("duplicate key (first given at line {})", it->second));
    reject_duplicate_keys(r, kv.second, key, visited);
  }
}

/// Records where each document starts (the events inside are not needed).
class DocumentStarts : public YAML::EventHandler {
 public:
  std::vector<YAML::Mark> starts;
  void OnDocumentStart(const YAML::Mark& m) override { starts.push_back(m); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t, const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t, YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

/// The 1-based line of the '---' that starts the second document: the last line beginning with "---" after the
/// first document's start and up to the second's (0-based lines first, second); the second's own line when there
/// is none (a bare document after "...").
inline int document_start_line(const std::string& text, int first, int second) {
  int marker = -1, line = 0;
  for (std::size_t i = 0; i < text.size() && line <= second; ++line) {
    if (line > first && text.compare(i, 3, "---") == 0) marker = line;
    const std::size_t nl = text.find('\n', i);
    if (nl == std::string::npos) break;
    i = nl + 1;
  }
  return (marker >= 0 ? marker : second) + 1;
}

/// A text holding more than one YAML document is an InputError at the second's '---'. The parser is asked for two
/// documents at most (yaml-cpp's LoadAll never returns on some malformed texts such as a lone ','); a second
/// document starting where the first did is text the parser cannot consume: malformed.
inline void reject_second_document(const std::string& path, const std::string& text) {
  std::istringstream in(text);
  YAML::Parser parser(in);
  DocumentStarts docs;
  if (!parser.HandleNextDocument(docs) || !parser.HandleNextDocument(docs) || docs.starts.size() < 2) return;
  const YAML::Mark& first = docs.starts[0];
  const YAML::Mark& second = docs.starts[1];
  if (second.pos == first.pos)
    throw InputError(
        fmt::format("{}:{}: malformed YAML: unexpected text where a document should start", path, second.line + 1));
  throw InputError(fmt::format("{}:{}: a second YAML document ('---'): expected one document per file", path,
                               document_start_line(text, first.line, second.line)));
}

/// The 1-based line of the first line whose indentation holds a tab (blank and comment lines aside), 0 if none.
/// YAML forbids tabs there; yaml-cpp's own message for them ("end of map not found", ...) does not say so.
inline int first_tab_indented_line(const std::string& text) {
  int line = 1;
  for (std::size_t i = 0; i < text.size(); ++line) {
    std::size_t nl = text.find('\n', i);
    if (nl == std::string::npos) nl = text.size();
    const std::size_t first = text.find_first_not_of(" \t", i);
    const bool content = first < nl && text[first] != '#' && text[first] != '\r';
    if (content && text.find('\t', i) < first) return line;
    i = nl + 1;
  }
  return 0;
}

/// Parses a whole YAML input file: exactly one document, no duplicate keys; any top-level type. A tab in the
/// indentation is named as such, at its line.
inline YAML::Node parse_yaml_file(const std::string& path) {
  const std::string text = read_input_text(path);
  if (const int tab = first_tab_indented_line(text); tab > 0)
    throw InputError(fmt::format("{}:{}: a tab in the indentation; YAML indents with spaces", path, tab));
  YAML::Node root;
  try {
    root = YAML::Load(text);
    reject_second_document(path, text);
  } catch (const YAML::ParserException& e) {
    throw InputError(fmt::format("{}:{}: malformed YAML: {}", path, e.mark.line + 1, e.msg));
  }
  std::size_t visited = 0;
  reject_duplicate_keys(Reader(path), root, "", visited);
  return root;
}

/// parse_yaml_file for the files whose top level is a mapping of keys (problems, gains, tune configs).
inline YAML::Node load_yaml(const std::string& path) {
  YAML::Node root = parse_yaml_file(path);
  if (!root.IsMap()) throw InputError(fmt::format("{}: expected a YAML mapping at the top level", path));
  return root;
}


/// `feedforward:` and `feedforward_model:` of a mapping (a gains file or a tune config) in the file `path`:
/// the kind (default none) and the model (nominal, or a bounds file from `fit --out` relative to the file).
Feedforward read_feedforward_keys(const Reader& r, const YAML::Node& root, const std::string& path);

/// A problem's `uncertainty:` block (src/io/uncertainty_io.cpp): the dimensions in the order of
/// problems/README.md; a key not written adds no dimension.
UncertaintySet read_uncertainty(const Reader& r, const YAML::Node& n);
/// A problem's `monte_carlo:` block (src/io/monte_carlo_io.cpp).
MonteCarloSpec read_monte_carlo(const Reader& r, const YAML::Node& n);
/// A problem's `spec:` block; `assumption_2: {bounds: FILE}` is read relative to the problem file's folder.
Spec read_spec(const Reader& r, const YAML::Node& n);

}  // namespace deltatune::io_detail
