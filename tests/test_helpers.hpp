#pragma once
// Shared test helpers (STYLE.md, "From Drake"): a matrix comparison that prints both matrices and the stated
// tolerance on failure, data-file lookup in the source tree, running the built CLI with its stdout, stderr and
// exit code captured, and self-cleaning temporary folders and files.

#include <catch2/catch.hpp>

#include <deltatune/base/process.hpp>
#include <deltatune/control/controller.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <Eigen/Core>
#include <fmt/format.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>
#include <vector>

#include <fcntl.h>

#ifndef DELTATUNE_SOURCE_DIR
#error "DELTATUNE_SOURCE_DIR must be defined for the test binary (tests/CMakeLists.txt)"
#endif
#ifndef DELTATUNE_BINARY
#error "DELTATUNE_BINARY must be defined for the test binary (tests/CMakeLists.txt)"
#endif

namespace deltatune::test {

/// A well-behaved SI gain set of the scale docs/design.md §5 reports (K_p ~ 100-400 N m/rad, K_d ~ 2-8 N m s/rad,
/// H ~ 1 N m), with the given switching (boundary layer phi 0.5 rad/s for sat).
inline Gains moderate_gains(Switching sw) {
  Gains g;
  g.K_p0 = 60; g.K_d0 = 3; g.K_pmin = 150; g.K_pmax = 400; g.K_dmin = 2; g.K_dmax = 6;
  g.lambda = 20; g.alpha_1 = 0.6; g.alpha_2 = 0.8; g.delta_1 = 0.002; g.delta_2 = 0.05; g.H = 0.8;
  g.switching = sw;
  g.phi = 0.5;
  return g;
}

/// A short rest-to-rest line from (0, 0, -0.37) m to (dx, 0, -0.38) m at 15 m/s^2 with 50 ms rest at the end: runs of
/// different lengths of the same set-up.
inline TrajectorySpec short_line(double dx) {
  TrajectorySpec t;
  t.start = Vec3(0, 0, -0.37);
  t.segments.push_back({SegmentType::line, Vec3(dx, 0.0, -0.38), 0, Vec3(0, 0, 1), 0});
  t.a_max = 15;
  t.hold_end = 0.05;
  return t;
}

// ---------------------------------------------------------------------------------------------------------------
// Matrix comparison

/// Result of comparing two matrices entry by entry: ok when both have the same non-zero size, every entry is finite
/// and max |a_ij - b_ij| <= abs_tol + rel_tol * max |b_ij|.
struct MatrixComparison {
  bool ok = false;
  std::string message;  ///< both matrices, the worst entry and the tolerance: shown by Catch when the check fails
};

template <class A, class B>
MatrixComparison compare_matrices(const Eigen::MatrixBase<A>& actual, const Eigen::MatrixBase<B>& expected,
                                  double abs_tol, double rel_tol = 0.0) {
  MatrixComparison c;
  std::ostringstream os;
  os.precision(17);
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols()) {
    os << "size mismatch: actual " << actual.rows() << "x" << actual.cols() << ", expected " << expected.rows() << "x"
       << expected.cols();
    c.message = os.str();
    return c;
  }
  // Every caller compares fixed-size vectors or matrices (or parsed ones of the expected size): an empty pair means
  // the value under test was never filled (e.g. a JSON key missing on both sides) and must not pass as "equal".
  if (expected.size() == 0) {
    os << "empty matrices (" << actual.rows() << "x" << actual.cols() << "): nothing compared";
    c.message = os.str();
    return c;
  }
  const Eigen::MatrixXd a = actual.template cast<double>(), b = expected.template cast<double>();
  const bool finite = a.allFinite() && b.allFinite();
  const double scale = b.cwiseAbs().maxCoeff();
  const double tol = abs_tol + rel_tol * scale;
  Eigen::Index wi = 0, wj = 0;
  const double worst = (a - b).cwiseAbs().maxCoeff(&wi, &wj);
  c.ok = finite && worst <= tol;
  os << "actual =\n" << a << "\nexpected =\n" << b << "\nmax |actual - expected| = " << worst << " at (" << wi << ", "
     << wj << "), tolerance = " << tol << " (abs " << abs_tol << " + rel " << rel_tol << " x max|expected| " << scale
     << ")" << (finite ? "" : "\nNON-FINITE ENTRY");
  c.message = os.str();
  return c;
}

}  // namespace deltatune::test

