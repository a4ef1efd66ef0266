#pragma once
// Small helpers shared by the subcommands: option validation and default data paths.

#include <deltatune/io/problem_io.hpp>

#include <filesystem>
#include <fmt/format.h>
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

/// Creates the output folder if needed and checks that it is writable, before any work is done.
inline void check_out_dir(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir) || ::access(dir.c_str(), W_OK) != 0)
    throw InputError(fmt::format("--out {}: cannot create or write to this folder", dir));
}

struct BenchArgs {
  std::string problem = "problems/paper-case1.yaml";
  bool json = false;
};
int run_bench(const BenchArgs& args);

}  // namespace deltatune
