// Falsification: the uncertainty set's mapping, the spec's robustness, the simulator's new plant keys, the search
// (known answers from sweeps, the fragile zero-delay gains, optimiser against random sampling, determinism), the
// worst case written as a scenario, `falsify` on bad input, and counterexample-guided tuning.

#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <string>
#include <thread>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using namespace deltatune::test;
using Catch::Matchers::Contains;
using json = nlohmann::json;

namespace {

const std::string kCase1 = "problems/paper-case1.yaml";
const std::string kTuned = "configs/tuned-paper-case1.yaml";
const std::string kZeroDelay = "tests/data/tuned-paper-case1-zero-delay.yaml";

UncertainDimension range_dim(UncertainParam p, const char* name, double lo, double hi) {
  UncertainDimension d{p, name, "", lo, hi, {}};
  return d;
}

FalsifyTarget target_for(const ProblemSetup& setup, const std::string& gains_rel) {
  const GainsFile gf = load_gains(data_path(gains_rel), setup.problem.robot.gear_ratio);
  FalsifyTarget t;
  t.setup = &setup;
  t.controller = gf.controller.value_or(ControllerType::npdsmc);
  t.gains = gf.si;
  t.feedforward = gf.feedforward;
  t.base = setup.problem.plant;
  return t;
}

}  // namespace

TEST_CASE("an uncertain dimension maps the unit cube onto its range, integers and sets in equal bins", "[falsify]") {
  const UncertainDimension c = range_dim(UncertainParam::payload, "payload", 0.1, 0.5);
  CHECK(c.value_at(0.0) == Approx(0.1));
  CHECK(c.value_at(1.0) == Approx(0.5));
  CHECK(c.value_at(0.25) == Approx(0.2));
  CHECK(c.value_at(-3.0) == Approx(0.1));  // clamped
  CHECK(c.coordinate_of(0.3) == Approx(0.5));

  const UncertainDimension n = range_dim(UncertainParam::delay_steps, "delay_steps", 1, 3);
  REQUIRE(n.count() == 3);
  // Three bins of width 1/3: [0, 1/3) -> 1, [1/3, 2/3) -> 2, [2/3, 1] -> 3.
  CHECK(n.value_at(0.0) == 1);
  CHECK(n.value_at(0.33) == 1);
  CHECK(n.value_at(0.34) == 2);
  CHECK(n.value_at(0.66) == 2);
  CHECK(n.value_at(0.67) == 3);
  CHECK(n.value_at(1.0) == 3);
  UncertainDimension s{UncertainParam::encoder_counts, "encoder_counts", "", 0, 0, {0, 1024, 4096}};
  for (int i = 0; i < s.count(); ++i) CHECK(s.value_at(s.coordinate_of(s.value_of(i))) == s.value_of(i));  // round trip
}

TEST_CASE("a point of the set becomes the plant it names, and a disturbance family acts only when chosen",
          "[falsify]") {
  UncertaintySet set;
  set.dims = {
      range_dim(UncertainParam::payload, "payload", 0, 1),
      range_dim(UncertainParam::viscous, "viscous", 0, 1),
      range_dim(UncertainParam::delay_steps, "delay_steps", 0, 4),
      UncertainDimension{UncertainParam::disturbance_family,
                         "disturbance",
                         "",
                         0,
                         0,
                         {static_cast<double>(DisturbanceKind::sine), static_cast<double>(DisturbanceKind::noise)}},
      range_dim(UncertainParam::sine_amplitude, "disturbance.sine.amplitude", 0, 1),
      range_dim(UncertainParam::sine_phase, "disturbance.sine.phase", 0, 6),
      range_dim(UncertainParam::noise_amplitude, "disturbance.noise.amplitude", 0, 1),
      range_dim(UncertainParam::initial_error_2, "initial_error[2]", -0.1, 0.1)};
  PlantSpec base;
  base.loop.torque_limit = 2.5;
  const std::vector<double> sine{0.2, 0.03, 3, static_cast<double>(DisturbanceKind::sine), 0.4, 1.5, 0.7, -0.01};
  const PlantSpec p = set.plant_at(base, sine, 99);
  CHECK(p.payload == 0.2);
  CHECK(p.viscous == Vec3::Constant(0.03));
  CHECK(p.loop.delay_steps == 3);
  CHECK(p.disturbance.kind == DisturbanceKind::sine);
  CHECK(p.disturbance.amplitude == Vec3::Constant(0.4));
  CHECK(p.disturbance.phase == 1.5);
  CHECK(p.initial_error == Vec3(0, -0.01, 0));
  CHECK(p.loop.torque_limit == 2.5);  // not in the set: the base's
  CHECK(set.acts(4, sine));
  CHECK_FALSE(set.acts(6, sine));  // the noise amplitude does not act when the sine is chosen
  std::vector<double> noise = sine;
  noise[3] = static_cast<double>(DisturbanceKind::noise);
  const PlantSpec q = set.plant_at(base, noise, 99);
  CHECK(q.disturbance.kind == DisturbanceKind::noise);
  CHECK(q.disturbance.amplitude == Vec3::Constant(0.7));
  CHECK(q.disturbance.seed == 99u);
  CHECK_THROWS_AS(set.plant_at(base, {0.1}, 1), std::invalid_argument);
}

