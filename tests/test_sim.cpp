// Simulator: allocation-free steps, integrator accuracy, the exact lumped disturbance (3), statuses.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/margins.hpp>

#include <Eigen/Core>
#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <malloc.h>
#include <new>
#include <random>

#include "../src/sim/disturbance_signal.hpp"
#include "test_helpers.hpp"
#include <utility>

using namespace deltatune;

// Counts every heap allocation of the process (the whole test binary), so a test can see whether the number of
// allocations of a simulation grows with its length. AddressSanitizer replaces operator new itself, so under it
// the counter is off and that test says so (the Release suite runs it).
// It also keeps the bytes allocated through operator new and not yet freed, and their peak (malloc_usable_size of
// each block), so a test can measure what a data structure costs per sample.
static std::atomic<long> g_allocations{0};
static std::atomic<long long> g_live_bytes{0}, g_peak_bytes{0};
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kCountAllocations = false;
#else
constexpr bool kCountAllocations = true;
static void* counted(void* p) {
  if (!p) throw std::bad_alloc();
  ++g_allocations;
  const long long live = g_live_bytes += static_cast<long long>(malloc_usable_size(p));
  long long peak = g_peak_bytes.load();
  while (live > peak && !g_peak_bytes.compare_exchange_weak(peak, live)) {
  }
  return p;
}
static void uncounted(void* p) {
  if (p) g_live_bytes -= static_cast<long long>(malloc_usable_size(p));
  std::free(p);
}
void* operator new(std::size_t n) { return counted(std::malloc(n ? n : 1)); }
void* operator new[](std::size_t n) { return counted(std::malloc(n ? n : 1)); }
void operator delete(void* p) noexcept { uncounted(p); }
void operator delete(void* p, std::size_t) noexcept { uncounted(p); }
void operator delete[](void* p) noexcept { uncounted(p); }
void operator delete[](void* p, std::size_t) noexcept { uncounted(p); }
#endif
namespace deltatune::test {
long long heap_live_bytes();  // declared where they are used (tests/test_fit.cpp)
long long heap_peak_bytes_reset();
long long heap_peak_bytes();
}  // namespace deltatune::test
long deltatune::test::heap_allocations() { return g_allocations.load(); }
long long deltatune::test::heap_live_bytes() { return g_live_bytes.load(); }
long long deltatune::test::heap_peak_bytes_reset() { return g_peak_bytes.exchange(g_live_bytes.load()); }
long long deltatune::test::heap_peak_bytes() { return g_peak_bytes.load(); }
bool deltatune::test::counting_heap_allocations() { return kCountAllocations; }

namespace {

std::string problem_path(const char* name) { return std::string(DELTATUNE_SOURCE_DIR) + "/problems/" + name; }

Gains test_gains(Switching sw) { return test::moderate_gains(sw); }

TrajectorySpec short_path(double dx) { return test::short_line(dx); }

// Allocations of a short and a long run of the same set-up: equal when a step allocates nothing. fresh: each run
// makes its disturbance signals (sim/disturbance_signal.hpp) anew; otherwise it finds them made by a run before.
std::pair<long, long> allocations_short_long(const DeltaModel& model, const Trajectory& short_traj,
                                             const Trajectory& long_traj, const Scenario& sc, const SimOptions& opt,
                                             bool fresh) {
  auto allocations = [&](const Trajectory& traj) {
    (void)simulate(model, traj, ControllerType::npdsmc, test_gains(Switching::sat), sc, opt);
    if (fresh) detail::clear_disturbance_signals();  // the memo's own tables stay grown: that is not per step
    const long a0 = g_allocations.load();
    const SimResult r = simulate(model, traj, ControllerType::npdsmc, test_gains(Switching::sat), sc, opt);
    const long a1 = g_allocations.load();
    REQUIRE(r.status == SimStatus::ok);
    return a1 - a0;
  };
  return {allocations(short_traj), allocations(long_traj)};
}

}  // namespace

TEST_CASE("A simulation step allocates nothing: allocations do not grow with the run length", "[sim]") {
  if (!kCountAllocations) {
    WARN("allocation counting is off under AddressSanitizer; the Release suite runs this test");
    return;
  }
  const Problem pb = load_problem(problem_path("paper-case1.yaml"));
  const DeltaModel model(pb.robot);
  const Trajectory short_traj(model, short_path(0.02), 1e-3), long_traj(model, short_path(0.08), 1e-3);
  REQUIRE(long_traj.size() > short_traj.size() + 50);
  for (bool trace : {false, true}) {
    for (Integrator integ : {Integrator::verlet, Integrator::rk2, Integrator::rk4, Integrator::semi_implicit_euler}) {
      SimOptions opt = pb.sim;
      opt.integrator = integ;
      opt.record_trace = trace;
      Scenario noise = pb.scenario("noise_encoder");  // exercises noise, quantisation and the velocity estimate
      noise.plant.viscous = Vec3::Constant(0.01);
      noise.plant.coulomb = Vec3::Constant(0.05);
      for (const Scenario& sc : {noise, pb.scenario("sine_disturbance")})
        for (bool fresh : {true, false}) {
          INFO("integrator " << to_string(integ) << ", trace " << trace << ", " << sc.name << ", fresh " << fresh);
          const auto [short_run, long_run] = allocations_short_long(model, short_traj, long_traj, sc, opt, fresh);
          CHECK(long_run == short_run);  // only set-up allocations, the same for both lengths
        }
    }
  }
}

