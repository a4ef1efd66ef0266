// deltatune command line: parse, call the library, print, map to an exit code.
// Each subcommand lives in its own cmd_*.cpp and registers itself (register_command).
// Exit codes: 0 success, 1 a check failed (a certificate, an assumption), 2 bad input, 3 internal error,
// 4 an output could not be written (a full disk, no permission on the file, an I/O error).

#include <CLI/CLI.hpp>
#include <algorithm>
#include <fcntl.h>
#include <fmt/format.h>
#include <iostream>
#include <string>
#include <unistd.h>
#include <vector>

#include <deltatune/base/escape.hpp>
#include <deltatune/base/spelling.hpp>

#include "cli_common.hpp"

namespace deltatune {
namespace {
std::vector<std::pair<int, CommandSetup>>& registry() {
  static std::vector<std::pair<int, CommandSetup>> r;
  return r;
}
const Cluster* g_cluster = nullptr;
const Cluster g_alone;
bool g_internal_error = false;  // the command ended by an unexpected exception (exit code 3)

/// The subcommands that take part in an MPI job (the others run on rank 0 alone): tune, falsify, certify
/// --simulate and compare --tuned spread their runs; plain certify and compare end at once on the other ranks.
bool spreads_work(const std::string& subcommand) {
  return subcommand == "tune" || subcommand == "falsify" || subcommand == "certify" || subcommand == "compare";
}

/// A worker rank's standard output and error go to /dev/null: rank 0 prints for the job.
void silence_worker() {
  const int fd = ::open("/dev/null", O_WRONLY);
  if (fd < 0) return;
  ::dup2(fd, STDOUT_FILENO);
  ::dup2(fd, STDERR_FILENO);
  ::close(fd);
}
/// The first argument when it is neither an option nor a subcommand: the message names it, lists the subcommands
/// and suggests the nearest one (at most 2 edits away). Empty when the first argument is fine.
std::string unknown_subcommand(const CLI::App& app, int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') return {};
  const std::string given = argv[1];
  std::vector<std::string> names;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    if (sub->check_name(given)) return {};
    names.push_back(sub->get_name());
  }
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  const std::string nearest = nearest_name(given, names);
  return fmt::format("unknown subcommand '{}': expected one of {}{}", given, list,
                     nearest.empty() ? "" : fmt::format(" (did you mean '{}'?)", nearest));
}
}  // namespace
const Cluster& cli_cluster() { return g_cluster ? *g_cluster : g_alone; }

bool register_command(int order, CommandSetup setup) {
  registry().emplace_back(order, std::move(setup));
  return true;
}
}  // namespace deltatune

namespace {
int run_main(int argc, char** argv);
}

int main(int argc, char** argv) {
  using namespace deltatune;
  std::unique_ptr<Cluster> cluster;
  try {
    cluster = Cluster::join(&argc, &argv);
  } catch (const std::exception& e) {
    std::cerr << "deltatune: " << terminal_line(e.what()) << "\n";
    return 2;
  }
  g_cluster = cluster.get();
  if (!cluster->leader()) silence_worker();
  const int code = run_main(argc, argv);
  // An internal error may be one rank's alone and leave the others inside a collective: under mpirun it ends the
  // whole job instead of leaving it waiting. Bad input fails on every rank alike (they all read the same files),
  // and a result's exit code (1, 130) is every rank's decision in step: those end normally.
  if (g_internal_error && cluster->size() > 1) cluster->abort(code);
  return code;
}

namespace {
int run_main(int argc, char** argv) {
  using namespace deltatune;
  CLI::App app{"deltatune: tune, certify and fit NPD-SMC gains for Delta parallel robots"};
  app.require_subcommand(1);
  app.footer("Exit codes: 0 success, 1 a check failed, 2 bad input, 3 internal error, 4 an output could not be written "
             "(full disk, no permission, I/O error), 130 interrupted");
  auto& reg = registry();
  std::stable_sort(reg.begin(), reg.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  Commands cmds;
  for (auto& [order, setup] : reg) setup(app, cmds);

  if (const std::string bad = unknown_subcommand(app, argc, argv); !bad.empty()) {
    std::cerr << "deltatune: " << terminal_line(bad) << "\n";
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "deltatune: " << terminal_line(e.what()) << "\n";
    return 2;
  } catch (const InputError& e) {  // an option's own check (add_budget_option)
    std::cerr << "deltatune: " << terminal_line(e.what()) << "\n";
    return 2;
  }
  try {
    for (auto& c : cmds) {
      if (!c.app->parsed()) continue;
      if (cli_cluster().size() > 1 && !spreads_work(c.app->get_name())) {
        if (!cli_cluster().leader()) return 0;
        std::cerr << "deltatune: " << c.app->get_name()
                  << " does not spread its work over MPI ranks: rank 0 runs it alone\n";
        g_cluster = nullptr;
      }
      return c.run();
    }
  } catch (const InputError& e) {
    std::cerr << "deltatune: " << terminal_line(e.what()) << "\n";
    return 2;
  } catch (const std::invalid_argument& e) {
    std::cerr << "deltatune: " << terminal_line(e.what()) << "\n";
    return 2;
  } catch (const OutputError& e) {  // the input was fine: the system refused a write (only rank 0 writes)
    std::cerr << "deltatune: " << terminal_line(e.what()) << "\n";
    return 4;
  } catch (const std::exception& e) {
    std::cerr << "deltatune: internal error: " << terminal_line(e.what()) << "\n";
    g_internal_error = true;
    return 3;
  }
  return 0;
}
}  // namespace
