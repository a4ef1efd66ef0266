#include <deltatune/base/escape.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <iterator>
#include <cctype>

namespace deltatune {

namespace {

struct CodePoint {
  int length = 0;       ///< bytes of the well-formed UTF-8 sequence at the position; 0 when there is none
  char32_t value = 0;
};

/// The well-formed UTF-8 sequence at s[i] (RFC 3629: no overlong form, no surrogate, at most U+10FFFF).
CodePoint utf8_at(std::string_view s, std::size_t i) {
  const auto b = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  if (c < 0x80) return {1, c};
  int n = 0;
  char32_t v = 0, min = 0;
  if (c >= 0xC2 && c <= 0xDF) n = 2, v = c & 0x1F, min = 0x80;
  else if (c >= 0xE0 && c <= 0xEF) n = 3, v = c & 0x0F, min = 0x800;
  else if (c >= 0xF0 && c <= 0xF4) n = 4, v = c & 0x07, min = 0x10000;
  else return {};
  if (i + n > s.size()) return {};
  for (int k = 1; k < n; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return {};
    v = (v << 6) | (b(i + k) & 0x3F);
  }
  if (v < min || v > 0x10FFFF || (v >= 0xD800 && v <= 0xDFFF)) return {};
  return {n, v};
}

bool printable_ascii(unsigned char c) { return c >= 0x20 && c < 0x7F; }

/// A non-ASCII code point that shows as text on one line: not a C1 control, not a line or paragraph separator,
/// not the byte-order mark, not a non-character.
bool printable_wide(char32_t v) {
  return v >= 0xA0 && v != 0x2028 && v != 0x2029 && v != 0xFEFF && v != 0xFFFE && v != 0xFFFF;
}

std::string hex_byte(unsigned char c) { return fmt::format("\\x{:02x}", c); }

/// Walks `text` by code points: printable ASCII and printable well-formed UTF-8 go to `keep` (bytes), every other
/// byte to `other` (one call per byte, so invalid sequences are shown byte by byte).
template <class Keep, class Other>
void for_each_piece(std::string_view text, Keep keep, Other other) {
  for (std::size_t i = 0; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (printable_ascii(c)) {
      keep(text.substr(i, 1));
      ++i;
      continue;
    }
    const CodePoint cp = c >= 0x80 ? utf8_at(text, i) : CodePoint{};
    if (cp.length > 1 && printable_wide(cp.value)) {
      keep(text.substr(i, static_cast<std::size_t>(cp.length)));
      i += static_cast<std::size_t>(cp.length);
    } else {
      other(c);
      ++i;
    }
  }
}

bool is_plain_identifier(std::string_view s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
}

std::string lower(std::string_view s) {
  std::string o(s);
  for (char& c : o) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return o;
}

// C++20 keywords ([lex.key]) and alternative tokens ([lex.digraph]).
constexpr std::string_view kCppKeywords[] = {
    "alignas", "alignof", "asm", "auto", "bool", "break", "case", "catch", "char", "char8_t", "char16_t", "char32_t",
    "class", "concept", "const", "consteval", "constexpr", "constinit", "const_cast", "continue", "co_await",
    "co_return", "co_yield", "decltype", "default", "delete", "do", "double", "dynamic_cast", "else", "enum",
    "explicit", "export", "extern", "false", "float", "for", "friend", "goto", "if", "inline", "int", "long",
    "mutable", "namespace", "new", "noexcept", "nullptr", "operator", "private", "protected", "public", "register",
    "reinterpret_cast", "requires", "return", "short", "signed", "sizeof", "static", "static_assert", "static_cast",
    "struct", "switch", "template", "this", "thread_local", "throw", "true", "try", "typedef", "typeid", "typename",
    "union", "unsigned", "using", "virtual", "void", "volatile", "wchar_t", "while",
    "and", "and_eq", "bitand", "bitor", "compl", "not", "not_eq", "or", "or_eq", "xor", "xor_eq",
    "std", "posix"};

// Read as a boolean or null by YAML 1.1 (yes/no/on/off/y/n too) or YAML 1.2 (true/false/null), in any case.
constexpr std::string_view kYamlWords[] = {"true", "false", "yes", "no", "on", "off", "y", "n", "null"};

bool set_why(std::string* why, std::string text) {
  if (why) *why = std::move(text);
  return false;
}

}  // namespace

std::string printable_label(std::string_view text) {
  std::string o;
  o.reserve(text.size());
  for_each_piece(text, [&](std::string_view k) { o += k; }, [&](unsigned char) { o += '?'; });
  return o;
}

std::string terminal_line(std::string_view text) {
  std::string s;
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) s += fmt::format("\\x{:02x}", u);
    else s += c;
  }
  return s;
}

// ---------------------------------------------------------------------------------------------------------------
// gnuplot

std::string gnuplot_string(std::string_view text) {
  // Pieces joined by '.': each run of plain text single-quoted, and each quote and line break as gnuplot's own
  // double-quoted constant ("'" or "\n"), which holds no backquote. (gnuplot 5.4 misreads a '' escape at the start
  // or end of a single-quoted string, so quotes never go inside one.)
  std::string o, piece;
  auto add = [&](const std::string& p) { o += (o.empty() ? "" : ".") + p; };
  auto flush = [&] {
    if (!piece.empty()) add("'" + piece + "'");
    piece.clear();
  };
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = std::min(text.find('\n', start), text.size());
    for (char c : printable_label(text.substr(start, end - start))) {
      if (c != '\'') {
        piece += c;
        continue;
      }
      flush();
      add("\"'\"");
    }
    flush();
    if (end == text.size()) break;
    add("\"\\n\"");
    start = end + 1;
  }
  return o.empty() ? std::string("''") : o;
}