TEST_CASE("A simulation makes no Eigen heap allocation (EIGEN_RUNTIME_NO_MALLOC)", "[sim]") {
  const Problem pb = load_problem(problem_path("paper-case1.yaml"));
  const DeltaModel model(pb.robot);
  const Trajectory traj(model, pb.trajectory, pb.period());
  Eigen::internal::set_is_malloc_allowed(false);  // an Eigen heap allocation now aborts the test
  const SimResult r =
      simulate(model, traj, ControllerType::npdsmc, test_gains(Switching::sat), pb.scenarios.front(), pb.sim);
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(r.status == SimStatus::ok);
}

TEST_CASE("Default integration keeps every RMSE within 1% of a run with 10x finer sub-steps (NPD-SMC, boundary layer)",
          "[sim]") {
  for (const char* name : {"paper-case1.yaml", "paper-case2.yaml"}) {
    const ProblemSetup s(load_problem(problem_path(name)));
    SimOptions fine = s.problem.sim;
    fine.integrator = Integrator::rk4;
    fine.substeps = 10 * s.problem.sim.substeps;
    int checked = 0;
    for (const Scenario& sc : s.problem.scenarios) {
      // Encoder quantisation maps a 1e-9 rad difference of state to a whole count (2 pi / (4096 r_g) = 1.3e-4 rad),
      // so two integrators' runs part ways there whatever their accuracy: such scenarios measure sensitivity, not
      // integration error, and are left out of this claim.
      if (sc.plant.loop.encoder_counts > 0) continue;
      const SimResult a =
          simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), sc, s.problem.sim);
      const SimResult b = simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), sc, fine);
      INFO(name << " scenario " << sc.name);
      REQUIRE(a.status == SimStatus::ok);
      REQUIRE(b.status == SimStatus::ok);
      const double pairs[4][2] = {{a.metrics.rmse_x, b.metrics.rmse_x}, {a.metrics.rmse_y, b.metrics.rmse_y},
                                  {a.metrics.rmse_z, b.metrics.rmse_z}, {a.metrics.rmse, b.metrics.rmse}};
      for (const auto& p : pairs) CHECK(std::abs(p[0] - p[1]) <= 0.01 * p[1]);
      ++checked;
    }
    // nominal, payload_30g, friction and sine_disturbance: every shipped scenario but noise_encoder.
    INFO(name);
    REQUIRE(checked >= 4);
  }
}

TEST_CASE(
    "The semi-implicit Euler integrator is measurably less accurate than the default (the choice is evidence-based)",
    "[sim]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  SimOptions fine = s.problem.sim, euler = s.problem.sim;
  fine.integrator = Integrator::rk4;
  fine.substeps = 10;
  euler.integrator = Integrator::semi_implicit_euler;
  euler.substeps = 1;
  const Scenario& sc = s.problem.scenarios.front();
  const double ref =
      simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), sc, fine).metrics.rmse;
  const double def =
      simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), sc, s.problem.sim)
          .metrics.rmse;
  const double eul =
      simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), sc, euler).metrics.rmse;
  CHECK(std::abs(def - ref) < 0.001 * ref);
  CHECK(std::abs(eul - ref) > 0.05 * ref);
}

TEST_CASE("RMSE follows (34)-(35) and the trace holds the run", "[sim]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  SimOptions opt = s.problem.sim;
  opt.record_trace = true;
  const SimResult r = simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat),
                               s.problem.scenarios.front(), opt);
  REQUIRE(r.status == SimStatus::ok);
  REQUIRE(r.trace);
  const Trace& tr = *r.trace;
  REQUIRE(tr.t.size() == s.trajectory.size());
  double sx = 0, sy = 0, sz = 0, peak = 0;
  for (std::size_t k = 0; k < tr.t.size(); ++k) {
    const Vec3 e = tr.x[k] - tr.x_d[k];
    sx += e.x() * e.x();
    sy += e.y() * e.y();
    sz += e.z() * e.z();
    peak = std::max(peak, tr.tau[k].cwiseAbs().maxCoeff());
    Vec3 xfk;
    REQUIRE(forward_kinematics(s.model, tr.q[k], xfk) == KinStatus::ok);
    CHECK((xfk - tr.x[k]).norm() < 1e-12);  // the traced position is FK of the traced joints
  }
  const double n = static_cast<double>(tr.t.size());
  CHECK(r.metrics.rmse_x == Approx(std::sqrt(sx / n)).epsilon(1e-12));
  CHECK(r.metrics.rmse_y == Approx(std::sqrt(sy / n)).epsilon(1e-12));
  CHECK(r.metrics.rmse_z == Approx(std::sqrt(sz / n)).epsilon(1e-12));
  CHECK(r.metrics.rmse == Approx(std::sqrt((sx + sy + sz) / n)).epsilon(1e-12));
  CHECK(r.metrics.peak_torque == Approx(peak));
  CHECK(r.metrics.rmse > 0);
}

