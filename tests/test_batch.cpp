// Batched simulator (sim/batch.hpp): every lane equals simulate() of its scenario and gains, bit for bit, whatever
// the lane does (finishes, saturates, diverges, leaves the workspace), for every integrator, law and kernel width.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/experiment.hpp>

#include <catch2/catch.hpp>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <gnu/libc-version.h>
#include <limits>
#include <memory>
#include <random>
#include <tuple>
#include <fmt/format.h>

#include "../src/sim/spread_simulations.hpp"
#include "../src/sim/batch_kernel.hpp"
#include "../src/sim/disturbance_signal.hpp"
#include "test_helpers.hpp"
#include "test_same_run.hpp"

using namespace deltatune;
using deltatune::test::require_same_run;

namespace {

std::string problem_path(const char* name) { return std::string(DELTATUNE_SOURCE_DIR) + "/problems/" + name; }

Gains test_gains(Switching sw) { return test::moderate_gains(sw); }

// The problem's own scenarios and one of each kind of plant the simulator models, including lanes that saturate,
// diverge (twelve periods of delay with a generous torque limit) and start far from the path.
std::vector<Scenario> scenario_zoo(const Problem& pb) {
  std::vector<Scenario> z = pb.scenarios;
  auto add = [&](const std::string& name, auto&& edit) {
    Scenario s = pb.scenarios.front();
    s.name = name;
    edit(s.plant);
    z.push_back(s);
  };
  add("friction", [](PlantSpec& p) { p.viscous = Vec3(0.02, 0.01, 0.03); p.coulomb = Vec3(0.05, 0.0, 0.08); });
  add("step", [](PlantSpec& p) {
    p.disturbance.kind = DisturbanceKind::step;
    p.disturbance.amplitude = Vec3(0.3, -0.2, 0.1);
    p.disturbance.start = 0.1;
  });
  add("sine", [](PlantSpec& p) {
    p.disturbance.kind = DisturbanceKind::sine;
    p.disturbance.amplitude = Vec3::Constant(0.2);
    p.disturbance.frequency = 3;
    p.disturbance.phase = 0.4;
  });
  add("noise", [](PlantSpec& p) {
    p.disturbance.kind = DisturbanceKind::noise;
    p.disturbance.amplitude = Vec3::Constant(0.1);
    p.disturbance.seed = 7;
  });
  add("encoder", [](PlantSpec& p) { p.loop.encoder_counts = 2048; });
  add("delay 3 measurement", [](PlantSpec& p) {
    p.loop.delay_steps = 3;
    p.loop.delay_kind = DelayKind::measurement;
  });
  add("masses", [](PlantSpec& p) {
    p.payload = 0.2;
    p.plate_mass_scale = 1.3;
    p.arm_mass_scale = 0.8;
    p.forearm_mass_scale = 1.2;
    p.motor_inertia_scale = 1.5;
  });
  add("saturating", [](PlantSpec& p) { p.loop.torque_limit = 0.6; });
  add("diverging", [](PlantSpec& p) { p.loop.delay_steps = 12; p.loop.torque_limit = 50; });
  add("far start", [](PlantSpec& p) { p.initial_error = Vec3(0.5, 0.5, 0.5); p.loop.delay_steps = 0; });
  add("initial error", [](PlantSpec& p) { p.initial_error = Vec3(0.3, -0.25, 0.2); p.loop.delay_steps = 0; });
  return z;
}

struct Outcomes {
  int ok = 0, diverged = 0, other = 0, saturated = 0;
};

// The zoo through simulate() and through simulate_batch at widths 4 and 8; every lane must equal its reference.
Outcomes check_zoo(const ProblemSetup& s, const std::vector<Scenario>& zoo, ControllerType type, const Gains& g,
                   const SimOptions& opt, const std::string& what) {
  std::vector<const Scenario*> ptrs;
  for (const Scenario& sc : zoo) ptrs.push_back(&sc);
  std::vector<SimResult> ref;
  Outcomes o;
  for (const Scenario* sc : ptrs) {
    ref.push_back(simulate(s.model, s.trajectory, type, g, *sc, opt));
    const SimResult& r = ref.back();
    (r.status == SimStatus::ok ? o.ok : r.status == SimStatus::diverged ? o.diverged : o.other) += 1;
    o.saturated += r.metrics.saturated_fraction > 0 ? 1 : 0;
    UNSCOPED_INFO(sc->name << ": " << to_string(r.status) << " " << r.message);
  }
  for (int width : {4, 8}) {
    const std::vector<SimResult> batch = simulate_batch(s.model, s.trajectory, type, g, ptrs, opt, width);
    REQUIRE(batch.size() == ref.size());
    for (std::size_t i = 0; i < ref.size(); ++i)
      require_same_run(batch[i], ref[i], fmt::format("{}, width {}, scenario {}", what, width, zoo[i].name));
  }
  return o;
}

}  // namespace

