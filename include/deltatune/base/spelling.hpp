#pragma once
// "Did you mean ...?": the nearest of a list of names to a word that is none of them.

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace deltatune {

/// Edit distance (insertions, deletions, substitutions) between a and b.
std::size_t edit_distance(std::string_view a, std::string_view b);

/// The first of `names` nearest to `given`, when at most `max_edits` edits away; else empty.
std::string nearest_name(std::string_view given, const std::vector<std::string>& names, std::size_t max_edits = 2);

}  // namespace deltatune