TEST_CASE(
    "The lumped disturbance d(t) of (3) is zero for the nominal plant, w(t) when only w differs, Delta m J^T (xddot + "
    "g e_z) for a payload",
    "[sim]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  SimOptions opt = s.problem.sim;
  opt.record_trace = true;
  Scenario nominal;
  nominal.plant.loop.torque_limit = 100;
  const SimResult r0 =
      simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), nominal, opt);
  REQUIRE(r0.status == SimStatus::ok);
  CHECK(r0.metrics.max_d_norm < 1e-9);  // roundoff only (torques ~1 N m)

  Scenario step = nominal;
  step.plant.disturbance.kind = DisturbanceKind::step;
  step.plant.disturbance.amplitude = Vec3(0.1, -0.2, 0.3);
  step.plant.disturbance.start = 0.1;
  const SimResult r1 = simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), step, opt);
  REQUIRE(r1.status == SimStatus::ok);
  for (std::size_t k = 0; k < r1.trace->t.size(); ++k) {
    const Vec3 w = r1.trace->t[k] < 0.1 ? Vec3::Zero() : step.plant.disturbance.amplitude;
    CHECK((r1.trace->d[k] - w).norm() < 1e-9);
  }

  // A payload changes M and G: d = Delta M qddot + Delta C qdot + Delta G, and its norm is of order the payload's
  // weight torque.
  Scenario payload = nominal;
  payload.plant.payload = 0.03;
  const SimResult r2 =
      simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), payload, opt);
  REQUIRE(r2.status == SimStatus::ok);
  CHECK(r2.metrics.max_d_norm > 0.03 * 9.81 * 0.05);  // > weight times a small lever (|J| ~ 0.1-0.2 m/rad)

  // Closed form (docs/design.md §4, Codourey): M = I_b I + m_nt J^T J, C = m_nt J^T Jdot, G = -k_b cos q + m_nt g J^T
  // e_z, and a payload changes only m_nt, by Delta m. So d = Delta m J^T (J qddot + Jdot qdot + g e_z) = Delta m J^T
  // (xddot + g e_z) with xddot the plate's acceleration (gravity is (0, 0, -g), z up: docs/design.md §3). Here xddot
  // comes from the traced motion alone, J from compute_kinematics at the traced joints: nothing of the simulator's
  // dynamics is reused.
  //
  // Difference scheme: the torque is held over each period [t_k, t_k + T], and the traced d_k uses the acceleration
  // just after t_k (under tau_k). A central difference across t_k would mix in the acceleration under tau_(k-1),
  // wrong by half the jump where tau jumps (measured: 0.08 N m of max ||d|| 0.15 N m where the path's acceleration
  // switches). So xddot(t_k+) is taken from the period that follows t_k only, by the cubic Hermite interpolant of
  // x and xdot = J qdot at both ends of it: xddot(t_k+) = (6 (x_(k+1) - x_k) - T (4 xdot_k + 2 xdot_(k+1))) / T^2,
  // exact for a cubic, error ~ T^2 |d4x/dt4| / 6 within a period where tau is constant and the motion smooth.
  // This is the truth when the traced motion solves the ODE within each period: with RK4 and 4 sub-steps it does
  // (measured worst 2.3e-6 N m, 1.5e-5 of max ||d||; tolerance 0.1 %). The default velocity Verlet runs too: its
  // step is a parabola in q with the start acceleration while its end velocity averages two accelerations, an O(T)
  // mismatch the Hermite scheme reads as acceleration (measured worst 0.8 % of max ||d||; tolerance 2 %).
  const DeltaModel plant(plant_params(s.model.params(), payload.plant));
  const double dm = plant.m_nt() - s.model.m_nt();
  REQUIRE(dm == Approx(0.03).epsilon(1e-12));
  REQUIRE(plant.I_b() == s.model.I_b());
  REQUIRE(plant.arm_gravity_lever() == s.model.arm_gravity_lever());
  SimOptions rk4 = opt;
  rk4.integrator = Integrator::rk4;
  rk4.substeps = 4;
  const std::pair<const SimOptions*, double> runs[2] = {{&rk4, 1e-3}, {&opt, 0.02}};
  for (const auto& [o, rel_tol] : runs) {
    const SimResult r3 =
        simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), payload, *o);
    REQUIRE(r3.status == SimStatus::ok);
    const Trace& tr = *r3.trace;
    REQUIRE(tr.t.size() == s.trajectory.size());
    REQUIRE(tr.t.size() > 100);
    const double T = payload.plant.loop.period;
    double worst = 0, max_d = 0;
    std::size_t checked = 0, worst_k = 0;
    DeltaData d0, d1;
    for (std::size_t k = 0; k + 1 < tr.t.size(); ++k) {
      REQUIRE(compute_kinematics(s.model, d0, tr.q[k], tr.qdot[k]) == KinStatus::ok);
      REQUIRE(compute_kinematics(s.model, d1, tr.q[k + 1], tr.qdot[k + 1]) == KinStatus::ok);
      const Vec3 xddot = (6.0 * (tr.x[k + 1] - tr.x[k]) - T * (4.0 * d0.xdot + 2.0 * d1.xdot)) / (T * T);
      const Vec3 expected = dm * d0.J.transpose() * (xddot + s.model.gravity() * Vec3::UnitZ());
      const double err = (tr.d[k] - expected).norm();
      if (err > worst) worst = err, worst_k = k;
      max_d = std::max(max_d, tr.d[k].norm());
      ++checked;
    }
    INFO("integrator " << to_string(o->integrator) << " x " << o->substeps
                       << ": worst |d - Delta m J^T (xddot + g e_z)| = " << worst << " N m at t = " << tr.t[worst_k]
                       << " s, d = " << tr.d[worst_k].transpose() << ", max ||d|| = " << max_d << " N m");
    REQUIRE(checked == tr.t.size() - 1);
    CHECK(std::max(max_d, tr.d.back().norm()) == Approx(r3.metrics.max_d_norm).epsilon(1e-12));
    CHECK(max_d > 0.03 * 9.81 * 0.05);
    CHECK(worst < rel_tol * max_d);
  }
}

