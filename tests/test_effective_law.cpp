// The effective law (sim/effective_law.hpp): the simulator's tally against a recount from the trace, what the
// shipped tuned set acts as (a linear PD, by closed form), a gain set that leaves its clamps; and tune's given
// bounds (--vm, --ld) with the fit -> tune -> certify workflow on a log with a payload the model does not know.
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/sim/effective_law.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/tune/tune_job.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "test_helpers.hpp"

using namespace deltatune;
using deltatune::test::data_path;

namespace {

// The region of (13) (or (14)) at x = |e| from the formula itself, not from GainSchedule's thresholds.
GainRegion region_by_formula(double K0, double alpha, double delta, double kmin, double kmax, double x) {
  const double raw = K0 * std::pow(std::max(x, delta), alpha - 1.0);
  if (raw >= kmax) return GainRegion::at_max;
  if (raw <= kmin) return GainRegion::at_min;
  return x <= delta ? GainRegion::floor : GainRegion::power;
}

// A gain set whose gain functions leave their clamps at the errors of paper-case1 (K_p from about 300 to 800 N m/rad
// at 1 mrad to 0.1 mrad, K_d rising below delta_2 to its floor).
Gains unclamped_gains() {
  Gains g = test::moderate_gains(Switching::sat);
  g.K_p0 = 20; g.alpha_1 = 0.6; g.delta_1 = 1e-4; g.K_pmin = 1; g.K_pmax = 1e4;
  g.K_d0 = 3; g.alpha_2 = 0.8; g.delta_2 = 0.05; g.K_dmin = 0.1; g.K_dmax = 100;
  return g;
}

}  // namespace

TEST_CASE("effective law: the simulator's tally equals a recount from the trace, at delay 0 and 1",
          "[effective_law][sim]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  const Gains g = unclamped_gains();
  for (int delay : {0, 1}) {
    Scenario sc;
    sc.plant = setup.problem.plant;
    sc.plant.loop.delay_steps = delay;
    SimOptions so = setup.problem.sim;
    so.record_trace = true;
    LawCounts c;
    const SimResult r = simulate_tallied(setup.model, setup.trajectory, ControllerType::npdsmc, g, sc, so, c);
    REQUIRE(r.status == SimStatus::ok);
    const Trace& tr = *r.trace;
    // The same run without the tally: the tally changes nothing.
    const SimResult plain = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, g, sc, so);
    CHECK(plain.metrics.rmse == r.metrics.rmse);
    std::array<std::size_t, 4> kp{}, kd{};
    std::size_t inside = 0, sat_steps = 0;
    double max_s = 0;
    for (std::size_t k = 0; k < tr.t.size(); ++k) {
      const std::size_t kd_ = k >= static_cast<std::size_t>(delay) ? k - delay : 0;  // the sample the law saw
      const Vec3 e = tr.q_d[kd_] - tr.q[kd_], ed = tr.qdot_d[kd_] - tr.qdot[kd_];
      for (int i = 0; i < 3; ++i) {
        ++kp[static_cast<int>(region_by_formula(g.K_p0, g.alpha_1, g.delta_1, g.K_pmin, g.K_pmax, std::abs(e[i])))];
        ++kd[static_cast<int>(region_by_formula(g.K_d0, g.alpha_2, g.delta_2, g.K_dmin, g.K_dmax, std::abs(ed[i])))];
        inside += std::abs(tr.s[k][i]) < g.phi ? 1 : 0;
        max_s = std::max(max_s, std::abs(tr.s[k][i]));
      }
      sat_steps += tr.tau[k].cwiseAbs().maxCoeff() >= sc.plant.loop.torque_limit ? 1 : 0;
    }
    INFO("delay " << delay);
    CHECK(c.steps == tr.t.size());
    CHECK(c.samples == 3 * tr.t.size());
    CHECK(c.kp == kp);
    CHECK(c.kd == kd);
    CHECK(c.s_inside == inside);
    CHECK(c.saturated_steps == sat_steps);
    CHECK(c.max_abs_s == max_s);
    // This set leaves its clamps: both gain functions vary, so it is reported as nonlinear.
    CHECK(c.kp[static_cast<int>(GainRegion::power)] > 0);
    CHECK(c.kd[static_cast<int>(GainRegion::power)] > 0);
    const EffectiveLaw law = effective_law(ControllerType::npdsmc, g, c, {"delay"});
    CHECK(law.kind == LawKind::npd_smc);
    CHECK_FALSE(law.k_p);
    CHECK(law.kp.lo < law.kp.hi);
    CHECK(law.kd.lo < law.kd.hi);
    // Every parameter of (13)-(14) that the power and floor regions use enters the torque.
    for (const char* p : {"K_p0", "alpha_1", "K_d0", "alpha_2"})
      CHECK(std::find(law.inert.begin(), law.inert.end(), p) == law.inert.end());
  }
}

