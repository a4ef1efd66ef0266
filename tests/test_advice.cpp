// Advice that can be followed (theorem/advice.hpp): each piece applied and re-checked with the code that judges
// gains: the margins of the suggested gains by analyse_margins, the suggested a_max by bounds estimated anew on the
// resampled trajectory.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/advice.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/certificate.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

#include "test_helpers.hpp"

using namespace deltatune;
using deltatune::test::data_path;

namespace {

struct Case {
  ProblemSetup setup{load_problem(data_path("problems/paper-case1.yaml"))};
  TheoremBounds bounds = estimate_bounds(setup.model, setup.trajectory, BoundsOptions{}, setup.problem.joint_box);
  LoopOptions loop = setup.problem.plant.loop;
  MarginAnalysis analyse(ControllerType type, const Gains& g) const {
    return analyse_margins(type, g, bounds.beta_1.value, bounds.beta_2.value, loop, MarginTargets{}, MarginSearch{});
  }
};

}  // namespace

TEST_CASE("advice: the gain changes suggested for missed margins meet them when applied", "[advice][margins]") {
  const Case c;
  // The paper's NPD-SMC set misses PM, GM and M_s on the case-1 loop (one period of delay).
  const GainsFile gf = load_gains(data_path("configs/paper-npdsmc.yaml"), c.setup.problem.robot.gear_ratio);
  const MarginAnalysis before = c.analyse(ControllerType::npdsmc, gf.si);
  REQUIRE_FALSE(before.holds);
  const std::vector<MarginAdvice> advice = margin_advice(before, ControllerType::npdsmc, gf.si, MarginSearch{});
  REQUIRE(!advice.empty());
  CHECK(advice.front().kind == MarginAdviceKind::gain_scales);
  for (const MarginAdvice& v : advice) {
    INFO(v.change);
    // The suggestion is exactly the stated scales of the start gains.
    const Gains& g = v.gains;
    CHECK(g.K_p0 == gf.si.K_p0 * v.kp_scale);
    CHECK(g.K_pmax == gf.si.K_pmax * v.kp_scale);
    CHECK(g.K_dmin == gf.si.K_dmin * v.kd_scale);
    CHECK(g.phi == gf.si.phi * v.phi_scale);
    CHECK(g.H == gf.si.H);
    // Applied and re-checked: its margins meet the targets they were suggested for.
    const MarginAnalysis after = c.analyse(ControllerType::npdsmc, g);
    CHECK(after.holds);
    CHECK(after.worst_pm_deg >= MarginTargets{}.pm_deg);
    CHECK(after.worst_gm_db >= MarginTargets{}.gm_db);
    CHECK(after.worst_ms <= MarginTargets{}.ms);
    CHECK(after.worst_spectral_radius_extra < 1.0);
  }
  const auto lines = margin_advice_lines(before, advice);
  REQUIRE(lines.size() == advice.size());
  CHECK_THAT(lines.front(), Catch::StartsWith("  advice: scale (13) by "));
  // Gains that meet the targets get no advice and no line.
  const GainsFile tuned = load_gains(data_path("configs/tuned-paper-case1.yaml"), c.setup.problem.robot.gear_ratio);
  const MarginAnalysis ok = c.analyse(ControllerType::npdsmc, tuned.si);
  REQUIRE(ok.holds);
  CHECK(margin_advice(ok, ControllerType::npdsmc, tuned.si, MarginSearch{}).empty());
  CHECK(margin_advice_lines(ok, {}).empty());
}