TEST_CASE(
    "Every lane of a batch equals simulate() bit for bit, trace included, for every integrator and sub-step count",
    "[sim][batch]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const std::vector<Scenario> zoo = scenario_zoo(s.problem);
  INFO("batch kernels run " << batch_target() << " with " << batch_lanes(8) << " lanes");
  for (Integrator integ : {Integrator::verlet, Integrator::rk2, Integrator::rk4, Integrator::semi_implicit_euler})
    for (int substeps : {1, 3}) {
      SimOptions opt = s.problem.sim;
      opt.integrator = integ;
      opt.substeps = substeps;
      opt.record_trace = true;
      opt.settle_time = 0.3;
      const Outcomes o = check_zoo(s, zoo, ControllerType::npdsmc, test_gains(Switching::sat), opt,
                                   fmt::format("{} x {}", to_string(integ), substeps));
      // The zoo covers the lanes the issue names: finished, saturated, diverged.
      CHECK(o.ok >= 5);
      CHECK(o.diverged >= 1);
      CHECK(o.saturated >= 1);
    }
}

TEST_CASE("Every lane equals simulate() for each law, sgn and boundary layer, with and without feedforward and d(t)",
          "[sim][batch]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const std::vector<Scenario> zoo = scenario_zoo(s.problem);
  for (ControllerType type : {ControllerType::pd, ControllerType::npd, ControllerType::pdsmc, ControllerType::npdsmc})
    for (Switching sw : {Switching::sgn, Switching::sat}) {
      SimOptions opt = s.problem.sim;
      opt.record_trace = type == ControllerType::npdsmc;
      check_zoo(s, zoo, type, test_gains(sw), opt,
                fmt::format("{} {}", to_string(type), sw == Switching::sat ? "sat" : "sgn"));
    }
  SimOptions ff = s.problem.sim;
  ff.feedforward.kind = FeedforwardKind::inverse_dynamics;
  ff.record_trace = true;
  for (FeedforwardTiming timing : {FeedforwardTiming::sample, FeedforwardTiming::midpoint}) {
    ff.feedforward.timing = timing;
    check_zoo(s, zoo, ControllerType::npdsmc, test_gains(Switching::sat), ff, "feedforward");
  }
  // Most lanes with an encoder and with friction (the zoo has one encoder lane in a batch).
  std::vector<Scenario> sensors = zoo;
  for (std::size_t i = 0; i < sensors.size(); i += 4) sensors[i].plant.loop.encoder_counts = 0;
  for (std::size_t i = 0; i < sensors.size(); ++i)
    if (i % 4 != 0) {
      sensors[i].plant.loop.encoder_counts = 1024 << (i % 3);
      sensors[i].plant.coulomb = Vec3::Constant(0.04);
    }
  SimOptions traced = s.problem.sim;
  traced.record_trace = true;
  check_zoo(s, sensors, ControllerType::npdsmc, test_gains(Switching::sat), traced,
            "encoders and friction on most lanes");
  SimOptions no_d = s.problem.sim;
  no_d.compute_disturbance = false;
  check_zoo(s, zoo, ControllerType::npdsmc, test_gains(Switching::sgn), no_d, "without d(t)");
}

TEST_CASE("A batch of any size gives the same runs: one scenario, a partial batch, several batches", "[sim][batch]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const std::vector<Scenario> zoo = scenario_zoo(s.problem);
  SimOptions opt = s.problem.sim;
  std::vector<const Scenario*> all;
  for (const Scenario& sc : zoo) all.push_back(&sc);
  const std::vector<SimResult> ref =
      simulate_batch(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), all, opt, 1);
  for (std::size_t n : {std::size_t{1}, std::size_t{3}, all.size()}) {
    const std::vector<const Scenario*> some(all.end() - n, all.end());
    const auto b = simulate_batch(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), some, opt);
    REQUIRE(b.size() == n);
    for (std::size_t i = 0; i < n; ++i) require_same_run(b[i], ref[all.size() - n + i], fmt::format("{} scenarios", n));
  }
  CHECK(simulate_batch(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), {}, opt).empty());
  CHECK_THROWS_WITH(
      simulate_batch(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), all, opt, 3),
      Catch::Contains("width must be 1, 4 or 8"));
}

