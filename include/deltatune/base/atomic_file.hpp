#pragma once
// Writing output files so that a reader never sees a half-written one (a temporary and a rename).

#include <deltatune/base/errors.hpp>

#include <string>
#include <utility>
#include <vector>

namespace deltatune {

/// Writes content to path through a temporary file in the same folder and a rename, so a reader never
/// sees a half-written file; every write, the close and the rename are checked. An existing device or FIFO
/// (/dev/null, /dev/stdout) is written in place. Throws OutputError "PATH: cannot write: REASON" when the system
/// refuses a write (ENOSPC, EACCES, EIO, ...), leaving no temporary behind; a path that leads nowhere (a folder,
/// a missing folder, a file where a folder should be) is an InputError.
void write_file_atomic(const std::string& path, const std::string& content);
/// Several files (path, content) as one output: all are written to temporaries first and renamed only when every
/// one was written, so a failure in one leaves none of them written.
void write_files_atomic(const std::vector<std::pair<std::string, std::string>>& files);

}  // namespace deltatune
