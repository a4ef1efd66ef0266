#include <fmt/format.h>
#include <unistd.h>

#include <deltatune/base/errors.hpp>
#include <deltatune/base/output_path.hpp>
#include <filesystem>

namespace deltatune {

namespace fs = std::filesystem;

std::string safe_file_name(const std::string& name) {
  std::string s;
  for (std::size_t i = 0; i < name.size(); ++i) {
    const char c = name[i];
    const bool ok =
        (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' || c == '_' || c == '-';
    if (c == '.' && ((i + 1 < name.size() && name[i + 1] == '.') || (i > 0 && name[i - 1] == '.')))
      s += '_';
    else
      s += ok ? c : '_';
  }
  if (s.empty() || s == ".") s = "_";
  return s;
}

void check_out_file(const std::string& path, const char* opt, bool dash_is_stdout) {
  if (path.empty() || (dash_is_stdout && path == "-")) return;
  if (path == "-")
    throw InputError(
        fmt::format("{} -: this command prints its summary on standard output: name a file (or /dev/stdout "
                    "to send the file there too)",
                    opt));
  const fs::path p(path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec) || ::access(dir.c_str(), W_OK | X_OK) != 0)
    throw InputError(fmt::format("{} {}: the folder {} does not exist or is not writable", opt, path, dir.string()));
  if (fs::is_directory(p, ec)) throw InputError(fmt::format("{} {}: is a folder, expected a file path", opt, path));
}

void check_out_dir(const std::string& dir, const char* opt) {
  if (dir == "-") throw InputError(fmt::format("{} -: expected a folder (the output is several files)", opt));
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir, ec) || ::access(dir.c_str(), W_OK | X_OK) != 0)
    throw InputError(fmt::format("{} {}: cannot create or write to this folder", opt, dir));
}

}  // namespace deltatune
