#pragma once
// The up-front checks of the paths a command writes to, before any work: a bad path is bad input (InputError, one
// line naming the option), not a failure after a long search.

#include <string>

namespace deltatune {

/// A problem's `name:` made safe as one component of a default file or folder name (out/tune-NAME-LAW.yaml,
/// reports/NAME-COMMAND/): every character outside [A-Za-z0-9._-] (path separators included) becomes '_', and a
/// run of dots becomes '_' too, so the result never contains ".." nor leaves the folder it is put in.
std::string safe_file_name(const std::string& name);

/// The one up-front check of a file output (--out FILE of tune, fit, certify and bounds; tune --history): the
/// file's folder must already exist and be writable, and the path must not name a folder. Nothing is created, so
/// a typo in the folder is bad input (exit 2) rather than a new folder. Empty path: no output, nothing to check.
/// "-" is refused (these commands print their summary on standard output; /dev/stdout sends the file there too),
/// except where `dash_is_stdout` says the output itself goes there (export). `opt` names the option.
void check_out_file(const std::string& path, const char* opt, bool dash_is_stdout = false);

/// A folder output (simulate --out DIR): unlike a file output the folder is the output, so it is created if
/// missing (as --report DIR is), then checked for writing, before any work is done.
void check_out_dir(const std::string& dir, const char* opt = "--out");

}  // namespace deltatune
