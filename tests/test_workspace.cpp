// Workspace (robot/workspace.hpp): the axis range against its closed form, the reach radius as a property of
// the map, and the `workspace` command's outputs and errors.

#include <deltatune/io/problem_io.hpp>
#include <deltatune/robot/workspace.hpp>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "test_helpers.hpp"

using namespace deltatune;
using Catch::Matchers::Contains;
using deltatune::test::data_path;
using deltatune::test::run_cli;
using deltatune::test::TempDir;

TEST_CASE("The reachable heights on the axis are those of the closed form |PO| in [L_B - L_A, L_A + L_B]",
          "[workspace]") {
  // On the axis every arm sees its plate joint P at horizontal distance R - r from its motor axis O, in the
  // plane of its elbow circle: reachable iff L_B - L_A <= |PO| = sqrt((R - r)^2 + z^2) <= L_A + L_B.
  const DeltaModel model(load_problem(data_path("problems/paper-case1.yaml")).robot);
  const double d = model.R() - model.r();
  const double z_lo = -std::sqrt(std::pow(model.L_A() + model.L_B(), 2) - d * d);
  const double z_hi = -std::sqrt(std::pow(model.L_B() - model.L_A(), 2) - d * d);
  const WorkspaceAxis a = workspace_axis(model, 1e9);
  INFO("closed form [" << z_lo << ", " << z_hi << "] m, found [" << a.reach_lo << ", " << a.reach_hi << "] m");
  CHECK(a.reach_lo == Approx(z_lo).margin(1e-4));
  CHECK(a.reach_hi == Approx(z_hi).margin(1e-4));
  CHECK(a.good_lo == Approx(a.reach_lo).margin(1e-4));  // no condition limit: the same range
  // A tight limit shrinks the well-conditioned range inside the reachable one.
  const WorkspaceAxis tight = workspace_axis(model, 1.5);
  CHECK(tight.good_lo > a.reach_lo + 0.01);
  CHECK(tight.good_hi <= a.reach_hi);
  CHECK(workspace_condition(model, Vec3(0, 0, z_lo - 1e-3)) == std::numeric_limits<double>::infinity());
  CHECK(std::isfinite(workspace_condition(model, Vec3(0, 0, z_lo + 1e-3))));
}

TEST_CASE("Inside the reach radius every point is reachable, and just outside it some direction is not",
          "[workspace]") {
  const DeltaModel model(load_problem(data_path("problems/paper-case1.yaml")).robot);
  const double kmax = 10.0;
  const WorkspaceLevel l = workspace_level(model, -0.40, kmax);
  INFO("reach " << l.reach_radius << " m, good " << l.good_radius << " m");
  REQUIRE(l.reach_radius > 0.2);
  CHECK(l.good_radius <= l.reach_radius);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int k = 0; k < 2000; ++k) {
    const double r = 0.999 * l.good_radius * std::sqrt(U(rng)), phi = 2 * M_PI * U(rng);
    CHECK(workspace_condition(model, Vec3(r * std::cos(phi), r * std::sin(phi), -0.40)) <= kmax);
  }
  // Somewhere on the circle of radius reach + 2 mm the plate cannot go (the bound is tight to the ray resolution).
  bool any_out = false;
  for (int k = 0; k < 720 && !any_out; ++k) {
    const double phi = 2 * M_PI * k / 720.0, r = l.reach_radius + 2e-3;
    any_out = !std::isfinite(workspace_condition(model, Vec3(r * std::cos(phi), r * std::sin(phi), -0.40)));
  }
  CHECK(any_out);
  // The slice counts the same region: its reachable area is between the two discs' areas around it.
  const WorkspaceSlice s = workspace_slice(model, -0.40, 0.005, kmax);
  CHECK(s.reachable_area >= M_PI * std::pow(l.reach_radius - 0.005, 2));
  CHECK(s.good_area <= s.reachable_area);
}

TEST_CASE("workspace prints the axis range, the reach table and the slice, as JSON too, and rejects bad options",
          "[workspace][cli]") {
  const auto r = run_cli({"workspace", data_path("problems/paper-case1.yaml"), "--json", "--step", "0.02"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  CHECK(j["max_condition"] == 10.0);
  CHECK(j["axis"]["reach"][0].get<double>() == Approx(-0.5704).margin(2e-4));
  CHECK(j["slice"]["z"].get<double>() < -0.36);
  CHECK(j["slice"]["z"].get<double>() > -0.43);  // the trajectory's mean height
  const int n = j["slice"]["n"];
  CHECK(j["slice"]["cond"].size() == static_cast<std::size_t>(n));
  CHECK(j["trajectory"]["max_condition"].get<double>() >= 1.0);
  CHECK(j["levels"].size() > 10);
  TempDir tmp;
  const auto rep = run_cli(
      {"workspace", data_path("problems/paper-case1.yaml"), "--z", "-0.45", "--step", "0.02", "--report", tmp.path()});
  INFO(rep.describe());
  CHECK(rep.exit_code == 0);
  CHECK_THAT(rep.out, Contains("Slice z = -0.4500 m (--z)"));
  CHECK(std::filesystem::exists(tmp.file("workspace-slice.csv")));
  CHECK(std::filesystem::exists(tmp.file("workspace-levels.csv")));
  CHECK(std::filesystem::exists(tmp.file("index.html")));
  for (const auto& [opt, value] : std::vector<std::pair<std::string, std::string>>{
           {"--step", "0"}, {"--step", "1"}, {"--z", "0.1"}, {"--level-step", "0"}}) {
    const auto b = run_cli({"workspace", data_path("problems/paper-case1.yaml"), opt, value});
    INFO(opt << " " << value << b.describe());
    CHECK(b.exit_code == 2);
    CHECK(b.err_lines() == 1);
    CHECK_THAT(b.err, Contains(opt));
  }
}