TEST_CASE("advice: a failing (15) names its dominant term, and the a_max it suggests meets (15) on new bounds",
          "[advice][theorem]") {
  const Case c;
  const GainsFile gf = load_gains(data_path("configs/tuned-paper-case1.yaml"), c.setup.problem.robot.gear_ratio);
  Gains g = theorem_gains(ControllerType::npdsmc, gf.si);
  g.H = 1.5;  // below what (15) asks on this trajectory
  TheoremBounds b = c.bounds;
  give_bound(b, "l_d", 0.2, "test");
  const Certificate cert = check_theorem(g, b, alpha_traj(c.setup.trajectory, g.lambda));
  const InequalityCheck& c15 = cert.inequalities[0];
  REQUIRE_FALSE(c15.holds);
  const TheoremAdvice adv = theorem_advice(c.setup, g, cert, b);
  REQUIRE(!adv.dominant.empty());
  // The dominant term, recounted from the certificate's own terms.
  const auto top = *std::max_element(c15.terms.begin(), c15.terms.end(),
                                     [](const auto& x, const auto& y) { return x.second < y.second; });
  CHECK_THAT(adv.dominant.front(),
             Catch::StartsWith(fmt::format("(15) short by {:.4g} N m: dominant term {} = {:.4g} N m", -c15.margin,
                                           top.first, top.second)));
  CHECK_FALSE(adv.h_above_limit);  // (15) asks less than the 3.4 N m limit here
  REQUIRE(adv.a_max_meeting_15);
  const double a_max = *adv.a_max_meeting_15;
  CHECK(a_max < c.setup.problem.trajectory.a_max);
  // Applied: the trajectory resampled at 0.99 x the suggested a_max, every bound estimated anew on it: (15) holds;
  // at 1.02 x it fails (the suggestion is the largest a_max that meets it).
  const auto margin_15_at = [&](double am) {
    TrajectorySpec spec = c.setup.problem.trajectory;
    spec.a_max = am;
    const Trajectory traj(c.setup.model, spec, c.setup.problem.period());
    TheoremBounds nb = estimate_bounds(c.setup.model, traj, BoundsOptions{}, c.setup.problem.joint_box);
    give_bound(nb, "l_d", 0.2, "test");
    return theorem_margins(g, nb, alpha_traj(traj, g.lambda))[0];
  };
  CHECK(margin_15_at(0.99 * a_max) > 0);
  CHECK(margin_15_at(1.02 * a_max) < 0);
  // Each knob's stated effect is its (15) margin recomputed.
  REQUIRE(adv.knobs.size() == 3);
  Gains half = g;
  half.lambda *= 0.5;
  CHECK(adv.knobs[1].margin_15 == theorem_margins(half, b, alpha_traj(c.setup.trajectory, half.lambda))[0]);
  CHECK(adv.knobs[1].margin_15 > c15.margin);  // a lower lambda lowers alpha_traj beta_2 and lambda beta_2 V_m
  const auto lines = theorem_advice_lines(adv);
  CHECK_THAT(lines.front(), Catch::StartsWith("  dominant: (15) short by"));
}

TEST_CASE("advice: an H needed at or above the torque limit is flagged", "[advice][theorem]") {
  const Case c;
  const GainsFile gf = load_gains(data_path("configs/tuned-paper-case1.yaml"), c.setup.problem.robot.gear_ratio);
  const Gains g = theorem_gains(ControllerType::npdsmc, gf.si);
  TheoremBounds b = c.bounds;
  give_bound(b, "l_d", 3.0, "test");  // (15)'s right side then exceeds the 3.4 N m drives
  const Certificate cert = check_theorem(g, b, alpha_traj(c.setup.trajectory, g.lambda));
  REQUIRE(cert.inequalities[0].rhs >= c.setup.problem.plant.loop.torque_limit);
  const TheoremAdvice adv = theorem_advice(c.setup, g, cert, b);
  CHECK(adv.h_above_limit);
  CHECK_THAT(adv.h_limit_text, Catch::Contains("at or above the torque limit 3.4 N m"));
  CHECK_THAT(adv.dominant.front(), Catch::Contains("dominant term l_d = 3 N m"));
  // l_d does not fall with a_max: no a_max in (0, 1] x meets (15), and the advice says none.
  CHECK_FALSE(adv.a_max_meeting_15);
  // Gains that pass get no advice.
  give_bound(b, "l_d", 0.2, "test");
  const Certificate good = check_theorem(g, b, alpha_traj(c.setup.trajectory, g.lambda));
  REQUIRE(good.holds);
  CHECK(theorem_advice_lines(theorem_advice(c.setup, g, good, b)).empty());
}

TEST_CASE("advice: certify --json carries the margin advice for the paper's set", "[advice][cli]") {
  const test::CliResult r = test::run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains",
                                           data_path("configs/paper-npdsmc.yaml"), "--ld", "0.4", "--json"});
  CHECK(r.exit_code == 1);
  const auto j = nlohmann::json::parse(r.out);
  REQUIRE(!j["advice"]["margins"].empty());
  CHECK(j["advice"]["margins"][0]["holds"] == true);
  CHECK(j["advice"]["margins"][0]["worst_pm_deg"].get<double>() >= 45.0);
}
