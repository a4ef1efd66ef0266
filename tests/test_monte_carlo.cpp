// Monte Carlo scenarios: the generator (determinism, independence of count, sample moments against the
// distributions' own), the problem file's block (bad keys exit 2 naming them), the quantile aggregation, the
// Wilson interval, and certify --simulate's share of sampled plants meeting the spec.

#include <deltatune/sim/sample_statistics.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/monte_carlo.hpp>
#include <deltatune/tune/tuner.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using namespace deltatune::test;
using Catch::Matchers::Contains;
using json = nlohmann::json;

namespace {

const std::string kMc = "problems/paper-case1-monte-carlo.yaml";

// Sample mean and standard deviation.
std::pair<double, double> moments(const std::vector<double>& v) {
  const double n = static_cast<double>(v.size());
  const double m = std::accumulate(v.begin(), v.end(), 0.0) / n;
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return {m, std::sqrt(s / (n - 1))};
}

}  // namespace

TEST_CASE("the same seed gives the same sampled plants, and plant i does not depend on the count", "[monte_carlo]") {
  const Problem a = load_problem(data_path(kMc));
  const Problem b = load_problem(data_path(kMc));
  REQUIRE(a.scenarios.size() == 1001);
  CHECK(a.scenarios[0].name == "nominal");
  CHECK_FALSE(a.scenarios[0].sampled);
  CHECK(a.scenarios[1].name == "mc0001");
  CHECK(a.scenarios[1000].name == "mc1000");
  for (std::size_t i = 1; i < a.scenarios.size(); ++i) {
    CHECK(a.scenarios[i].sampled);
    CHECK(a.scenarios[i].plant.payload == b.scenarios[i].plant.payload);
    CHECK(a.scenarios[i].plant.viscous == b.scenarios[i].plant.viscous);
  }
  MonteCarloSpec small = a.monte_carlo;
  small.count = 10;
  const std::vector<Scenario> first = small.scenarios(a.plant);
  for (int i = 0; i < 10; ++i) {
    CHECK(first[static_cast<std::size_t>(i)].plant.initial_error ==
          a.scenarios[static_cast<std::size_t>(i) + 1].plant.initial_error);
    CHECK(first[static_cast<std::size_t>(i)].plant.disturbance.phase ==
          a.scenarios[static_cast<std::size_t>(i) + 1].plant.disturbance.phase);
  }
  MonteCarloSpec other = a.monte_carlo;
  other.seed = 2;
  CHECK(other.scenario(a.plant, 0).plant.payload != a.scenarios[1].plant.payload);
}

TEST_CASE("sample moments of each distribution match its parameters within sampling error", "[monte_carlo]") {
  constexpr int n = 20000;
  std::mt19937_64 rng = scenario_rng(3, 0);
  auto check = [&](const Distribution& d, double mean, double sd) {
    std::vector<double> v(n);
    for (double& x : v) x = d.draw(rng);
    const auto [m, s] = moments(v);
    INFO("expected mean " << mean << " sd " << sd << ", sample " << m << " " << s);
    // 5 standard errors: the mean's is sd / sqrt(n), the sd's about sd / sqrt(2 n) (normal-like shapes).
    CHECK(std::abs(m - mean) < 5 * sd / std::sqrt(n));
    CHECK(std::abs(s - sd) < 5 * sd / std::sqrt(2.0 * n) + 1e-12);
    CHECK(d.mean() == Approx(mean).margin(1e-12));
    CHECK(d.stddev() == Approx(sd).margin(1e-12));
    CHECK(*std::min_element(v.begin(), v.end()) >= d.min_value());
    CHECK(*std::max_element(v.begin(), v.end()) <= d.max_value());
  };
  Distribution u;
  u.a = 0.5, u.b = 2.0;
  check(u, 1.25, 1.5 / std::sqrt(12.0));
  Distribution g;
  g.kind = DistributionKind::normal;
  g.a = 1.0, g.b = 0.05;
  check(g, 1.0, 0.05);
  // Truncated to [mean - sd, mean + 2 sd]: alpha = -1, beta = 2, Z = Phi(2) - Phi(-1) (closed form of the moments).
  Distribution t = g;
  t.truncate = std::make_pair(0.95, 1.10);
  const double pa = std::exp(-0.5) / std::sqrt(2 * M_PI), pb = std::exp(-2.0) / std::sqrt(2 * M_PI);
  const double Z = 0.5 * std::erfc(-2.0 / std::sqrt(2.0)) - 0.5 * std::erfc(1.0 / std::sqrt(2.0));
  const double tm = 1.0 + 0.05 * (pa - pb) / Z;
  const double tv = 0.05 * 0.05 * (1 + (-1.0 * pa - 2.0 * pb) / Z - std::pow((pa - pb) / Z, 2));
  check(t, tm, std::sqrt(tv));
  Distribution c;
  c.kind = DistributionKind::choice;
  c.choices = {1, 2};
  c.weights = {9, 1};
  check(c, 1.1, 0.3);  // Bernoulli(0.1) + 1
}

