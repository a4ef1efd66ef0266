#pragma once
#include <cmath>
// Small helpers shared by the subcommands: option validation and default data paths.

#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/json_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/tune/tuner.hpp>

#include <CLI/CLI.hpp>
#include <atomic>
#include <charconv>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <vector>

#include <filesystem>
#include <fmt/format.h>
#include <limits>
#include <string>
#include <unistd.h>

namespace deltatune {

/// A path under the source tree (configs/, problems/): as given if it exists from the working folder,
/// otherwise relative to the source tree this binary was built from.
inline std::string resolve_data_path(const std::string& rel) {
  namespace fs = std::filesystem;
  if (fs::exists(rel)) return rel;
  const fs::path alt = fs::path(DELTATUNE_SOURCE_DIR) / rel;
  return fs::exists(alt) ? alt.string() : rel;
}

inline ControllerType parse_controller_option(const std::string& name) {
  try {
    return parse_controller(name);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--controller: ") + e.what());
  }
}

/// Loads gains for a given law; a fixed-gain law (pd, pdsmc) needs alpha_1 = alpha_2 = 1 so that K_p0 and
/// K_d0 have the units of linear gains (N m/rad, N m s/rad) after conversion.
inline GainsFile load_gains_for(const std::string& path, double gear_ratio, ControllerType type) {
  GainsFile gf = load_gains(path, gear_ratio);
  const bool fixed = type == ControllerType::pd || type == ControllerType::pdsmc;
  if (fixed && (gf.user.alpha_1 != 1.0 || gf.user.alpha_2 != 1.0))
    throw InputError(fmt::format("{}: gains.alpha_1/alpha_2: controller {} uses K_p0 and K_d0 as fixed linear gains, so the "
                                 "file must have alpha_1 = alpha_2 = 1 (it has {} and {})",
                                 path, to_string(type), gf.user.alpha_1, gf.user.alpha_2));
  return gf;
}

/// --budget and --threads of tune and compare --tuned, checked before anything is printed. budget 0 is the
/// internal "the config's" (the option not given: a given --budget 0 is refused by add_budget_option).
inline void check_tune_options(long budget, int threads) {
  if (budget != 0 && (budget < 1 || budget > kMaxTuneBudget))
    throw InputError(fmt::format("--budget {}: expected 1 to {} evaluations", budget, kMaxTuneBudget));
  if (threads < 1 || threads > kMaxTuneThreads)
    throw InputError(fmt::format("--threads {}: expected 1 to {}", threads, kMaxTuneThreads));
}

/// --budget of tune and compare --tuned: a given value must be 1..kMaxTuneBudget (0 too is refused: leave the
/// option out for the config's budget, which `budget` keeps as 0). Checked as the option is parsed (InputError).
inline CLI::Option* add_budget_option(CLI::App* app, long& budget, const std::string& help) {
  return app->add_option_function<long>(
      "--budget",
      [&budget](const long& v) {
        if (v < 1 || v > kMaxTuneBudget)
          throw InputError(fmt::format("--budget {}: expected 1 to {} evaluations (leave --budget out for the config's "
                                       "budget)", v, kMaxTuneBudget));
        budget = v;
      },
      help);
}

/// --seed of tune, falsify and compare --tuned: a whole number 0 to 2^64 - 1 exactly as written. (CLI11 would
/// read -1 into an unsigned seed as 2^64 - 1 without a word.) Checked as the option is parsed (InputError).
inline CLI::Option* add_seed_option(CLI::App* app, std::uint64_t& seed, const std::string& help) {
  return app
      ->add_option_function<std::string>(
          "--seed",
          [&seed](const std::string& text) {
            std::uint64_t v = 0;
            const char* end = text.data() + text.size();
            const auto [ptr, ec] = std::from_chars(text.data(), end, v);  // no sign accepted for an unsigned type
            if (text.empty() || ec != std::errc() || ptr != end)
              throw InputError(fmt::format("--seed {}: expected a whole number from 0 to {}", text,
                                           std::numeric_limits<std::uint64_t>::max()));
            seed = v;
          },
          help)
      ->default_str(std::to_string(seed));
}

// Margin targets from --pm, --gm, --ms, --extra-delay: out of range names the option that set the key.
inline void check_margin_options(const MarginTargets& t) {
  std::string err;
  if (t.is_valid(&err, "margins")) return;
  // "margins.KEY = V: expected ..." -> the option that set KEY.
  const std::string key = err.substr(8, err.find(' ') - 8);
  const std::string opt = key == "pm_deg" ? "--pm" : key == "gm_db" ? "--gm" : key == "ms" ? "--ms" : "--extra-delay";
  throw InputError(fmt::format("{}: {}", opt, err.substr(err.find('=') + 2)));
}

/// A problem's `name:` made safe as one component of a default file or folder name (out/tune-NAME-LAW.yaml,
/// reports/NAME-COMMAND/): every character outside [A-Za-z0-9._-] (path separators included) becomes '_', and a
/// run of dots becomes '_' too, so the result never contains ".." nor leaves the folder it is put in.
inline std::string safe_file_name(const std::string& name) {
  std::string s;
  for (std::size_t i = 0; i < name.size(); ++i) {
    const char c = name[i];
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
                    c == '-';
    if (c == '.' && ((i + 1 < name.size() && name[i + 1] == '.') || (i > 0 && name[i - 1] == '.'))) s += '_';
    else s += ok ? c : '_';
  }
  if (s.empty() || s == ".") s = "_";
  return s;
}

/// The one up-front check of a file output (--out FILE of tune, fit, certify and bounds; tune --history): the
/// file's folder must already exist and be writable, and the path must not name a folder. Nothing is created, so
/// a typo in the folder is bad input (exit 2) rather than a new folder. Empty path: no output, nothing to check.
/// "-" is refused (these commands print their summary on standard output; /dev/stdout sends the file there too),
/// except where `dash_is_stdout` says the output itself goes there (export).
inline void check_out_file(const std::string& path, const char* opt, bool dash_is_stdout = false) {
  namespace fs = std::filesystem;
  if (path.empty() || (dash_is_stdout && path == "-")) return;
  if (path == "-")
    throw InputError(fmt::format("{} -: this command prints its summary on standard output: name a file (or /dev/stdout "
                                 "to send the file there too)", opt));
  const fs::path p(path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec) || ::access(dir.c_str(), W_OK | X_OK) != 0)
    throw InputError(fmt::format("{} {}: the folder {} does not exist or is not writable", opt, path, dir.string()));
  if (fs::is_directory(p, ec)) throw InputError(fmt::format("{} {}: is a folder, expected a file path", opt, path));
}

