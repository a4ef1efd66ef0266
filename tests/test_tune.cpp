// tune: known optimum through the objective interface, feasibility handling, determinism, interruption, bad input.
#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

#include <catch2/catch.hpp>
#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include "test_helpers.hpp"

using namespace deltatune;
using deltatune::test::data_path;
using deltatune::test::run_cli;
using deltatune::test::TempDir;

namespace {

const ProblemSetup& case1() {
  static const ProblemSetup s(load_problem(data_path("problems/paper-case1.yaml")));
  return s;
}

TheoremBounds case1_bounds() {
  BoundsOptions bo;
  bo.samples = 500;  // coarse is enough here: these tests check the tuner, not the bounds
  bo.refine_starts = 1;
  return estimate_bounds(case1().model, case1().trajectory, bo, std::nullopt);
}

TuneConfig base_config() {
  TuneConfig c = load_tune_config(data_path("configs/tune-default.yaml"), case1().problem.robot.gear_ratio);
  c.time_limit = 0;
  return c;
}

FreeGain free_gain(const char* name, double lo, double hi, bool log = true) { return FreeGain{gain_index(name), lo, hi, log}; }

}  // namespace

TEST_CASE("The tuner finds a known optimum injected through the objective interface", "[tune]") {
  TuneConfig cfg = base_config();
  cfg.constraints = ConstraintMode::off;
  cfg.free = {free_gain("K_pmin", 10, 1000), free_gain("K_dmin", 0.2, 12), free_gain("lambda", 0.05, 5)};
  cfg.start.K_pmax = 2000;
  cfg.start.K_dmax = 50;
  cfg.budget = 600;
  TuneOptions o;
  o.seed = 3;
  // Minimum at K_pmin = 300, K_dmin = 4, lambda = 0.8 (a smooth bowl in log coordinates).
  o.surrogate = [](const Gains& g) {
    const double a = std::log(g.K_pmin / 300.0), b = std::log(g.K_dmin / 4.0), c = std::log(g.lambda / 0.8);
    return a * a + b * b + c * c;
  };
  const TuneSummary s = tune(case1(), cfg, case1_bounds(), 0.3, o);
  REQUIRE(s.feasible);
  CHECK(s.best.K_pmin == Approx(300).epsilon(0.01));
  CHECK(s.best.K_dmin == Approx(4).epsilon(0.01));
  CHECK(s.best.lambda == Approx(0.8).epsilon(0.01));
  CHECK(s.evaluations <= 600);
}

TEST_CASE("A constrained optimum on the boundary of (17) is found and is feasible", "[tune]") {
  // The surrogate pulls K_dmin to 0.2 N m s/rad, below what (17) allows, so the best feasible point lies on (17).
  TuneConfig cfg = base_config();
  cfg.free = {free_gain("K_dmin", 0.2, 12), free_gain("H", 0.05, 3.4)};
  cfg.budget = 400;
  TuneOptions o;
  o.surrogate = [](const Gains& g) { return std::log(g.K_dmin / 0.2) + 0.01 * std::log(g.H); };
  const TheoremBounds b = case1_bounds();
  const TuneSummary s = tune(case1(), cfg, b, 0.3, o);
  REQUIRE(s.feasible);
  const Gains tg = theorem_gains(ControllerType::npdsmc, s.best);
  const auto m = theorem_margins(tg, [&] {
    TheoremBounds bb = b;
    BoundEstimate ld;
    ld.value = ld.raw = 0.3;
    bb.l_d = ld;
    return bb;
  }(), alpha_traj(case1().trajectory, tg.lambda));
  CHECK(m[2] > 0);                               // (17) holds ...
  CHECK(m[2] < 0.02 * s.best.K_dmin * 2);        // ... within 2% of its boundary
}