TEST_CASE("a bad monte_carlo key exits 2 naming it, and nothing is written", "[monte_carlo][cli]") {
  const std::string text = read_text(data_path(kMc));
  struct Case {
    const char* what;
    std::string from, to, key;
  };
  const std::vector<Case> cases = {
      {"unknown key", "  payload: {uniform:", "  paylod: {uniform:", "monte_carlo.paylod"},
      {"unknown distribution", "payload: {uniform: [0.0, 0.05]}", "payload: {beta: [0.0, 0.05]}",
       "monte_carlo.payload.beta"},
      {"two distributions", "payload: {uniform: [0.0, 0.05]}", "payload: {uniform: [0.0, 0.05], choice: [0]}",
       "monte_carlo.payload"},
      {"untruncated normal for a mass", "payload: {uniform: [0.0, 0.05]}", "payload: {normal: [0.02, 0.01]}",
       "monte_carlo.payload"},
      {"reversed uniform", "payload: {uniform: [0.0, 0.05]}", "payload: {uniform: [0.05, 0.0]}",
       "monte_carlo.payload.uniform"},
      {"tiny truncation window", "truncate: [0.85, 1.15]}  # [-] 5 %", "truncate: [1.4, 1.5]}  # [-] 5 %",
       "monte_carlo.plate_mass_scale.truncate"},
      {"zero sd", "normal: [1.0, 0.05], truncate: [0.85, 1.15]}  # [-] 5 %",
       "normal: [1.0, 0.0], truncate: [0.85, 1.15]}  # [-] 5 %", "monte_carlo.plate_mass_scale.normal"},
      {"uniform for an integer key", "delay_steps: {choice: [1, 2], weights: [9, 1]}", "delay_steps: {uniform: [1, 2]}",
       "monte_carlo.delay_steps"},
      {"fractional delay", "delay_steps: {choice: [1, 2], weights: [9, 1]}", "delay_steps: {choice: [1, 2.5]}",
       "monte_carlo.delay_steps.choice[1]"},
      {"wrong weight count", "weights: [9, 1]}", "weights: [9]}", "monte_carlo.delay_steps.weights"},
      {"zero weight", "weights: [9, 1]}", "weights: [9, 0]}", "monte_carlo.delay_steps.weights[1]"},
      {"count zero", "  count: 1000", "  count: 0", "monte_carlo.count"},
      {"count too large", "  count: 1000", "  count: 100001", "monte_carlo.count"},
      {"disturbance kind", "    kind: sine", "    kind: chirp", "monte_carlo.disturbance.kind"},
      {"zero frequency", "frequency: {uniform: [0.5, 10.0]}", "frequency: {uniform: [0.0, 10.0]}",
       "monte_carlo.disturbance.frequency"},
  };
  TempDir dir;
  for (const auto& c : cases) {
    SECTION(c.what) {
      // A copy beside the one it includes the robot from.
      const std::string problem = dir.write(
          "broken.yaml",
          replace_once(replace_once(text, "from: paper-case1.yaml", "from: " + data_path("problems/paper-case1.yaml")),
                       c.from, c.to));
      const std::string out = dir.file("c.json");
      const CliResult r =
          run_cli({"certify", problem, "--gains", data_path("configs/tuned-paper-case1.yaml"), "--out", out});
      INFO(r.describe());
      CHECK(r.exit_code == 2);
      CHECK(r.err_lines() == 1);
      CHECK_THAT(r.err, Contains(problem) && Contains(c.key));
      CHECK(dir.entries().size() == 1);
    }
  }
}