/// A folder output (simulate --out DIR): unlike a file output the folder is the output, so it is created if
/// missing (as --report DIR is), then checked for writing, before any work is done.
inline void check_out_dir(const std::string& dir, const char* opt = "--out") {
  namespace fs = std::filesystem;
  if (dir == "-") throw InputError(fmt::format("{} -: expected a folder (the output is several files)", opt));
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir, ec) || ::access(dir.c_str(), W_OK | X_OK) != 0)
    throw InputError(fmt::format("{} {}: cannot create or write to this folder", opt, dir));
}

using json = Json;

/// A parsed subcommand and what to run when it was given.
struct Command {
  CLI::App* app;
  std::function<int()> run;
};
using Commands = std::vector<Command>;
using CommandSetup = std::function<void(CLI::App&, Commands&)>;
/// Called from a static initialiser in each cmd_*.cpp; order sets the --help listing order.
bool register_command(int order, CommandSetup setup);

/// The MPI job this process runs in (one process without mpirun). Only tune and falsify spread their work over it;
/// under mpirun every other subcommand runs on rank 0 alone. Only rank 0 prints and writes files.
const Cluster& cli_cluster();
/// Set by Ctrl-C (SIGINT) or SIGTERM while a StopOnSignals lives: a long search stops and keeps its best result.
/// SIGTERM counts too: it is what mpirun sends every rank when Ctrl-C reaches it, and what a batch system sends
/// at a job's time limit.
std::atomic<bool>& stop_requested();
/// Routes SIGINT and SIGTERM to stop_requested() (which, once set, stays set for the process: one command per
/// process); the destructor puts the previous handlers back. Nested objects restore each other in turn.
class StopOnSignals {
 public:
  StopOnSignals();
  ~StopOnSignals();
  StopOnSignals(const StopOnSignals&) = delete;
  StopOnSignals& operator=(const StopOnSignals&) = delete;

 private:
  void (*previous_int_)(int);
  void (*previous_term_)(int);
};
/// " x N MPI ranks" under mpirun with N > 1 ranks, else empty: for the header lines beside the thread count.
inline std::string ranks_text() {
  return cli_cluster().size() > 1 ? fmt::format(" x {} MPI ranks", cli_cluster().size()) : std::string();
}
/// The cluster for a command that spreads its work: null when this process runs alone.
inline const Cluster* spread_cluster() { return cli_cluster().size() > 1 ? &cli_cluster() : nullptr; }

/// The paper's gain set for a controller (configs/paper-*.yaml).
inline std::string default_gains_path(ControllerType c) {
  switch (c) {
    case ControllerType::npd: return resolve_data_path("configs/paper-npd.yaml");
    case ControllerType::pdsmc: return resolve_data_path("configs/paper-pdsmc.yaml");
    case ControllerType::pd: return resolve_data_path("configs/paper-pdsmc.yaml");
    case ControllerType::npdsmc: return resolve_data_path("configs/paper-npdsmc.yaml");
  }
  return {};
}

}  // namespace deltatune