TEST_CASE("The batch kernels report their lanes and instruction set", "[sim][batch]") {
  const int l4 = batch_lanes(4), l8 = batch_lanes(8);
  CHECK(l4 >= 1);
  CHECK(l4 <= 4);
  CHECK(l8 >= l4);
  CHECK(l8 <= 8);
  CHECK(batch_lanes() == l8);
  CHECK(std::string(batch_target()).size() > 0);
}

TEST_CASE("Lanes that reach a serial or a parallel singularity end with simulate()'s status and message while the "
          "others go on", "[sim][batch]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  // Motors too weak to hold the arms (0.05 N m) from a start far off the path, with the divergence limits opened so
  // that the plant falls until its kinematics fail.
  std::vector<Scenario> zoo;
  for (const auto& [e, lim] : {std::pair{Vec3(-0.5, -0.5, 0.5), 0.05}, std::pair{Vec3(-0.3, -0.5, 0.5), 0.05},
                               std::pair{Vec3(0.5, 0.0, 0.0), 0.05}, std::pair{Vec3(0.3, 0.0, 0.0), 3.4}}) {
    Scenario sc = s.problem.scenarios.front();
    sc.name = fmt::format("start {} {} {}, limit {}", e.x(), e.y(), e.z(), lim);
    sc.plant.initial_error = e;
    sc.plant.loop.torque_limit = lim;
    sc.plant.loop.delay_steps = 0;
    zoo.push_back(sc);
  }
  for (Integrator integ : {Integrator::verlet, Integrator::rk4}) {
    SimOptions opt = s.problem.sim;
    opt.integrator = integ;
    opt.max_tracking_error = 10;
    opt.max_joint_speed = 1e4;
    opt.record_trace = true;
    const Outcomes o = check_zoo(s, zoo, ControllerType::npdsmc, test_gains(Switching::sat), opt, to_string(integ));
    CHECK(o.other >= 2);  // singular
    CHECK(o.ok >= 1);
  }
}

TEST_CASE("Batch plans: consecutive runs in batches of at most the lane count, split further when threads would idle",
          "[sim][batch]") {
  Gains a, b;
  Scenario sc;
  std::vector<detail::SimRun> runs;
  for (int i = 0; i < 6; ++i) runs.push_back({&a, &sc});
  for (int i = 0; i < 11; ++i) runs.push_back({&b, &sc});
  using Plan = std::vector<std::pair<std::size_t, std::size_t>>;
  // One thread, 8 lanes: 17 runs of two candidates in full batches and the rest; the first holds both candidates'
  // runs.
  CHECK(detail::plan_batches(runs, 1, 8) == Plan{{0, 8}, {8, 16}, {16, 17}});
  const std::vector<detail::SimRun> sixteen(runs.begin(), runs.begin() + 16);
  CHECK(detail::plan_batches(sixteen, 1, 8) == Plan{{0, 8}, {8, 16}});
  // Two threads, 9 runs: a full batch and the last run already give each thread one; three threads: 3 + 3 + 3.
  const std::vector<detail::SimRun> nine(runs.begin(), runs.begin() + 9);
  CHECK(detail::plan_batches(nine, 2, 8) == Plan{{0, 8}, {8, 9}});
  CHECK(detail::plan_batches(nine, 3, 8) == Plan{{0, 3}, {3, 6}, {6, 9}});
  // Lanes of 1: one run per batch (the scalar reference).
  CHECK(detail::plan_batches(runs, 1, 1).size() == 17);
  // One candidate of 6 runs on 2 threads: two batches of 3 rather than one of 6 and an idle thread.
  const std::vector<detail::SimRun> one(runs.begin(), runs.begin() + 6);
  CHECK(detail::plan_batches(one, 2, 8) == Plan{{0, 3}, {3, 6}});
  CHECK(detail::plan_batches(one, 1, 8) == Plan{{0, 6}});
  CHECK(detail::plan_batches({}, 2, 8).empty());
  // Every run is in exactly one batch, in order; the fewest batches that give every worker one (or every run its
  // own when there are fewer runs than workers): full batches and a last one, or near-equal ones.
  for (std::size_t workers : {1, 2, 3, 16})
    for (std::size_t lanes : {1, 2, 4, 8}) {
      const Plan p = detail::plan_batches(runs, workers, lanes);
      const std::size_t full = (runs.size() + lanes - 1) / lanes;
      CHECK(p.size() == std::min(runs.size(), std::max(workers, full)));
      std::size_t next = 0, smallest = runs.size(), largest = 0;
      for (std::size_t b = 0; b < p.size(); ++b) {
        const auto [first, last] = p[b];
        CHECK(first == next);
        CHECK(last > first);
        CHECK(last - first <= lanes);
        if (full >= workers && b + 1 < p.size()) CHECK(last - first == lanes);
        smallest = std::min(smallest, last - first);
        largest = std::max(largest, last - first);
        next = last;
      }
      CHECK(next == runs.size());
      if (full < workers) CHECK(largest - smallest <= 1);
    }
}