/// CHECK that two Eigen matrices agree to abs_tol (+ rel_tol x max|expected|); prints both when they do not.
/// Every call site states the reason of its tolerance in a comment.
#define CHECK_MATRIX_NEAR(actual, expected, ...)                                                  \
  do {                                                                                            \
    const auto dt_cmp_ = ::deltatune::test::compare_matrices((actual), (expected), __VA_ARGS__); \
    INFO(#actual " vs " #expected "\n" << dt_cmp_.message);                                     \
    CHECK(dt_cmp_.ok);                                                                            \
  } while (false)
#define REQUIRE_MATRIX_NEAR(actual, expected, ...)                                                \
  do {                                                                                            \
    const auto dt_cmp_ = ::deltatune::test::compare_matrices((actual), (expected), __VA_ARGS__); \
    INFO(#actual " vs " #expected "\n" << dt_cmp_.message);                                     \
    REQUIRE(dt_cmp_.ok);                                                                          \
  } while (false)

namespace deltatune::test {

// ---------------------------------------------------------------------------------------------------------------
// Files

/// Absolute path of a file in the source tree, e.g. data_path("problems/paper-case1.yaml").
inline std::string data_path(const std::string& rel) {
  return (std::filesystem::path(DELTATUNE_SOURCE_DIR) / rel).string();
}

/// Path of the built deltatune executable.
inline std::string cli_binary() { return DELTATUNE_BINARY; }

inline std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("test helper: cannot read " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("test helper: cannot write " + path);
  out << text;
}

/// text with the one occurrence of `from` replaced by `to`. Throws when `from` is absent or ambiguous, so a test
/// that derives a broken input from a shipped file fails loudly (instead of testing nothing) if that file changes.
inline std::string replace_once(const std::string& text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  if (pos == std::string::npos) throw std::runtime_error("test helper: text not found: '" + from + "'");
  if (text.find(from, pos + 1) != std::string::npos)
    throw std::runtime_error("test helper: text occurs more than once: '" + from + "'");
  return text.substr(0, pos) + to + text.substr(pos + from.size());
}

/// 1-based line number of the first occurrence of `needle` in text (0 if absent).
inline int line_of(const std::string& text, const std::string& needle) {
  const auto pos = text.find(needle);
  if (pos == std::string::npos) return 0;
  int line = 1;
  for (std::size_t i = 0; i < pos; ++i) line += text[i] == '\n';
  return line;
}

/// A fresh folder under $TMPDIR (or /tmp), removed with its contents on destruction.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string templ = std::string(base && *base ? base : "/tmp") + "/deltatune-test-XXXXXX";
    std::vector<char> buf(templ.begin(), templ.end());
    buf.push_back('\0');
    if (!::mkdtemp(buf.data())) throw std::runtime_error("test helper: mkdtemp failed for " + templ);
    path_ = buf.data();
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return (std::filesystem::path(path_) / name).string(); }
  /// Writes text to path()/name and returns the full path.
  std::string write(const std::string& name, const std::string& text) const {
    const std::string p = file(name);
    write_text(p, text);
    return p;
  }
  /// Names of the entries of path()/sub (non-recursive), including hidden ones.
  std::vector<std::string> entries(const std::string& sub = "") const {
    std::vector<std::string> names;
    const std::filesystem::path dir = sub.empty() ? std::filesystem::path(path_) : std::filesystem::path(path_) / sub;
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) return names;
    for (const auto& e : std::filesystem::directory_iterator(dir)) names.push_back(e.path().filename().string());
    return names;
  }

 private:
  std::string path_;
};

// ---------------------------------------------------------------------------------------------------------------
// Running the CLI

/// Heap allocations of the whole test binary so far (operator new is counted in test_sim.cpp), and whether they
/// are counted at all (not under AddressSanitizer, which replaces operator new itself).
long heap_allocations();
bool counting_heap_allocations();

struct CliResult {
  int exit_code = -1;  ///< the process's exit status; 128 + signal number when it was killed by a signal
  std::string out, err;
  /// Number of lines on stderr (a final line without '\n' counts).
  int err_lines() const {
    int n = 0;
    for (char c : err) n += c == '\n';
    if (!err.empty() && err.back() != '\n') ++n;
    return n;
  }
  std::string describe() const {
    return "exit code " + std::to_string(exit_code) + "\n--- stdout ---\n" + out + "\n--- stderr ---\n" + err;
  }
};

/// Waits for a child process and returns its wait status (base/process.hpp: retried when a signal interrupts the
/// wait, a test failure, not a loop, when the wait itself fails).
inline int wait_child(pid_t pid) { return deltatune::wait_status(pid); }

/// Runs the built deltatune with the given arguments (no shell: arguments are passed as they are), capturing
/// stdout and stderr through temporary files (no pipe deadlock on long outputs) and the exit code. A non-null
/// path_value replaces PATH in the child's environment (built before the fork), e.g. to hide gnuplot.
/// interrupt_after_s > 0: the child gets SIGINT (as from Ctrl-C) that many seconds after it started.
/// run_program runs any program (argv[0] a path) the same way: mpirun, for the MPI tests.
inline CliResult run_program(std::vector<std::string> argv_s, const std::string& cwd = "",
                             const std::string* path_value = nullptr, int interrupt_after_s = 0) {
  TempDir io;
  const std::string out_path = io.file("stdout"), err_path = io.file("stderr");
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e)
    if (!path_value || std::string(*e).rfind("PATH=", 0) != 0) env_s.emplace_back(*e);
  if (path_value) env_s.push_back("PATH=" + *path_value);
  const pid_t pid = deltatune::start_process(std::move(argv_s), out_path, err_path, cwd, &env_s);
  if (interrupt_after_s > 0) {
    std::this_thread::sleep_for(std::chrono::seconds(interrupt_after_s));
    ::kill(pid, SIGINT);
  }
  CliResult r;
  r.exit_code = deltatune::exit_code_of(wait_child(pid));
  r.out = read_text(out_path);
  r.err = read_text(err_path);
  return r;
}

inline CliResult run_cli(const std::vector<std::string>& args, const std::string& cwd = "",
                         const std::string* path_value = nullptr, int interrupt_after_s = 0) {
  std::vector<std::string> argv_s{cli_binary()};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  return run_program(std::move(argv_s), cwd, path_value, interrupt_after_s);
}

/// The seconds a Ctrl-C test waits before the SIGINT: long enough for the set-up and the first evaluations of
/// a long job, several times longer under AddressSanitizer.
#if defined(__SANITIZE_ADDRESS__)
inline constexpr int kInterruptWaitSeconds = 20;
#else
inline constexpr int kInterruptWaitSeconds = 4;
#endif

}  // namespace deltatune::test
