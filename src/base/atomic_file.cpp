#include <deltatune/base/atomic_file.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

namespace deltatune {

namespace {

// A path that leads nowhere (a missing folder, a file where a folder should be) is bad input; any other refusal
// (ENOSPC, EDQUOT, EACCES, EPERM, EROFS, EIO, ...) is the system's, on a path that was fine: an OutputError.
[[noreturn]] void throw_write_error(const std::string& path, int err) {
  const std::string msg = fmt::format("{}: cannot write: {}", path, std::strerror(err));
  if (err == ENOENT || err == ENOTDIR || err == EISDIR || err == ENAMETOOLONG || err == ELOOP) throw InputError(msg);
  throw OutputError(msg);
}

/// Writes all of content to fd; false with errno set on a short or failed write.
bool write_all(int fd, const std::string& content) {
  const char* p = content.data();
  std::size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    if (n == 0) {
      errno = EIO;
      return false;
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  return true;
}

/// One file being written: a temporary beside a regular (or new) target, or the target itself when it is a
/// device or FIFO (/dev/null, /dev/stdout), which cannot be replaced by a rename.
struct StagedFile {
  std::string path, tmp;  // tmp empty: written in place
};

StagedFile stage_file(const std::string& path, const std::string& content) {
  namespace fs = std::filesystem;
  struct stat st{};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
    if (S_ISDIR(st.st_mode)) throw InputError(fmt::format("{}: cannot write: is a folder", path));
    const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) throw_write_error(path, errno);
    if (!write_all(fd, content)) {
      const int err = errno;
      ::close(fd);
      throw_write_error(path, err);
    }
    if (::close(fd) != 0) throw_write_error(path, errno);
    return {path, ""};
  }
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string tmp = (dir / fmt::format(".{}.tmp.{}", target.filename().string(), ::getpid())).string();
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) throw_write_error(path, errno);
  int err = 0;
  if (!write_all(fd, content)) err = errno;
  if (::close(fd) != 0 && err == 0) err = errno;  // a delayed write error (full disk, quota, NFS) shows here
  if (err != 0) {
    ::unlink(tmp.c_str());
    throw_write_error(path, err);
  }
  return {path, tmp};
}

}  // namespace

void write_files_atomic(const std::vector<std::pair<std::string, std::string>>& files) {
  std::vector<StagedFile> staged;
  auto discard = [&] {
    for (const auto& f : staged)
      if (!f.tmp.empty()) ::unlink(f.tmp.c_str());
  };
  try {
    for (const auto& [path, content] : files) staged.push_back(stage_file(path, content));
  } catch (...) {
    discard();
    throw;
  }
  for (std::size_t i = 0; i < staged.size(); ++i) {
    if (staged[i].tmp.empty()) continue;
    if (std::rename(staged[i].tmp.c_str(), staged[i].path.c_str()) != 0) {
      const int err = errno;
      for (std::size_t k = i; k < staged.size(); ++k)
        if (!staged[k].tmp.empty()) ::unlink(staged[k].tmp.c_str());
      throw_write_error(staged[i].path, err);
    }
  }
}

void write_file_atomic(const std::string& path, const std::string& content) { write_files_atomic({{path, content}}); }

}  // namespace deltatune