TEST_CASE("A diverging run ends early with a status and a finite penalty, never an exception or NaN", "[sim]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  Gains g = test_gains(Switching::sgn);
  g.K_dmin = g.K_dmax = g.K_d0 = 200;  // K_d T / M >> 2: the sampled derivative loop is unstable
  Scenario sc;
  sc.plant.loop.torque_limit = 1e6;
  SimResult r;
  REQUIRE_NOTHROW(r = simulate(s.model, s.trajectory, ControllerType::npdsmc, g, sc, s.problem.sim));
  CHECK(r.status != SimStatus::ok);
  CHECK(r.end_time < s.trajectory.duration());
  const double cost = r.rmse_or_penalty(s.trajectory.duration());
  CHECK(std::isfinite(cost));
  CHECK(cost >= 1.0);
  CHECK(std::isfinite(r.metrics.rmse));
  CHECK_FALSE(r.message.empty());
}

TEST_CASE("Torque saturation caps every torque at the limit and reports the saturated fraction", "[sim]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  Scenario sc;
  sc.plant.loop.torque_limit = 0.3;  // far below what the path needs
  const SimResult r =
      simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), sc, s.problem.sim);
  CHECK(r.metrics.peak_torque <= 0.3 + 1e-15);
  CHECK(r.metrics.saturated_fraction > 0.05);
}

TEST_CASE("Seeded noise is reproducible and the seed matters", "[sim]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  Scenario sc = s.problem.scenario("noise_encoder");
  const auto run = [&](std::uint64_t seed) {
    Scenario c = sc;
    c.plant.disturbance.seed = seed;
    return simulate(s.model, s.trajectory, ControllerType::npdsmc, test_gains(Switching::sat), c, s.problem.sim)
        .metrics.rmse;
  };
  CHECK(run(7) == run(7));
  CHECK(run(7) != run(8));
}

TEST_CASE("The prepared gain schedule gives the same gains as (13)-(14) evaluated directly", "[sim][control]") {
  // Random gain sets with alpha below, at and above 1, and errors spanning the clamps and delta.
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    Gains g;
    g.K_p0 = std::exp(std::log(1.0) + U(rng) * std::log(1000.0));
    g.K_d0 = std::exp(U(rng) * std::log(50.0));
    g.K_pmin = 10 * U(rng) * 20;
    g.K_pmax = g.K_pmin + 1 + 500 * U(rng);
    g.K_dmin = U(rng) * 5;
    g.K_dmax = g.K_dmin + 0.1 + 10 * U(rng);
    const double alphas[3] = {0.2 + 0.7 * U(rng), 1.0, 1.0 + U(rng)};
    g.alpha_1 = alphas[trial % 3];
    g.alpha_2 = alphas[(trial / 3) % 3];
    g.delta_1 = 1e-4 + 0.05 * U(rng);
    g.delta_2 = 1e-3 + U(rng);
    const GainSchedule sched(g);
    for (int k = 0; k < 50; ++k) {
      const double e = (U(rng) - 0.5) * std::pow(10.0, -5 + 5 * U(rng));
      // Relative 1e-12: the two paths differ only by the rounding of pow at the clamp thresholds.
      CHECK(sched.kp(e) == Approx(kp_gain(g, e)).epsilon(1e-12));
      CHECK(sched.kd(e) == Approx(kd_gain(g, e)).epsilon(1e-12));
    }
  }
}

namespace {

Gains pd_gains(double kp, double kd) {
  Gains g;
  g.K_p0 = g.K_pmin = g.K_pmax = kp;
  g.K_d0 = g.K_dmin = g.K_dmax = kd;
  g.lambda = 1;
  g.delta_1 = 0.01;
  g.delta_2 = 0.1;
  return g;
}

}  // namespace

TEST_CASE("Delay kinds: the measurement kind chases a phantom error qdot_d d T on a constant-velocity path, the "
          "computation kind does not", "[sim]") {
  Problem pb = load_problem(problem_path("paper-case1.yaml"));
  pb.trajectory.segments = {SegmentSpec{SegmentType::line, Vec3(0.10, 0.0, -0.37)}};
  pb.trajectory.start = Vec3(-0.10, 0.0, -0.37);
  pb.trajectory.profile = TimeProfile::trapezoidal;
  pb.trajectory.v_max = 0.25;  // cruise at 0.25 m/s for 0.75 s
  pb.trajectory.a_max = 5.0;
  const ProblemSetup s(pb);
  const Gains g = pd_gains(139, 1.5);  // PM 46 deg, GM 9.6 dB at delay 1: stable up to delay 3
  auto run = [&](int d, DelayKind kind) {
    Scenario sc;
    sc.plant.loop.delay_steps = d;
    sc.plant.loop.delay_kind = kind;
    SimOptions o = s.problem.sim;
    o.record_trace = true;
    SimResult r = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, o);
    REQUIRE(r.status == SimStatus::ok);
    return r;
  };
  const SimResult r0 = run(0, DelayKind::computation);
  const std::size_t k = static_cast<std::size_t>(0.45 / s.problem.period());  // mid-cruise
  REQUIRE(k < r0.trace->t.size());
  const Vec3 qdot_d = r0.trace->qdot_d[k];
  REQUIRE(qdot_d.cwiseAbs().maxCoeff() > 0.5);  // rad/s: the phantom error is well above the rounding
  const Vec3 e0 = r0.trace->q_d[k] - r0.trace->q[k];
  int checked = 0;
  for (int d : {1, 2}) {
    const double T = s.problem.period();
    const SimResult rc = run(d, DelayKind::computation), rm = run(d, DelayKind::measurement);
    const Vec3 ec = rc.trace->q_d[k] - rc.trace->q[k], em = rm.trace->q_d[k] - rm.trace->q[k];
    const Vec3 phantom = qdot_d * d * T;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(phantom[i]) < 2e-4) continue;
      CHECK(std::abs(ec[i] - e0[i]) < 0.1 * std::abs(phantom[i]));
      CHECK(std::abs(em[i] - e0[i] + phantom[i]) < 0.2 * std::abs(phantom[i]));
      ++checked;
    }
  }
  REQUIRE(checked >= 4);
}

