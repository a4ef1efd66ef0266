// tune: known optimum through the objective interface, feasibility handling, determinism, interruption, bad input.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/trajectory/trajectory.hpp>
#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <csignal>
#include <fcntl.h>
#include <fmt/format.h>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sys/resource.h>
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

FreeGain free_gain(const char* name, double lo, double hi, bool log = true) {
  return FreeGain{gain_index(name), lo, hi, log};
}

}  // namespace

TEST_CASE("The tuner finds a known optimum injected through the objective interface", "[tune]") {
  TuneConfig cfg = base_config();
  cfg.constraints = ConstraintMode::off;
  cfg.margins.reset();  // unconstrained: the margins are their own switch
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
  cfg.margins.reset();  // (15)-(17) only: the margins (their own switch) are tested below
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
  cfg.margins.reset();  // (15)-(17) only: the margins (their own switch) are tested below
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
  cfg.margins.reset();  // a box that only (15) rules out: the margins (their own switch) are tested below
  cfg.scenarios = {"nominal"};
  // Non-saturating fixed gains (the scale of docs/design.md §5), and H far below what (15) needs.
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

TEST_CASE("The same seed gives the same result, whatever the thread count, and another seed explores differently",
          "[tune]") {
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

TEST_CASE("The batched simulator changes nothing in a tune: every evaluation as with simulate() one scenario at a time",
          "[tune][batch]") {
  TuneConfig cfg = base_config();
  cfg.budget = 150;
  const TheoremBounds b = case1_bounds();
  auto run = [&](int width, int threads) {
    TuneOptions o;
    o.seed = 5;
    o.threads = threads;
    o.batch_width = width;
    return tune(case1(), cfg, b, std::nullopt, o);
  };
  const TuneSummary scalar = run(1, 1);
  for (const auto& [width, threads] : {std::pair{0, 1}, std::pair{4, 2}, std::pair{8, 2}}) {
    INFO("batch width " << width << ", " << threads << " thread(s)");
    const TuneSummary batched = run(width, threads);
    REQUIRE(batched.history.size() == scalar.history.size());
    for (std::size_t k = 0; k < scalar.history.size(); ++k) {
      REQUIRE(batched.history[k].cost == scalar.history[k].cost);
      REQUIRE(batched.history[k].constraints == scalar.history[k].constraints);
    }
    for (int i = 0; i <= kPhiIndex; ++i) CHECK(gain_value(batched.best, i) == gain_value(scalar.best, i));
    CHECK(batched.best_result.l_d_used == scalar.best_result.l_d_used);
  }
  TuneOptions bad;
  bad.batch_width = 3;
  CHECK_THROWS_WITH(tune(case1(), cfg, b, std::nullopt, bad), Catch::Contains("batch_width 3"));
}

TEST_CASE("Ctrl-C (SIGINT) stops tune and leaves a valid gains file with the best feasible gains", "[tune][cli]") {
  TempDir tmp;
  const std::string out = tmp.file("gains.yaml");
  // Start from the shipped tuned gains, which meet every constraint: a feasible best exists from the first
  // evaluation on, however slowly the build runs (the paper's start point misses the margins).
  // The config's boundary_layer would override the start file's phi: keep the tuned one.
  const std::string tuned = data_path("configs/tuned-paper-case1.yaml");
  std::string text = deltatune::test::read_text(data_path("configs/tune-default.yaml"));
  text = deltatune::test::replace_once(text, "start: paper-npdsmc.yaml", "start: " + tuned);
  text = deltatune::test::replace_once(text, "boundary_layer: 1.0",
                                       fmt::format("boundary_layer: {:.17g}", load_gains(tuned, 12.0).si.phi));
  const std::string config = tmp.write("tune.yaml", text);
  // Interrupted long before the budget ends.
  const deltatune::test::CliResult r =
      deltatune::test::run_cli({"tune", data_path("problems/paper-case1.yaml"), "--config", config, "--budget",
                                "1000000", "--out", out, "--quiet"},
                               "", nullptr, deltatune::test::kInterruptWaitSeconds);
  INFO(r.describe());
  CHECK(r.exit_code == 130);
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
      {"range lower > upper",
       deltatune::test::replace_once(base_abs, "K_pmin:  {range: [10.0, 1000.0]", "K_pmin:  {range: [1000.0, 10.0]"),
       {},
       "free.K_pmin.range"},
      {"unknown gain",
       deltatune::test::replace_once(base_abs, "  K_p0:    {range", "  K_q0:    {range"),
       {},
       "free.K_q0"},
      {"unknown global algorithm",
       deltatune::test::replace_once(base_abs, "global: lhs ", "global: annealing "),
       {},
       "algorithm.global"},
      {"unknown local algorithm",
       deltatune::test::replace_once(base_abs, "local: cobyla ", "local: newton "),
       {},
       "algorithm.local"},
      {"budget < 1 in the config",
       deltatune::test::replace_once(base_abs, "budget: 4000 ", "budget: 0 "),
       {},
       "algorithm.budget"},
      {"budget < 1 on the command line", base_abs, {"--budget", "-3"}, "--budget"},
      {"unknown scenario",
       deltatune::test::replace_once(base_abs, "scenarios: []", "scenarios: [nominal, moonbase]"),
       {},
       "objective.scenarios"},
  };
  for (const Case& c : cases) {
    const std::string cfg = tmp.write("cfg.yaml", c.config);
    const std::string out = tmp.file("never.yaml");
    std::vector<std::string> args{"tune",   data_path("problems/paper-case1.yaml"), "--config", cfg, "--out", out,
                                  "--quiet"};
    args.insert(args.end(), c.extra.begin(), c.extra.end());
    const auto r = run_cli(args);
    INFO(c.what << "\n" << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Catch::Contains(c.expect));
    CHECK_FALSE(std::filesystem::exists(out));
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Sampled-data margins as constraints (constraints.margins), and phi as a tuned variable

namespace {

LoopOptions case1_loop() { return case1().problem.plant.loop; }

// The range over e >= 0 of the incremental slope d(K(e) e)/de of a gain function, by central differences of the
// law's own gain (kp_gain / kd_gain) on a dense log grid of errors: independent of margins.cpp's closed form.
std::pair<double, double> numeric_slope_range(const Gains& g, bool proportional) {
  auto f = [&](double e) { return (proportional ? kp_gain(g, e) : kd_gain(g, e)) * e; };
  double lo = 1e300, hi = -1e300;
  for (double le = -9; le <= 1; le += 0.002) {
    const double e = std::pow(10.0, le), h = 1e-7 * e;
    const double slope = (f(e + h) - f(e - h)) / (2 * h);
    lo = std::min(lo, slope);
    hi = std::max(hi, slope);
  }
  return {lo, hi};
}

}  // namespace

TEST_CASE(
    "With the margins on, the tuned gains meet the targets on a fine grid and stay stable with one more period of "
    "delay",
    "[tune]") {
  TuneConfig cfg = base_config();
  REQUIRE(cfg.margins);  // on by default, with the default targets
  CHECK(cfg.margins->pm_deg == 45.0);
  CHECK(cfg.margins->gm_db == 7.6);
  CHECK(cfg.margins->ms == 2.0);
  CHECK(cfg.margins->extra_delay == 1);
  REQUIRE(gain_index("phi") == kPhiIndex);
  bool phi_free = false;
  for (const FreeGain& f : cfg.free) phi_free = phi_free || f.index == kPhiIndex;
  CHECK(phi_free);  // the default searches the boundary layer
  cfg.scenarios = {"nominal", "payload_30g"};
  cfg.budget = 300;
  TuneOptions o;
  o.seed = 5;
  const TheoremBounds b = case1_bounds();
  const TuneSummary s = tune(case1(), cfg, b, std::nullopt, o);
  INFO(s.message);
  REQUIRE(s.feasible);
  REQUIRE(s.constraint_names.size() == 12);
  CHECK(s.constraint_names[7] == "pm");
  CHECK(s.constraint_names[11] == "extra_delay");
  for (double c : s.best_result.constraints) CHECK(c <= 0.0);

  // The result's own analysis on a finer grid than the tuner's corners (certify uses 5 points per axis).
  const LoopOptions loop = case1_loop();
  const MarginAnalysis a = analyse_margins(ControllerType::npdsmc, s.best, b.beta_1.value, b.beta_2.value, loop,
                                           MarginTargets{}, MarginSearch{7});
  INFO("PM " << a.worst_pm_deg << " deg, GM " << a.worst_gm_db << " dB, M_s " << a.worst_ms << ", rho "
             << a.worst_spectral_radius << ", rho+1 " << a.worst_spectral_radius_extra << ", binding " << a.binding);
  CHECK(a.worst_pm_deg >= 45.0);
  CHECK(a.worst_gm_db >= 7.6);
  CHECK(a.worst_ms <= 2.0);
  CHECK(a.worst_spectral_radius < 1.0);
  CHECK(a.holds);
  // The summary carries the margins of the result.
  REQUIRE(s.margins);
  CHECK(s.margins->holds);

  // Stability with one more period of delay, from slopes derived here: the boundary layer's H/phi and lambda H/phi
  // plus the incremental gains of (13)-(14), differentiated numerically; every corner of J x k_p x k_d.
  const Gains& g = s.best;
  REQUIRE(g.switching == Switching::sat);
  const auto [p_lo, p_hi] = numeric_slope_range(g, true);
  const auto [d_lo, d_hi] = numeric_slope_range(g, false);
  const double bl = g.H / g.phi;
  LoopOptions more = loop;
  more.delay_steps = loop.delay_steps + 1;
  double worst = 0;
  for (double J : {b.beta_1.value, b.beta_2.value})
    for (double kp : {p_lo + g.lambda * bl, p_hi + g.lambda * bl})
      for (double kd : {d_lo + bl, d_hi + bl}) worst = std::max(worst, spectral_radius(more, J, kp, kd));
  INFO("derivative slope up to " << d_hi + bl << " N m s/rad, proportional up to " << p_hi + g.lambda * bl
                                 << " N m/rad");
  CHECK(worst < 1.0);
  CHECK(worst > 0.0);
}

TEST_CASE("A candidate unstable at the plant's delay is not simulated: the objective never sees it", "[tune]") {
  // PD: the loop's slopes are K_p0 and K_d0 exactly. K_d0 spans stable values and ones far above the sampled
  // derivative limit (about 2 J/T ~ 9.5 N m s/rad at J = beta_1, T = 1 ms).
  TuneConfig cfg = base_config();
  cfg.controller = ControllerType::pd;
  cfg.constraints = ConstraintMode::off;
  cfg.start.K_p0 = 30;
  cfg.start.K_d0 = 0.4;
  cfg.free = {free_gain("K_p0", 5, 200), free_gain("K_d0", 0.1, 100)};
  cfg.global_algorithm = "random";
  cfg.local_algorithm = "none";
  cfg.global_fraction = 1.0;
  cfg.budget = 60;
  const TheoremBounds b = case1_bounds();
  const LoopOptions loop = case1_loop();
  auto unstable = [&](const Gains& g) {  // at the plant's own delay, for some J in [beta_1, beta_2]
    return spectral_radius(loop, b.beta_1.value, g.K_p0, g.K_d0) >= 1.0 ||
           spectral_radius(loop, b.beta_2.value, g.K_p0, g.K_d0) >= 1.0;
  };
  std::vector<Gains> seen;  // every candidate the objective was asked about
  TuneOptions o;
  o.seed = 9;
  o.surrogate = [&](const Gains& g) {
    seen.push_back(g);
    return std::log(g.K_p0);
  };
  const TuneSummary s = tune(case1(), cfg, b, 0.3, o);
  REQUIRE(s.history.size() == 60);
  long n_unstable = 0;
  for (const Evaluation& e : s.history) {
    REQUIRE(e.values.size() == 2);
    Gains g = cfg.start;
    g.K_p0 = e.values[0];
    g.K_d0 = e.values[1];
    if (e.phase == "start" || !unstable(g)) continue;
    ++n_unstable;
    INFO("evaluation " << e.index << ": K_p0 " << g.K_p0 << ", K_d0 " << g.K_d0);
    CHECK(e.skipped);
    CHECK_FALSE(e.feasible);
    CHECK(e.cost == kSkippedCost);
  }
  CHECK(n_unstable >= 10);  // the box is mostly unstable: the test has something to check
  // The objective saw exactly the simulated candidates, and none of the unstable ones.
  CHECK(static_cast<long>(seen.size()) == s.evaluations - s.skipped);
  CHECK(s.skipped >= n_unstable);
  REQUIRE_FALSE(unstable(cfg.start));
  for (const Gains& g : seen) CHECK_FALSE(unstable(g));
  CHECK(s.best_result.feasible);
  CHECK_FALSE(s.best_result.skipped);

  // The start point is always simulated, even when it fails the margins by far.
  cfg.start.K_d0 = 80;
  REQUIRE(unstable(cfg.start));
  seen.clear();
  cfg.budget = 5;
  const TuneSummary s2 = tune(case1(), cfg, b, 0.3, o);
  REQUIRE_FALSE(s2.history.empty());
  CHECK_FALSE(s2.history.front().skipped);
  REQUIRE_FALSE(seen.empty());
  CHECK(seen.front().K_d0 == 80);
}

TEST_CASE("A skipped candidate in a real tune is not simulated and is counted", "[tune]") {
  TuneConfig cfg = base_config();
  cfg.scenarios = {"nominal"};
  cfg.free = {free_gain("K_dmin", 20, 40), free_gain("K_dmax", 40, 80)};  // far above the sampled limit
  cfg.budget = 8;
  TuneOptions o;
  const TuneSummary s = tune(case1(), cfg, case1_bounds(), std::nullopt, o);
  REQUIRE(s.history.size() == 8);
  CHECK(s.skipped == 7);  // every candidate but the start
  CHECK_FALSE(s.feasible);
  CHECK(s.termination == TuneTermination::no_feasible);
  // The least infeasible point is the (simulated, stable) start: its margins are what the message names.
  CHECK_FALSE(s.best_result.skipped);
  CHECK(s.best_result.constraints[10] <= 0);
  CHECK_THAT(s.message, Catch::Contains("no feasible gain set"));
  for (std::size_t k = 1; k < s.history.size(); ++k) {
    CHECK(s.history[k].skipped);
    CHECK(s.history[k].cost == kSkippedCost);
    CHECK(s.history[k].constraints[10] > 0);  // stability
  }
  CHECK(s.start_result.scenarios.size() == 1);  // the start was simulated
}

TEST_CASE("constraints.margins: off drops the margin constraints, a mapping sets the targets", "[tune]") {
  TempDir tmp;
  const std::string base = deltatune::test::read_text(data_path("configs/tune-default.yaml"));
  const std::string start = data_path("configs/paper-npdsmc.yaml");
  const std::string base_abs = deltatune::test::replace_once(base, "start: paper-npdsmc.yaml", "start: " + start);
  const double rg = case1().problem.robot.gear_ratio;
  const std::string block =
      "  margins:                    # sampled-data margins of the linearised loop (`off` drops them); any law, any "
      "mode\n"
      "    pm_deg: 45.0              # phase margin >= 45 deg\n"
      "    gm_db: 7.6                # gain margin >= 7.6 dB (both ways)\n"
      "    ms: 2.0                   # peak sensitivity M_s <= 2\n"
      "    extra_delay: 1            # still stable with this many periods more delay than the plant has\n";
  REQUIRE(base_abs.find(block) != std::string::npos);  // the default file states the defaults

  const TuneConfig off =
      load_tune_config(tmp.write("off.yaml", deltatune::test::replace_once(base_abs, block, "  margins: off\n")), rg);
  CHECK_FALSE(off.margins);
  CHECK(constraint_names(off).size() == 7);
  const TuneConfig some = load_tune_config(
      tmp.write("some.yaml",
                deltatune::test::replace_once(base_abs, block, "  margins: {pm_deg: 60, extra_delay: 2}\n")),
      rg);
  REQUIRE(some.margins);
  CHECK(some.margins->pm_deg == 60.0);
  CHECK(some.margins->gm_db == 7.6);  // unset keys keep the defaults
  CHECK(some.margins->ms == 2.0);
  CHECK(some.margins->extra_delay == 2);

  // With the margins off, nothing is skipped and the constraint vector has the seven of (15)-(17) and the runs.
  TuneConfig c = off;
  c.scenarios = {"nominal"};
  c.free = {free_gain("K_dmin", 20, 40), free_gain("K_dmax", 40, 80)};
  c.budget = 4;
  TuneOptions o;
  const TuneSummary s = tune(case1(), c, case1_bounds(), std::nullopt, o);
  CHECK(s.skipped == 0);
  for (const Evaluation& e : s.history) CHECK(e.constraints.size() == 7);
  REQUIRE(s.margins);  // still shown for the result, against the default targets
  CHECK_FALSE(s.margins->holds);
}

TEST_CASE("Bad margin targets in a config file exit 2 with one line naming the file, line and key", "[tune][cli]") {
  TempDir tmp;
  const std::string base = deltatune::test::read_text(data_path("configs/tune-default.yaml"));
  const std::string start = data_path("configs/paper-npdsmc.yaml");
  const std::string base_abs = deltatune::test::replace_once(base, "start: paper-npdsmc.yaml", "start: " + start);
  struct Case {
    const char* from;
    const char* to;
    const char* key;
  };
  const std::vector<Case> cases = {
      {"pm_deg: 45.0 ", "pm_deg: 0 ", "constraints.margins.pm_deg"},
      {"pm_deg: 45.0 ", "pm_deg: -10 ", "constraints.margins.pm_deg"},
      {"gm_db: 7.6 ", "gm_db: -1 ", "constraints.margins.gm_db"},
      {"ms: 2.0 ", "ms: 0.5 ", "constraints.margins.ms"},
      {"extra_delay: 1 ", "extra_delay: -1 ", "constraints.margins.extra_delay"},
      {"extra_delay: 1 ", "extra_delay: 1.5 ", "constraints.margins.extra_delay"},
      {"ms: 2.0 ", "m_s: 2.0 ", "constraints.margins.m_s"},
      {nullptr, "  margins: on\n", "constraints.margins"},
  };
  const std::string block =
      "  margins:                    # sampled-data margins of the linearised loop (`off` drops them); any law, any "
      "mode\n"
      "    pm_deg: 45.0              # phase margin >= 45 deg\n"
      "    gm_db: 7.6                # gain margin >= 7.6 dB (both ways)\n"
      "    ms: 2.0                   # peak sensitivity M_s <= 2\n"
      "    extra_delay: 1            # still stable with this many periods more delay than the plant has\n";
  for (const Case& c : cases) {
    const std::string text = deltatune::test::replace_once(base_abs, c.from ? c.from : block, c.to);
    const std::string cfg = tmp.write("cfg.yaml", text);
    const std::string out = tmp.file("never.yaml");
    const auto r = run_cli({"tune", data_path("problems/paper-case1.yaml"), "--config", cfg, "--out", out, "--quiet"});
    INFO(c.to << "\n" << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Catch::Contains(c.key));
    // The line of the offending key (1-based).
    const std::size_t at = text.find(c.to);
    REQUIRE(at != std::string::npos);
    const long line = 1 + std::count(text.begin(), text.begin() + static_cast<long>(at), '\n');
    CHECK_THAT(r.err, Catch::Contains("cfg.yaml:" + std::to_string(line) + ":"));
    CHECK_FALSE(std::filesystem::exists(out));
  }
}

TEST_CASE(
    "tune --pm, --gm, --ms replace the config's targets: the result meets them, and bad values exit 2 naming the "
    "option",
    "[tune][cli]") {
  TempDir tmp;
  const std::string out = tmp.file("pm55.yaml");
  // PM >= 55 deg is well above what the default target leaves (45.0 deg at the optimum): the override must bite.
  const auto r = run_cli({"tune", data_path("problems/paper-case1.yaml"), "--pm", "55", "--gm", "8", "--ms", "1.9",
                          "--budget", "300", "--quiet", "--json", "--out", out});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["margins"]["targets"]["pm_deg"] == 55.0);
  CHECK(j["margins"]["targets"]["gm_db"] == 8.0);
  CHECK(j["margins"]["targets"]["ms"] == 1.9);
  CHECK(j["margins"]["worst_pm_deg"].get<double>() >= 55.0);
  CHECK(j["margins"]["worst_gm_db"].get<double>() >= 8.0);
  CHECK(j["margins"]["worst_ms"].get<double>() <= 1.9);
  // certify's own analysis agrees, with the same targets; with PM >= 70 deg the same gains miss.
  const std::string l_d = std::to_string(j["l_d"].get<double>());
  const auto c = run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains", out, "--ld", l_d, "--pm", "55",
                          "--gm", "8", "--ms", "1.9"});
  INFO(c.describe());
  CHECK(c.exit_code == 0);
  const auto c75 =
      run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains", out, "--ld", l_d, "--pm", "70"});
  CHECK(c75.exit_code == 1);
  CHECK_THAT(c75.out, Catch::Contains("missed: phase margin"));

  for (const auto& [opt, value] : std::vector<std::pair<std::string, std::string>>{
           {"--pm", "0"}, {"--pm", "180"}, {"--gm", "-1"}, {"--ms", "0.5"}, {"--extra-delay", "-1"}}) {
    const std::string never = tmp.file("never.yaml");
    const auto b = run_cli({"tune", data_path("problems/paper-case1.yaml"), opt, value, "--quiet", "--out", never});
    INFO(opt << " " << value << "\n" << b.describe());
    CHECK(b.exit_code == 2);
    CHECK(b.err_lines() == 1);
    CHECK_THAT(b.err, Catch::StartsWith("deltatune: " + opt + ": "));
    CHECK_FALSE(std::filesystem::exists(never));
  }
}