TEST_CASE("the spec's robustness is (bound - value) / bound per clause and a run that stops is below -1", "[falsify]") {
  Spec spec;
  spec.rmse = 2e-3;
  spec.max_error = 4e-3;
  spec.max_saturated_fraction = 0.1;
  spec.l_d = 1.0;
  SimResult run;
  run.metrics.rmse = 1e-3;
  run.metrics.max_settled_error = 5e-3;
  run.metrics.saturated_fraction = 0.0;
  run.metrics.max_d_norm = 0.25;
  run.end_time = 1.0;
  const std::vector<ClauseValue> c = evaluate_spec(spec, run, 1.0);
  REQUIRE(c.size() == 5);
  CHECK(c[0].name == "max_error");
  CHECK(c[0].rho == Approx(-0.25));
  CHECK(c[1].rho == Approx(0.5));
  CHECK(c[2].rho == Approx(1.0));
  CHECK(c[3].rho == Approx(0.75));
  CHECK(c[4].name == "completes");
  std::string binding;
  CHECK(robustness(c, &binding) == Approx(-0.25));
  CHECK(binding == "max_error");
  run.status = SimStatus::diverged;
  run.end_time = 0.25;
  const std::vector<ClauseValue> d = evaluate_spec(spec, run, 1.0);
  CHECK(robustness(d, &binding) == Approx(-1.75));  // -1 - (1 - 0.25)
  CHECK(binding == "completes");
}

TEST_CASE("the simulator starts at q_d(0) + initial_error and counts max_settled_error from settle_time",
          "[falsify][sim]") {
  const ProblemSetup setup(load_problem(data_path(kCase1)));
  const GainsFile gf = load_gains(data_path(kTuned), setup.problem.robot.gear_ratio);
  Scenario sc = setup.problem.scenarios.front();
  sc.plant.initial_error = Vec3(0.02, -0.01, 0.005);
  SimOptions o = setup.problem.sim;
  o.record_trace = true;
  o.settle_time = 0.1;
  const SimResult r = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gf.si, sc, o);
  REQUIRE(r.status == SimStatus::ok);
  const Trace& tr = *r.trace;
  CHECK(compare_matrices(tr.q.front() - tr.q_d.front(), sc.plant.initial_error, 1e-15).ok);
  CHECK(tr.qdot.front() == Vec3::Zero());
  // Independent maxima from the trace.
  double all = 0, settled = 0;
  for (std::size_t k = 0; k < tr.t.size(); ++k) {
    const double e = (tr.x[k] - tr.x_d[k]).norm();
    all = std::max(all, e);
    if (tr.t[k] >= 0.1) settled = std::max(settled, e);
  }
  CHECK(r.metrics.max_error == Approx(all).epsilon(1e-12));
  CHECK(r.metrics.max_settled_error == Approx(settled).epsilon(1e-12));
  CHECK(settled < all);  // the initial error's transient is before 0.1 s
}

