// The loop's constants (control/loop.hpp): one LoopOptions value, read from a problem file, reaches its four
// readers (the simulator, the batched simulator, the margins, the real-time controller export builds and the
// exported file), and LoopOptions::IsValid names each field out of range with its value.
#include <deltatune/control/loop.hpp>
#include <deltatune/control/realtime.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/margins_job.hpp>

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "test_helpers.hpp"
#include "test_same_run.hpp"

using namespace deltatune;
using namespace deltatune::test;

namespace {

// paper-case1 in another loop: 2 ms, two periods of computation delay, a 4096-count encoder, a 2.0 N m limit.
std::string loop_problem_text() {
  std::string t = read_text(data_path("problems/paper-case1.yaml"));
  t = replace_once(t, "  period: 0.001 ", "  period: 0.002 ");
  t = replace_once(t, "  torque_limit: 3.4 ", "  torque_limit: 2.0 ");
  t = replace_once(t, "  delay_steps: 1 ", "  delay_steps: 2 ");
  t = replace_once(t, "  delay_kind: computation\n", "  delay_kind: computation\n  encoder_counts: 4096\n");
  return t;
}

// Every field of two loops, exactly.
void check_same_loop(const LoopOptions& a, const LoopOptions& b, const std::string& what) {
  INFO(what);
  CHECK(a.period == b.period);
  CHECK(a.delay_steps == b.delay_steps);
  CHECK(a.delay_kind == b.delay_kind);
  CHECK(a.torque_limit == b.torque_limit);
  CHECK(a.encoder_counts == b.encoder_counts);
}

}  // namespace

