#pragma once
// Reading a user's text file (a CSV log or trajectory) whole, with limits that keep a wrong path harmless: a folder
// is named as such, a line longer than max_line stops the read as soon as it is seen (a device such as /dev/zero
// never ends a line), and so does a file larger than max_bytes. Every failure is an InputError naming the path.

#include <cstddef>
#include <string>

namespace deltatune {

/// `expected` completes the messages, e.g. "a CSV text log, one sample per line".
std::string read_text_file(const std::string& path, std::size_t max_line, std::size_t max_bytes, const std::string& expected);

}  // namespace deltatune