TEST_CASE("a sine disturbance with phase pi is the same run as the negated amplitude", "[falsify][sim]") {
  const ProblemSetup setup(load_problem(data_path(kCase1)));
  const GainsFile gf = load_gains(data_path(kTuned), setup.problem.robot.gear_ratio);
  Scenario a = setup.problem.scenarios.front(), b = a;
  a.plant.disturbance.kind = b.plant.disturbance.kind = DisturbanceKind::sine;
  a.plant.disturbance.frequency = b.plant.disturbance.frequency = 3.0;
  a.plant.disturbance.amplitude = Vec3::Constant(0.3);
  a.plant.disturbance.phase = M_PI;
  b.plant.disturbance.amplitude = Vec3::Constant(-0.3);
  const SimResult ra = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gf.si, a, setup.problem.sim);
  const SimResult rb = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gf.si, b, setup.problem.sim);
  CHECK(ra.metrics.rmse == Approx(rb.metrics.rmse).epsilon(1e-9));
  Scenario c = b;
  c.plant.disturbance.amplitude = Vec3::Constant(0.3);  // phase 0, positive: a different run
  const SimResult rc = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gf.si, c, setup.problem.sim);
  CHECK(std::abs(rc.metrics.rmse - ra.metrics.rmse) > 1e-6 * ra.metrics.rmse);
}

TEST_CASE("falsify finds the one violating payload region a sweep predicts", "[falsify]") {
  const ProblemSetup setup(load_problem(data_path(kCase1)));
  FalsifyTarget t = target_for(setup, kTuned);
  t.set.dims = {range_dim(UncertainParam::payload, "payload", 0.0, 0.4)};
  // The bound: the max error at 0.25 kg. A sweep shows the error grows with the payload, so exactly the payloads
  // above the threshold (near 0.25 kg) violate it.
  t.spec.max_error = 1.0;  // placeholder for the sweep
  const double bound = evaluate_point(t, {0.25}, 1).run.metrics.max_settled_error;
  t.spec.max_error = bound;
  double previous = -1, threshold = -1;
  for (int i = 0; i <= 40; ++i) {
    const double p = 0.01 * i;
    const FalsifyCase c = evaluate_point(t, {p}, 1);
    INFO("payload " << p);
    CHECK(c.run.metrics.max_settled_error >= previous);  // monotonic: one violating region
    previous = c.run.metrics.max_settled_error;
    if (c.rho < 0 && threshold < 0) threshold = p;
  }
  REQUIRE(threshold > 0.2);
  REQUIRE(threshold < 0.3);
  FalsifyOptions o;
  o.budget = 60;
  const FalsifyResult r = falsify(t, o);
  CHECK(r.counterexample());
  CHECK(r.worst.values[0] >= threshold - 0.01);
  CHECK(r.evaluations <= 60);
}

TEST_CASE(
    "the zero-delay gains are falsified by a delay of 0 to 2 periods while the robust shipped gains survive their own "
    "set",
    "[falsify]") {
  const ProblemSetup setup(load_problem(data_path(kCase1)));
  FalsifyOptions o;
  o.budget = 100;
  Spec spec;
  spec.rmse = 1e-3;
  {
    FalsifyTarget t = target_for(setup, kZeroDelay);
    t.base.loop.delay_steps = 0;
    t.set.dims = {range_dim(UncertainParam::delay_steps, "delay_steps", 0, 2)};
    t.spec = spec;
    const FalsifyResult r = falsify(t, o);
    CHECK(r.counterexample());
    CHECK(r.worst.plant.loop.delay_steps >= 1);
  }
  {
    // The shipped gains were tuned on the computation delay, one more period and a 30 g payload.
    FalsifyTarget t = target_for(setup, kTuned);
    t.set.dims = {range_dim(UncertainParam::delay_steps, "delay_steps", 1, 2),
                  range_dim(UncertainParam::payload, "payload", 0, 0.03)};
    t.spec = spec;
    const FalsifyResult r = falsify(t, o);
    CHECK_FALSE(r.counterexample());
    CHECK(r.worst.rho > 0.1);
  }
}