TEST_CASE("phi is tuned and written to the gains file, and it is not searched with sgn switching or for NPD",
          "[tune]") {
  TuneConfig cfg = base_config();
  cfg.scenarios = {"nominal"};
  cfg.budget = 40;
  const TheoremBounds b = case1_bounds();
  TuneOptions o;
  o.seed = 2;
  const TuneSummary s = tune(case1(), cfg, b, std::nullopt, o);
  REQUIRE(s.history.size() > 2);
  REQUIRE(s.history[1].values.size() == 13);  // the twelve gains and phi
  const FreeGain* fphi = nullptr;
  for (const FreeGain& f : cfg.free)
    if (f.index == kPhiIndex) fphi = &f;
  REQUIRE(fphi);
  bool moved = false;
  for (const Evaluation& e : s.history) {
    CHECK(e.values[12] >= fphi->lo);
    CHECK(e.values[12] <= fphi->hi);
    moved = moved || e.values[12] != cfg.start.phi;
  }
  CHECK(moved);
  // The gains file stores the tuned phi as boundary_layer.
  TempDir tmp;
  const std::string path = tmp.write("g.yaml", gains_to_yaml(s.best, ControllerType::npdsmc, "test"));
  const GainsFile gf = load_gains(path, case1().problem.robot.gear_ratio);
  CHECK(gf.si.phi == Approx(s.best.phi).epsilon(1e-14));
  CHECK(gf.si.switching == Switching::sat);

  TuneConfig sgn = cfg;
  sgn.start.switching = Switching::sgn;
  sgn.budget = 3;
  const TuneSummary s_sgn = tune(case1(), sgn, b, std::nullopt, o);
  for (const Evaluation& e : s_sgn.history) CHECK(e.values.size() == 12);
  TuneConfig npd = cfg;
  npd.controller = ControllerType::npd;
  npd.budget = 3;
  const TuneSummary s_npd = tune(case1(), npd, b, std::nullopt, o);
  for (const Evaluation& e : s_npd.history) CHECK(e.values.size() == 11);  // neither H nor phi
}