namespace {

// Gain sets that differ in every constant of the law and in the shape of the gain functions: power laws inside
// their clamps' band (the library's pow), constant functions (alpha = 1), clamps that always bind, other deltas
// and clamp bounds, sgn and the boundary layer.
std::vector<Gains> mixed_gain_sets() {
  std::vector<Gains> sets;
  sets.push_back(test_gains(Switching::sat));
  sets.push_back(test_gains(Switching::sgn));
  Gains g = test_gains(Switching::sat);
  g.alpha_1 = 1.0;  // k_p constant
  g.lambda = 35;
  g.phi = 0.2;
  sets.push_back(g);
  g = test_gains(Switching::sgn);
  g.alpha_2 = 1.0;  // k_d constant
  g.H = 1.5;
  g.K_p0 = 90;
  sets.push_back(g);
  g = test_gains(Switching::sat);
  g.K_p0 = 4000;  // k_p pinned at K_pmax, k_d at K_dmin
  g.K_d0 = 0.5;
  g.phi = 1.1;
  sets.push_back(g);
  g = test_gains(Switching::sat);
  g.alpha_1 = 1.0;
  g.alpha_2 = 1.0;  // both constant
  g.K_d0 = 4;
  sets.push_back(g);
  // Other deltas and clamp bounds: delta_1, delta_2, K_pmin, K_pmax, K_dmin, K_dmax.
  for (const auto& [sw, c] : {std::pair{Switching::sat, std::array{0.01, 0.2, 120.0, 450.0, 1.5, 7.0}},
                              std::pair{Switching::sgn, std::array{0.0005, 0.02, 150.0, 300.0, 2.5, 5.0}}}) {
    g = test_gains(sw);
    std::tie(g.delta_1, g.delta_2, g.K_pmin, g.K_pmax, g.K_dmin, g.K_dmax) =
        std::tuple{c[0], c[1], c[2], c[3], c[4], c[5]};
    sets.push_back(g);
  }
  return sets;
}

// Each scenario of the zoo with each gain set in turn, so every batch mixes gain sets and plants, through
// simulate() and simulate_batch at widths 4 and 8 for each law; every lane must equal its reference.
void check_mixed_gains(const ProblemSetup& s, const std::vector<Scenario>& zoo, const std::vector<Gains>& sets,
                       std::initializer_list<ControllerType> types, const SimOptions& opt, const std::string& what) {
  for (ControllerType type : types) {
    std::vector<const Scenario*> scenarios;
    std::vector<const Gains*> gains;
    for (std::size_t i = 0; i < zoo.size(); ++i)
      for (std::size_t k = 0; k < 2; ++k) {
        scenarios.push_back(&zoo[i]);
        gains.push_back(&sets[(i + k * 3) % sets.size()]);
      }
    std::vector<SimResult> ref;
    for (std::size_t i = 0; i < scenarios.size(); ++i)
      ref.push_back(simulate(s.model, s.trajectory, type, *gains[i], *scenarios[i], opt));
    for (int width : {4, 8}) {
      const std::vector<SimResult> batch = simulate_batch(s.model, s.trajectory, type, gains, scenarios, opt, width);
      REQUIRE(batch.size() == ref.size());
      for (std::size_t i = 0; i < ref.size(); ++i)
        require_same_run(batch[i], ref[i],
                         fmt::format("{}: {}, width {}, run {} ({}, gain set {})", what, to_string(type), width, i,
                                     scenarios[i]->name, (gains[i] - sets.data())));
    }
  }
}

}  // namespace