TEST_CASE("effective law: the shipped tuned set acts as a linear PD with k_p = K_pmax + H lambda/phi",
          "[effective_law]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  const GainsFile gf = load_gains(data_path("configs/tuned-paper-case1.yaml"), setup.problem.robot.gear_ratio);
  const Gains& g = gf.si;
  // Independent truth: (13) gives K_pmax at every error up to 0.5 rad (the simulator's divergence bound), (14)
  // gives K_dmin at every velocity error up to 10 rad/s.
  for (double x : {0.0, 1e-6, 1e-3, 0.1, 0.5}) CHECK(kp_gain(g, x) == g.K_pmax);
  for (double x : {0.0, 1e-3, 0.15, 1.0, 10.0}) CHECK(kd_gain(g, x) == g.K_dmin);
  const EffectiveLaw law = effective_law(setup, ControllerType::npdsmc, g, gf.feedforward);
  std::vector<std::string> named;
  for (const auto& sc : setup.problem.scenarios)
    if (!sc.sampled) named.push_back(sc.name);
  CHECK(law.scenarios == named);
  CHECK(law.kind == LawKind::linear_pd);
  CHECK(law.kp.share[static_cast<int>(GainRegion::at_max)] == 1.0);
  CHECK(law.kd.share[static_cast<int>(GainRegion::at_min)] == 1.0);
  CHECK(law.s_inside == 1.0);
  CHECK(law.counts.max_abs_s < g.phi);
  REQUIRE(law.k_p);
  CHECK(*law.k_p == g.K_pmax + g.H * g.lambda / g.phi);
  CHECK(*law.k_d == g.K_dmin + g.H / g.phi);
  CHECK(law.k_p_formula == "K_pmax + H lambda/phi");
  CHECK(law.k_d_formula == "K_dmin + H/phi");
  CHECK(law.inert == std::vector<std::string>{"K_p0", "K_pmin", "alpha_1", "delta_1", "K_d0", "K_dmax", "alpha_2",
                                              "delta_2"});
  // The law's torque inside the boundary layer is that PD's, to rounding.
  const Vec3 e(2e-4, -1e-4, 5e-5), ed(0.01, -0.02, 0.003);
  const Vec3 tau = control_torque(ControllerType::npdsmc, g, e, ed);
  for (int i = 0; i < 3; ++i) CHECK(tau[i] == Approx(*law.k_p * e[i] + *law.k_d * ed[i]).epsilon(1e-12));
  const std::vector<std::string> lines = effective_law_lines(law);
  REQUIRE(lines.size() == 3);
  CHECK_THAT(lines[1],
             Catch::StartsWith("  k_p on a clamp 100.0% (K_pmin 0.0%, K_pmax 100.0%; floor 0.0%, power 0.0%)"));
  CHECK_THAT(lines[2], Catch::StartsWith("  acts as a linear PD: k_p = K_pmax + H lambda/phi = "));
  CHECK_THAT(lines[2], Catch::Contains("inert along these runs: K_p0, K_pmin, alpha_1, delta_1"));
}