TEST_CASE("An infeasible start still reaches a feasible result (real simulations)", "[tune]") {
  TuneConfig cfg = base_config();
  cfg.scenarios = {"nominal", "payload_30g"};
  cfg.start.H = 0.06;  // (15) fails by far at the start
  cfg.budget = 200;
  TuneOptions o;
  o.seed = 5;
  const TuneSummary s = tune(case1(), cfg, case1_bounds(), std::nullopt, o);
  CHECK_FALSE(s.start_result.feasible);
  REQUIRE(s.feasible);
  CHECK(s.best_result.cost < s.start_result.cost);
  REQUIRE(s.constraint_names == constraint_names(cfg));
  REQUIRE(s.best_result.constraints.size() == s.constraint_names.size());
  REQUIRE(s.start_result.constraints.size() == s.constraint_names.size());
  for (double c : s.best_result.constraints) CHECK(c <= 0.0);

  // Feasibility recomputed from the returned gains and runs, not from the tuner's constraint vector.
  REQUIRE(cfg.controller == ControllerType::npdsmc);
  const Gains& g = s.best;
  REQUIRE(s.best_result.scenarios.size() == cfg.scenarios.size());
  double max_d = 0, max_qdot = 0, max_sat = 0;
  for (const auto& sm : s.best_result.scenarios) {
    INFO("scenario " << sm.scenario);
    CHECK(sm.status == SimStatus::ok);
    max_d = std::max(max_d, sm.metrics.max_d_norm);
    max_qdot = std::max(max_qdot, sm.metrics.max_qdot_norm);
    max_sat = std::max(max_sat, sm.metrics.saturated_fraction);
  }
  const TheoremBounds& b = s.bounds;
  // l_d is simulated (no fixed l_d): the safety factor times the largest ||d|| of the runs (tuner.hpp).
  const double l_d = cfg.l_d_safety * max_d;
  CHECK(s.best_result.l_d_used == Approx(l_d).epsilon(1e-12));
  CHECK(l_d > 0);
  const double lam = g.lambda, mu = b.mu.value, b2 = b.beta_2.value, Vm = b.V_m.value;
  const double alpha = alpha_traj(case1().trajectory, lam);
  // (15)-(17) as the paper writes them (certificate.hpp), with the returned gains.
  const double m15 = g.H - (alpha * b2 + b.K_c.value * Vm * Vm + lam * b2 * Vm + b.K_G.value + l_d);
  const double m16 = 2 * lam * g.K_pmin - (2 * lam * mu + 2 * lam * lam * mu + lam * g.K_dmax);
  const double m17 = 2 * g.K_dmin - (2 * lam * mu + 2 * mu + lam * g.K_dmax);
  INFO("margins (15) " << m15 << " N m, (16) " << m16 << ", (17) " << m17 << "; l_d " << l_d << " N m");
  CHECK(m15 > 0);
  CHECK(m16 > 0);
  CHECK(m17 > 0);
  // The library's allocation-free margins agree with the hand computation.
  TheoremBounds bb = b;
  BoundEstimate ld;
  ld.value = ld.raw = l_d;
  bb.l_d = ld;
  const auto m = theorem_margins(theorem_gains(ControllerType::npdsmc, g), bb, alpha);
  CHECK(m[0] == Approx(m15).margin(1e-12));
  CHECK(m[1] == Approx(m16).margin(1e-12));
  CHECK(m[2] == Approx(m17).margin(1e-12));
  CHECK(g.K_pmin <= g.K_pmax);
  CHECK(g.K_dmin <= g.K_dmax);
  CHECK(max_sat <= cfg.max_saturated_fraction);
  CHECK(max_qdot <= Vm);  // Assumption 1 (cfg.assumption_1 is on in tune-default.yaml)
  CHECK(cfg.assumption_1);
}

TEST_CASE("A box with no feasible gain set ends with a message naming the tightest inequality", "[tune]") {
  TuneConfig cfg = base_config();
  cfg.scenarios = {"nominal"};
  // Non-saturating fixed gains (DESIGN §5 scale), and H far below what (15) needs.
  cfg.start.K_p0 = 60; cfg.start.K_d0 = 3; cfg.start.K_pmin = 150; cfg.start.K_pmax = 400; cfg.start.K_dmin = 2;
  cfg.start.K_dmax = 6; cfg.start.lambda = 1.0; cfg.start.alpha_1 = 0.6; cfg.start.alpha_2 = 0.8;
  cfg.start.delta_1 = 0.002; cfg.start.delta_2 = 0.05; cfg.start.H = 0.08;
  cfg.free = {free_gain("H", 0.05, 0.1), free_gain("K_pmin", 100, 500)};
  cfg.budget = 60;
  TuneOptions o;
  const TuneSummary s = tune(case1(), cfg, case1_bounds(), 0.3, o);
  CHECK_FALSE(s.feasible);
  CHECK(s.termination == TuneTermination::no_feasible);
  CHECK_THAT(s.tightest, Catch::Contains("(15)"));
  CHECK_THAT(s.tightest, Catch::Contains("short by"));
  CHECK_THAT(s.message, Catch::Contains("no feasible gain set"));
}