TEST_CASE("The nonlinear loop agrees with the linear margins: unstable by the spectral radius at delay d diverges or "
          "saturates there, inside the margins it does not", "[sim][margins]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const TheoremBounds b = estimate_bounds(s.model, s.trajectory, BoundsOptions{}, std::nullopt);
  const double J_lo = b.beta_1.value, J_hi = b.beta_2.value;
  int checked = 0;
  for (int d : {1, 2}) {
    for (DelayKind kind : {DelayKind::computation, DelayKind::measurement}) {
      Scenario sc;
      sc.plant.loop.period = s.problem.period();
      sc.plant.loop.delay_steps = d;
      sc.plant.loop.delay_kind = kind;
      const LoopOptions& lp = sc.plant.loop;  // the simulated loop is the analysed one
      // Inside: a PD with margins at this delay. Outside: scaled until every inertia of [beta_1, beta_2] is unstable.
      const double kp = d == 1 ? 139 : 70, kd = d == 1 ? 1.5 : 0.9;
      const MarginAnalysis in =
          analyse_margins(ControllerType::pd, pd_gains(kp, kd), J_lo, J_hi, lp, MarginTargets{}, {5});
      REQUIRE(in.worst_spectral_radius < 1.0);
      const SimResult ok = simulate(s.model, s.trajectory, ControllerType::pd, pd_gains(kp, kd), sc, s.problem.sim);
      CHECK(ok.status == SimStatus::ok);
      CHECK(ok.metrics.saturated_fraction == 0.0);
      double f = 1.0;
      while (spectral_radius(lp, J_hi, f * kp, f * kd) < 1.0) f *= 1.1;
      f *= 1.1;
      REQUIRE(spectral_radius(lp, J_lo, f * kp, f * kd) > 1.0);
      const SimResult bad =
          simulate(s.model, s.trajectory, ControllerType::pd, pd_gains(f * kp, f * kd), sc, s.problem.sim);
      CHECK((bad.status != SimStatus::ok || bad.metrics.saturated_fraction > 0.05));
      ++checked;
    }
  }
  REQUIRE(checked == 4);
}

// ---- Model-based feedforward (sim/feedforward.hpp): tau = sat(tau_ff + (10)) ----

namespace {

// RMSE (34) of the traced plate position over samples k >= k0 [m].
double rmse_from(const Trace& tr, std::size_t k0) {
  double se = 0;
  std::size_t n = 0;
  for (std::size_t k = k0; k < tr.t.size(); ++k, ++n) se += (tr.x[k] - tr.x_d[k]).squaredNorm();
  return n > 0 ? std::sqrt(se / static_cast<double>(n)) : 0.0;
}

Feedforward inverse_dynamics_ff(std::optional<FeedforwardModel> model = std::nullopt,
                                FeedforwardTiming timing = FeedforwardTiming::midpoint) {
  Feedforward ff;
  ff.kind = FeedforwardKind::inverse_dynamics;
  ff.model = std::move(model);
  ff.source = ff.model ? "test model" : "nominal";
  ff.timing = timing;
  return ff;
}

}  // namespace

TEST_CASE("Feedforward from the exact plant model, no disturbance: the RMSE is below 2% of the feedback-only RMSE "
          "(robust PD, one and two periods of computation delay)", "[sim][feedforward]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const Gains g = pd_gains(139, 1.5);  // PM 46 deg, GM 9.6 dB at delay 1 (the delay-kinds test above)
  const std::size_t k0 = 20;           // after the first periods (20 ms)
  int checked = 0;
  for (int d : {1, 2}) {
    Scenario sc = s.problem.scenarios.front();
    REQUIRE(sc.plant.loop.delay_kind == DelayKind::computation);
    sc.plant.loop.delay_steps = d;
    SimOptions fb = s.problem.sim;
    fb.record_trace = true;
    SimOptions ff = fb;
    ff.feedforward = inverse_dynamics_ff();  // the nominal model is the plant here
    const SimResult a = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, fb);
    const SimResult b = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, ff);
    REQUIRE(a.status == SimStatus::ok);
    REQUIRE(b.status == SimStatus::ok);
    const double ea = rmse_from(*a.trace, k0), eb = rmse_from(*b.trace, k0);
    INFO("delay " << d << ": feedback only " << ea * 1e3 << " mm, with feedforward " << eb * 1e3 << " mm");
    CHECK(ea > 5e-4);  // the feedback alone is of order 0.7 mm on this path
    CHECK(eb < 0.02 * ea);
    CHECK(b.metrics.rmse < 0.02 * a.metrics.rmse);  // over the whole run too
    CHECK(b.metrics.saturated_fraction == 0.0);
    // The trace holds the feedforward part; with the exact model it is the torque the path needs.
    REQUIRE(b.trace->tau_ff.size() == b.trace->t.size());
    CHECK(a.trace->tau_ff.empty());
    ++checked;
  }
  REQUIRE(checked == 2);
}

