// The MPI back-end (parallel/cluster.hpp): the same command under mpirun gives the single-process result to the
// last digit, with more ranks than runs, and stops every rank on Ctrl-C. Hidden ([.mpi]): ctest runs them through
// tests/CMakeLists.txt only when the build found Open MPI, and reports them as skipped otherwise.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "test_helpers.hpp"

#include <filesystem>
#include <regex>

using namespace deltatune;
using namespace deltatune::test;
using nlohmann::json;

namespace {

#ifdef DELTATUNE_MPIEXEC
const char* const kMpiexec = DELTATUNE_MPIEXEC;
#else
const char* const kMpiexec = "mpiexec";
#endif

std::string src(const std::string& rel) { return std::string(DELTATUNE_SOURCE_DIR) + "/" + rel; }

// deltatune under mpirun with `ranks` processes on this machine (loopback, more ranks than cores allowed).
CliResult run_mpi(int ranks, const std::vector<std::string>& args, const std::vector<std::string>& mpi_options = {},
                  int interrupt_after_s = 0) {
  std::vector<std::string> argv{kMpiexec, "--allow-run-as-root", "--oversubscribe", "--mca", "btl", "self,vader"};
  argv.insert(argv.end(), mpi_options.begin(), mpi_options.end());
  argv.insert(argv.end(), {"-np", std::to_string(ranks), cli_binary()});
  argv.insert(argv.end(), args.begin(), args.end());
  return run_program(argv, "", nullptr, interrupt_after_s);
}

// The shipped Monte Carlo problem with `count` sampled plants (the robot taken from the shipped file).
std::string monte_carlo_problem(const TempDir& dir, int count) {
  std::string text = read_text(src("problems/paper-case1-monte-carlo.yaml"));
  text = std::regex_replace(text, std::regex("robot: \\{from: paper-case1.yaml\\}"),
                            "robot: {from: " + src("problems/paper-case1.yaml") + "}");
  text = std::regex_replace(text, std::regex("count: 1000"), "count: " + std::to_string(count));
  return dir.write("mc.yaml", text);
}

json tune_json(const CliResult& r) {
  INFO(r.describe());
  REQUIRE(r.out.find('{') != std::string::npos);
  return json::parse(r.out.substr(r.out.find('{')));
}

// Every number of the two tunes that comes from the search and the simulations (not the clock).
void require_same_tune(const json& a, const json& b) {
  CHECK(a["gains_si"] == b["gains_si"]);
  CHECK(a["cost"].get<double>() == b["cost"].get<double>());
  CHECK(a["evaluations"] == b["evaluations"]);
  CHECK(a["skipped"] == b["skipped"]);
  CHECK(a["feasible"] == b["feasible"]);
  CHECK(a["l_d"].get<double>() == b["l_d"].get<double>());
  REQUIRE(a["scenarios"].size() == b["scenarios"].size());
  for (std::size_t i = 0; i < a["scenarios"].size(); ++i)
    CHECK(a["scenarios"][i]["after"] == b["scenarios"][i]["after"]);
}

}  // namespace

TEST_CASE("mpi: tune on 2 ranks gives the single-process gains and history to the last digit", "[.mpi]") {
  TempDir dir;
  const std::string problem = monte_carlo_problem(dir, 40);
  auto args = [&](const std::string& tag) {
    return std::vector<std::string>{"tune",
                                    problem,
                                    "--config",
                                    src("configs/tune-monte-carlo.yaml"),
                                    "--budget",
                                    "30",
                                    "--seed",
                                    "5",
                                    "--json",
                                    "--out",
                                    dir.file(tag + ".yaml"),
                                    "--history",
                                    dir.file(tag + ".csv")};
  };
  const CliResult one = run_cli(args("one"));
  const CliResult two = run_mpi(2, args("two"));
  INFO(one.describe() << "\n" << two.describe());
  REQUIRE(one.exit_code <= 1);
  REQUIRE(two.exit_code == one.exit_code);
  const json a = tune_json(one), b = tune_json(two);
  require_same_tune(a, b);
  CHECK(a["evaluations"].get<long>() == 30);
  // The history rows (every evaluation's gains, cost and constraints) without the wall-clock column.
  auto without_wall = [](const std::string& csv) { return std::regex_replace(csv, std::regex(",[0-9.]+\n"), ",_\n"); };
  CHECK(without_wall(read_text(dir.file("one.csv"))) == without_wall(read_text(dir.file("two.csv"))));
  if (a["feasible"].get<bool>()) CHECK(read_text(dir.file("one.yaml")) == read_text(dir.file("two.yaml")));
  // Only rank 0 prints: one JSON document.
  CHECK(std::count(two.out.begin(), two.out.end(), '{') == std::count(one.out.begin(), one.out.end(), '{'));
}