TEST_CASE("A batch of several candidates' runs: every lane equals simulate() with its own gains, for each law",
          "[sim][batch]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const std::vector<Scenario> zoo = scenario_zoo(s.problem);
  const std::vector<Gains> sets = mixed_gain_sets();
  SimOptions opt = s.problem.sim;
  opt.record_trace = true;
  check_mixed_gains(s, zoo, sets,
                    {ControllerType::pd, ControllerType::npd, ControllerType::pdsmc, ControllerType::npdsmc}, opt,
                    "mixed gain sets");
  // Every lane's gain functions constant (alpha = 1), with different constants: the kernel's all-constant path.
  std::vector<Gains> constant;
  for (int i = 0; i < 4; ++i) {
    Gains g = test_gains(Switching::sat);
    g.alpha_1 = g.alpha_2 = 1.0;
    g.K_p0 = 160 + 50 * i;
    g.K_d0 = 2.5 + 0.8 * i;
    constant.push_back(g);
  }
  check_mixed_gains(s, zoo, constant, {ControllerType::npd, ControllerType::npdsmc}, opt, "constant gain functions");
  // Distinct gain sets give distinct runs (the lanes do use their own gains).
  const Scenario* nominal[] = {&zoo.front(), &zoo.front()};
  const Gains* two[] = {&sets[0], &sets[2]};
  const auto r = simulate_batch(s.model, s.trajectory, ControllerType::npdsmc, two, nominal, opt, 8);
  CHECK(r[0].metrics.rmse != r[1].metrics.rmse);
  const Gains* one_set[] = {&sets[0]};
  CHECK_THROWS_WITH(simulate_batch(s.model, s.trajectory, ControllerType::npdsmc, one_set, nominal, opt),
                    "simulate_batch: one gain set per scenario expected");
}

TEST_CASE("A batched step allocates nothing: allocations do not grow with the run length, no Eigen heap allocation",
          "[sim][batch]") {
  const Problem pb = load_problem(problem_path("paper-case1.yaml"));
  const DeltaModel model(pb.robot);
  const Trajectory short_traj(model, test::short_line(0.02), 1e-3), long_traj(model, test::short_line(0.08), 1e-3);
  REQUIRE(long_traj.size() > short_traj.size() + 50);
  std::vector<const Scenario*> lanes;
  for (const Scenario& sc : pb.scenarios) lanes.push_back(&sc);  // friction, sine, noise, encoder, delays
  for (bool trace : {false, true}) {
    SimOptions opt = pb.sim;
    opt.record_trace = trace;
    INFO("trace " << trace);
    if (test::counting_heap_allocations()) {
      // fresh: the runs make their disturbance signals (sim/disturbance_signal.hpp); else they find them made.
      for (bool fresh : {true, false}) {
        auto allocations = [&](const Trajectory& traj) {
          (void)simulate_batch(model, traj, ControllerType::npdsmc, test_gains(Switching::sat), lanes, opt);
          if (fresh) detail::clear_disturbance_signals();  // the memo's own tables stay grown: not per step
          const long a0 = test::heap_allocations();
          const auto r = simulate_batch(model, traj, ControllerType::npdsmc, test_gains(Switching::sat), lanes, opt);
          const long a1 = test::heap_allocations();
          for (const SimResult& run : r) REQUIRE(run.status == SimStatus::ok);
          return a1 - a0;
        };
        INFO("fresh " << fresh);
        CHECK(allocations(long_traj) == allocations(short_traj));  // set-up only (results, traces reserved once)
      }
    } else {
      WARN("allocation counting is off under AddressSanitizer; the Release suite runs this part");
    }
    Eigen::internal::set_is_malloc_allowed(false);  // an Eigen heap allocation now aborts the test
    const auto r = simulate_batch(model, long_traj, ControllerType::npdsmc, test_gains(Switching::sat), lanes, opt);
    Eigen::internal::set_is_malloc_allowed(true);
    CHECK(r.size() == lanes.size());
  }
}