std::string gnuplot_comment(std::string_view text) {
  std::string o;
  for_each_piece(
      text, [&](std::string_view k) { o += k == "\\" ? hex_byte('\\') : std::string(k); },
      [&](unsigned char c) { o += hex_byte(c); });
  return o;
}

// ---------------------------------------------------------------------------------------------------------------
// C++

std::string cpp_comment(std::string_view text) {
  std::string o;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (!printable_ascii(c) || c == '\\') o += hex_byte(c);
    else if (c == '/' && !o.empty() && o.back() == '*') o += hex_byte(c);
    else if (c == '?' && !o.empty() && o.back() == '?') o += hex_byte(c);
    else o += static_cast<char>(c);
  }
  return o;
}

bool is_cpp_identifier(std::string_view name, std::string* why) {
  if (!is_plain_identifier(name))
    return set_why(why, "expected a C++ identifier: letters, digits and '_', not starting with a digit");
  if (std::find(std::begin(kCppKeywords), std::end(kCppKeywords), name) != std::end(kCppKeywords))
    return set_why(why, name == "std" || name == "posix" ? "a namespace reserved to the standard library"
                                                         : "a C++ keyword, not an identifier");
  if (name[0] == '_' || name.find("__") != std::string_view::npos)
    return set_why(why, "reserved to the C++ implementation (a leading '_' or a \"__\")");
  return true;
}

// ---------------------------------------------------------------------------------------------------------------
// YAML

std::string yaml_quoted(std::string_view text) {
  std::string o = "\"";
  for (std::size_t i = 0; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    const CodePoint cp = c >= 0x80 ? utf8_at(text, i) : CodePoint{1, c};
    if (cp.length == 0) {
      o += hex_byte(c);  // invalid UTF-8
      ++i;
      continue;
    }
    if (c == '"' || c == '\\') o += std::string("\\") + static_cast<char>(c);
    else if (c == '\n') o += "\\n";
    else if (c == '\r') o += "\\r";
    else if (c == '\t') o += "\\t";
    else if (c < 0x80 && !printable_ascii(c)) o += hex_byte(c);
    else if (c >= 0x80 && !printable_wide(cp.value)) o += fmt::format("\\u{:04x}", static_cast<unsigned>(cp.value));
    else o.append(text.substr(i, static_cast<std::size_t>(cp.length)));
    i += static_cast<std::size_t>(cp.length);
  }
  return o + "\"";
}

std::string yaml_comment(std::string_view text) {
  std::string o;
  for_each_piece(text, [&](std::string_view k) { o += k; }, [&](unsigned char c) { o += hex_byte(c); });
  return o;
}

bool is_yaml_plain_key(std::string_view name, std::string* why) {
  if (!is_plain_identifier(name))
    return set_why(why, "expected a plain name: letters, digits and '_', not starting with a digit");
  if (std::find(std::begin(kYamlWords), std::end(kYamlWords), lower(name)) != std::end(kYamlWords))
    return set_why(why, "YAML reads this word as a boolean or null, not as a name");
  return true;
}

// ---------------------------------------------------------------------------------------------------------------
// HTML, Markdown, CSV

std::string html_escape(std::string_view text) {
  std::string o;
  o.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&#39;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string markdown_text(std::string_view text) {
  std::string o;
  for_each_piece(
      text,
      [&](std::string_view k) {
        if (k.size() == 1 && std::string_view("\\`*_[]<>&").find(k[0]) != std::string_view::npos) o += '\\';
        o += k;
      },
      [&](unsigned char c) { o += c == '\n' || c == '\r' || c == '\t' ? ' ' : '?'; });
  return o;
}

namespace {
std::size_t longest_backquote_run(std::string_view s) {
  std::size_t best = 0, run = 0;
  for (char c : s) {
    run = c == '`' ? run + 1 : 0;
    best = std::max(best, run);
  }
  return best;
}
}  // namespace

std::string markdown_code(std::string_view text) {
  std::string body;
  for_each_piece(text, [&](std::string_view k) { body += k; },
                 [&](unsigned char c) { body += c == '\n' || c == '\r' || c == '\t' ? ' ' : '?'; });
  const std::string fence(longest_backquote_run(body) + 1, '`');
  const bool pad = !body.empty() && (body.front() == '`' || body.back() == '`');
  return fence + (pad ? " " : "") + body + (pad ? " " : "") + fence;
}

std::string markdown_code_block(std::string_view text, std::string_view info) {
  const std::string fence(std::max<std::size_t>(3, longest_backquote_run(text) + 1), '`');
  std::string o = fence + printable_label(info) + "\n";
  o += text;
  if (text.empty() || text.back() != '\n') o += '\n';
  return o + fence + "\n";
}

std::string csv_field(std::string_view text) {
  if (text.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(text);
  std::string o = "\"";
  for (char c : text) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

}  // namespace deltatune
