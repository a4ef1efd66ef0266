#pragma once
// The two errors a user can cause or meet, apart from the developer-invariant checks (base/check.hpp): bad input
// (InputError, exit 2) and an output the system refused (OutputError, exit 4). Every module throws them; none gives
// them meaning, so they live at the bottom.

#include <stdexcept>

namespace deltatune {

/// A bad input: the message is one line, "FILE:LINE: KEY: what was expected". CLI maps it to exit code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An output the system would not take (a full disk, no permission on the file, an I/O error): the input was
/// fine, so this is not an InputError. The message is one line, "PATH: cannot write: REASON". CLI exit code 4.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace deltatune