TEST_CASE("effective law: sgn switching on constant gains is PD-SMC, and PD and NPD leave the switching inert",
          "[effective_law]") {
  const Gains g = test::moderate_gains(Switching::sgn);
  LawCounts c;
  c.samples = 30;
  c.steps = 10;
  c.kp[static_cast<int>(GainRegion::at_max)] = 30;
  c.kd[static_cast<int>(GainRegion::at_min)] = 30;
  EffectiveLaw law = effective_law(ControllerType::npdsmc, g, c, {"x"});
  CHECK(law.kind == LawKind::pd_smc);
  CHECK(*law.k_p == g.K_pmax);
  CHECK(*law.k_d == g.K_dmin);
  CHECK(std::find(law.inert.begin(), law.inert.end(), "phi") != law.inert.end());
  law = effective_law(ControllerType::pd, g, c, {"x"});
  CHECK(law.kind == LawKind::linear_pd);
  CHECK(*law.k_p == g.K_p0);
  CHECK(*law.k_d == g.K_d0);
  for (const char* p : {"K_pmax", "H", "lambda", "phi"})
    CHECK(std::find(law.inert.begin(), law.inert.end(), p) != law.inert.end());
  c.kp[static_cast<int>(GainRegion::at_max)] = 20;
  c.kp[static_cast<int>(GainRegion::at_min)] = 10;  // two values: the gain varies
  law = effective_law(ControllerType::npd, g, c, {"x"});
  CHECK(law.kind == LawKind::npd);
  CHECK(law.kp.lo == g.K_pmin);
  CHECK(law.kp.hi == g.K_pmax);
}

TEST_CASE("effective law: certify --json and export --problem say what the shipped set acts as",
          "[effective_law][cli]") {
  const std::string problem = data_path("problems/paper-case1.yaml");
  const std::string gains = data_path("configs/tuned-paper-case1.yaml");
  const test::CliResult c = test::run_cli({"certify", problem, "--gains", gains, "--json"});
  const auto j = nlohmann::json::parse(c.out);
  CHECK(j["effective_law"]["kind"] == "linear_pd");
  CHECK(j["effective_law"]["k_p"]["share"]["at_max"] == 1.0);
  CHECK(j["effective_law"]["boundary_layer"]["s_inside"] == 1.0);
  const test::CliResult e = test::run_cli({"export", gains, "--format", "json", "--problem", problem});
  CHECK(e.exit_code == 0);
  const auto x = nlohmann::json::parse(e.out);
  CHECK(x["provenance"]["effective_law"] == j["effective_law"]);
}

TEST_CASE("tune job: a given V_m or l_d is validated, applied like certify's, and a low V_m refused before the search",
          "[tune][tune_job][effective_law]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  TuneJobOptions o;
  o.config_path = data_path("configs/tune-default.yaml");
  o.config = load_tune_config(o.config_path, setup.problem.robot.gear_ratio);
  o.budget = 1;
  std::string why;
  o.V_m = GivenBound{-1.0, "--vm"};
  CHECK_FALSE(o.IsValid(&why));
  CHECK(why == "--vm -1: expected a bound >= 0 and <= 1e+06 rad/s (SI, joint side)");
  o.V_m = GivenBound{1e-3, "--vm"};
  CHECK(o.IsValid(&why));
  try {
    (void)run_tune_job(setup, o);
    FAIL("no InputError");
  } catch (const InputError& e) {
    CHECK_THAT(std::string(e.what()), Catch::StartsWith("--vm 0.001: expected V_m >="));
  }
  o.V_m = GivenBound{9.0, "--vm"};
  o.l_d = GivenBound{0.5, "--ld"};
  const TuneJobResult r = run_tune_job(setup, o);
  CHECK(r.bounds.V_m.raw == 9.0);
  CHECK(r.bounds.V_m.source == "given");
  CHECK(r.summary.l_d_source == "given");
  CHECK(r.summary.best_result.l_d_used == 0.5);
  CHECK(r.bounds.l_d->value == 0.5);
}