TEST_CASE("The same seed gives the same result, whatever the thread count, and another seed explores differently", "[tune]") {
  TuneConfig cfg = base_config();
  cfg.scenarios = {"nominal", "friction", "sine_disturbance"};
  cfg.budget = 120;
  const TheoremBounds b = case1_bounds();
  auto run = [&](std::uint64_t seed, int threads) {
    TuneOptions o;
    o.seed = seed;
    o.threads = threads;
    return tune(case1(), cfg, b, std::nullopt, o);
  };
  const TuneSummary a = run(11, 1), a2 = run(11, 2), c = run(12, 1);
  REQUIRE(a.history.size() == a2.history.size());
  CHECK(a.best_result.cost == a2.best_result.cost);
  for (int i = 0; i < 12; ++i) CHECK(gain_value(a.best, i) == gain_value(a2.best, i));
  for (std::size_t k = 0; k < a.history.size(); ++k) CHECK(a.history[k].cost == a2.history[k].cost);
  REQUIRE(c.history.size() > 1);
  CHECK(a.history[1].values != c.history[1].values);
}

TEST_CASE("Ctrl-C (SIGINT) stops tune and leaves a valid gains file with the best feasible gains", "[tune][cli]") {
  TempDir tmp;
  const std::string out = tmp.file("gains.yaml");
  const std::string err_path = tmp.file("stderr");
  std::vector<std::string> args{deltatune::test::cli_binary(), "tune", data_path("problems/paper-case1.yaml"), "--budget",
                                "1000000", "--out", out, "--quiet"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const int fd = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    ::dup2(fd, STDERR_FILENO);
    const int nul = ::open("/dev/null", O_WRONLY);
    ::dup2(nul, STDOUT_FILENO);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  // Enough time for the first feasible candidates (hundreds of evaluations per second), far less than the budget.
  std::this_thread::sleep_for(std::chrono::seconds(4));
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 130);
  const GainsFile gf = load_gains(out, 12.0);  // throws (fails the test) if missing or malformed
  CHECK(gf.si.is_valid(nullptr));
  CHECK_THAT(gf.note, Catch::Contains("interrupted"));
  for (const auto& e : std::filesystem::directory_iterator(tmp.path()))
    CHECK(e.path().filename().string().find(".tmp.") == std::string::npos);  // no temporary left behind
}

TEST_CASE("tune rejects bad input with one line naming the file and key, exit 2, nothing written", "[tune][cli]") {
  TempDir tmp;
  const std::string base = deltatune::test::read_text(data_path("configs/tune-default.yaml"));
  const std::string start = data_path("configs/paper-npdsmc.yaml");
  const std::string base_abs = deltatune::test::replace_once(base, "start: paper-npdsmc.yaml", "start: " + start);
  struct Case {
    const char* what;
    std::string config;
    std::vector<std::string> extra;
    const char* expect;
  };
  const std::vector<Case> cases = {
      {"range lower > upper", deltatune::test::replace_once(base_abs, "K_pmin:  {range: [10.0, 1000.0]", "K_pmin:  {range: [1000.0, 10.0]"), {}, "free.K_pmin.range"},
      {"unknown gain", deltatune::test::replace_once(base_abs, "  K_p0:    {range", "  K_q0:    {range"), {}, "free.K_q0"},
      {"unknown global algorithm", deltatune::test::replace_once(base_abs, "global: lhs ", "global: annealing "), {}, "algorithm.global"},
      {"unknown local algorithm", deltatune::test::replace_once(base_abs, "local: cobyla ", "local: newton "), {}, "algorithm.local"},
      {"budget < 1 in the config", deltatune::test::replace_once(base_abs, "budget: 2000 ", "budget: 0 "), {}, "algorithm.budget"},
      {"budget < 1 on the command line", base_abs, {"--budget", "-3"}, "--budget"},
      {"unknown scenario", deltatune::test::replace_once(base_abs, "scenarios: []", "scenarios: [nominal, moonbase]"), {}, "objective.scenarios"},
  };
  for (const Case& c : cases) {
    const std::string cfg = tmp.write("cfg.yaml", c.config);
    const std::string out = tmp.file("never.yaml");
    std::vector<std::string> args{"tune", data_path("problems/paper-case1.yaml"), "--config", cfg, "--out", out, "--quiet"};
    args.insert(args.end(), c.extra.begin(), c.extra.end());
    const auto r = run_cli(args);
    INFO(c.what << "\n" << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Catch::Contains(c.expect));
    CHECK_FALSE(std::filesystem::exists(out));
  }
}
