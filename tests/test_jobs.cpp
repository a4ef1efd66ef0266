// The library jobs of fit, falsify, compare --readings, export, workspace and bench called from C++ without the
// command line (as a second front end would), each checked against the command line's own output of the same run;
// fit's V_m against a recount from the log and the reference.
#include <algorithm>
#include <deltatune/falsify/falsify_job.hpp>
#include <deltatune/fit/fit_job.hpp>
#include <deltatune/io/export_job.hpp>
#include <deltatune/io/json_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/compare.hpp>
#include <deltatune/sim/model_job.hpp>
#include <deltatune/sim/workspace_job.hpp>
#include <deltatune/timing/timing.hpp>
#include <deltatune/verdict/verdict.hpp>
#include <nlohmann/json.hpp>

#include "test_helpers.hpp"

using namespace deltatune;
using deltatune::test::TempDir;

namespace {

// A log of problems/fit-excitation.yaml's path on its `test_plant` scenario (payload, friction, a 2 Hz sine), as
// `simulate --out` writes it; *true_peak: the largest true ||qdot|| of that run.
std::string excitation_log(const TempDir& dir, double* true_peak) {
  const ProblemSetup setup(load_problem(test::data_path("problems/fit-excitation.yaml")));
  SimOptions so = setup.problem.sim;
  so.record_trace = true;
  const Gains g = load_gains(test::data_path("configs/fit-excitation-gains.yaml"), setup.problem.robot.gear_ratio).si;
  const SimResult r =
      simulate(setup.model, setup.trajectory, ControllerType::npdsmc, g, setup.problem.scenario("test_plant"), so);
  REQUIRE(r.status == SimStatus::ok);
  *true_peak = 0;
  for (const Vec3& v : r.trace->qdot) *true_peak = std::max(*true_peak, v.norm());
  return dir.write("log.csv", trace_to_csv(*r.trace));
}

FitJobOptions fit_job_options(const Problem& pb, const std::string& log) {
  FitJobOptions o;
  o.log = log;
  o.fit.coulomb_velocity = pb.plant.coulomb_velocity;
  o.fit.torque_limit = pb.plant.loop.torque_limit;
  return o;
}

nlohmann::json parse_out(const test::CliResult& r) {
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));
  return nlohmann::json::parse(r.out);
}

}  // namespace

TEST_CASE("fit job: the command line's bounds, and V_m covers the log's raw and the reference's peak with --safety",
          "[jobs][fit]") {
  TempDir dir;
  double true_peak = 0;
  const std::string log = excitation_log(dir, &true_peak);
  const std::string problem = test::data_path("problems/fit-excitation.yaml");
  const ProblemSetup setup(load_problem(problem));
  const FitJobOptions o = fit_job_options(setup.problem, log);
  const FitSummary s = run_fit_job(setup, o);
  REQUIRE(s.termination == FitSummary::Termination::success);

  // Recount: the filtered peak is fit_log's own; the raw peak the logged dq and the central differences of q; the
  // reference's from its samples.
  LogReadOptions lo;
  lo.gear_ratio = setup.problem.robot.gear_ratio;
  const LogData data = read_log(log, lo);
  REQUIRE(data.qdot);
  const double filtered = fit_log(data, setup.model, o.fit).V_m.value;
  double raw = 0, reference = 0;
  for (const Vec3& v : *data.qdot) raw = std::max(raw, v.norm());
  for (std::size_t k = 1; k + 1 < data.size(); ++k)
    raw = std::max(raw, ((data.q[k + 1] - data.q[k - 1]) / (data.t[k + 1] - data.t[k - 1])).norm());
  for (const TrajectorySample& x : setup.trajectory.samples()) reference = std::max(reference, x.qdot.norm());
  CHECK(raw > filtered);  // the filter rounds the peaks off: without the margin the run that made the log exceeds V_m
  CHECK(s.V_m.value == Approx(kFitVmSafety * std::max({filtered, raw, reference})).epsilon(1e-12));
  CHECK(s.V_m.value >= true_peak);
  CHECK(kFitVmSafety == 1.2);
  CHECK(s.V_m.note.find("(fit --safety)") != std::string::npos);

  // The command line runs the same job: the same bounds to the last digit, the margin printed with its source.
  const auto j = parse_out(test::run_cli({"fit", log, "--problem", problem, "--json"}));
  for (const char* name : {"mu", "K_c", "V_m", "l_d"}) {
    INFO(name);
    const FitBound& b = std::string(name) == "mu"    ? s.mu
                        : std::string(name) == "K_c" ? s.K_c
                        : std::string(name) == "V_m" ? s.V_m
                                                     : *s.l_d;
    CHECK(j["bounds"][name]["value"].get<double>() == b.value);
  }
  const auto text = test::run_cli({"fit", log, "--problem", problem, "--safety", "1.5"});
  INFO(text.describe());
  CHECK(text.exit_code == 0);
  CHECK(text.out.find("1.5 x max(filtered") != std::string::npos);
  const auto j15 = parse_out(test::run_cli({"fit", log, "--problem", problem, "--safety", "1.5", "--json"}));
  CHECK(j15["bounds"]["V_m"]["value"].get<double>() == Approx(s.V_m.value * 1.5 / 1.2).epsilon(1e-12));
  const auto bad = test::run_cli({"fit", log, "--problem", problem, "--safety", "0.9"});
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("--safety 0.9: expected a factor in [1, 100]") != std::string::npos);
}