TEST_CASE("The C library's tanh is exactly +-1 from |x| = 19.5 on (the batch skips the call there)", "[sim][batch]") {
  // 1 - 2 / (expm1(2|x|) + 2) is within half an ulp of 1 for |x| > 18.7; 19.5 leaves a margin. Every double of
  // [19.5, 19.5 + 2e-10], a dense random sample up to 50, and the large and infinite values.
  long not_one = 0, n = 0;
  for (double x = 19.5; x < 19.5 + 2e-10; x = std::nextafter(x, 100.0), ++n)
    not_one += std::tanh(x) != 1.0 || std::tanh(-x) != -1.0;
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(19.5, 50.0);
  for (int i = 0; i < 200000; ++i, ++n) {
    const double x = u(rng);
    not_one += std::tanh(x) != 1.0 || std::tanh(-x) != -1.0;
  }
  for (double x : {22.0, 1e3, 1e300, std::numeric_limits<double>::infinity()}) not_one += std::tanh(x) != 1.0;
  CHECK(n > 1000);
  CHECK(not_one == 0);
  CHECK(std::tanh(18.0) < 1.0);  // and the threshold is not vacuous
}

TEST_CASE("The kernels' copy of the C library's tanh gives its bits on the whole domain, on each instruction set",
          "[sim][batch]") {
  // Independent of the copy's own start-up check: other arguments (fixed seed), many more of them.
  std::mt19937_64 rng(77);
  std::uniform_real_distribution<double> u(-19.0, 19.0), lg(-55.0, std::log2(19.0));
  std::vector<double> xs;
  for (int i = 0; i < 400000; ++i) {
    xs.push_back(u(rng));
    xs.push_back(std::copysign(std::exp2(lg(rng)), u(rng)));
  }
  const std::vector<std::string> targets = detail::batch_kernel_targets();
  struct Restore {
    ~Restore() { detail::restrict_batch_kernel_target_for_test(-1); }
  } restore;
  int with_copy = 0;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    detail::restrict_batch_kernel_target_for_test(static_cast<int>(i));
    INFO("kernel " << targets[i]);
    if (!detail::batch_kernel_vector_tanh()) continue;  // the library lane by lane: exact by construction
    ++with_copy;
    std::vector<double> out(xs.size());
    detail::batch_kernel_tanh_for_test(xs.data(), out.data(), xs.size());
    long differ = 0, outside = 0;
    for (std::size_t k = 0; k < xs.size(); ++k) {
      if (std::isnan(out[k])) {
        ++outside;
        continue;
      }
      const double ref = std::tanh(xs[k]);
      differ += std::memcmp(&ref, &out[k], sizeof(double)) != 0;
    }
    CHECK(differ == 0);
    CHECK(outside == 0);  // every argument drawn is inside the domain 2^-55 <= |x| < 19
  }
  // The copy is of GNU libc 2.36's tanh and FMA expm1: with that library, an FMA target (AVX2, AVX-512) has it.
  const bool fma_target = std::find_if(targets.begin(), targets.end(), [](const std::string& t) {
                            return t.rfind("AVX", 0) == 0;
                          }) != targets.end();
  if (fma_target && std::string(gnu_get_libc_version()) == "2.36") CHECK(with_copy > 0);
  else WARN("no kernel here uses the copy (C library " << gnu_get_libc_version() << "): friction calls the library");
}