TEST_CASE("A thread count out of 1..256 exits 2 with one line naming the option, before any output", "[tune][cli]") {
  TempDir tmp;  // the working folder: the default out/ must not appear
  const std::string problem = data_path("problems/paper-case1.yaml");
  const std::vector<std::vector<std::string>> cmds = {
      {"tune", problem, "--threads", "1000", "--budget", "2"},
      {"tune", problem, "--threads", "257", "--budget", "2"},
      {"tune", problem, "--threads", "0", "--budget", "2"},
      {"compare", problem, "--tuned", "--threads", "1000", "--budget", "2"},
  };
  for (const auto& args : cmds) {
    const std::string n = *(std::find(args.begin(), args.end(), "--threads") + 1);
    const auto r = run_cli(args, tmp.path());
    INFO(args[0] << " --threads " << n << "\n" << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Catch::Contains("--threads " + n) && Catch::Contains("expected 1 to 256"));
    CHECK(r.out.empty());
    CHECK(tmp.entries().empty());
  }
  TuneOptions o;
  o.threads = 1000;
  CHECK_THROWS_AS(tune(case1(), base_config(), case1_bounds(), std::nullopt, o), std::invalid_argument);
}

TEST_CASE("Worker threads that cannot start give one clear error instead of a hang", "[tune]") {
  // A child process with little address space: most of the 256 thread stacks cannot be mapped. The pool must join
  // the threads it started and throw; a hang is caught by alarm() (SIGALRM kills the child).
  TuneConfig cfg = base_config();
  cfg.budget = 2;
  const TheoremBounds b = case1_bounds();
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    ::alarm(60);
    long pages = 0, page = ::sysconf(_SC_PAGESIZE);
    {
      std::ifstream statm("/proc/self/statm");
      statm >> pages;
    }
    const rlim_t limit = static_cast<rlim_t>(pages) * page + (rlim_t(256) << 20);  // 256 MB more than now
    struct rlimit rl{limit, limit};
    if (::setrlimit(RLIMIT_AS, &rl) != 0) ::_exit(10);
    TuneOptions o;
    o.threads = 256;
    try {
      tune(case1(), cfg, b, std::nullopt, o);
      ::_exit(11);  // every thread started: the limit did not bite, the test proves nothing
    } catch (const std::runtime_error& e) {
      const std::string m = e.what();
      ::_exit(m.find("threads 256: could not start worker thread") != std::string::npos ? 0 : 12);
    } catch (...) {
      ::_exit(13);
    }
  }
  const int status = deltatune::test::wait_child(pid);
  INFO("child status " << status << (WIFSIGNALED(status) ? " (killed by a signal: hung or crashed)" : ""));
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
}

