#pragma once
// Child processes without a shell: `bench --scale` starts its tune runs this way, and the tests start the command
// line. One waiting rule for all: a wait interrupted by a signal is retried, any other waitpid failure throws.

#include <sys/types.h>

#include <string>
#include <vector>

namespace deltatune {

/// Starts argv[0] (a path; the arguments are passed as they are) with its standard output and error written to
/// out_path and err_path (created, truncated; "" = /dev/null), in folder `cwd` when not empty, with environment
/// `env` ("NAME=value" entries) when not null, else this process's. Returns the child's pid. The child exits 126
/// when it cannot open its files or enter `cwd`, 127 when the exec fails. Throws std::runtime_error when the fork
/// fails. Everything the child needs is built before the fork (safe in a multi-threaded process).
pid_t start_process(std::vector<std::string> argv, const std::string& out_path, const std::string& err_path,
                    const std::string& cwd = "", const std::vector<std::string>* env = nullptr);

/// Waits for child `pid` and returns its wait status (as waitpid gives it): retried when a signal interrupts the
/// wait, std::runtime_error naming errno when the wait itself fails (instead of waiting for ever).
int wait_status(pid_t pid);

/// The exit code of a wait status: the child's exit code, or 128 + the signal number that ended it.
int exit_code_of(int status);

}  // namespace deltatune