TEST_CASE("The kernels' torque clamp gives saturate()'s bits and flags on every instruction set, edge values included",
          "[sim][batch]") {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> values = {0.0, -0.0, nan, -nan, inf, -inf, 1e300, -1e300, 5e-324, -5e-324};
  std::vector<double> limits = {3.4, 0.6, 1e-300, 5e-324, inf, 1e300};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-8.0, 8.0);
  for (double lim : limits) {
    for (double v : {lim, std::nextafter(lim, 0.0), std::nextafter(lim, inf)}) {
      values.push_back(v);
      values.push_back(-v);
    }
  }
  for (int i = 0; i < 200; ++i) values.push_back(u(rng));
  // Every value on every joint against every limit, the joints of one torque drawn from different values.
  std::vector<double> tau, limit;
  for (std::size_t i = 0; i < values.size(); ++i)
    for (double lim : limits) {
      tau.insert(tau.end(), {values[i], values[(i * 7 + 3) % values.size()], values[(i * 13 + 5) % values.size()]});
      limit.push_back(lim);
    }
  const std::size_t n = limit.size();
  const std::vector<std::string> targets = detail::batch_kernel_targets();
  struct Restore {
    ~Restore() { detail::restrict_batch_kernel_target_for_test(-1); }
  } restore;
  long clamped_runs = 0;
  for (std::size_t t = 0; t < targets.size(); ++t) {
    detail::restrict_batch_kernel_target_for_test(static_cast<int>(t));
    INFO("kernel " << targets[t]);
    std::vector<double> out(3 * n);
    std::unique_ptr<bool[]> clamped(new bool[n]);
    detail::batch_kernel_saturate_for_test(tau.data(), limit.data(), out.data(), clamped.get(), n);
    long differ = 0, flags = 0;
    for (std::size_t i = 0; i < n; ++i) {
      Vec3 ref(tau[3 * i], tau[3 * i + 1], tau[3 * i + 2]);
      const bool sat = saturate(ref, limit[i]);
      differ += std::memcmp(ref.data(), &out[3 * i], 3 * sizeof(double)) != 0;
      flags += sat != clamped[i];
      clamped_runs += sat;
    }
    CHECK(differ == 0);
    CHECK(flags == 0);
  }
  CHECK(clamped_runs > 0);
  // saturate() itself against its formula, on values where the answer is known.
  Vec3 a(4.0, -4.0, 3.4), b(-0.0, nan, -3.4);
  CHECK(saturate(a, 3.4));
  CHECK(a == Vec3(3.4, -3.4, 3.4));
  CHECK(saturate(b, 3.4));
  CHECK((std::signbit(b[0]) && b[0] == 0.0 && std::isnan(b[1]) && b[2] == -3.4));
  Vec3 c(1.0, -2.0, std::nextafter(3.4, 0.0));
  CHECK_FALSE(saturate(c, 3.4));
  CHECK(c == Vec3(1.0, -2.0, std::nextafter(3.4, 0.0)));
}

TEST_CASE("Every instruction set's kernel gives simulate()'s runs: the dispatch picks each in turn", "[sim][batch]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const std::vector<Scenario> zoo = scenario_zoo(s.problem);
  const std::vector<std::string> targets = detail::batch_kernel_targets();
  REQUIRE(!targets.empty());
  CHECK(targets.front() == batch_target());  // the best is the default
  struct Restore {
    ~Restore() { detail::restrict_batch_kernel_target_for_test(-1); }
  } restore;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    detail::restrict_batch_kernel_target_for_test(static_cast<int>(i));
    INFO("kernel " << targets[i] << ", " << batch_lanes(8) << " lanes");
    REQUIRE(std::string(batch_target()) == targets[i]);
    for (Integrator integ : {Integrator::verlet, Integrator::rk4}) {
      SimOptions opt = s.problem.sim;
      opt.integrator = integ;
      opt.substeps = integ == Integrator::rk4 ? 2 : 1;
      opt.record_trace = true;
      check_zoo(s, zoo, ControllerType::npdsmc, test_gains(Switching::sat), opt, targets[i] + " " + to_string(integ));
    }
    // Coulomb friction on every lane: each joint's tanh through the kernel's copy where this target has one.
    std::vector<Scenario> friction = zoo;
    for (Scenario& sc : friction) sc.plant.coulomb = Vec3(0.05, 0.02, 0.08);
    SimOptions traced = s.problem.sim;
    traced.record_trace = true;
    check_zoo(s, friction, ControllerType::npdsmc, test_gains(Switching::sat), traced,
              targets[i] + " friction everywhere");
    // One lane with friction (its joints' tanh packed into one vector of the copy inside an evaluation), the
    // problem's own friction scenario among nominal lanes.
    const Scenario& own = s.problem.scenario("friction");
    const std::vector<Scenario> one = {zoo[0], own, zoo[0], zoo[1], zoo[0], zoo[0]};
    check_zoo(s, one, ControllerType::npdsmc, test_gains(Switching::sat), traced, targets[i] + " one friction lane");
    // Lanes of different candidates side by side (the gains' masks compile differently on each target).
    check_mixed_gains(s, zoo, mixed_gain_sets(), {ControllerType::npd, ControllerType::npdsmc}, traced,
                      targets[i] + " mixed gain sets");
  }
  detail::restrict_batch_kernel_target_for_test(-1);
  CHECK(std::string(batch_target()) == targets.front());
}
