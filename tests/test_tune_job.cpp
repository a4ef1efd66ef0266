// The tune job (tune/tune_job.hpp) called from C++ without the command line, against the command line's own
// results: the shipped gains file of the default tune, and a CLI run with the same seed and budget.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/tune/tune_job.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/tune/tune_rounds.hpp>

#include <catch2/catch.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <stdexcept>
#include <variant>

#include "test_helpers.hpp"

using namespace deltatune;
using deltatune::test::data_path;

namespace {

TuneJobOptions default_job(const ProblemSetup& setup) {
  TuneJobOptions o;
  o.config_path = data_path("configs/tune-default.yaml");
  o.config = load_tune_config(o.config_path, setup.problem.robot.gear_ratio);
  return o;
}

}  // namespace

TEST_CASE("tune job: the default tune from C++ gives the shipped tuned gains bit for bit", "[tune][tune_job]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  TuneJobOptions o = default_job(setup);
  o.seed = 1;
  o.with_evidence = true;
  const TuneJobResult run = run_tune_job(setup, o);
  // configs/tuned-paper-case1.yaml is `deltatune tune problems/paper-case1.yaml` (seed 1, 1 thread): its note
  // records 3678 evaluations and termination converged, and its gains are written to round-trip precision.
  const GainsFile shipped = load_gains(data_path("configs/tuned-paper-case1.yaml"), setup.problem.robot.gear_ratio);
  CHECK(run.summary.feasible);
  CHECK(run.summary.evaluations == 3678);
  CHECK(run.summary.termination == TuneTermination::converged);
  for (int i = 0; i <= kPhiIndex; ++i) {
    INFO(tunable_name(i));
    CHECK(gain_value(run.summary.best, i) == gain_value(shipped.si, i));
  }
  CHECK(run.summary.best.switching == shipped.si.switching);
  CHECK(fmt::format("{:.4g}", run.summary.best_result.l_d_used) == "0.4157");
  CHECK(run.certificate.holds);
  CHECK(run.evidence.holds());
  // The re-check used the simulated l_d the constraints used.
  REQUIRE(run.bounds.l_d);
  CHECK(run.bounds.l_d->value == run.summary.best_result.l_d_used);
}

TEST_CASE("tune job: the same seed and budget give the command line's result", "[tune][tune_job][cli]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  TuneJobOptions o = default_job(setup);
  o.seed = 5;
  o.budget = 40;
  o.with_evidence = true;
  const TuneJobResult run = run_tune_job(setup, o);

  deltatune::test::TempDir tmp;
  const auto r = deltatune::test::run_cli({"tune", data_path("problems/paper-case1.yaml"), "--seed", "5", "--budget",
                                           "40", "--out", tmp.file("g.yaml"), "--quiet", "--json"});
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["evaluations"].get<long>() == run.summary.evaluations);
  CHECK(j["feasible"].get<bool>() == run.summary.feasible);
  CHECK(j["cost"].get<double>() == run.summary.best_result.cost);
  CHECK(j["start_cost"].get<double>() == run.summary.start_result.cost);
  CHECK(j["l_d"].get<double>() == run.summary.best_result.l_d_used);
  CHECK(j["certificate_holds"].get<bool>() == run.certificate.holds);
  CHECK(j["evidence_holds"].get<bool>() == run.evidence.holds());
  for (int i = 0; i < 12; ++i) {
    INFO(kGainNames[i]);
    CHECK(j["gains_si"][kGainNames[i]].get<double>() == gain_value(run.summary.best, i));
  }
  CHECK(j["gains_si"]["boundary_layer"].get<double>() == run.summary.best.phi);
}

TEST_CASE("tune job: overrides apply to a copy of the config, and IsValid names what is out of range",
          "[tune][tune_job]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  TuneJobOptions o = default_job(setup);
  std::string why;
  CHECK(o.IsValid(&why));

  o.config.margins.reset();  // margins off: a --pm switches them on with the default targets for the rest
  o.pm_deg = 50.0;
  o.controller = ControllerType::pdsmc;
  o.extra_scenarios = {"extra"};
  const TuneConfig c = o.effective_config();
  REQUIRE(c.margins);
  CHECK(c.margins->pm_deg == 50.0);
  CHECK(c.margins->gm_db == MarginTargets{}.gm_db);
  CHECK(c.controller == ControllerType::pdsmc);
  CHECK(!o.config.margins);  // the loaded config is untouched
  CHECK(c.scenarios == o.config.scenarios);  // the config lists none: every scenario of the problem, the extra too
  o.config.scenarios = {"nominal"};
  CHECK(o.effective_config().scenarios == std::vector<std::string>{"nominal", "extra"});

  o.pm_deg = -5.0;
  CHECK_FALSE(o.IsValid(&why));
  CHECK_THAT(why, Catch::StartsWith("margins.pm_deg"));
  CHECK_THROWS_AS(run_tune_job(setup, o), InputError);
  o.pm_deg.reset();
  o.threads = 0;
  CHECK_FALSE(o.IsValid(&why));
  CHECK_THAT(why, Catch::StartsWith("threads 0"));
  o.threads = 1;
  o.budget = kMaxTuneBudget + 1;
  CHECK_FALSE(o.IsValid(&why));
  CHECK_THAT(why, Catch::StartsWith("budget"));
}

TEST_CASE("tune job: a bounds file's V_m below the reference's peak speed is refused before the search",
          "[tune][tune_job]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  TuneJobOptions o = default_job(setup);
  BoundsFile bf;
  bf.path = "in-memory.yaml";
  bf.values["V_m"] = BoundValue{1e-3, BoundSource::given, ""};
  o.bounds_file = bf;
  o.budget = 1;
  try {
    (void)run_tune_job(setup, o);
    FAIL("no InputError");
  } catch (const InputError& e) {
    CHECK_THAT(std::string(e.what()), Catch::StartsWith("in-memory.yaml: bounds.V_m.value 0.001: expected V_m >="));
  }
}