TEST_CASE("falsify job: the command line's search, baseline-free, to the last digit", "[jobs][falsify]") {
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const std::string gains = test::data_path("configs/tuned-paper-case1.yaml");
  const ProblemSetup setup(load_problem(problem));
  const GainsFile gf = load_gains(gains, setup.problem.robot.gear_ratio);
  const ControllerType type = gf.controller.value_or(ControllerType::npdsmc);
  const FalsifyTarget target = falsify_target(setup, type, gf.si, gf.feedforward);
  FalsifyJobOptions o;
  o.search.budget = 40;
  o.search.seed = 3;
  long calls = 0;
  o.progress = [&](FalsifyMethod m, long, long, double, double) { calls += m == FalsifyMethod::optimiser; };
  const FalsifyJobResult r = run_falsify_job(target, o);
  CHECK(r.result.evaluations == 40);
  CHECK(calls > 0);
  CHECK_FALSE(r.baseline);
  CHECK_FALSE(r.nominal);
  std::string why;
  FalsifyJobOptions bad = o;
  bad.search.budget = 0;
  CHECK_FALSE(bad.IsValid(&why));
  CHECK(why.rfind("budget 0: expected 1 to", 0) == 0);

  auto j = parse_out(test::run_cli({"falsify", problem, "--gains", gains, "--budget", "40", "--seed", "3", "--json"}));
  auto mine = nlohmann::json::parse(falsify_json({setup.problem.name, problem, gains, "", type, 40}, target, r.result,
                                                 nullptr, r.samples ? &*r.samples : nullptr)
                                        .dump());
  j["result"].erase("wall_s");
  mine["result"].erase("wall_s");
  CHECK(j.dump() == mine.dump());
}

