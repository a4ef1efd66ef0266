// The verdict as text, one line per part (verdict/verdict.hpp).
#include <deltatune/verdict/verdict.hpp>

#include <fmt/format.h>

#include <utility>

namespace deltatune {

std::vector<std::string> verdict_lines(const VerdictResult& r) {
  const Verdict& v = r.verdict;
  std::vector<std::string> lines;
  for (const auto& [name, p] : {std::pair<const char*, const VerdictPart*>{"theorem", &v.theorem},
                                {"margins", &v.margins},
                                {"simulation", &v.simulation},
                                {"spec", &v.spec}}) {
    const char* status = p->status == PartStatus::holds ? "holds" : p->status == PartStatus::fails ? "FAILS"
                                                                                                     : "not checked";
    std::string line = fmt::format("{:<11} {:<12} {}", name, status, p->why);
    if (!p->check_with.empty())
      line += p->status == PartStatus::not_checked ? fmt::format(" (checked by {})", p->check_with)
                                                   : fmt::format(" (not checked: {})", p->check_with);
    lines.push_back(line);
  }
  lines.push_back("VERDICT: " + verdict_line(r));
  return lines;
}

}  // namespace deltatune
