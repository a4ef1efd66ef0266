#pragma once
// Small helpers shared by the subcommands: option validation and default data paths.

#include <deltatune/base/output_path.hpp>
#include <deltatune/base/stop_signal.hpp>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/json_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/tune/tune_job.hpp>  // check_v_m_covers_reference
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

using json = Json;

/// A job's "key value: expected ..." (IsValid's *why) as the option's error: "--key value: expected ...", with the
/// key's '_' written '-' ("level_step 1: ..." -> "--level-step 1: ...").
inline std::string option_error(std::string why) {
  for (std::size_t i = 0; i < why.size() && why[i] != ' '; ++i) why[i] = why[i] == '_' ? '-' : why[i];
  return "--" + why;
}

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