TEST_CASE("on the shipped set the optimiser reaches a lower rho than random sampling at the same budget", "[falsify]") {
  const ProblemSetup setup(load_problem(data_path(kCase1)));
  FalsifyTarget t = target_for(setup, kTuned);
  t.set = setup.problem.uncertainty;
  t.spec = setup.problem.spec;
  REQUIRE(t.set.dims.size() == 19);
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    FalsifyOptions o;
    o.budget = 500;
    o.seed = seed;
    const FalsifyResult opt = falsify(t, o);
    o.method = FalsifyMethod::random;
    const FalsifyResult rnd = falsify(t, o);
    INFO("seed " << seed << ": optimiser " << opt.worst.rho << ", random " << rnd.worst.rho);
    CHECK(opt.evaluations == 500);
    CHECK(rnd.evaluations == 500);
    CHECK(opt.worst.rho < rnd.worst.rho - 0.05);
  }
}

TEST_CASE("the same seed gives the same worst case for any thread count", "[falsify]") {
  const ProblemSetup setup(load_problem(data_path(kCase1)));
  FalsifyTarget t = target_for(setup, kTuned);
  t.set = setup.problem.uncertainty;
  t.spec = setup.problem.spec;
  for (FalsifyMethod m : {FalsifyMethod::optimiser, FalsifyMethod::random}) {
    FalsifyOptions o;
    o.budget = 150;
    o.seed = 7;
    o.method = m;
    const FalsifyResult a = falsify(t, o);
    o.threads = 2;
    const FalsifyResult b = falsify(t, o);
    CHECK(a.worst.rho == b.worst.rho);
    CHECK(a.worst.values == b.worst.values);
    o.seed = 8;
    const FalsifyResult c = falsify(t, o);
    CHECK(c.worst.values != a.worst.values);
  }
}