TEST_CASE("algorithm.time_limit stops a long tune at an evaluation boundary with the best so far", "[tune]") {
  // A surrogate that takes 20 ms per evaluation: a budget of 10^6 would take hours, the limit of 1 s ends it
  // after some tens of evaluations in the sampling phase (checked before every batch) or the local phase.
  for (const char* global : {"lhs", "none"}) {
    TuneConfig cfg = base_config();
    cfg.constraints = ConstraintMode::off;
    cfg.margins.reset();
    cfg.free = {free_gain("K_pmin", 10, 1000), free_gain("K_dmin", 0.2, 12)};
    cfg.start.K_pmax = 2000;
    cfg.start.K_dmax = 50;
    cfg.global_algorithm = global;
    cfg.budget = 1000000;
    cfg.time_limit = 1.0;
    TuneOptions o;
    o.surrogate = [](const Gains& g) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      return std::pow(std::log(g.K_pmin / 300.0), 2) + std::pow(std::log(g.K_dmin / 4.0), 2);
    };
    const TuneSummary s = tune(case1(), cfg, case1_bounds(), 0.3, o);
    INFO("global " << global << ": " << s.evaluations << " evaluations in " << s.wall_s << " s, " << s.message);
    CHECK(s.termination == TuneTermination::time_limit);
    CHECK(s.evaluations >= 2);
    CHECK(s.evaluations < 1000);  // nowhere near the budget
    CHECK(s.wall_s >= 1.0);       // it ran up to the limit
    CHECK(s.feasible);            // constraints off: the best so far is kept and returned
  }
}