TEST_CASE("mpi: more ranks than scenario runs gives the same tune", "[.mpi]") {
  TempDir dir;
  const std::string problem = monte_carlo_problem(dir, 1);  // the nominal scenario and one sampled plant: 2 runs
  const std::vector<std::string> args{"tune",     problem, "--config",        src("configs/tune-monte-carlo.yaml"),
                                      "--budget", "12",    "--seed",          "2",
                                      "--json",   "--out", dir.file("g.yaml")};
  const CliResult one = run_cli(args);
  const CliResult three = run_mpi(3, args);
  INFO(one.describe() << "\n" << three.describe());
  REQUIRE(three.exit_code == one.exit_code);
  require_same_tune(tune_json(one), tune_json(three));
}

TEST_CASE("mpi: falsify on 2 ranks finds the single-process worst case", "[.mpi]") {
  const std::vector<std::string> args{"falsify",  src("problems/paper-case1.yaml"),
                                      "--gains",  src("configs/tuned-paper-case1.yaml"),
                                      "--budget", "300",
                                      "--seed",   "3",
                                      "--json"};
  const CliResult one = run_cli(args);
  const CliResult two = run_mpi(2, args);
  INFO(one.describe() << "\n" << two.describe());
  REQUIRE(two.exit_code == one.exit_code);
  json a = tune_json(one)["result"], b = tune_json(two)["result"];
  CHECK(a["counterexample"].get<bool>());
  CHECK(a["evaluations"].get<long>() == 300);
  // Everything but the clock: the worst point, rho per clause, the binding clause, the phases' message.
  a.erase("wall_s");
  b.erase("wall_s");
  CHECK(a == b);
}

TEST_CASE("mpi: Ctrl-C on mpirun stops every rank and rank 0 keeps the best so far", "[.mpi]") {
  // mpirun answers Ctrl-C with SIGCONT, then SIGTERM to every rank after odls_base_sigkill_timeout, then SIGKILL
  // after as long again: deltatune takes SIGTERM as Ctrl-C. The timeout is raised for a loaded test machine.
  TempDir dir;
  const std::string problem = monte_carlo_problem(dir, 200);
  const CliResult r = run_mpi(2,
                              {"tune", problem, "--config", src("configs/tune-monte-carlo.yaml"), "--budget", "100000",
                               "--seed", "1", "--out", dir.file("best.yaml")},
                              {"--mca", "odls_base_sigkill_timeout", "5"}, kInterruptWaitSeconds + 2);
  INFO(r.describe());
  CHECK(r.out.find("1 thread(s) x 2 MPI ranks") != std::string::npos);
  CHECK(r.out.find("termination: interrupted") != std::string::npos);
  // The ranks ended by themselves (not by SIGKILL, not by MPI_Abort): rank 0's code, 130 when no feasible set was
  // found before the interrupt, 0 or 1 when a gains file was written.
  CHECK((r.exit_code == 0 || r.exit_code == 1 || r.exit_code == 130));
  CHECK(r.err.find("MPI_ABORT") == std::string::npos);
  if (r.out.find("Wrote ") != std::string::npos) {
    const std::string g = read_text(dir.file("best.yaml"));
    CHECK(g.find("termination interrupted") != std::string::npos);
  }
}

TEST_CASE("mpi: certify --simulate on 2 ranks gives the single-process certificate", "[.mpi]") {
  TempDir dir;
  const std::vector<std::string> args{"certify",    monte_carlo_problem(dir, 25),
                                      "--gains",    src("configs/tuned-paper-case1.yaml"),
                                      "--simulate", "--json"};
  const CliResult one = run_cli(args);
  const CliResult two = run_mpi(2, args);
  INFO(one.describe() << "\n" << two.describe());
  REQUIRE(one.exit_code <= 1);
  REQUIRE(two.exit_code == one.exit_code);
  const json a = tune_json(one), b = tune_json(two);
  CHECK(a["assumptions"]["scenarios"].size() == 26);
  CHECK(a == b);  // evidence of all 26 scenarios, the delay sweep and the sampled share, to the last digit
}

TEST_CASE("mpi: compare --tuned on 2 ranks gives the single-process table", "[.mpi]") {
  const std::vector<std::string> args{
      "compare", src("problems/paper-case1.yaml"), "--tuned", "--budget", "40", "--seed", "4", "--json"};
  const CliResult one = run_cli(args);
  const CliResult two = run_mpi(2, args);
  INFO(one.describe() << "\n" << two.describe());
  REQUIRE(one.exit_code == 0);
  REQUIRE(two.exit_code == 0);
  CHECK(tune_json(one) == tune_json(two));
}

TEST_CASE("mpi: a command that does not spread its work runs once on rank 0", "[.mpi]") {
  const CliResult one = run_cli({"bounds", src("problems/paper-case1.yaml")});
  const CliResult two = run_mpi(2, {"bounds", src("problems/paper-case1.yaml")});
  INFO(one.describe() << "\n" << two.describe());
  REQUIRE(one.exit_code == 0);
  CHECK(two.exit_code == 0);
  CHECK(two.out == one.out);  // printed once, the same as alone
  CHECK(two.err.find("bounds does not spread its work over MPI ranks: rank 0 runs it alone") != std::string::npos);
}
