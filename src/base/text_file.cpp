#include <deltatune/base/text_file.hpp>
#include <deltatune/base/errors.hpp>

#include <array>
#include <filesystem>
#include <fmt/format.h>
#include <fstream>
#include <sys/stat.h>

namespace deltatune {

std::string special_file_kind(const std::string& path) {
  struct stat st{};
  if (::stat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode)) return {};
  if (S_ISDIR(st.st_mode)) return "a folder";
  if (S_ISCHR(st.st_mode)) return "a character device";
  if (S_ISBLK(st.st_mode)) return "a block device";
  if (S_ISFIFO(st.st_mode)) return "a pipe (FIFO)";
  if (S_ISSOCK(st.st_mode)) return "a socket";
  return "not a regular file";
}

std::string read_text_file(const std::string& path, std::size_t max_line, std::size_t max_bytes,
                           const std::string& expected) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(fmt::format("{}: is a folder, expected {}", path, expected));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open the file for reading", path));
  std::string text;
  std::array<char, 1 << 16> buf{};
  std::size_t line_start = 0;
  int lineno = 1;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    const auto n = static_cast<std::size_t>(in.gcount());
    if (n == 0) break;
    const std::size_t old = text.size();
    text.append(buf.data(), n);
    for (std::size_t i = old; i < text.size(); ++i)
      if (text[i] == '\n') line_start = i + 1, ++lineno;
    if (text.size() - line_start > max_line + 3)  // + a CR before the line break, or a byte-order mark
      throw InputError(
          fmt::format("{}:{}: the line is longer than {} bytes (a binary file, or no line breaks?): expected {}", path,
                      lineno, max_line, expected));
    if (text.size() > max_bytes)
      throw InputError(fmt::format("{}: the file is larger than {} MiB: expected {} of at most that size", path,
                                   max_bytes >> 20, expected));
  }
  if (in.bad()) throw InputError(fmt::format("{}: read error", path));
  return text;
}

}  // namespace deltatune