TEST_CASE("Feedforward timing: the zero-order hold's mean torque (midpoint) tracks better than the sample at the "
          "start of the hold", "[sim][feedforward]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const Gains g = pd_gains(139, 1.5);
  const Scenario& sc = s.problem.scenarios.front();
  SimOptions mid = s.problem.sim, start = s.problem.sim;
  mid.feedforward = inverse_dynamics_ff(std::nullopt, FeedforwardTiming::midpoint);
  start.feedforward = inverse_dynamics_ff(std::nullopt, FeedforwardTiming::sample);
  const SimResult a = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, mid);
  const SimResult b = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, start);
  REQUIRE(a.status == SimStatus::ok);
  REQUIRE(b.status == SimStatus::ok);
  INFO("midpoint " << a.metrics.rmse * 1e3 << " mm, sample " << b.metrics.rmse * 1e3 << " mm");
  CHECK(a.metrics.rmse < 0.8 * b.metrics.rmse);  // measured 0.0080 against 0.0129 mm on paper-case1
  CHECK(Feedforward{}.timing == FeedforwardTiming::midpoint);  // the default is the better one
}

TEST_CASE("A payload the feedforward model does not know: the RMSE lies between feedback only and feedforward from "
          "the model that knows the payload", "[sim][feedforward]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const Gains g = pd_gains(139, 1.5);
  const Scenario& sc = s.problem.scenario("payload_30g");
  REQUIRE(sc.plant.payload == Approx(0.030));
  const DeltaModel plant(plant_params(s.model.params(), sc.plant));
  SimOptions none = s.problem.sim, nominal = s.problem.sim, knows = s.problem.sim;
  nominal.feedforward = inverse_dynamics_ff();
  knows.feedforward = inverse_dynamics_ff(FeedforwardModel::of(plant));
  CHECK(knows.feedforward.model->m_nt == Approx(FeedforwardModel::of(s.model).m_nt + 0.030));
  const SimResult a = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, none);
  const SimResult b = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, nominal);
  const SimResult c = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, knows);
  REQUIRE(a.status == SimStatus::ok);
  REQUIRE(b.status == SimStatus::ok);
  REQUIRE(c.status == SimStatus::ok);
  INFO("feedback only " << a.metrics.rmse * 1e3 << " mm, nominal feedforward " << b.metrics.rmse * 1e3
                        << " mm, payload-aware feedforward " << c.metrics.rmse * 1e3 << " mm");
  CHECK(c.metrics.rmse < b.metrics.rmse);
  CHECK(b.metrics.rmse < a.metrics.rmse);
  // The model that knows the payload is exact here: as good as the nominal model on the nominal plant (< 2%).
  CHECK(c.metrics.rmse < 0.02 * a.metrics.rmse);
  // The model error costs something measurable: the nominal feedforward keeps more than 5% of the error.
  CHECK(b.metrics.rmse > 0.05 * a.metrics.rmse);
}

TEST_CASE("Gravity feedforward adds G^(q_d) only, and inverse dynamics with identified friction cancels the plant's "
          "friction", "[sim][feedforward]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const Gains g = pd_gains(139, 1.5);
  // Gravity alone: on the nominal plant it removes the static droop G / K_p, so it lies between.
  {
    const Scenario& sc = s.problem.scenarios.front();
    SimOptions none = s.problem.sim, grav = s.problem.sim, full = s.problem.sim;
    grav.feedforward.kind = FeedforwardKind::gravity;
    full.feedforward = inverse_dynamics_ff();
    const double a = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, none).metrics.rmse;
    const double b = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, grav).metrics.rmse;
    const double c = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, full).metrics.rmse;
    INFO("none " << a * 1e3 << " mm, gravity " << b * 1e3 << " mm, inverse dynamics " << c * 1e3 << " mm");
    CHECK(b < a);
    CHECK(c < b);
  }
  // On a rest hold the gravity feedforward is the whole torque: tau_ff = G(q_d) exactly, the error stays ~0.
  {
    Problem pb = load_problem(problem_path("paper-case1.yaml"));
    pb.trajectory.segments = {SegmentSpec{SegmentType::line, Vec3(0.0, 0.0, -0.371)}};  // 1 mm, then rest
    pb.trajectory.hold_end = 0.3;
    const ProblemSetup h(pb);
    SimOptions o = h.problem.sim;
    o.record_trace = true;
    o.feedforward.kind = FeedforwardKind::gravity;
    const SimResult r = simulate(h.model, h.trajectory, ControllerType::pd, g, h.problem.scenarios.front(), o);
    REQUIRE(r.status == SimStatus::ok);
    const std::size_t k = r.trace->t.size() - 1;
    DeltaData dd;
    REQUIRE(compute_dynamics(h.model, dd, r.trace->q_d[k], Vec3::Zero()) == KinStatus::ok);
    CHECK((r.trace->tau_ff[k] - dd.G).norm() < 1e-12);
    SimOptions fb = h.problem.sim;
    const SimResult r0 = simulate(h.model, h.trajectory, ControllerType::pd, g, h.problem.scenarios.front(), fb);
    INFO("final error with gravity feedforward " << r.metrics.final_error * 1e6 << " um, without "
                                                 << r0.metrics.final_error * 1e6 << " um");
    CHECK(r.metrics.final_error < 0.01 * r0.metrics.final_error);
  }
  // Friction: a model with the plant's viscous and Coulomb friction (as fit identifies them) does better than one
  // without, and matches the frictionless case.
  {
    const Scenario& sc = s.problem.scenario("friction");
    REQUIRE(sc.plant.viscous != Vec3::Zero());
    FeedforwardModel with = FeedforwardModel::of(s.model);
    with.viscous = sc.plant.viscous;
    with.coulomb = sc.plant.coulomb;
    with.coulomb_velocity = sc.plant.coulomb_velocity;
    SimOptions a = s.problem.sim, b = s.problem.sim;
    a.feedforward = inverse_dynamics_ff();
    b.feedforward = inverse_dynamics_ff(with);
    const double ra = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, a).metrics.rmse;
    const double rb = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, b).metrics.rmse;
    const double r_nominal =
        simulate(s.model, s.trajectory, ControllerType::pd, g, s.problem.scenarios.front(), a).metrics.rmse;
    INFO("friction plant: frictionless model " << ra * 1e3 << " mm, model with friction " << rb * 1e3 << " mm");
    CHECK(rb < 0.2 * ra);
    CHECK(rb < 2.0 * r_nominal);
  }
}

