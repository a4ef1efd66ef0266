#pragma once
// One table of names per enum, read both ways: to_string and parse of an enum are a lookup in the same table, so a
// name cannot be added to one and forgotten in the other. A table lists each value once, in the order its parse
// error lists the names; the first entry of a value is its name.
//
//   constexpr NameOf<Region> kRegionNames[] = {{Region::tube, "tube"}, {Region::box, "box"}};
//   name_in(kRegionNames, r)              -> "tube" or "box" ("?" for a value not in the table)
//   value_in(kRegionNames, "box")         -> a pointer to Region::box, nullptr for an unknown name
//   names_in(kRegionNames, ", ", " or ")  -> "tube or box" (the separator, and the last one)

#include <cstddef>
#include <string>
#include <string_view>

namespace deltatune {

template <class E>
struct NameOf {
  E value;
  const char* name;
};

template <class E, std::size_t N>
constexpr const char* name_in(const NameOf<E> (&table)[N], E value) {
  for (const NameOf<E>& e : table)
    if (e.value == value) return e.name;
  return "?";
}

template <class E, std::size_t N>
constexpr const E* value_in(const NameOf<E> (&table)[N], std::string_view name) {
  for (const NameOf<E>& e : table)
    if (name == e.name) return &e.value;
  return nullptr;
}

template <class E, std::size_t N>
std::string names_in(const NameOf<E> (&table)[N], std::string_view separator, std::string_view last_separator) {
  std::string s;
  for (std::size_t i = 0; i < N; ++i) {
    if (i > 0) s += i + 1 == N ? last_separator : separator;
    s += table[i].name;
  }
  return s;
}

}  // namespace deltatune
