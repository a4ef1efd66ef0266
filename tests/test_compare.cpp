// The compare job (sim/compare.hpp) against the CLI: `deltatune compare problems/paper-case1.yaml --json` printed
// these RMSE values before the job moved out of the CLI.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/compare.hpp>

#include <catch2/catch.hpp>

#include "test_helpers.hpp"

using namespace deltatune;
using deltatune::test::data_path;

TEST_CASE("compare job: the paper's gains on case 1 give the CLI's RMSE values", "[compare]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  CompareOptions opt;
  for (ControllerType t : {ControllerType::npd, ControllerType::pdsmc, ControllerType::npdsmc})
    opt.sets.emplace_back(t, load_gains(data_path(std::string("configs/paper-") + to_string(t) + ".yaml"),
                                        setup.problem.robot.gear_ratio));
  std::string why;
  REQUIRE(opt.IsValid(&why));
  const CompareResult r = run_compare(setup, opt);
  REQUIRE(r.runs.size() == 3);
  CHECK(r.scenario == "nominal");
  CHECK(r.all_finished);
  CHECK(r.paper_laws);
  const double cli_rmse[3] = {0.0006685891139079226, 0.0007303068479953055, 0.0005810127594754657};
  for (int i = 0; i < 3; ++i) CHECK(r.runs[i].result.metrics.rmse == Approx(cli_rmse[i]).epsilon(1e-12));
  // The CLI's line: "NPD-SMC changes RMSE by +13.1% vs NPD and +20.4% vs PD-SMC", recomputed from its RMSE.
  CHECK(r.improvement_vs_npd == Approx(100.0 * (cli_rmse[0] - cli_rmse[2]) / cli_rmse[0]).epsilon(1e-9));
  CHECK(r.improvement_vs_pdsmc == Approx(100.0 * (cli_rmse[1] - cli_rmse[2]) / cli_rmse[1]).epsilon(1e-9));
}

TEST_CASE("compare job: no gains is not a valid job, and a set not NPD, PD-SMC, NPD-SMC has no improvements",
          "[compare]") {
  CompareOptions opt;
  std::string why;
  CHECK_FALSE(opt.IsValid(&why));
  CHECK(why.find("sets") != std::string::npos);
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  opt.sets.emplace_back(ControllerType::npdsmc, load_gains(data_path("configs/paper-npdsmc.yaml"),
                                                           setup.problem.robot.gear_ratio));
  opt.scenario = "friction";
  const CompareResult r = run_compare(setup, opt);
  REQUIRE(r.runs.size() == 1);
  CHECK(r.scenario == "friction");
  CHECK_FALSE(r.paper_laws);
  CHECK(r.improvement_vs_npd == 0.0);
}