TEST_CASE("Saturation applies to the sum of feedforward and feedback", "[sim][feedforward]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  Scenario sc = s.problem.scenarios.front();
  // First measure the feedforward torque the path needs, then cap below its peak.
  SimOptions o = s.problem.sim;
  o.record_trace = true;
  o.feedforward = inverse_dynamics_ff();
  const SimResult free_run = simulate(s.model, s.trajectory, ControllerType::pd, pd_gains(139, 1.5), sc, o);
  REQUIRE(free_run.status == SimStatus::ok);
  double ff_peak = 0;
  for (const Vec3& v : free_run.trace->tau_ff) ff_peak = std::max(ff_peak, v.cwiseAbs().maxCoeff());
  REQUIRE(ff_peak > 0.3);
  sc.plant.loop.torque_limit = 0.6 * ff_peak;
  // With no feedback, tau must be exactly sat(tau_ff) at every traced sample.
  const SimResult r = simulate(s.model, s.trajectory, ControllerType::pd, pd_gains(0, 0), sc, o);
  REQUIRE(r.trace);
  REQUIRE(r.trace->t.size() > 10);
  int clipped = 0;
  for (std::size_t k = 0; k < r.trace->t.size(); ++k)
    for (int i = 0; i < 3; ++i) {
      const double ff = r.trace->tau_ff[k][i];
      const double expected = std::max(-sc.plant.loop.torque_limit, std::min(ff, sc.plant.loop.torque_limit));
      CHECK(r.trace->tau[k][i] == expected);
      clipped += std::abs(ff) > sc.plant.loop.torque_limit ? 1 : 0;
    }
  CHECK(clipped > 0);
  CHECK(r.metrics.peak_torque <= sc.plant.loop.torque_limit);
  CHECK(r.metrics.saturated_fraction > 0.0);
  // With feedback too, every torque stays within the limit and the steps at the limit are counted.
  const SimResult rf = simulate(s.model, s.trajectory, ControllerType::pd, pd_gains(139, 1.5), sc, o);
  CHECK(rf.metrics.peak_torque <= sc.plant.loop.torque_limit);
  CHECK(rf.metrics.saturated_fraction > 0.0);
}

TEST_CASE("Delay kinds with feedforward: the feedforward is not delayed, and the measurement kind still chases the "
          "phantom error qdot_d d T, the computation kind does not", "[sim][feedforward]") {
  Problem pb = load_problem(problem_path("paper-case1.yaml"));
  pb.trajectory.segments = {SegmentSpec{SegmentType::line, Vec3(0.10, 0.0, -0.37)}};
  pb.trajectory.start = Vec3(-0.10, 0.0, -0.37);
  pb.trajectory.profile = TimeProfile::trapezoidal;
  pb.trajectory.v_max = 0.25;
  pb.trajectory.a_max = 5.0;
  const ProblemSetup s(pb);
  const Gains g = pd_gains(139, 1.5);
  const double T = s.problem.period();
  auto run = [&](int d, DelayKind kind) {
    Scenario sc;
    sc.plant.loop.delay_steps = d;
    sc.plant.loop.delay_kind = kind;
    SimOptions o = s.problem.sim;
    o.record_trace = true;
    o.feedforward = inverse_dynamics_ff();
    SimResult r = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, o);
    REQUIRE(r.status == SimStatus::ok);
    return r;
  };
  const std::size_t k = static_cast<std::size_t>(0.45 / T);  // mid-cruise
  const SimResult r0 = run(0, DelayKind::computation);
  REQUIRE(k < r0.trace->t.size());
  const Vec3 qdot_d = r0.trace->qdot_d[k];
  int checked = 0;
  for (int d : {1, 2}) {
    const SimResult rc = run(d, DelayKind::computation), rm = run(d, DelayKind::measurement);
    // The feedforward is the same series whatever the delay (the reference is known ahead).
    for (std::size_t j = 0; j < r0.trace->t.size(); ++j) {
      REQUIRE(rc.trace->tau_ff[j] == r0.trace->tau_ff[j]);
      REQUIRE(rm.trace->tau_ff[j] == r0.trace->tau_ff[j]);
    }
    const Vec3 ec = rc.trace->q_d[k] - rc.trace->q[k], em = rm.trace->q_d[k] - rm.trace->q[k];
    const Vec3 phantom = qdot_d * d * T;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(phantom[i]) < 2e-4) continue;
      // With the exact model the computation kind tracks to well below the phantom error; the measurement kind's
      // law nulls q_d(k) - q(k - d), so q runs ahead by qdot_d d T: q_d - q = -qdot_d d T, as without feedforward.
      CHECK(std::abs(ec[i]) < 0.05 * std::abs(phantom[i]));
      CHECK(std::abs(em[i] + phantom[i]) < 0.2 * std::abs(phantom[i]));
      ++checked;
    }
  }
  REQUIRE(checked >= 4);
}