TEST_CASE("readings job: the paper's gains under each unit reading, ranked by a recount, the command line's JSON",
          "[jobs][compare]") {
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const ProblemSetup setup(load_problem(problem));
  const double rg = setup.problem.robot.gear_ratio;
  const std::vector<GainsReading> readings = paper_gains_readings(rg, [](const std::string& p) {
    return test::data_path(p);
  });
  REQUIRE(readings.size() == 3);
  // The third reading takes the second's numbers as SI; the second reads K_pmin in N m/deg (x 180/pi in SI) and
  // K_dmin in N m s/rad (as written).
  const GainsFile& per_degree = readings[1].sets[2].second;
  const GainsFile& as_si = readings[2].sets[2].second;
  CHECK(as_si.si.K_p0 == per_degree.user.K_p0);
  CHECK(as_si.si.K_pmin == per_degree.user.K_pmin);
  CHECK(per_degree.si.K_pmin == Approx(per_degree.user.K_pmin * 180.0 / M_PI).epsilon(1e-12));
  CHECK(per_degree.si.K_dmin == per_degree.user.K_dmin);

  const ReadingsResult rr = run_compare_readings(setup, "", readings);
  REQUIRE(rr.rows.size() == 3);
  CHECK(rr.scenario == setup.problem.scenarios.front().name);
  for (std::size_t i = 0; i < rr.rows.size(); ++i) {
    const ReadingRow& row = rr.rows[i];
    REQUIRE(row.runs.size() == 3);
    std::vector<std::pair<double, std::string>> by_rmse;  // the ranking recounted
    for (const ControllerRun& run : row.runs) by_rmse.emplace_back(run.result.metrics.rmse, run.label);
    std::stable_sort(by_rmse.begin(), by_rmse.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    REQUIRE(row.ranking);
    CHECK(*row.ranking == by_rmse[0].second + " < " + by_rmse[1].second + " < " + by_rmse[2].second);
    // Each row is the plain compare job of that reading's sets.
    CompareOptions co;
    co.sets = readings[i].sets;
    CHECK(run_compare(setup, co).runs[2].result.metrics.rmse == row.runs[2].result.metrics.rmse);
  }
  REQUIRE(rr.paper_ranking);
  CHECK(rr.paper[2]->rmse == setup.problem.paper_results->find(ControllerType::npdsmc)->rmse);

  auto j = parse_out(test::run_cli({"compare", problem, "--readings", "--json"}));
  auto mine = nlohmann::json::parse(
      compare_readings_json(setup.problem.name, problem, setup.problem.scenario(rr.scenario), rr,
                            setup.problem.paper_results)
          .dump());
  for (auto* doc : {&j, &mine})
    for (auto& r : (*doc)["readings"])
      for (auto& c : r["controllers"]) c.erase("gains_file");  // the CLI resolves configs/ its own way
  CHECK(j.dump() == mine.dump());
}

TEST_CASE("export job: the command line's file in each format, certify's verdict, the problem's joints, refusals",
          "[jobs][export]") {
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const std::string gains = test::data_path("configs/tuned-paper-case1.yaml");
  ProblemSetup setup(load_problem(problem));
  const GainsFile gf = load_gains_for(gains, setup.problem.robot.gear_ratio, ControllerType::npdsmc);
  for (const char* format : {"ros2", "json", "header"}) {
    ExportOptions o;
    o.format = format;
    const ExportResult r = run_export_job(gf, &setup, o);
    const test::CliResult cli = test::run_cli({"export", gains, "--format", format, "--problem", problem});
    INFO(format << ": " << cli.describe());
    CHECK(cli.exit_code == 0);
    CHECK(cli.out == r.text);
    CHECK(r.certified() == judge(setup, gf, VerdictOptions{}).verdict.holds);
  }
  // Without a problem nothing is certified and the file says so.
  ExportOptions header;
  header.format = "header";
  const ExportResult bare = run_export_job(gf, nullptr, header);
  CHECK_FALSE(bare.certified());
  CHECK(bare.text.find("kCertified") == std::string::npos);
  // The joints come from the problem's robot.joint_names unless given.
  setup.problem.joint_names = {"shoulder_a", "shoulder_b", "shoulder_c"};
  ExportOptions ros2;
  ros2.format = "ros2";
  CHECK(run_export_job(gf, &setup, ros2).text.find("\"shoulder_b\"") != std::string::npos);
  ros2.joints = "x,y,z";
  const std::string given = run_export_job(gf, &setup, ros2).text;
  CHECK(given.find("\"y\"") != std::string::npos);
  CHECK(given.find("shoulder_b") == std::string::npos);
  // Refusals, each naming the option and the value.
  std::string why;
  ExportOptions bad;
  bad.format = "xml";
  CHECK_FALSE(bad.IsValid(true, &why));
  CHECK(why == "--format xml: expected ros2, json or header");
  bad.format = "header";
  bad.name = "class";
  CHECK_FALSE(bad.IsValid(true, &why));
  CHECK(why.rfind("--controller-name 'class': ", 0) == 0);
  bad.name = "ok_name";
  bad.ld = 0.3;
  CHECK_FALSE(bad.IsValid(false, &why));
  CHECK(why.rfind("--ld: needs --problem", 0) == 0);
  CHECK_THROWS_AS(run_export_job(gf, nullptr, bad), InputError);
}

TEST_CASE("workspace job: the command line's JSON", "[jobs][workspace]") {
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const ProblemSetup setup(load_problem(problem));
  WorkspaceJobOptions o;
  o.step = 0.01;
  const WorkspaceJobResult r = run_workspace_job(setup, o);
  const TrajectoryExtent& te = r.trajectory;
  const Json mine = workspace_json(setup.problem.name, r.max_condition, r.axis, r.levels, r.z, r.slice, r.at_z,
                                   {te.z_lo, te.z_hi, te.radius, te.max_cond});
  const auto j = parse_out(test::run_cli({"workspace", problem, "--step", "0.01", "--json"}));
  CHECK(j.dump() == nlohmann::json::parse(mine.dump()).dump());
  std::string why;
  o.level_step = 1;
  CHECK_FALSE(o.IsValid(&why));
  CHECK(why == "level_step 1: expected a height step in [0.001, 0.2] m");
  const auto bad = test::run_cli({"workspace", problem, "--level-step", "1"});
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("--level-step 1: expected a height step in [0.001, 0.2] m") != std::string::npos);
}

