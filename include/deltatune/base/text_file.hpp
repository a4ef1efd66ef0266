#pragma once
// Reading a user's text file (a CSV log or trajectory) whole, with limits that keep a wrong path harmless: a folder
// is named as such, a line longer than max_line stops the read as soon as it is seen (a device such as /dev/zero
// never ends a line), and so does a file larger than max_bytes. Every failure is an InputError naming the path.

#include <cstddef>
#include <string>

namespace deltatune {

/// `expected` completes the messages, e.g. "a CSV text log, one sample per line".
std::string read_text_file(const std::string& path, std::size_t max_line, std::size_t max_bytes,
                           const std::string& expected);

/// What a path that exists but is not a regular file is, for messages ("a folder", "a character device", "a pipe
/// (FIFO)", "a socket", "a block device"); empty for a regular file or a path that does not exist. Symbolic links
/// are followed (/dev/stdin names what it points to).
std::string special_file_kind(const std::string& path);

}  // namespace deltatune
