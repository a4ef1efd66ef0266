#pragma once
// Shared by the libFuzzer targets: the input as a file (the readers take paths), and the verdict.
// A documented bad-input exception (what deltatune maps to exit 2: InputError, std::invalid_argument) is a
// correct answer; anything else (another exception = exit 3, a crash, a sanitizer report, a hang) is a finding.

#include <deltatune/io/problem_io.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

namespace deltatune::fuzz {

/// A private folder holding the fuzz input, next to copies of configs/ (so `start: paper-npdsmc.yaml` and
/// other relative references of the seeds resolve); removed at exit.
inline const std::filesystem::path& work_dir() {
  static const std::filesystem::path dir = [] {
    namespace fs = std::filesystem;
    std::string tmpl = (fs::temp_directory_path() / "deltatune-fuzz-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) std::abort();
    const fs::path d(tmpl);
    fs::copy(fs::path(DELTATUNE_SOURCE_DIR) / "configs", d, fs::copy_options::recursive);
    std::atexit([] { std::error_code ec; fs::remove_all(work_dir(), ec); });
    return d;
  }();
  return dir;
}

/// Writes the input to work_dir()/input.yaml and returns that path.
inline std::string input_file(const std::uint8_t* data, std::size_t size) {
  const std::string path = (work_dir() / "input.yaml").string();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) std::abort();
  return path;
}

[[noreturn]] inline void finding(const char* what, const std::string& detail) {
  std::fprintf(stderr, "deltatune fuzz finding: %s: %s\n", what, detail.c_str());
  std::abort();
}

/// Runs one reader call: bad-input exceptions are fine; an empty message is a finding, as is every other exception.
template <class F>
void expect_clean(F&& read) {
  try {
    read();
  } catch (const InputError& e) {
    if (!*e.what()) finding("InputError without a message", "");
  } catch (const std::invalid_argument& e) {
    if (!*e.what()) finding("std::invalid_argument without a message", "");
  } catch (const std::exception& e) {
    finding("internal error (exit 3)", e.what());
  } catch (...) {
    finding("unknown exception (exit 3)", "");
  }
}

}  // namespace deltatune::fuzz
