#include <deltatune/theorem/bound_values.hpp>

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

}  // namespace deltatune