TEST_CASE("fit -> tune -> certify on a log with a payload the model does not know exits 0 at each step",
          "[effective_law][cli][fit][tune]") {
  test::TempDir dir;
  const std::string problem = data_path("problems/paper-case1.yaml");
  // The log: the shipped set on the payload_30g plant (30 g the model does not have).
  test::CliResult r = test::run_cli({"simulate", problem, "--gains", data_path("configs/tuned-paper-case1.yaml"),
                                     "--scenario", "payload_30g", "--out", dir.file("run")});
  REQUIRE(r.exit_code == 0);
  const std::string bounds = dir.file("bounds.yaml");
  r = test::run_cli({"fit", dir.file("run") + "/trace.csv", "--problem", problem, "--out", bounds});
  REQUIRE(r.exit_code == 0);
  // A short tune from the shipped set on the plants the log speaks for (nominal and the payload).
  std::string cfg = test::read_text(data_path("configs/tune-default.yaml"));
  const auto replace = [&](const std::string& from, const std::string& to) {
    const auto at = cfg.find(from);
    REQUIRE(at != std::string::npos);
    cfg.replace(at, from.size(), to);
  };
  replace("start: paper-npdsmc.yaml", "start: " + data_path("configs/tuned-paper-case1.yaml"));
  replace("boundary_layer: 1.0", "boundary_layer: 7.5408052710005533");
  replace("scenarios: []", "scenarios: [nominal, payload_30g]");
  replace("global: lhs", "global: none");
  replace("budget: 4000", "budget: 30");
  const std::string config = dir.write("tune.yaml", cfg), tuned = dir.file("tuned.yaml");
  // A V_m below the reference's own peak speed is refused before any search, in one line with the values.
  const ProblemSetup setup(load_problem(problem));
  const double peak =
      estimate_bounds(setup.model, setup.trajectory, BoundsOptions{}, setup.problem.joint_box).max_qdot_d;
  r = test::run_cli({"tune", problem, "--config", config, "--bounds", bounds, "--vm", "1", "--out", tuned, "--quiet"});
  CHECK(r.exit_code == 2);
  CHECK(r.err == fmt::format("deltatune: --vm 1: expected V_m >= {:.6g} rad/s, the peak joint speed ||qdot_d|| of the "
                             "reference (Assumption 1 must hold along it), and <= 1e+06 rad/s\n",
                             peak));
  CHECK_THAT(r.out, !Catch::Contains("evaluations"));
  // The log's own peak speed, unfiltered (the trace's dq1..dq3 columns).
  double log_peak = 0;
  {
    std::istringstream in(test::read_text(dir.file("run") + "/trace.csv"));
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<double> v;
      std::istringstream row(line);
      for (std::string cell; std::getline(row, cell, ',');) v.push_back(std::stod(cell));
      REQUIRE(v.size() == 28);
      log_peak = std::max(log_peak, Vec3(v[16], v[17], v[18]).norm());
    }
  }
  const BoundsFile fitted = load_bounds(bounds);
  CHECK(fitted.get("V_m")->value >= peak);  // fit's V_m covers the reference's own peak
  CHECK(fitted.get("V_m")->value >= 1.2 * log_peak * (1 - 1e-12));  // and the log's own unfiltered peak, by --safety
  // The fitted bounds alone (V_m and l_d with fit's --safety margin): tune and certify take them as they come.
  std::vector<std::string> tune = {"tune", problem, "--config", config, "--bounds", bounds, "--out", tuned, "--quiet"};
  r = test::run_cli(tune);
  INFO(r.out << r.err);
  CHECK(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("Effective law along 2 run(s) (nominal, payload_30g;"));
  // (15)-(17) and the margins with the fitted bounds. (--simulate would also run the problem's friction and
  // disturbance scenarios, whose ||d|| the payload log never saw: Assumption 2 fails there, as it should.)
  r = test::run_cli({"certify", problem, "--gains", tuned, "--bounds", bounds});
  INFO(r.out << r.err);
  CHECK(r.exit_code == 0);
}