TEST_CASE("A simulation step with feedforward allocates nothing", "[sim][feedforward]") {
  if (!kCountAllocations) {
    WARN("allocation counting is off under AddressSanitizer; the Release suite runs this test");
    return;
  }
  const Problem pb = load_problem(problem_path("paper-case1.yaml"));
  const DeltaModel model(pb.robot);
  const Trajectory short_traj(model, short_path(0.02), 1e-3), long_traj(model, short_path(0.08), 1e-3);
  FeedforwardModel fm = FeedforwardModel::of(model);
  fm.viscous = Vec3::Constant(0.01);
  fm.coulomb = Vec3::Constant(0.05);
  for (FeedforwardKind kind : {FeedforwardKind::gravity, FeedforwardKind::inverse_dynamics}) {
    for (FeedforwardTiming timing : {FeedforwardTiming::sample, FeedforwardTiming::midpoint}) {
      for (bool trace : {false, true}) {
        SimOptions opt = pb.sim;
        opt.record_trace = trace;
        opt.feedforward = inverse_dynamics_ff(fm, timing);
        opt.feedforward.kind = kind;
        Scenario sc = pb.scenario("noise_encoder");
        INFO(to_string(kind) << ", " << to_string(timing) << ", trace " << trace);
        for (bool fresh : {true, false}) {
          const auto [short_run, long_run] = allocations_short_long(model, short_traj, long_traj, sc, opt, fresh);
          CHECK(long_run == short_run);
        }
      }
    }
  }
  // And no Eigen heap allocation.
  const Trajectory traj(model, pb.trajectory, pb.period());
  SimOptions opt = pb.sim;
  opt.feedforward = inverse_dynamics_ff(fm);
  Eigen::internal::set_is_malloc_allowed(false);
  const SimResult r =
      simulate(model, traj, ControllerType::npdsmc, test_gains(Switching::sat), pb.scenarios.front(), opt);
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(r.status == SimStatus::ok);
}

TEST_CASE("The longest delay, kMaxDelaySteps: the law sees the state of kMaxDelaySteps periods before (a recount "
          "from the trace), the batch agrees, one more period is refused", "[sim]") {
  const ProblemSetup s(load_problem(problem_path("paper-case1.yaml")));
  const Gains g = pd_gains(8, 0.4);
  const std::size_t d = static_cast<std::size_t>(kMaxDelaySteps);
  for (DelayKind kind : {DelayKind::computation, DelayKind::measurement}) {
    Scenario sc;
    sc.plant.loop.delay_steps = kMaxDelaySteps;
    sc.plant.loop.delay_kind = kind;
    SimOptions o = s.problem.sim;
    o.record_trace = true;
    const SimResult r = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, o);
    const Trace& tr = *r.trace;
    REQUIRE(tr.t.size() > 10 * d);
    long differ = 0;
    for (std::size_t k = 0; k < tr.t.size(); ++k) {
      const std::size_t kd = k >= d ? k - d : 0;  // the state at kd is the one measured at k
      const std::size_t kr = kind == DelayKind::computation ? kd : k;  // and the reference sample
      const Vec3 e = tr.q_d[kr] - tr.q[kd], ed = tr.qdot_d[kr] - tr.qdot[kd];
      const Vec3 s_k = ed + g.lambda * e;
      differ += s_k != tr.s[k];
    }
    INFO("delay kind " << to_string(kind));
    CHECK(differ == 0);
    o.record_trace = false;
    const SimResult one = simulate(s.model, s.trajectory, ControllerType::pd, g, sc, o);
    const std::vector<const Scenario*> both{&sc, &sc};
    const std::vector<SimResult> batch = simulate_batch(s.model, s.trajectory, ControllerType::pd, g, both, o, 8);
    for (const SimResult& b : batch) {
      CHECK(b.status == one.status);
      CHECK(b.metrics.rmse == one.metrics.rmse);
      CHECK(b.metrics.max_error == one.metrics.max_error);
    }
  }
  PlantSpec p;
  p.loop.delay_steps = kMaxDelaySteps;
  CHECK_NOTHROW(validate_plant(p, "plant"));
  p.loop.delay_steps = kMaxDelaySteps + 1;
  CHECK_THROWS_WITH(validate_plant(p, "plant"), "plant.delay_steps = 16: expected an integer in 0..15");
}

TEST_CASE("Name tables of the simulator's enums: names read back, unknown names are listed as before", "[sim]") {
  for (Integrator i : {Integrator::verlet, Integrator::rk2, Integrator::rk4, Integrator::semi_implicit_euler})
    CHECK(parse_integrator(to_string(i)) == i);
  for (DelayKind k : {DelayKind::computation, DelayKind::measurement}) CHECK(parse_delay_kind(to_string(k)) == k);
  for (DisturbanceKind k :
       {DisturbanceKind::none, DisturbanceKind::step, DisturbanceKind::sine, DisturbanceKind::noise})
    CHECK(parse_disturbance_kind(to_string(k)) == k);
  for (FeedforwardKind k : {FeedforwardKind::none, FeedforwardKind::gravity, FeedforwardKind::inverse_dynamics})
    CHECK(parse_feedforward_kind(to_string(k)) == k);
  CHECK(std::string(to_string(Integrator::semi_implicit_euler)) == "semi_implicit_euler");
  CHECK(std::string(to_string(DelayKind::measurement)) == "measurement");
  CHECK(std::string(to_string(DisturbanceKind::noise)) == "noise");
  CHECK_THROWS_WITH(parse_integrator("euler"),
                    "unknown integrator 'euler': expected one of verlet, rk2, rk4, semi_implicit_euler");
  CHECK_THROWS_WITH(parse_delay_kind("late"), "unknown delay kind 'late': expected computation or measurement");
  CHECK_THROWS_WITH(parse_disturbance_kind("ramp"), "unknown kind 'ramp': expected none, step, sine or noise");
  CHECK_THROWS_WITH(parse_feedforward_kind("full"),
                    "unknown feedforward 'full': expected none, gravity or inverse_dynamics");
}
