// The module graph against the layers written in docs/design.md §2 ("Layers"): every include from one module's
// files (src/<module>/, include/deltatune/<module>/) of another module's header must point to a lower floor. The
// arrows that still run sideways or back up are listed below, each must still exist (so the list shrinks as they
// are removed), and no other may appear.

#include "test_helpers.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

using Arrow = std::pair<std::string, std::string>;  // (from module, to module)

// The floors of docs/design.md's "Layers" table: rows "| floor | `m1`, `m2` |" under the heading "### Layers".
std::map<std::string, int> read_layers(const fs::path& design) {
  std::ifstream in(design);
  REQUIRE(in.good());
  std::map<std::string, int> floor;
  std::string line;
  bool inside = false;
  const std::regex row(R"(^\|\s*(\d+)\s*\|([^|]*)\|.*$)");  // the modules cell only
  const std::regex name("`([a-z_]+)`");
  while (std::getline(in, line)) {
    if (line.rfind("### ", 0) == 0 || line.rfind("## ", 0) == 0) inside = line == "### Layers";
    std::smatch m;
    if (!inside || !std::regex_match(line, m, row)) continue;
    const int f = std::stoi(m[1]);
    const std::string cells = m[2];
    for (std::sregex_iterator it(cells.begin(), cells.end(), name), end; it != end; ++it) floor[(*it)[1]] = f;
  }
  return floor;
}

// The modules of docs/design.md's module table: the rows "| `m` | responsible for | never |" of §2.
std::set<std::string> read_module_rows(const fs::path& design) {
  std::ifstream in(design);
  REQUIRE(in.good());
  std::set<std::string> out;
  const std::regex row(R"(^\|\s*`([a-z_]+)`\s*\|.*\|.*\|\s*$)");
  for (std::string line; std::getline(in, line);)
    if (std::smatch m; std::regex_match(line, m, row)) out.insert(m[1]);
  return out;
}

// Every arrow between modules made by an include in a module's own files.
std::set<Arrow> read_arrows(const fs::path& root, const std::set<std::string>& modules) {
  std::set<Arrow> arrows;
  const std::regex inc(R"re(^\s*#\s*include\s*[<"](?:deltatune/([a-z_]+)/|\.\./([a-z_]+)/))re");
  for (const auto& m : modules)
    for (const fs::path& dir : {root / "src" / m, root / "include" / "deltatune" / m}) {
      if (!fs::is_directory(dir)) continue;
      for (const auto& e : fs::recursive_directory_iterator(dir)) {
        if (!e.is_regular_file()) continue;
        std::ifstream in(e.path());
        std::string line;
        while (std::getline(in, line)) {
          std::smatch s;
          if (!std::regex_search(line, s, inc)) continue;
          const std::string to = s[1].matched ? s[1].str() : s[2].str();
          if (to != m) arrows.insert({m, to});
        }
      }
    }
  return arrows;
}

std::string list(const std::set<Arrow>& a) {
  std::string s;
  for (const auto& [f, t] : a) s += "  " + f + " -> " + t + "\n";
  return s.empty() ? "  (none)\n" : s;
}

}  // namespace

TEST_CASE("layers: every include runs from a higher floor to a lower one, as docs/design.md writes them", "[layers]") {
  const fs::path root = DELTATUNE_SOURCE_DIR;
  const auto floor = read_layers(root / "docs" / "design.md");
  REQUIRE(floor.size() >= 10);  // the table was found and read
  // The verdict stands on falsify (its spec part searches the set) and under tune (which judges its start gains).
  REQUIRE(floor.count("verdict") == 1);
  CHECK(floor.at("falsify") < floor.at("verdict"));
  CHECK(floor.at("verdict") < floor.at("tune"));

  // Every folder under src/ and include/deltatune/ is a module of the table.
  std::set<std::string> modules;
  for (const fs::path& dir : {root / "src", root / "include" / "deltatune"})
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory()) modules.insert(e.path().filename().string());
  const std::set<std::string> described = read_module_rows(root / "docs" / "design.md");
  for (const auto& m : modules) {
    INFO("module " << m << " has no floor in docs/design.md's Layers table");
    CHECK(floor.count(m) == 1);
    INFO("module " << m << " has no row in docs/design.md's module table (module | responsible for | never)");
    CHECK(described.count(m) == 1);
  }
  for (const auto& [m, f] : floor) {  // and the tables name no module the tree lacks
    INFO("docs/design.md's Layers table names " << m << ", which has no folder under src/ or include/deltatune/");
    CHECK(modules.count(m) == 1);
  }

  // Arrows that still run sideways or back up (each is work to remove, never to add to): none left.
  const std::set<Arrow> known = {};

  std::set<Arrow> bad, found_known;
  for (const auto& a : read_arrows(root, modules)) {
    if (!floor.count(a.first) || !floor.count(a.second)) continue;  // reported above
    if (floor.at(a.second) < floor.at(a.first)) continue;
    (known.count(a) ? found_known : bad).insert(a);
  }
  std::set<Arrow> gone;
  std::set_difference(known.begin(), known.end(), found_known.begin(), found_known.end(),
                      std::inserter(gone, gone.end()));
  INFO("arrows to a floor not below their own:\n" << list(bad));
  CHECK(bad.empty());
  INFO("listed as known but no longer there (delete them from the list):\n" << list(gone));
  CHECK(gone.empty());
}

TEST_CASE("layers: the check sees a back-up arrow", "[layers]") {
  // The reader on a small tree made here: a lower module including a higher one is an arrow the check sees.
  deltatune::test::TempDir tmp;
  const fs::path root = tmp.path();
  fs::create_directories(root / "src" / "robot");
  fs::create_directories(root / "include" / "deltatune" / "sim");
  std::ofstream(root / "src" / "robot" / "a.cpp") << "#include <deltatune/sim/simulator.hpp>\n#include <vector>\n";
  std::ofstream(root / "include" / "deltatune" / "sim" / "b.hpp") << "#  include \"../robot/x.hpp\"\n";
  const auto arrows = read_arrows(root, {"robot", "sim"});
  CHECK(arrows == std::set<Arrow>{{"robot", "sim"}, {"sim", "robot"}});
}

TEST_CASE("Every test name is one ctest entry that runs its test", "[layers]") {
  // ctest runs each test case by passing its name to this binary: a ';' splits the name into two CMake list items
  // (two entries, each matching no test, so nothing runs), and a leading '-' is read as an option of Catch's.
  const fs::path root = DELTATUNE_SOURCE_DIR;
  const std::regex test_case(R"re(TEST_CASE\(\s*"([^"]*)")re");
  int names = 0;
  for (const auto& e : fs::directory_iterator(root / "tests")) {
    if (e.path().extension() != ".cpp") continue;
    std::ifstream in(e.path());
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (std::sregex_iterator it(text.begin(), text.end(), test_case), end; it != end; ++it) {
      const std::string name = (*it)[1];
      ++names;
      INFO(e.path().filename().string() << ": \"" << name << "\"");
      CHECK(name.find(';') == std::string::npos);
      CHECK(!name.empty());
      CHECK(name.front() != '-');
      CHECK(name.front() != ' ');
    }
  }
  CHECK(names > 300);  // the names were found
}
