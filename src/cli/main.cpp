// deltatune command line: parse, call the library, print, map to an exit code.
// Each subcommand lives in its own cmd_*.cpp and registers itself (register_command).
// Exit codes: 0 success, 1 a check failed (a certificate, an assumption), 2 bad input, 3 internal error.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <iostream>

#include "cli_common.hpp"

namespace deltatune {
namespace {
std::vector<std::pair<int, CommandSetup>>& registry() {
  static std::vector<std::pair<int, CommandSetup>> r;
  return r;
}
}  // namespace
bool register_command(int order, CommandSetup setup) {
  registry().emplace_back(order, std::move(setup));
  return true;
}
}  // namespace deltatune

int main(int argc, char** argv) {
  using namespace deltatune;
  CLI::App app{"deltatune: tune, certify and fit NPD-SMC gains for Delta parallel robots"};
  app.require_subcommand(1);
  auto& reg = registry();
  std::stable_sort(reg.begin(), reg.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  Commands cmds;
  for (auto& [order, setup] : reg) setup(app, cmds);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "deltatune: " << e.what() << "\n";
    return 2;
  }
  try {
    for (auto& c : cmds)
      if (c.app->parsed()) return c.run();
  } catch (const InputError& e) {
    std::cerr << "deltatune: " << e.what() << "\n";
    return 2;
  } catch (const std::invalid_argument& e) {
    std::cerr << "deltatune: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "deltatune: internal error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
