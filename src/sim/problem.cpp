#include <deltatune/sim/problem.hpp>

#include <fmt/format.h>

namespace deltatune {

const PaperResult* PaperResults::find(ControllerType c) const {
  for (const auto& [type, res] : laws)
    if (type == c) return &res;
  return nullptr;
}

const Scenario& Problem::scenario(const std::string& n) const {
  std::string list;
  for (const auto& s : scenarios) {
    if (s.name == n) return s;
    list += (list.empty() ? "" : ", ") + s.name;
  }
  throw InputError(fmt::format("{}: scenarios: no scenario named '{}': expected one of {}", path, n, list));
}

}  // namespace deltatune
