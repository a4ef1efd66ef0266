// deltatune command line: parse, call the library, print, map to an exit code.
// Each subcommand lives in its own cmd_*.cpp and registers itself (register_command).
// Exit codes: 0 success, 1 a check failed (a certificate, an assumption), 2 bad input, 3 internal error,
// 4 an output could not be written (a full disk, no permission on the file, an I/O error).

#include <CLI/CLI.hpp>
#include <algorithm>
#include <csignal>
#include <fcntl.h>
#include <fmt/format.h>
#include <iostream>
#include <string>
#include <unistd.h>
#include <vector>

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
/// An error message as one printable line: control bytes (a newline, a bell, ESC from a key or value of an input
/// file, say) become \\xNN, so a message always stays on one line and cannot drive the terminal.
std::string one_line(const std::string& msg) {
  std::string s;
  for (const char c : msg) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) s += fmt::format("\\x{:02x}", u);
    else s += c;
  }
  return s;
}

/// Edit distance (insertions, deletions, substitutions) between a and b.
std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

/// The first argument when it is neither an option nor a subcommand: the message names it, lists the subcommands
/// and suggests the nearest one (at most 2 edits away). Empty when the first argument is fine.
std::string unknown_subcommand(const CLI::App& app, int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') return {};
  const std::string given = argv[1];
  std::string list, nearest;
  std::size_t best = 3;
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    if (sub->check_name(given)) return {};
    list += (list.empty() ? "" : ", ") + sub->get_name();
    const std::size_t d = edit_distance(given, sub->get_name());
    if (d < best) best = d, nearest = sub->get_name();
  }
  return fmt::format("unknown subcommand '{}': expected one of {}{}", given, list,
                     nearest.empty() ? "" : fmt::format(" (did you mean '{}'?)", nearest));
}
}  // namespace
const Cluster& cli_cluster() { return g_cluster ? *g_cluster : g_alone; }

std::atomic<bool>& stop_requested() {
  static std::atomic<bool> flag{false};
  return flag;
}
extern "C" void deltatune_on_stop_signal(int) { stop_requested().store(true); }
StopOnSignals::StopOnSignals() {
  previous_int_ = std::signal(SIGINT, deltatune_on_stop_signal);
  previous_term_ = std::signal(SIGTERM, deltatune_on_stop_signal);
}
StopOnSignals::~StopOnSignals() {
  std::signal(SIGINT, previous_int_);
  std::signal(SIGTERM, previous_term_);
}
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
    std::cerr << "deltatune: " << one_line(e.what()) << "\n";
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
    std::cerr << "deltatune: " << one_line(bad) << "\n";
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "deltatune: " << one_line(e.what()) << "\n";
    return 2;
  } catch (const InputError& e) {  // an option's own check (add_budget_option)
    std::cerr << "deltatune: " << one_line(e.what()) << "\n";
    return 2;
  }
  try {
    for (auto& c : cmds) {
      if (!c.app->parsed()) continue;
      if (cli_cluster().size() > 1 && !spreads_work(c.app->get_name())) {
        if (!cli_cluster().leader()) return 0;
        std::cerr << "deltatune: " << c.app->get_name() << " does not spread its work over MPI ranks: rank 0 runs it alone\n";
        g_cluster = nullptr;
      }
      return c.run();
    }
  } catch (const InputError& e) {
    std::cerr << "deltatune: " << one_line(e.what()) << "\n";
    return 2;
  } catch (const std::invalid_argument& e) {
    std::cerr << "deltatune: " << one_line(e.what()) << "\n";
    return 2;
  } catch (const OutputError& e) {  // the input was fine: the system refused a write (only rank 0 writes)
    std::cerr << "deltatune: " << one_line(e.what()) << "\n";
    return 4;
  } catch (const std::exception& e) {
    std::cerr << "deltatune: internal error: " << one_line(e.what()) << "\n";
    g_internal_error = true;
    return 3;
  }
  return 0;
}
}  // namespace