TEST_CASE("tune --bounds with V_m below the reference's peak joint speed is refused before the search, as certify does",
          "[tune][cli]") {
  TempDir dir;
  const std::string problem = data_path("problems/paper-case1.yaml");
  // The peak joint speed of the reference, recomputed from the sampled trajectory itself.
  const Problem pb = load_problem(problem);
  const DeltaModel model(pb.robot);
  const Trajectory traj(model, pb.trajectory, pb.period());
  double peak = 0;
  for (const TrajectorySample& s : traj.samples()) peak = std::max(peak, s.qdot.norm());
  REQUIRE(peak > 1.0);
  const std::string bounds = dir.write(
      "b.yaml", fmt::format("kind: deltatune-bounds\nbounds:\n  V_m: {{value: {:.6g}, unit: rad/s}}\n", 0.5 * peak));
  const auto r =
      run_cli({"tune", problem, "--bounds", bounds, "--budget", "1000", "--quiet", "--out", dir.file("g.yaml")});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  const std::string expected = fmt::format(
      "{}: bounds.V_m.value {:.6g}: expected V_m >= {:.6g} rad/s, the peak joint speed", bounds, 0.5 * peak, peak);
  CHECK_THAT(r.err, Catch::Contains(expected) && !Catch::Contains("phase margin"));
  CHECK_THAT(r.out, !Catch::Contains("evaluations"));  // no search ran
  CHECK(dir.entries() == std::vector<std::string>{"b.yaml"});
  // certify refuses the same file with the same figure.
  const auto c = run_cli(
      {"certify", problem, "--gains", data_path("configs/paper-npdsmc.yaml"), "--ld", "0.6", "--bounds", bounds});
  CHECK(c.exit_code == 2);
  CHECK_THAT(c.err, Catch::Contains(expected));
}