TEST_CASE("loop: one LoopOptions from the problem file reaches the simulator, the batch, the margins and export",
          "[loop][sim][batch][margins][export]") {
  const TempDir dir;
  const std::string path = dir.write("loop.yaml", loop_problem_text());
  const ProblemSetup setup(load_problem(path));
  LoopOptions want;  // what the file says, written out here
  want.period = 0.002;
  want.delay_steps = 2;
  want.delay_kind = DelayKind::computation;
  want.torque_limit = 2.0;
  want.encoder_counts = 4096;
  check_same_loop(setup.problem.plant.loop, want, "the base plant");
  CHECK(setup.problem.period() == 0.002);
  CHECK(setup.trajectory.period() == 0.002);
  // Every scenario copies the base plant: the period is the problem's in all of them.
  REQUIRE(setup.problem.scenarios.size() >= 2);
  for (const Scenario& sc : setup.problem.scenarios) {
    INFO(sc.name);
    CHECK(sc.plant.loop.period == 0.002);
    CHECK(sc.plant.loop.torque_limit == 2.0);
  }
  const Scenario& nominal = setup.problem.scenarios.front();
  check_same_loop(nominal.plant.loop, want, "the nominal scenario");

  const GainsFile gf = load_gains(data_path("configs/tuned-paper-case1.yaml"), setup.problem.robot.gear_ratio);
  const ControllerType type = gf.controller.value_or(ControllerType::npdsmc);
  SimOptions opt = setup.problem.sim;
  opt.record_trace = true;

  SECTION("the simulator: one sample every 2 ms, and the applied torque never beyond 2.0 N m (recounted)") {
    const SimResult r = simulate(setup.model, setup.trajectory, type, gf.si, nominal, opt);
    REQUIRE(r.status == SimStatus::ok);
    const Trace& tr = *r.trace;
    REQUIRE(tr.t.size() == setup.trajectory.size());
    for (std::size_t k = 1; k < tr.t.size(); ++k) REQUIRE(tr.t[k] - tr.t[k - 1] == Approx(0.002).margin(1e-12));
    double peak = 0;
    std::size_t at_limit = 0;
    for (const Vec3& tau : tr.tau) {
      peak = std::max(peak, tau.cwiseAbs().maxCoeff());
      at_limit += tau.cwiseAbs().maxCoeff() == 2.0 ? 1 : 0;
    }
    CHECK(peak == 2.0);  // the limit is reached, and never passed
    REQUIRE(at_limit > 0);
    CHECK(r.metrics.peak_torque == 2.0);
    CHECK(r.metrics.saturated_fraction == Approx(static_cast<double>(at_limit) / tr.tau.size()).margin(1e-12));
  }

  SECTION("the batched simulator gives the reference simulator's runs in this loop, bit for bit") {
    std::vector<const Scenario*> ptrs;
    for (const Scenario& sc : setup.problem.scenarios) ptrs.push_back(&sc);
    for (int width : {4, 8}) {
      const std::vector<SimResult> batch = simulate_batch(setup.model, setup.trajectory, type, gf.si, ptrs, opt, width);
      REQUIRE(batch.size() == ptrs.size());
      for (std::size_t i = 0; i < ptrs.size(); ++i)
        require_same_run(batch[i], simulate(setup.model, setup.trajectory, type, gf.si, *ptrs[i], opt),
                         fmt::format("width {}, scenario {}", width, ptrs[i]->name));
    }
  }

  SECTION("the margins analyse this loop") {
    MarginsJobOptions mo;
    mo.type = type;
    mo.si = gf.si;
    const MarginsJobResult m = run_margins_job(setup, mo);
    check_same_loop(m.loop, want, "the margins job's loop");
    check_same_loop(m.analysis.loop, want, "the analysis' loop");
    CHECK(m.loop.backward_difference());  // the encoder: velocity by backward difference
    // The delay enters: the same gains in the same loop without it have other figures.
    LoopOptions no_delay = want;
    no_delay.delay_steps = 0;
    const MarginAnalysis a0 = analyse_margins(type, gf.si, m.beta_1, m.beta_2, no_delay, mo.targets, mo.search);
    CHECK(a0.worst_pm_deg > m.analysis.worst_pm_deg);
  }

  SECTION("export's controller clamps at 2.0 N m, and the exported header carries the loop") {
    const RealtimeController rt(type, gf.si, setup.problem.plant.loop);
    CHECK(rt.torque_limit() == 2.0);
    const Vec3 big = rt.update(Vec3(1.0, -1.0, 0.5), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
    CHECK(rt.saturated());
    CHECK(big[0] == 2.0);
    CHECK(big[1] == -2.0);
    CHECK(big[2] == 2.0);
    const Vec3 small = rt.update(Vec3(1e-4, 0, 0), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
    CHECK_FALSE(rt.saturated());
    CHECK(std::abs(small[0]) < 2.0);
    const CliResult h = run_cli({"export", "--problem", path, data_path("configs/tuned-paper-case1.yaml"), "--format",
                                 "header"});
    REQUIRE(h.exit_code == 0);
    CHECK_THAT(h.out, Catch::Matchers::Contains("inline constexpr double kPeriod = 0.002;") &&
                          Catch::Matchers::Contains("inline constexpr int kDelaySteps = 2;") &&
                          Catch::Matchers::Contains("inline constexpr double kTorqueLimit = 2.0;") &&
                          Catch::Matchers::Contains("loop: period 0.002 s, delay 2 tick(s) (computation), torque "
                                                    "limit 2 N m"));
  }
}

TEST_CASE("loop: IsValid names each field out of range with its value", "[loop]") {
  std::string why;
  CHECK(LoopOptions{}.IsValid(&why));
  CHECK(LoopOptions{}.IsValid(nullptr));
  LoopOptions edge;  // the ends of the ranges are in them
  edge.delay_steps = kMaxDelaySteps;
  edge.encoder_counts = 0;
  edge.torque_limit = std::numeric_limits<double>::min();
  edge.period = 1e-6;
  CHECK(edge.IsValid(&why));
  struct Case {
    void (*edit)(LoopOptions&);
    const char* message;
  };
  const Case cases[] = {
      {[](LoopOptions& l) { l.period = 0; }, "loop.period = 0: expected a period > 0 s"},
      {[](LoopOptions& l) { l.period = -0.001; }, "loop.period = -0.001: expected a period > 0 s"},
      {[](LoopOptions& l) { l.period = std::nan(""); }, "loop.period = nan: expected a period > 0 s"},
      {[](LoopOptions& l) { l.period = std::numeric_limits<double>::infinity(); },
       "loop.period = inf: expected a period > 0 s"},
      {[](LoopOptions& l) { l.torque_limit = 0; }, "loop.torque_limit = 0: expected a torque > 0 N m"},
      {[](LoopOptions& l) { l.torque_limit = -2.5; }, "loop.torque_limit = -2.5: expected a torque > 0 N m"},
      {[](LoopOptions& l) { l.torque_limit = std::nan(""); }, "loop.torque_limit = nan: expected a torque > 0 N m"},
      {[](LoopOptions& l) { l.encoder_counts = -4096; },
       "loop.encoder_counts = -4096: expected a count >= 0 (0 = ideal)"},
      {[](LoopOptions& l) { l.delay_steps = -1; }, "loop.delay_steps = -1: expected an integer in 0..15"},
      {[](LoopOptions& l) { l.delay_steps = 17; }, "loop.delay_steps = 17: expected an integer in 0..15"},
  };
  for (const Case& c : cases) {
    LoopOptions l;
    c.edit(l);
    why.clear();
    CHECK_FALSE(l.IsValid(&why));
    CHECK(why == c.message);
    CHECK_FALSE(l.IsValid(nullptr));
  }
  // The plant's check words the same fault with the problem file's key.
  PlantSpec p;
  p.loop.torque_limit = -2.5;
  CHECK_THROWS_WITH(validate_plant(p, "scenarios[1].plant"),
                    "scenarios[1].plant.torque_limit = -2.5: expected a torque > 0 N m");
}
