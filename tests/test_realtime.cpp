// The real-time controller API (control/realtime.hpp): the simulator's torques from a recorded trace, bit for
// bit, at delay 0 and delay 1; no heap allocation per tick; noexcept; set-up errors named; a NaN gives zero torque.
#include <deltatune/control/realtime.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>

#include "test_helpers.hpp"

#include <cmath>
#include <limits>

using namespace deltatune;
using namespace deltatune::test;

namespace {

struct Recorded {
  ProblemSetup setup;
  GainsFile gains;
  SimResult run;
};

// The shipped tuned gains on paper-case1's nominal plant with the given delay and an ideal sensor, traced.
Recorded record(int delay_steps) {
  Recorded r{ProblemSetup(load_problem(data_path("problems/paper-case1.yaml"))), {}, {}};
  r.gains = load_gains(data_path("configs/tuned-paper-case1.yaml"), r.setup.problem.robot.gear_ratio);
  Scenario sc = r.setup.problem.scenarios.front();
  sc.plant.loop.delay_steps = delay_steps;
  sc.plant.loop.encoder_counts = 0;
  SimOptions o = r.setup.problem.sim;
  o.record_trace = true;
  r.run = simulate(r.setup.model, r.setup.trajectory, r.gains.controller.value_or(ControllerType::npdsmc), r.gains.si,
                   sc, o);
  return r;
}

}  // namespace

TEST_CASE("RealtimeController gives the simulator's torque on every tick of a recorded run", "[control]") {
  for (int delay : {0, 1}) {
    INFO("delay " << delay);
    const Recorded rec = record(delay);
    REQUIRE(rec.run.status == SimStatus::ok);
    const Trace& tr = *rec.run.trace;
    const RealtimeController rt(rec.gains.controller.value_or(ControllerType::npdsmc), rec.gains.si,
                                rec.setup.problem.scenarios.front().plant.loop);
    long ticks = 0, saturated = 0;
    for (std::size_t k = static_cast<std::size_t>(delay); k < tr.t.size(); ++k) {
      // With a computation delay of d ticks, the torque acting at tick k was computed from tick k - d's samples.
      const std::size_t m = k - static_cast<std::size_t>(delay);
      const Vec3 tau = rt.update(tr.q_d[m], tr.qdot_d[m], tr.q[m], tr.qdot[m]);
      REQUIRE(tau == tr.tau[k]);  // bit for bit: the same law, the same clamp
      saturated += rt.saturated() ? 1 : 0;
      ++ticks;
    }
    CHECK(ticks > 500);
    CHECK_FALSE(rt.fault());
    (void)saturated;
  }
}

TEST_CASE("RealtimeController::update is noexcept and allocates nothing per tick", "[control]") {
  const Recorded rec = record(1);
  const Trace& tr = *rec.run.trace;
  const RealtimeController rt(ControllerType::npdsmc, rec.gains.si, rec.setup.problem.plant.loop);
  const Vec3 z = Vec3::Zero();
  STATIC_REQUIRE(noexcept(rt.update(z, z, z, z)));
  STATIC_REQUIRE(noexcept(rt.update(z, z, z, z, z)));
  Vec3 sum = Vec3::Zero();
  const long before = heap_allocations();
  Eigen::internal::set_is_malloc_allowed(false);  // an Eigen heap allocation would abort here
  for (std::size_t k = 0; k < tr.t.size(); ++k)
    sum += rt.update(tr.q_d[k], tr.qdot_d[k], tr.q[k], tr.qdot[k], tr.tau[k]);
  Eigen::internal::set_is_malloc_allowed(true);
  const long after = heap_allocations();
  if (counting_heap_allocations()) CHECK(after == before);
  else WARN("operator new is not counted under AddressSanitizer: the allocation count is checked in the Release suite");
  CHECK(sum.allFinite());
}

TEST_CASE("RealtimeController refuses invalid gains and limits, and answers a NaN with zero torque", "[control]") {
  const GainsFile gf = load_gains(data_path("configs/tuned-paper-case1.yaml"), 12.0);
  Gains bad = gf.si;
  bad.K_pmin = 2 * bad.K_pmax;
  CHECK_THROWS_WITH(RealtimeController(ControllerType::npdsmc, bad), Catch::Matchers::Contains("K_pmin"));
  LoopOptions no_torque;
  no_torque.torque_limit = 0.0;
  CHECK_THROWS_WITH(RealtimeController(ControllerType::npdsmc, gf.si, no_torque),
                    "RealtimeController: loop.torque_limit = 0: expected a torque > 0 N m");
  LoopOptions loop;
  loop.torque_limit = 3.4;
  const RealtimeController rt(ControllerType::npdsmc, gf.si, loop);
  const Vec3 nan_q(std::numeric_limits<double>::quiet_NaN(), 0, 0);
  const Vec3 tau = rt.update(Vec3::Zero(), Vec3::Zero(), nan_q, Vec3::Zero());
  CHECK(tau == Vec3::Zero());
  CHECK(rt.fault());
  // A large error clamps at the limit, with the sign of the error.
  const Vec3 big = rt.update(Vec3(1.0, -1.0, 0.0), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
  CHECK(big[0] == 3.4);
  CHECK(big[1] == -3.4);
  CHECK(rt.saturated());
  CHECK_FALSE(rt.fault());
}