TEST_CASE("the quantile aggregation is the value of rank ceil(q n)", "[monte_carlo][tune]") {
  std::vector<double> v(100);
  for (int i = 0; i < 100; ++i) v[static_cast<std::size_t>(i)] = 100.0 - i;  // 100 down to 1, unsorted order
  TuneConfig cfg;
  cfg.aggregation = Aggregation::quantile;
  cfg.quantile = 0.99;
  CHECK(aggregate_scenarios(v, cfg) == 99.0);
  cfg.quantile = 0.5;
  CHECK(aggregate_scenarios(v, cfg) == 50.0);
  cfg.quantile = 1.0;
  CHECK(aggregate_scenarios(v, cfg) == 100.0);
  cfg.quantile = 0.001;
  CHECK(aggregate_scenarios(v, cfg) == 1.0);
  cfg.aggregation = Aggregation::cvar;
  cfg.cvar_fraction = 0.02;
  CHECK(aggregate_scenarios(v, cfg) == Approx(99.5));
}

TEST_CASE("Wilson's score interval matches the published values", "[monte_carlo]") {
  // 97 successes in 100 trials: (0.9155, 0.9897) at 95 % (Newcombe 1998, Table I's method 3 reproduced).
  const auto [lo, hi] = wilson_interval(97, 100);
  CHECK(lo == Approx(0.91548).margin(1e-5));
  CHECK(hi == Approx(0.98975).margin(1e-5));
  const auto [lo0, hi0] = wilson_interval(0, 10);
  CHECK(lo0 == 0.0);
  CHECK(hi0 == Approx(0.27753).margin(1e-5));
  const auto [lo1, hi1] = wilson_interval(10, 10);
  CHECK(lo1 == Approx(0.72247).margin(1e-5));
  CHECK(hi1 == Approx(1.0));
}

TEST_CASE("certify --simulate reports the share of sampled plants meeting the spec, counted independently",
          "[monte_carlo][cli]") {
  TempDir dir;
  // 40 plants keep the test quick.
  std::string text = read_text(data_path(kMc));
  text = replace_once(text, "from: paper-case1.yaml", "from: " + data_path("problems/paper-case1.yaml"));
  text = replace_once(text, "  count: 1000", "  count: 40");
  text = replace_once(text, "rmse: 0.001 ", "rmse: 0.0008 ");  // a bound some plants miss
  const std::string problem = dir.write("mc.yaml", text);
  const std::string gains = data_path("configs/tuned-paper-case1.yaml");
  const CliResult r = run_cli({"certify", problem, "--gains", gains, "--simulate", "--json"});
  INFO(r.describe());
  const json j = json::parse(r.out);
  const json& s = j["sampled_plants"];
  REQUIRE(s["runs"].size() == 40);
  // Independent count: simulate each sampled plant here and apply the spec's clauses.
  const ProblemSetup setup(load_problem(problem));
  const GainsFile gf = load_gains(gains, setup.problem.robot.gear_ratio);
  SimOptions o = setup.problem.sim;
  o.settle_time = setup.problem.spec.settle_time;
  std::size_t meeting = 0;
  for (const Scenario& sc : setup.problem.scenarios) {
    if (!sc.sampled) continue;
    const SimResult run = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gf.si, sc, o);
    bool ok = run.status == SimStatus::ok && run.metrics.rmse <= 0.0008 && run.metrics.max_settled_error <= 0.002 &&
              run.metrics.saturated_fraction <= 0.01;
    meeting += ok ? 1 : 0;
  }
  CHECK(s["meeting"].get<std::size_t>() == meeting);
  CHECK(meeting > 0);
  CHECK(meeting < 40);
  const auto [lo, hi] = wilson_interval(meeting, 40);
  CHECK(s["wilson_95"][0].get<double>() == Approx(lo));
  CHECK(s["wilson_95"][1].get<double>() == Approx(hi));
  // The console summarises the sampled plants in one line instead of listing 40.
  const CliResult c = run_cli({"certify", problem, "--gains", gains, "--simulate"});
  CHECK_THAT(c.out, Contains(fmt::format("{} of 40 meet the problem's spec", meeting)));
  CHECK_THAT(c.out, !Contains("mc0007 "));
  // falsify reports the same share beside its search.
  const CliResult f = run_cli({"falsify", problem, "--gains", gains, "--budget", "20", "--json"});
  INFO(f.describe());
  const json fj = json::parse(f.out);
  CHECK(fj["sampled_plants"]["meeting"].get<std::size_t>() == meeting);
}