TEST_CASE("tune rounds job: counterexample-guided rounds from C++ give the command line's rounds and gains",
          "[tune][tune_job][falsify][cli]") {
  const std::string problem = data_path("tests/data/falsify-delay.yaml");
  const std::string config = data_path("tests/data/tune-cegis.yaml");
  ProblemSetup setup(load_problem(problem));
  const std::size_t scenarios_before = setup.problem.scenarios.size();
  TuneRoundsOptions o;
  o.tune.config_path = config;
  o.tune.config = load_tune_config(config, setup.problem.robot.gear_ratio);
  o.rounds = 4;
  o.falsify_budget = 40;
  std::vector<int> seen;
  o.on_round = [&](const FalsifyRound& fr, const TuneJobResult&) { seen.push_back(fr.round); };
  const TuneRoundsResult res = run_tune_rounds(setup, o);

  deltatune::test::TempDir tmp;
  const auto r = deltatune::test::run_cli({"tune", problem, "--config", config, "--falsify-rounds", "4",
                                           "--falsify-budget", "40", "--out", tmp.file("g.yaml"), "--json"});
  INFO(r.describe());
  const auto j = nlohmann::json::parse(r.out);
  const auto& rounds = j["falsify_rounds"];
  REQUIRE(rounds.size() == res.rounds.size());
  REQUIRE(res.rounds.size() >= 2);  // the first round's gains break at the larger delay (test_falsify.cpp)
  CHECK(seen.size() == res.rounds.size());
  for (std::size_t k = 0; k < res.rounds.size(); ++k) {
    const FalsifyRound& fr = res.rounds[k];
    INFO("round " << fr.round);
    CHECK(rounds[k]["round"].get<int>() == fr.round);
    CHECK(rounds[k]["tune_evaluations"].get<long>() == fr.tune_evaluations);
    CHECK(rounds[k]["falsify_evaluations"].get<long>() == fr.falsify_evaluations);
    CHECK(rounds[k]["nominal_rmse"].get<double>() == fr.nominal_rmse);
    CHECK(rounds[k]["worst_rho"].get<double>() == fr.worst_rho);
    CHECK(rounds[k]["added"].get<std::string>() == fr.added);
    CHECK(rounds[k]["point"].get<std::string>() == fr.point);
    CHECK(fr.counterexample == (fr.worst_rho < 0));
  }
  CHECK(res.rounds.front().added == "falsified_round1");
  CHECK(!res.falsified);
  // One scenario added to the problem per round that added one.
  CHECK(setup.problem.scenarios.size() == scenarios_before + res.rounds.size() - 1);
  for (int i = 0; i < 12; ++i) {
    INFO(kGainNames[i]);
    CHECK(j["gains_si"][kGainNames[i]].get<double>() == gain_value(res.last.summary.best, i));
  }
}

namespace {

const report::Figure* find_figure(const report::Document& doc, const std::string& name) {
  for (const auto& sec : doc.sections)
    for (const auto& b : sec.blocks)
      if (const auto* f = std::get_if<report::Figure>(&b); f && f->name == name) return f;
  return nullptr;
}

}  // namespace

TEST_CASE("tune job: the report's runs are the search's own simulations, and the report draws them as given",
          "[tune][tune_job][report]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  TuneJobOptions o = default_job(setup);
  o.budget = 20;
  o.with_report_runs = true;
  const TuneJobResult run = run_tune_job(setup, o);
  REQUIRE(run.report_runs);
  const TuneReportRuns& rr = *run.report_runs;
  // The first tuned scenario (the config lists none: the problem's first), simulated once more with a trace: the
  // same numbers the search had for the start point and the best point on it.
  CHECK(rr.scenario == setup.problem.scenarios.front().name);
  REQUIRE(run.summary.start_result.scenarios.front().scenario == rr.scenario);
  CHECK(rr.before.metrics.rmse == run.summary.start_result.scenarios.front().metrics.rmse);
  CHECK(rr.after.metrics.rmse == run.summary.best_result.scenarios.front().metrics.rmse);
  REQUIRE(rr.before.trace);
  REQUIRE(rr.after.trace);
  CHECK(rr.delay_sweep.has_value() == run.summary.margins.has_value());

  report::TuneReportInput in;
  in.setup = &setup;
  in.config = &run.cfg;
  in.summary = &run.summary;
  in.bounds = &run.bounds;
  in.certificate = &run.certificate;
  in.stride = 7;
  CHECK_THROWS_AS(report::tune_report(in), std::invalid_argument);  // no runs: the report simulates nothing itself
  in.runs = &rr;
  const report::Document doc = report::tune_report(in);
  const report::Figure* err = find_figure(doc, "tune_error");
  REQUIRE(err);
  // Row i is sample 7 i of the traces: e = x_d - x in mm, recomputed here from the job's traces.
  const Trace& after = *rr.after.trace;
  const int col = err->data.column("after__tuned_gains__e_z_mm");
  REQUIRE(err->data.rows.size() == (after.t.size() + 6) / 7);
  for (std::size_t i = 0; i < err->data.rows.size(); i += 50)
    CHECK(err->data.rows[i][col] == 1e3 * (after.x_d[7 * i][2] - after.x[7 * i][2]));
  CHECK((find_figure(doc, "tune_delay_sweep") != nullptr) == rr.delay_sweep.has_value());
}