TEST_CASE("falsify --out writes the worst case as a scenario that reproduces it exactly", "[falsify][cli]") {
  TempDir dir;
  const std::string out = dir.file("worst.yaml");
  const CliResult r = run_cli({"falsify", data_path(kCase1), "--gains", data_path(kTuned), "--budget", "120", "--seed",
                               "3", "--out", out, "--json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 1);  // the shipped set and spec falsify the shipped gains (README)
  const json j = json::parse(r.out);
  const double rho = j["result"]["worst_rho"];
  CHECK(rho < 0);
  CHECK(j["result"]["seed"] == 3);
  // Paste it into the problem (the last key there is spec:, so the scenarios list follows on its own).
  const std::string text = read_text(out);
  CHECK_THAT(text, Contains("--seed 3"));
  std::string problem = read_text(data_path(kCase1));
  const auto cut = problem.find("\nscenarios:");
  REQUIRE(cut != std::string::npos);
  const auto next = problem.find("\n\n", cut + 1);
  problem = problem.substr(0, cut + 1) + problem.substr(next + 2) + text.substr(text.find("\nscenarios:"));
  const std::string pasted = dir.write("pasted.yaml", problem);
  const ProblemSetup setup(load_problem(pasted));
  REQUIRE(setup.problem.scenarios.size() == 1);
  const GainsFile gf = load_gains(data_path(kTuned), setup.problem.robot.gear_ratio);
  SimOptions o = setup.problem.sim;
  o.settle_time = setup.problem.spec.settle_time;
  const SimResult run =
      simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gf.si, setup.problem.scenarios[0], o);
  CHECK(robustness(evaluate_spec(setup.problem.spec, run, setup.trajectory.duration())) == rho);
}

TEST_CASE("falsify rejects a bad uncertainty or spec key with exit code 2 naming it, and writes nothing",
          "[falsify][cli]") {
  const std::string text = read_text(data_path(kCase1));
  struct Case {
    const char* what;
    std::string from, to, key;
  };
  const std::vector<Case> cases = {
      {"reversed range", "payload: [0.0, 0.05]", "payload: [0.05, 0.0]", "uncertainty.payload"},
      {"unknown key", "  payload: [0.0, 0.05]", "  paylod: [0.0, 0.05]", "uncertainty.paylod"},
      {"not a range", "payload: [0.0, 0.05]", "payload: 0.05", "uncertainty.payload"},
      {"negative mass", "payload: [0.0, 0.05]", "payload: [-0.1, 0.05]", "uncertainty.payload"},
      {"fractional delay", "delay_steps: [1, 2] ", "delay_steps: [1, 2.5] ", "uncertainty.delay_steps"},
      {"delay too long", "delay_steps: [1, 2] ", "delay_steps: [1, 16] ", "uncertainty.delay_steps"},
      {"repeated count", "encoder_counts: [0, 4096]", "encoder_counts: [4096, 4096]", "uncertainty.encoder_counts[1]"},
      {"zero frequency", "frequency: [0.5, 10.0]", "frequency: [0.0, 10.0]", "uncertainty.disturbance.sine.frequency"},
      {"unknown family", "    step: {amplitude", "    stair: {amplitude", "uncertainty.disturbance.stair"},
      {"initial error too big", "initial_error: [-0.005, 0.005]", "initial_error: [-0.005, 0.9]",
       "uncertainty.initial_error"},
      {"zero bound", "rmse: 0.001 ", "rmse: 0 ", "spec.rmse"},
      {"fraction above 1", "max_saturated_fraction: 0.01", "max_saturated_fraction: 2", "spec.max_saturated_fraction"},
      {"settle after the end", "settle_time: 0.1 ", "settle_time: 9.0 ", "spec.settle_time"},
      {"unknown spec key", "  rmse: 0.001 ", "  rmse_max: 0.001 ", "spec.rmse_max"},
  };
  TempDir dir;
  for (const auto& c : cases) {
    SECTION(c.what) {
      const std::string problem = dir.write("broken.yaml", replace_once(text, c.from, c.to));
      const std::string out = dir.file("worst.yaml");
      const CliResult r = run_cli({"falsify", problem, "--gains", data_path(kTuned), "--out", out});
      INFO(r.describe());
      CHECK(r.exit_code == 2);
      CHECK(r.err_lines() == 1);
      CHECK_THAT(r.err, Contains(problem) && Contains(c.key));
      CHECK(r.out.empty());
      CHECK(dir.entries().size() == 1);  // only the problem: nothing written
    }
  }
  SECTION("a problem without an uncertainty block") {
    const CliResult r =
        run_cli({"falsify", data_path("problems/paper-case1-literal.yaml"), "--gains", data_path(kTuned)});
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK_THAT(r.err, Contains("uncertainty"));
  }
  SECTION("tune --falsify-rounds on a problem without a set, or out of range") {
    const CliResult a = run_cli({"tune", data_path("problems/paper-case1-literal.yaml"), "--falsify-rounds", "2"});
    INFO(a.describe());
    CHECK(a.exit_code == 2);
    CHECK(a.err_lines() == 1);
    CHECK_THAT(a.err, Contains("uncertainty"));
    const CliResult b = run_cli({"tune", data_path(kCase1), "--falsify-rounds", "21"});
    CHECK(b.exit_code == 2);
    CHECK_THAT(b.err, Contains("--falsify-rounds 21"));
    const CliResult c = run_cli({"tune", data_path(kCase1), "--falsify-rounds", "1", "--falsify-budget", "0"});
    CHECK(c.exit_code == 2);
    CHECK_THAT(c.err, Contains("--falsify-budget 0"));
  }
  SECTION("options out of range") {
    for (const std::vector<std::string>& extra :
         {std::vector<std::string>{"--budget", "0"}, {"--threads", "0"}, {"--method", "grid"}}) {
      std::vector<std::string> args{"falsify", data_path(kCase1), "--gains", data_path(kTuned)};
      args.insert(args.end(), extra.begin(), extra.end());
      const CliResult r = run_cli(args);
      INFO(r.describe());
      CHECK(r.exit_code == 2);
      CHECK_THAT(r.err, Contains(extra[0]));
    }
  }
}

TEST_CASE("tune --falsify-rounds ends with gains that falsify no longer breaks", "[falsify][tune][cli]") {
  TempDir dir;
  const std::string problem = data_path("tests/data/falsify-delay.yaml"),
                    config = data_path("tests/data/tune-cegis.yaml");
  const std::string out = dir.file("gains.yaml");
  const CliResult r = run_cli({"tune", problem, "--config", config, "--falsify-rounds", "4", "--falsify-budget", "40",
                               "--out", out, "--json", "--report=" + dir.file("rep")});
  INFO(r.describe());
  const json j = json::parse(r.out);
  const json& rounds = j["falsify_rounds"];
  REQUIRE(rounds.size() >= 2);  // the first round's gains break at the larger delay: the problem needs a second
  CHECK(rounds[0]["worst_rho"].get<double>() < 0);
  CHECK(rounds[0]["added"] == "falsified_round1");
  CHECK(rounds.back()["worst_rho"].get<double>() > 0);
  CHECK(rounds.back()["added"] == "");
  CHECK(r.exit_code == 0);
  // The tune report keeps the rounds: one CSV row per round after the header.
  const std::string csv = read_text(dir.file("rep") + "/tune_falsify_rounds.csv");
  CHECK(static_cast<std::size_t>(std::count(csv.begin(), csv.end(), '\n')) == rounds.size() + 1);
  CHECK_THAT(csv, Contains("falsified_round1"));
  // Independent check: falsify itself on the written gains, with a larger budget and another seed.
  const CliResult f = run_cli({"falsify", problem, "--gains", out, "--budget", "60", "--seed", "5"});
  INFO(f.describe());
  CHECK(f.exit_code == 0);
  CHECK_THAT(f.out, Contains("No counterexample in 60 evaluations"));
  // And the first round's gains alone (no rounds) are falsified.
  const std::string first = dir.file("first.yaml");
  const CliResult t1 = run_cli({"tune", problem, "--config", config, "--out", first, "--quiet"});
  REQUIRE(t1.exit_code == 0);
  CHECK(run_cli({"falsify", problem, "--gains", first, "--budget", "60"}).exit_code == 1);
}

TEST_CASE("Ctrl-C (SIGINT) stops falsify and writes the worst case found so far", "[falsify][cli]") {
  TempDir tmp;
  const std::string out = tmp.file("worst.yaml");
  // Long enough for a few hundred evaluations (the shipped set is falsified within 120), far less than the budget.
  const CliResult r = run_cli(
      {"falsify", data_path(kCase1), "--gains", data_path(kTuned), "--budget", "1000000", "--out", out, "--quiet"}, "",
      nullptr, kInterruptWaitSeconds >= 20 ? 8 : 3);
  INFO(r.describe());
  CHECK(r.exit_code == 1);  // a counterexample was found before the interruption
  const std::string text = read_text(out);
  CHECK_THAT(text, Contains("(interrupted)"));
  CHECK_THAT(text, Contains("  - name: falsified_seed1"));
  for (const auto& e : std::filesystem::directory_iterator(tmp.path()))
    CHECK(e.path().filename().string().find(".tmp.") == std::string::npos);
}

TEST_CASE("falsify --report draws rho against evaluations for the optimiser and the random baseline",
          "[falsify][cli][report]") {
  TempDir dir;
  const std::string rep = dir.file("rep");
  const CliResult r =
      run_cli({"falsify", data_path(kCase1), "--gains", data_path(kTuned), "--budget", "80", "--report=" + rep});
  INFO(r.describe());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Contains("Random baseline (same budget and seed)"));
  const std::string csv = read_text(rep + "/falsify_rho.csv");
  CHECK_THAT(csv, Contains("evaluation,nlopt_rho,random_rho"));
  int rows = 0;
  for (char c : csv) rows += c == '\n';
  CHECK(rows == 81);  // the header and one row per evaluation
  const std::string md = read_text(rep + "/report.md");
  CHECK_THAT(md, Contains("COUNTEREXAMPLE") && Contains("falsify_error") && Contains("falsify_torque"));
  CHECK_THAT(read_text(rep + "/falsify_error.csv"), Contains("nominal_e_mm,worst_e_mm"));
}