TEST_CASE("bench job: the integrators' accuracy of bench --integrators from C++", "[jobs][bench]") {
  BenchInputs in;
  in.problem = load_problem(test::data_path("problems/paper-case1.yaml"));
  in.tuned = load_gains(test::data_path("configs/tuned-paper-case1.yaml"), in.problem.robot.gear_ratio);
  const IntegratorBenchResult r = time_integrator_bench(in, BenchOptions{});
  REQUIRE(r.rows.size() == 4);
  const auto j = parse_out(test::run_cli({"bench", "--integrators", "--json"}));
  REQUIRE(j["integrators"].size() == 4);
  for (std::size_t i = 0; i < r.rows.size(); ++i) {
    INFO(to_string(r.rows[i].integrator));
    CHECK(r.rows[i].step_us > 0);
    CHECK(j["integrators"][i]["integrator"] == to_string(r.rows[i].integrator));
    for (std::size_t k = 0; k < r.scenarios.size(); ++k)  // timing aside, the same numbers
      CHECK(j["integrators"][i]["worst_rmse_rel_error"][r.scenarios[k]].get<double>() == r.rows[i].diff[k]);
  }
  BenchOptions bad;
  bad.tune_budget = -1;
  std::string why;
  CHECK_FALSE(bad.IsValid(&why));
}

TEST_CASE("model job: the command line's JSON at a state of the reference, and its refusals", "[jobs][model]") {
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const ProblemSetup setup(load_problem(problem));
  const TrajectorySample& x = setup.trajectory.samples()[setup.trajectory.size() / 2];
  const ModelAt m = model_at(setup.problem, x.q, x.qdot);
  CHECK(m.status == KinStatus::ok);
  CHECK((m.data.x - x.x).norm() < 1e-9);  // the reference's own pose
  const auto list = [](const Vec3& v) { return fmt::format("{},{},{}", v[0], v[1], v[2]); };
  const auto j = parse_out(test::run_cli({"model", problem, "--q", list(x.q), "--qdot", list(x.qdot)}));
  CHECK(j.dump() == nlohmann::json::parse(model_json(x.q, x.qdot, m.status, m.data).dump()).dump());
  CHECK_THROWS_AS(model_at(setup.problem, Vec3(4.0, 0, 0), Vec3::Zero()), InputError);
}
