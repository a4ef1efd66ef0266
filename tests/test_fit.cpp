// `fit` (docs/design.md §10): Savitzky-Golay filters, the log reader, identification with Ceres and the bounds from
// logs.
//
// Most tests run on logs that the library's own `simulate` makes with a plant that differs from the nominal model
// (payload 30 g, viscous and Coulomb friction, sine disturbance: the test plant below), written with trace_to_csv to a
// temp file and read back, exactly as `deltatune simulate --out` then `deltatune fit` would. The truth is taken from
// the same run: the plant's parameters (plant_params + DeltaModel), the trace's exact d(t) of (3), and the nominal
// model's C(q, qdot) evaluated on the trace's true states.
#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/fit_job.hpp>
#include <deltatune/fit/log_checks.hpp>
#include <deltatune/fit/log_repair.hpp>
#include <deltatune/fit/savgol.hpp>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/io/trajectory_csv.hpp>
#include <deltatune/sim/experiment.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using deltatune::test::TempDir;

namespace {

// ------------------------------------------------------------------------------------------------------------------
// Simulated experiments

// The identification experiment of problems/fit-excitation.yaml: a 2.6 s path (ten segments with rests, every joint
// in both directions, a_max = 15 m/s^2) on the paper-case1 robot, tracked by the smooth NPD-SMC of
// configs/fit-excitation-gains.yaml (boundary layer). The paper's own path is 0.69 s and mostly symmetric, too little
// to separate nine parameters; identification experiments use richer motion, as a user would. The paper's sgn gains
// are used in a separate test, where the torque chatters at the sample rate.
const char* const kExcitationProblem = "problems/fit-excitation.yaml";

// The test plant: problems/fit-excitation.yaml's `test_plant` scenario (payload 30 g, per-joint viscous and Coulomb
// friction, so that a mix-up of joints would show, and a 0.2 N m 2 Hz sine), or `test_plant_no_sine`.
PlantSpec test_plant(bool sine, int encoder_counts) {
  static const Problem pb = load_problem(test::data_path(kExcitationProblem));
  PlantSpec p = pb.scenario(sine ? "test_plant" : "test_plant_no_sine").plant;
  p.loop.encoder_counts = encoder_counts;
  return p;
}

struct Experiment {
  std::unique_ptr<ProblemSetup> setup;
  PlantSpec plant;
  Trace trace;
  double truth[kFitParams] = {};  // the plant's I_b, m_nt, k_b, viscous, Coulomb
  double max_d = 0;               // max ||d(t)|| from the trace's d columns, (3)
  double max_C = 0;               // max ||C_n(q, qdot)|| on the true states
  double max_Kc = 0;              // max ||C_n(q, qdot)|| / ||qdot|| on the true states
  double max_qdot = 0;            // max ||qdot|| on the true states
};

// excitation = false: problems/paper-case1.yaml's own (paper) path instead (same robot).
Experiment run_experiment(const PlantSpec& plant, bool paper_gains = false, bool excitation = true) {
  const Problem pb = load_problem(test::data_path(excitation ? kExcitationProblem : "problems/paper-case1.yaml"));
  Experiment e;
  e.setup = std::make_unique<ProblemSetup>(pb);
  e.plant = plant;
  e.plant.loop.torque_limit = pb.plant.loop.torque_limit;
  Scenario sc;
  sc.plant = e.plant;
  SimOptions so = pb.sim;
  so.record_trace = true;
  const Gains g =
      load_gains(test::data_path(paper_gains ? "configs/paper-npdsmc.yaml" : "configs/fit-excitation-gains.yaml"),
                 pb.robot.gear_ratio)
          .si;
  const SimResult r = simulate(e.setup->model, e.setup->trajectory, ControllerType::npdsmc, g, sc, so);
  REQUIRE(r.status == SimStatus::ok);
  e.trace = *r.trace;
  const DeltaModel actual(plant_params(e.setup->model.params(), e.plant));
  const double truth[kFitParams] = {actual.I_b(),     actual.m_nt(),    actual.arm_gravity_lever(),
                                    plant.viscous[0], plant.viscous[1], plant.viscous[2],
                                    plant.coulomb[0], plant.coulomb[1], plant.coulomb[2]};
  std::copy(std::begin(truth), std::end(truth), e.truth);
  DeltaData d;
  for (std::size_t k = 0; k < e.trace.t.size(); ++k) {
    e.max_d = std::max(e.max_d, e.trace.d[k].norm());
    compute_dynamics(e.setup->model, d, e.trace.q[k], e.trace.qdot[k]);
    const double c = spectral_norm(d.C), v = e.trace.qdot[k].norm();
    e.max_C = std::max(e.max_C, c);
    if (v > 0) e.max_Kc = std::max(e.max_Kc, c / v);
    e.max_qdot = std::max(e.max_qdot, v);
  }
  return e;
}

// What an encoder log holds: positions rounded to the counts (motor side, through r_g), velocities as backward
// differences of those, like the simulated controller sees them (simulator.cpp). The trace itself records the true q.
Trace encoder_log(Trace tr, int counts, double gear_ratio, double period) {
  const double res = 2.0 * M_PI / (counts * gear_ratio);
  for (auto& q : tr.q) q = (q.array() / res).round() * res;
  for (std::size_t k = 0; k < tr.q.size(); ++k)
    tr.qdot[k] = k == 0 ? Vec3::Zero() : Vec3((tr.q[k] - tr.q[k - 1]) / period);
  return tr;
}

FitSummary fit_trace(const Trace& tr, const Experiment& e, const TempDir& dir, FitOptions o = FitOptions{}) {
  const std::string path = dir.write("trace.csv", trace_to_csv(tr));
  LogReadOptions lo;
  lo.gear_ratio = e.setup->problem.robot.gear_ratio;
  lo.min_samples = static_cast<std::size_t>(o.filter.window);
  const LogData log = read_log(path, lo);
  o.coulomb_velocity = e.plant.coulomb_velocity;
  return fit_log(log, e.setup->model, o);
}

double rel_err(double est, double truth) { return std::abs(est / truth - 1.0); }

std::string param_table(const FitSummary& s, const double* truth) {
  std::string t;
  for (int j = 0; j < kFitParams; ++j)
    t += fmt::format("{:<9} {:>12.6g} true {:>12.6g} ({}) {}\n", s.parameters[j].name, s.parameters[j].value, truth[j],
                     truth[j] != 0 ? fmt::format("{:+.2f}%", 100.0 * (s.parameters[j].value / truth[j] - 1.0)) : "n/a",
                     to_string(s.parameters[j].status));
  return t;
}

bool contains(const std::string& s, const std::string& sub) { return s.find(sub) != std::string::npos; }

}  // namespace

// ------------------------------------------------------------------------------------------------------------------
// Savitzky-Golay

TEST_CASE("Savitzky-Golay filters are exact on polynomials of their order, at the centre and at both ends", "[fit]") {
  const double h = 1e-3;
  const std::size_t N = 200;
  std::vector<double> y(N), dy(N), ddy(N);
  for (std::size_t k = 0; k < N; ++k) {
    const double t = k * h;  // a quartic: order 4 reproduces it exactly
    y[k] = 0.3 - 2 * t + 5 * t * t - 40 * t * t * t + 100 * t * t * t * t;
    dy[k] = -2 + 10 * t - 120 * t * t + 400 * t * t * t;
    ddy[k] = 10 - 240 * t + 1200 * t * t;
  }
  const SavGolSpec spec{25, 4};
  const auto f0 = savgol_filter(y, spec, 0, h), f1 = savgol_filter(y, spec, 1, h), f2 = savgol_filter(y, spec, 2, h);
  for (std::size_t k = 0; k < N; ++k) {
    // Exact in exact arithmetic; 1e-8 absolute covers the rounding of the least-squares weights amplified by 1/h^2.
    INFO("sample " << k);
    CHECK(f0[k] == Approx(y[k]).margin(1e-10));
    CHECK(f1[k] == Approx(dy[k]).margin(1e-7));
    CHECK(f2[k] == Approx(ddy[k]).margin(1e-4));
  }
}

TEST_CASE("The torque kernel matches the acceleration filter exactly under a zero-order hold", "[fit]") {
  // Piecewise-constant accelerations a_k on [t_k, t_k+1), integrated exactly: the second differences of q are then
  // h^2 (a_(k-1) + a_k) / 2, and savgol_matched_input(a) must equal the second-derivative filter of q to rounding,
  // even though a_k here is white noise (nothing smooth about it).
  const double h = 1e-3;
  const std::size_t N = 400;
  std::mt19937_64 rng(42);
  std::normal_distribution<double> n(0.0, 100.0);
  std::vector<double> a(N), q(N);
  double p = 0.1, v = 0.5;
  for (std::size_t k = 0; k < N; ++k) {
    a[k] = n(rng);
    q[k] = p;
    p += h * v + 0.5 * h * h * a[k];
    v += h * a[k];
  }
  for (const SavGolSpec spec : {SavGolSpec{25, 4}, SavGolSpec{31, 3}, SavGolSpec{9, 2}}) {
    const auto acc = savgol_filter(q, spec, 2, h);
    const auto tau = savgol_matched_input(a, spec, InputHold::zoh);
    double worst = 0;
    for (std::size_t k = 0; k < N; ++k) worst = std::max(worst, std::abs(acc[k] - tau[k]));
    INFO("window " << spec.window << " order " << spec.order << ": max |qddot_SG - K a| = " << worst << " rad/s^2");
    CHECK(worst < 1e-6);  // rounding of q ~ 1e-16 rad amplified by 1/h^2 = 1e6 and the weights: ~1e-9..1e-7
    const auto K = savgol_accel_kernel(spec, 0);
    double sum = 0;
    for (double k : K) sum += k;
    CHECK(sum == Approx(1.0).margin(1e-9));  // unit gain at DC: a constant torque is a constant acceleration
  }
}

TEST_CASE("Savitzky-Golay options are validated with the field named", "[fit]") {
  std::string err;
  CHECK_FALSE(SavGolSpec{24, 4}.IsValid(&err, 2));
  CHECK(contains(err, "window = 24"));
  CHECK_FALSE(SavGolSpec{25, 1}.IsValid(&err, 2));
  CHECK(contains(err, "order = 1"));
  CHECK_FALSE(SavGolSpec{5, 4}.IsValid(&err, 2));
  CHECK(contains(err, "window = 5"));
  FitOptions o;
  o.quantile = 1.0;
  CHECK_FALSE(o.IsValid(&err));
  CHECK(contains(err, "quantile"));
  o = FitOptions{};
  o.identify = {"I_b", "mass"};
  CHECK_FALSE(o.IsValid(&err));
  CHECK(contains(err, "'mass'"));
  CHECK_THROWS_WITH(parse_identify_list("I_b,foo"), Catch::Contains("unknown parameter 'foo'"));
  CHECK(parse_identify_list("none").empty());
  CHECK(parse_identify_list("all").size() == 5);
}

// ------------------------------------------------------------------------------------------------------------------
// Identification on a synthetic log with a known answer (independent of the simulator)

TEST_CASE("Identification recovers known parameters from a log whose torques are the model's own (R1)", "[fit]") {
  // Smooth joint motion (sums of sines, every joint at its own frequencies), torques from the model's inverse dynamics
  // with a heavier plate and friction, sampled at 1 kHz: the only error left is the filters'.
  const Problem pb = load_problem(test::data_path("problems/paper-case1.yaml"));
  DeltaParams actual_p = pb.robot;
  actual_p.payload = 0.05;
  const DeltaModel nominal(pb.robot), actual(actual_p);
  const Vec3 fv(0.02, 0.015, 0.01), fc(0.03, 0.05, 0.04);
  const double vc = 0.05, h = 1e-3;
  Vec3 q0;
  REQUIRE(inverse_kinematics(nominal, Vec3(0, 0, -0.40), q0) == KinStatus::ok);
  std::string csv = "t,q1,q2,q3,tau1,tau2,tau3\n";
  DeltaData d;
  for (int k = 0; k <= 4000; ++k) {
    const double t = k * h;
    Vec3 q, qd, qdd;
    for (int i = 0; i < 3; ++i) {
      const double w1 = 2 * M_PI * (0.7 + 0.3 * i), w2 = 2 * M_PI * (1.9 + 0.45 * i);
      q[i] = q0[i] + 0.15 * std::sin(w1 * t) + 0.05 * std::sin(w2 * t + i);
      qd[i] = 0.15 * w1 * std::cos(w1 * t) + 0.05 * w2 * std::cos(w2 * t + i);
      qdd[i] = -0.15 * w1 * w1 * std::sin(w1 * t) - 0.05 * w2 * w2 * std::sin(w2 * t + i);
    }
    REQUIRE(compute_dynamics(actual, d, q, qd) == KinStatus::ok);
    Vec3 tau = inverse_dynamics(d, qd, qdd);
    for (int i = 0; i < 3; ++i) tau[i] += fv[i] * qd[i] + fc[i] * std::tanh(qd[i] / vc);
    csv += fmt::format("{:.6f},{:.12g},{:.12g},{:.12g},{:.12g},{:.12g},{:.12g}\n", t, q[0], q[1], q[2], tau[0], tau[1],
                       tau[2]);
  }
  LogData log = parse_log(csv, "synthetic.csv", LogReadOptions{});
  FitOptions o;
  o.torque_hold = InputHold::sample;  // the torques are samples of a smooth signal here, not held
  o.coulomb_velocity = vc;
  const FitSummary s = fit_log(log, nominal, o);
  const double truth[kFitParams] = {actual.I_b(), actual.m_nt(), actual.arm_gravity_lever(), fv[0], fv[1], fv[2], fc[0],
                                    fc[1],        fc[2]};
  INFO(param_table(s, truth) << s.FullReport());
  REQUIRE(s.identification_run);
  for (int j = 0; j < kFitParams; ++j) {
    CHECK(s.parameters[j].status == FitParameter::Status::identified);
    // 0.5%: the SG filter error on this smooth motion is ~1e-4 relative; friction, the smallest torques, sets it.
    CHECK(rel_err(s.parameters[j].value, truth[j]) < 0.005);
  }
  // The standard errors are small and positive, as for a nearly exact fit.
  for (const auto& p : s.parameters) CHECK((p.std_error && *p.std_error > 0 && *p.std_error < 0.01 * p.value));
}

// ------------------------------------------------------------------------------------------------------------------
// The fit's accuracy targets on simulated closed-loop logs: parameters and mu within 5%, l_d within 10%

// The sine's truth: w_i(t) = 0.2 sin(2 pi 2 t) N m on every joint (test_plant), i.e. amplitude 0.2, phase 0.
void check_sine_found(const FitSummary& s, double tol) {
  REQUIRE(s.periodic.size() == 1);
  const PeriodicComponent& pc = s.periodic[0];
  CHECK(pc.detected);
  CHECK(pc.frequency == Approx(2.0).epsilon(0.005));
  for (int i = 0; i < 3; ++i) {
    CHECK(rel_err(pc.amplitude[i], 0.2) < tol);
    CHECK(std::abs(pc.phase[i]) < 0.05);
    CHECK((pc.amplitude_se[i] && *pc.amplitude_se[i] > 0));
  }
}

TEST_CASE("fit identifies the test plant's parameters within 5%: payload, friction and sine disturbance", "[fit]") {
  // The test plant. The sine correlates with the motion over the log; --periodic auto finds it in the
  // residual and models it with nuisance terms, so the nine parameters are not biased by it.
  const Experiment e = run_experiment(test_plant(true, 0));
  TempDir dir;
  const FitSummary s = fit_trace(e.trace, e, dir);
  INFO(param_table(s, e.truth) << s.FullReport() << "true max||d|| " << e.max_d << " N m, max||C|| " << e.max_C
                                << ", K_c " << e.max_Kc << ", V_m " << e.max_qdot);
  REQUIRE(s.termination == FitSummary::Termination::success);
  for (int j = 0; j < kFitParams; ++j) {
    CHECK(s.parameters[j].status == FitParameter::Status::identified);
    CHECK(rel_err(s.parameters[j].value, e.truth[j]) < 0.05);  // target: 5%
  }
  check_sine_found(s, 0.01);
  REQUIRE(s.l_d);
  CHECK(rel_err(s.l_d->value, e.max_d) < 0.10);        // target: 10%
  CHECK(rel_err(s.mu.value, e.max_C) < 0.05);          // target: 5%
  CHECK(rel_err(s.K_c.value, e.max_Kc) < 0.05);        // same filter error as mu
  CHECK(rel_err(s.V_m.value, e.max_qdot) < 0.05);      // same
  REQUIRE(s.l_d_quantile);
  CHECK(*s.l_d_quantile <= s.l_d->value);
  // The 0.999 quantile of the true ||d(t)|| (nearest rank: the ceil(Q n)-th smallest of the n traced samples),
  // computed here from the simulator's exact d of (3): the fit's quantile, from filtered signals and the identified
  // model, is within 10% of it (the same tolerance as l_d itself).
  REQUIRE(FitOptions{}.quantile == 0.999);
  std::vector<double> true_dn;
  for (const Vec3& d : e.trace.d) true_dn.push_back(d.norm());
  REQUIRE(true_dn.size() > 1000);  // enough samples that the 0.999 quantile is not the maximum
  std::sort(true_dn.begin(), true_dn.end());
  const auto rank = static_cast<std::size_t>(std::ceil(0.999 * static_cast<double>(true_dn.size())));
  const double true_q = true_dn[rank - 1];
  INFO("fit's 0.999 quantile of ||d|| " << *s.l_d_quantile << " N m, true " << true_q << " N m (rank " << rank << " of "
                                         << true_dn.size() << "), true max " << true_dn.back() << " N m");
  CHECK(true_q > 0);
  CHECK(rel_err(*s.l_d_quantile, true_q) < 0.10);
  // The model explains the torque down to the filters' error once the sine is in it.
  CHECK(s.residual_rms < 0.01 * s.torque_rms);
  // Naming the frequency instead of detecting it gives the same parameters.
  FitOptions given;
  given.periodic = FitOptions::Periodic::given;
  given.periodic_frequencies = {2.0};
  const FitSummary g = fit_trace(e.trace, e, dir, given);
  REQUIRE(g.periodic.size() == 1);
  CHECK_FALSE(g.periodic[0].detected);
  for (int j = 0; j < kFitParams; ++j) CHECK(rel_err(g.parameters[j].value, e.truth[j]) < 0.05);
}

TEST_CASE("On a disturbance-free log fit finds no periodic disturbance and the parameters within 5%", "[fit]") {
  const Experiment e = run_experiment(test_plant(false, 0));
  TempDir dir;
  const FitSummary s = fit_trace(e.trace, e, dir);
  INFO(param_table(s, e.truth) << s.FullReport());
  REQUIRE(s.termination == FitSummary::Termination::success);
  CHECK(s.periodic.empty());  // detection does not invent a disturbance from the filters' error
  for (int j = 0; j < kFitParams; ++j) {
    CHECK(s.parameters[j].status == FitParameter::Status::identified);
    CHECK(rel_err(s.parameters[j].value, e.truth[j]) < 0.05);  // target: 5%
  }
  REQUIRE(s.l_d);
  CHECK(rel_err(s.l_d->value, e.max_d) < 0.10);  // target: 10%
  CHECK(rel_err(s.mu.value, e.max_C) < 0.05);    // target: 5%
  // The standard errors are honest about what a noise-free log gives: below 1% for every parameter.
  for (const auto& p : s.parameters) CHECK((p.std_error && *p.std_error < 0.01 * p.value));
}

TEST_CASE("With --periodic none the sine biases the parameters, the bounds do not move, and the report warns",
          "[fit]") {
  const Experiment e = run_experiment(test_plant(true, 0));
  TempDir dir;
  FitOptions none;
  none.periodic = FitOptions::Periodic::none;
  const FitSummary s = fit_trace(e.trace, e, dir, none);
  const FitSummary a = fit_trace(e.trace, e, dir);
  INFO(param_table(s, e.truth) << s.FullReport());
  CHECK(s.periodic.empty());
  // Over 2.6 s the 2 Hz sine correlates with the regressors and part of it is absorbed, mostly by the friction
  // parameters (measured: friction off by 100-360%, k_b by -7%). The bounds use the nominal reference: the same as
  // with the sine modelled, to the high-frequency term's share (which uses the identified inertia).
  double worst = 0;
  for (int j = 0; j < kFitParams; ++j) worst = std::max(worst, rel_err(s.parameters[j].value, e.truth[j]));
  CHECK(worst > 0.5);
  REQUIRE(s.l_d);
  REQUIRE(a.l_d);
  CHECK(s.mu.value == Approx(a.mu.value).epsilon(1e-12));
  CHECK(s.l_d->value == Approx(a.l_d->value).epsilon(0.01));
  // What the fit must do without the periodic model is say so: the residual is far above the filter noise (here
  // ~0.11 N m, of the sine's 0.14 N m RMS) and the report warns.
  CHECK(s.residual_rms > 0.1 * s.torque_rms);
  bool warned = false;
  for (const auto& n : s.notes) warned = warned || contains(n, "biased beyond their standard errors");
  CHECK(warned);
}

TEST_CASE("With encoder quantisation every fitted value is within 15%", "[fit]") {
  TempDir dir;
  for (const bool sine : {true, false}) {
    const Experiment e = run_experiment(test_plant(sine, 4096));
    const Trace log = encoder_log(e.trace, 4096, e.setup->problem.robot.gear_ratio, e.setup->problem.period());
    const FitSummary s = fit_trace(log, e, dir);
    INFO((sine ? "with" : "without") << " the sine\n" << param_table(s, e.truth) << s.FullReport() << "true max||d|| "
                                     << e.max_d << " N m, max||C|| " << e.max_C);
    for (int j = 0; j < kFitParams; ++j)
      CHECK(rel_err(s.parameters[j].value, e.truth[j]) < 0.15);  // 15% with an encoder
    REQUIRE(s.l_d);
    CHECK(rel_err(s.l_d->value, e.max_d) < 0.15);  // 15% with an encoder
    CHECK(rel_err(s.mu.value, e.max_C) < 0.15);
    CHECK(rel_err(s.K_c.value, e.max_Kc) < 0.15);
    CHECK(rel_err(s.V_m.value, e.max_qdot) < 0.15);
    if (sine) check_sine_found(s, 0.15);
  }
}

TEST_CASE("With the paper's sgn gains, torque chattering at the sample rate does not spoil identification or l_d",
          "[fit]") {
  // The paper's NPD-SMC gains switch H sgn(s) every millisecond (mean |delta tau| of several N m per step): the
  // torque kernel matched to the acceleration filter and the high-frequency term of d keep the fit consistent.
  const Experiment e = run_experiment(test_plant(false, 0), true);
  TempDir dir;
  const FitSummary s = fit_trace(e.trace, e, dir);
  INFO(param_table(s, e.truth) << s.FullReport() << "true max||d|| " << e.max_d);
  for (int j = 0; j < kFitParams; ++j) CHECK(rel_err(s.parameters[j].value, e.truth[j]) < 0.05);
  REQUIRE(s.l_d);
  CHECK(s.hf_correction_applied);
  CHECK(rel_err(s.l_d->value, e.max_d) < 0.10);
  // Without the high-frequency term, d(t) misses the chattering share (I - M_n M^-1) tau_hf: measurably lower.
  FitOptions no_hf;
  no_hf.torque_hf_correction = false;
  const FitSummary s2 = fit_trace(e.trace, e, dir, no_hf);
  REQUIRE(s2.l_d);
  CHECK(s2.l_d->value < s.l_d->value);
}

TEST_CASE("A poorly identified inertia does not enter d(t): the high-frequency term needs a well-known inertia",
          "[fit]") {
  // `deltatune simulate problems/paper-case1.yaml --scenario sine_disturbance`: the plant is the nominal model plus a
  // 0.2 N m sine, on the paper's 0.69 s path with the paper's chattering sgn gains. Over so short a log the sine
  // biases the identified inertia by tens of percent; applying the high-frequency term with it would put a
  // spurious share of the +-2 N m chattering into d(t) (measured: l_d 0.92 N m against a true 0.35 N m).
  PlantSpec p;
  p.disturbance.kind = DisturbanceKind::sine;
  p.disturbance.amplitude = Vec3::Constant(0.2);
  p.disturbance.frequency = 2.0;
  const Experiment e = run_experiment(p, true, false);
  TempDir dir;
  const FitSummary s = fit_trace(e.trace, e, dir);
  INFO(param_table(s, e.truth) << s.FullReport() << "true max||d|| " << e.max_d);
  REQUIRE(s.hf_inertia_relative_se);
  CHECK(*s.hf_inertia_relative_se > FitOptions{}.hf_max_relative_se);
  CHECK_FALSE(s.hf_correction_applied);
  REQUIRE(s.l_d);
  CHECK(rel_err(s.l_d->value, e.max_d) < 0.10);  // target: 10%
  // (mu is not checked here: with sgn switching every millisecond the true velocity ripples at the sample rate, and
  // the filtered velocity misses that ripple; measured mu -5.7% on this run, -4.6% on the next test's.)
  // 1.4 periods are too few for --periodic auto to claim a sine (it needs four), and it says how to name one.
  CHECK(s.periodic.empty());
  CHECK(contains(s.FullReport(), "--periodic F models one at F Hz"));
  // Named, the 2 Hz is modelled even on this short log: the inertia is then exact and the high-frequency term applies.
  FitOptions given;
  given.periodic = FitOptions::Periodic::given;
  given.periodic_frequencies = {2.0};
  const FitSummary g = fit_trace(e.trace, e, dir, given);
  INFO(param_table(g, e.truth) << g.FullReport());
  for (int j : {0, 1, 2}) CHECK(rel_err(g.parameters[j].value, e.truth[j]) < 0.01);
  CHECK(g.hf_correction_applied);
  REQUIRE(g.l_d);
  CHECK(rel_err(g.l_d->value, e.max_d) < 0.10);
}

TEST_CASE("A log without torques still gives mu, K_c and V_m, and says that l_d needs torques", "[fit]") {
  const Experiment e = run_experiment(test_plant(true, 0));
  TempDir dir;
  const FitSummary full = fit_trace(e.trace, e, dir);
  std::string csv = "t,q1,q2,q3\n";
  for (std::size_t k = 0; k < e.trace.t.size(); ++k)
    csv +=
        fmt::format("{:.6f},{:.9g},{:.9g},{:.9g}\n", e.trace.t[k], e.trace.q[k][0], e.trace.q[k][1], e.trace.q[k][2]);
  const std::string path = dir.write("no_tau.csv", csv);
  const LogData log = read_log(path, LogReadOptions{});
  const FitSummary s = fit_log(log, e.setup->model, FitOptions{});
  INFO(s.FullReport());
  CHECK_FALSE(s.l_d);
  CHECK_FALSE(s.identification_run);
  // With the nominal reference, mu, K_c and V_m depend on the positions only: the same as with torques.
  CHECK(s.mu.value == Approx(full.mu.value).epsilon(1e-12));
  CHECK(s.K_c.value == Approx(full.K_c.value).epsilon(1e-12));
  CHECK(s.V_m.value == Approx(full.V_m.value).epsilon(1e-12));
  CHECK(rel_err(s.mu.value, e.max_C) < 0.05);
  for (const auto& p : s.parameters) CHECK(p.status == FitParameter::Status::no_torque);
  CHECK(contains(s.FullReport(), "l_d needs torques"));
  const BoundsFile bf = fit_bounds_file(s, "problem.yaml");
  CHECK(bf.values.count("l_d") == 0);
  CHECK(bf.values.count("mu") == 1);

  // The CLI: exit 0, the text and the JSON say so, and the file has no l_d.
  const std::string out = dir.file("b.yaml");
  const auto r = test::run_cli({"fit", path, "--problem", test::data_path("problems/paper-case1.yaml"), "--out", out});
  INFO(r.describe());
  CHECK(r.exit_code == 0);
  CHECK(contains(r.out, "l_d needs torques"));
  CHECK(load_bounds(out).values.count("l_d") == 0);
  const auto rj = test::run_cli({"fit", path, "--problem", test::data_path("problems/paper-case1.yaml"), "--json"});
  const auto j = nlohmann::json::parse(rj.out);
  CHECK(j["bounds"]["l_d"].is_null());
  CHECK(j["bounds"]["mu"]["value"].get<double>() == Approx(s.mu.value).epsilon(1e-12));
}

TEST_CASE("fit --identify none keeps the nominal model, and a subset identifies only that subset", "[fit]") {
  const Experiment e = run_experiment(test_plant(false, 0));
  TempDir dir;
  FitOptions none;
  none.identify = {};
  const FitSummary s = fit_trace(e.trace, e, dir, none);
  CHECK_FALSE(s.identification_run);
  CHECK_FALSE(s.hf_correction_applied);  // no inertia estimate, no high-frequency term
  for (const auto& p : s.parameters) {
    CHECK(p.status == FitParameter::Status::not_requested);
    CHECK(p.value == p.nominal);
  }
  REQUIRE(s.l_d);
  CHECK(rel_err(s.l_d->value, e.max_d) < 0.10);  // smooth controller: little above the cut-off

  FitOptions masses;
  masses.identify = {"I_b", "m_nt", "k_b"};
  const FitSummary m = fit_trace(e.trace, e, dir, masses);
  INFO(param_table(m, e.truth));
  for (int j = 3; j < kFitParams; ++j) CHECK(m.parameters[j].status == FitParameter::Status::not_requested);
  // Friction left out is unmodelled torque: the masses absorb part of it, but m_nt (30 g of payload) still shows.
  CHECK(m.parameters[1].value > 1.2 * m.parameters[1].nominal);
}

TEST_CASE("A parameter the log does not excite is reported as such, not given a precision", "[fit]") {
  // Joint 3 never moves: its viscous and Coulomb columns are zero (every |qdot_3| is below min_speed as well).
  const Problem pb = load_problem(test::data_path("problems/paper-case1.yaml"));
  const DeltaModel model(pb.robot);
  Vec3 q0;
  REQUIRE(inverse_kinematics(model, Vec3(0, 0, -0.40), q0) == KinStatus::ok);
  std::string csv = "t,q1,q2,q3,tau1,tau2,tau3\n";
  DeltaData d;
  for (int k = 0; k <= 3000; ++k) {
    const double t = k * 1e-3;
    Vec3 q = q0, qd = Vec3::Zero(), qdd = Vec3::Zero();
    for (int i = 0; i < 2; ++i) {
      const double w = 2 * M_PI * (0.8 + 0.5 * i);
      q[i] += 0.2 * std::sin(w * t);
      qd[i] = 0.2 * w * std::cos(w * t);
      qdd[i] = -0.2 * w * w * std::sin(w * t);
    }
    REQUIRE(compute_dynamics(model, d, q, qd) == KinStatus::ok);
    Vec3 tau = inverse_dynamics(d, qd, qdd);
    for (int i = 0; i < 2; ++i) tau[i] += 0.01 * qd[i] + 0.05 * std::tanh(qd[i] / 0.05);
    csv += fmt::format("{:.6f},{:.12g},{:.12g},{:.12g},{:.12g},{:.12g},{:.12g}\n", t, q[0], q[1], q[2], tau[0], tau[1],
                       tau[2]);
  }
  const LogData log = parse_log(csv, "joint3_still.csv", LogReadOptions{});
  FitOptions o;
  o.torque_hold = InputHold::sample;
  const FitSummary s = fit_log(log, model, o);
  INFO(s.FullReport());
  for (int j : {5, 8}) {  // viscous3, coulomb3
    CHECK(s.parameters[j].status == FitParameter::Status::not_excited);
    CHECK_FALSE(s.parameters[j].std_error);
    CHECK(s.parameters[j].value == s.parameters[j].nominal);
    CHECK_FALSE(s.parameters[j].note.empty());
  }
  for (int j : {0, 1, 2, 3, 4, 6, 7}) CHECK(s.parameters[j].status == FitParameter::Status::identified);
  CHECK(contains(s.FullReport(), "not_excited"));
}

// ------------------------------------------------------------------------------------------------------------------
// Bounds file and round trip

TEST_CASE("Round trip: the bounds file of fit is read back with the same values, and certify --bounds uses them",
          "[fit]") {
  const Experiment e = run_experiment(test_plant(true, 0));
  TempDir dir;
  const std::string log = dir.write("trace.csv", trace_to_csv(e.trace));
  const std::string out = dir.file("fitted.yaml");
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const auto r = test::run_cli({"fit", log, "--problem", problem, "--out", out, "--json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  const BoundsFile bf = load_bounds(out);
  for (const char* name : {"mu", "K_c", "V_m", "l_d"}) {
    INFO(name);
    REQUIRE(bf.get(name));
    CHECK(bf.get(name)->source == BoundSource::fitted);
    // 17 significant digits in the file: the value read back is the double that was fitted.
    CHECK(bf.get(name)->value == j["bounds"][name]["value"].get<double>());
  }
  // Provenance: log name, sample count, time span, options and the identified parameters with standard errors.
  const std::string prov = bf.provenance_yaml;
  CHECK(contains(prov, "trace.csv"));
  CHECK(contains(prov, fmt::format("samples: {}", e.trace.t.size())));
  CHECK(contains(prov, "time_span_s"));
  CHECK(contains(prov, "window: 25"));
  CHECK(contains(prov, "std_error"));
  CHECK(contains(prov, "coulomb_velocity_rad_s"));

  const auto c = test::run_cli(
      {"certify", problem, "--gains", test::data_path("configs/paper-npdsmc.yaml"), "--bounds", out, "--json"});
  INFO(c.describe());
  REQUIRE((c.exit_code == 0 || c.exit_code == 1));  // the verdict does not matter here, only which values it used
  const auto cj = nlohmann::json::parse(c.out);
  for (const char* name : {"mu", "K_c", "V_m", "l_d"}) {
    INFO(name);
    CHECK(cj["bounds"][name]["source"].get<std::string>() == "fitted");
    // certify's default safety factor is 1, so it uses the fitted value itself.
    CHECK(cj["bounds"][name]["value"].get<double>() == Approx(bf.get(name)->value).epsilon(1e-12));
  }
}

TEST_CASE("fit --reference identified writes every model constant of (15)-(17) from the identified model", "[fit]") {
  const Experiment e = run_experiment(test_plant(false, 0));
  TempDir dir;
  FitOptions o;
  o.reference = ReferenceModel::identified;
  const FitSummary s = fit_trace(e.trace, e, dir, o);
  INFO(s.FullReport());
  REQUIRE(s.beta_1);
  REQUIRE(s.beta_2);
  REQUIRE(s.K_G);
  CHECK(s.reference_model.m_nt == s.parameters[1].value);
  // The identified model is (within 5%) the plant, so d(t) is then the friction alone: max ||f(qdot)|| along the run.
  double max_f = 0;
  for (std::size_t k = 0; k < e.trace.t.size(); ++k) {
    Vec3 f;
    for (int i = 0; i < 3; ++i)
      f[i] = e.plant.viscous[i] * e.trace.qdot[k][i] +
             e.plant.coulomb[i] * std::tanh(e.trace.qdot[k][i] / e.plant.coulomb_velocity);
    max_f = std::max(max_f, f.norm());
  }
  REQUIRE(s.l_d);
  CHECK(rel_err(s.l_d->value, max_f) < 0.10);
  const BoundsFile bf = fit_bounds_file(s, "p.yaml");
  for (const char* name : {"beta_1", "beta_2", "K_G", "K_c", "mu", "V_m", "l_d"}) CHECK(bf.values.count(name) == 1);
  std::string err;
  FitOptions bad;
  bad.reference = ReferenceModel::identified;
  bad.identify = {};
  CHECK_FALSE(bad.IsValid(&err));
}

// ------------------------------------------------------------------------------------------------------------------
// The log reader: units and bad input

namespace {
// A small valid log (t, q, tau) from a short simulated run.
std::string small_log(std::size_t rows) {
  static const Experiment e = run_experiment(test_plant(false, 0));
  std::string csv = "t,q1,q2,q3,tau1,tau2,tau3\n";
  for (std::size_t k = 0; k < rows; ++k)
    csv += fmt::format("{:.6f},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g}\n", e.trace.t[k], e.trace.q[k][0],
                       e.trace.q[k][1], e.trace.q[k][2], e.trace.tau[k][0], e.trace.tau[k][1], e.trace.tau[k][2]);
  return csv;
}
}  // namespace

TEST_CASE("Units lines are converted exactly with the gear ratio", "[fit]") {
  const double rg = 12.0;
  const std::string body =
      "t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3\n0,10,20,30,1,2,3,0.5,1,2\n0.001,11,21,31,1,2,3,0.5,1,2\n0.002,12,22,32,1,"
      "2,3,0.5,1,2\n";
  LogReadOptions o;
  o.gear_ratio = rg;
  o.max_abs_q = 0;  // raw values here are not angles of this robot; only the conversion is tested
  struct Case {
    std::string line;
    double q_scale, tau_scale, t_scale;
  } cases[] = {{"", 1.0, 1.0, 1.0},
               {"# units: q=deg, tau=motor_Nm\n", M_PI / 180.0, rg, 1.0},
               {"# units: q=motor_rad\n", 1.0 / rg, 1.0, 1.0},
               {"# units: q=motor_deg, tau=Nm, t=ms\n", M_PI / 180.0 / rg, 1.0, 1e-3}};
  for (const auto& c : cases) {
    INFO(c.line);
    const LogData log = parse_log("# a comment\n" + c.line + body, "u.csv", o);
    CHECK(log.q[1][2] == Approx(31.0 * c.q_scale).epsilon(1e-15));
    CHECK((*log.tau)[0][0] == Approx(0.5 * c.tau_scale).epsilon(1e-15));
    // Without a dq unit, dq is q's unit per t's unit (per ms with t=ms).
    CHECK((*log.qdot)[0][1] == Approx(2.0 * c.q_scale / c.t_scale).epsilon(1e-15));
    CHECK(log.t[1] == Approx(0.001 * c.t_scale).epsilon(1e-15));
  }
}

TEST_CASE("A log in degrees and motor-side torque fits to the same bounds as its SI twin", "[fit]") {
  const Experiment e = run_experiment(test_plant(true, 0));
  TempDir dir;
  const double rg = e.setup->problem.robot.gear_ratio;
  std::string si = "t,q1,q2,q3,tau1,tau2,tau3\n", user = "# units: q=deg, tau=motor_Nm\nt,q1,q2,q3,tau1,tau2,tau3\n";
  for (std::size_t k = 0; k < e.trace.t.size(); ++k) {
    const Vec3& q = e.trace.q[k];
    const Vec3& tau = e.trace.tau[k];
    si += fmt::format("{:.6f},{:.15g},{:.15g},{:.15g},{:.15g},{:.15g},{:.15g}\n", e.trace.t[k], q[0], q[1], q[2],
                      tau[0], tau[1], tau[2]);
    const Vec3 qd = q * 180.0 / M_PI, tm = tau / rg;
    user += fmt::format("{:.6f},{:.15g},{:.15g},{:.15g},{:.15g},{:.15g},{:.15g}\n", e.trace.t[k], qd[0], qd[1], qd[2],
                        tm[0], tm[1], tm[2]);
  }
  LogReadOptions lo;
  lo.gear_ratio = rg;
  const FitSummary a = fit_log(read_log(dir.write("si.csv", si), lo), e.setup->model, FitOptions{});
  const FitSummary b = fit_log(read_log(dir.write("user.csv", user), lo), e.setup->model, FitOptions{});
  REQUIRE(a.l_d);
  REQUIRE(b.l_d);
  // 15 printed digits and one rounding of each conversion: agreement to 1e-9 relative.
  CHECK(b.l_d->value == Approx(a.l_d->value).epsilon(1e-9));
  CHECK(b.mu.value == Approx(a.mu.value).epsilon(1e-9));
  CHECK(b.parameters[1].value == Approx(a.parameters[1].value).epsilon(1e-6));
  CHECK(b.units.q == "deg");
  CHECK(b.units.tau == "motor_Nm");
}

TEST_CASE("Bad logs are errors naming the file, line and column, exit code 2 and no bounds file written", "[fit]") {
  TempDir dir;
  const std::string problem = test::data_path("problems/paper-case1.yaml");
  const std::string good = small_log(200);
  struct Bad {
    const char* what;
    std::string text;
    std::string expect;  // substring of the message after "FILE:"
  };
  // Line numbers: the header is line 1, sample k is line k + 2.
  std::string non_numeric = good, nan_cell = good, backwards = good;
  {
    const int l = 6;  // sample 4
    std::vector<std::string> lines;
    std::stringstream ss(good);
    for (std::string s; std::getline(ss, s);) lines.push_back(s);
    auto join = [](const std::vector<std::string>& v) {
      std::string o;
      for (const auto& s : v) o += s + "\n";
      return o;
    };
    auto cells = [](const std::string& s) {
      std::vector<std::string> c;
      std::stringstream cs(s);
      for (std::string x; std::getline(cs, x, ',');) c.push_back(x);
      return c;
    };
    auto row = [](const std::vector<std::string>& c) {
      std::string o;
      for (std::size_t i = 0; i < c.size(); ++i) o += (i ? "," : "") + c[i];
      return o;
    };
    auto v = lines;
    auto c = cells(v[l - 1]);
    c[2] = "abc";  // q2, column 3
    v[l - 1] = row(c);
    non_numeric = join(v);
    v = lines;
    c = cells(v[l - 1]);
    c[5] = "nan";  // tau2, column 6
    v[l - 1] = row(c);
    nan_cell = join(v);
    v = lines;
    std::swap(v[l - 1], v[l]);  // line 7 (sample 5) now has the earlier time
    backwards = join(v);
  }
  const std::string missing = test::replace_once(good, "t,q1,q2,q3,", "t,q1,qx,q3,");
  const Bad bad[] = {
      {"missing column", missing, ":1: missing required column 'q2'"},
      {"non-numeric cell", non_numeric, ":6:3: q2 = 'abc': expected a number"},
      {"NaN cell", nan_cell, ":6:6: tau2 = 'nan': expected a finite number"},
      {"time backwards", backwards, ":7:1: t = "},
      {"shorter than the window", small_log(20), ":21:1: the log has 20 samples, fewer than the 25"},
      {"unknown unit", "# units: q=degrees, tau=Nm\n" + good, ":1:12: units: unknown unit 'degrees' for q"},
      {"unknown torque unit", "# units: tau=kNm\n" + good, ":1:14: units: unknown unit 'kNm' for tau"},
  };
  SECTION("each bad input of the log reader") for (const auto& b : bad) {
    INFO(b.what);
    const std::string log = dir.write("bad.csv", b.text);
    const std::string out = dir.file("never.yaml");
    const auto r = test::run_cli({"fit", log, "--problem", problem, "--out", out});
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, log + b.expect));
    CHECK_FALSE(std::filesystem::exists(out));
    CHECK(r.err_lines() == 1);
  }
  SECTION("a physically impossible value names its cell: degrees read as radians") {
    std::string deg = "t,q1,q2,q3\n";
    for (int k = 0; k < 50; ++k) deg += fmt::format("{:.3f},38.0,38.0,38.0\n", k * 1e-3);
    const std::string log = dir.write("deg.csv", deg);
    const auto r = test::run_cli({"fit", log, "--problem", problem});
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, log + ":2:2: q1 = 38 rad"));
    CHECK(contains(r.err, "units"));
  }
  SECTION("a dropped sample is reported as jitter at its line") {
    std::vector<std::string> lines;
    std::stringstream ss(good);
    for (std::string s; std::getline(ss, s);) lines.push_back(s);
    lines.erase(lines.begin() + 50);  // drop sample 49 (line 51): line 51 now holds sample 50, 2 ms after line 50
    std::string t;
    for (const auto& s : lines) t += s + "\n";
    const std::string log = dir.write("gap.csv", t);
    const auto r = test::run_cli({"fit", log, "--problem", problem});
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, log + ":51:1: sample period 0.002 s"));
  }
  SECTION("bad options are named") {
    const std::string log = dir.write("ok.csv", good);
    auto r = test::run_cli({"fit", log, "--problem", problem, "--window", "24"});
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "--window"));
    r = test::run_cli({"fit", log, "--problem", problem, "--identify", "mass"});
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "--identify"));
    r = test::run_cli({"fit", log, "--problem", problem, "--periodic", "2Hz"});
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "--periodic: '2Hz'"));
    r = test::run_cli({"fit", log, "--problem", problem, "--periodic", "600"});  // the log samples at 1 kHz
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "Nyquist"));
    r = test::run_cli({"fit", log, "--problem", problem, "--periodic", "2,2"});
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "--periodic: periodic: 2 Hz is listed twice"));
    r = test::run_cli({"fit", log, "--problem", problem, "--periodic", "1"});  // 0.2 s of log: a fifth of a period
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "(--periodic): 1 Hz has 0.199 periods"));
    r = test::run_cli({"fit", log, "--problem", problem, "--periodic", "100,102"});
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "closer than 1/T"));
    r = test::run_cli({"fit", log, "--problem", problem, "--out", dir.file("no/such/dir/b.yaml")});
    CHECK(r.exit_code == 2);
    CHECK(contains(r.err, "--out"));
  }
}

TEST_CASE("The fit report prints every number with its unit, and no NaN", "[fit]") {
  TempDir dir;
  const std::string log = dir.write("ok.csv", small_log(600));
  const auto r = test::run_cli(
      {"fit", log, "--problem", test::data_path("problems/paper-case1.yaml"), "--out", dir.file("b.yaml")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  for (const char* s : {"nan", "NaN", "inf"}) CHECK_FALSE(contains(r.out, s));
  CHECK(contains(r.out, "mu     = "));
  CHECK(contains(r.out, "N m s/rad"));
  CHECK(contains(r.out, "l_d    = "));
  CHECK(contains(r.out, "Fit wall time"));
  CHECK(contains(r.out, "Wrote "));
}

// ------------------------------------------------------------------------------------------------------------------
// Logs as robots write them: header forms, separators, units, glitches, sampling

namespace {

// The plain log of a run: t, q1..q3, dq1..dq3, tau1..tau3, SI joint side, every double printed exactly (shortest
// round trip), comma-separated. The variants below rewrite its header and separators only.
std::string plain_log(const Trace& tr, std::size_t every = 1) {
  std::string csv = "t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3\n";
  for (std::size_t k = 0; k < tr.t.size(); k += every)
    csv += fmt::format("{},{},{},{},{},{},{},{},{},{}\n", tr.t[k], tr.q[k][0], tr.q[k][1], tr.q[k][2], tr.qdot[k][0],
                       tr.qdot[k][1], tr.qdot[k][2], tr.tau[k][0], tr.tau[k][1], tr.tau[k][2]);
  return csv;
}

std::vector<std::string> csv_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream ss(text);
  for (std::string s; std::getline(ss, s);) lines.push_back(s);
  return lines;
}

std::string join_lines(const std::vector<std::string>& v) {
  std::string o;
  for (const auto& s : v) o += s + "\n";
  return o;
}

// The plain log with a new header line, its commas replaced by sep, and (decimal_comma) decimal points by commas.
std::string rewrite_log(const std::string& plain, const std::string& header, char sep, bool decimal_comma = false,
                        const std::string& prefix = "") {
  std::vector<std::string> lines = csv_lines(plain);
  lines[0] = header;
  for (std::size_t i = 1; i < lines.size(); ++i) {
    std::string& l = lines[i];
    for (char& c : l) c = c == ',' ? sep : (decimal_comma && c == '.') ? ',' : c;
  }
  return prefix + join_lines(lines);
}

// A cell of a data line (0-based column) replaced by text.
std::string set_cell(const std::string& line, int col, const std::string& text) {
  std::vector<std::string> c;
  std::stringstream cs(line);
  for (std::string x; std::getline(cs, x, ',');) c.push_back(x);
  c[col] = text;
  std::string o;
  for (std::size_t i = 0; i < c.size(); ++i) o += (i ? "," : "") + c[i];
  return o;
}

double cell_value(const std::string& line, int col) {
  std::stringstream cs(line);
  std::string x;
  for (int i = 0; i <= col; ++i) std::getline(cs, x, ',');
  return std::stod(x);
}

// Bounds to tol; parameters to param_tol (the identification stops at Ceres' tolerances, so a rounding of the
// inputs can move the parameters by more than the bounds).
void check_same_fit(const FitSummary& a, const FitSummary& b, double tol, double param_tol) {
  REQUIRE(a.l_d);
  REQUIRE(b.l_d);
  CHECK(b.samples == a.samples);
  CHECK(b.l_d->value == Approx(a.l_d->value).epsilon(tol));
  CHECK(b.mu.value == Approx(a.mu.value).epsilon(tol));
  CHECK(b.K_c.value == Approx(a.K_c.value).epsilon(tol));
  CHECK(b.V_m.value == Approx(a.V_m.value).epsilon(tol));
  for (int j = 0; j < kFitParams; ++j) {
    INFO(a.parameters[j].name);
    CHECK(b.parameters[j].value == Approx(a.parameters[j].value).epsilon(param_tol).margin(1e-15));
  }
}

bool has_warning(const std::vector<std::string>& w, const std::string& sub) {
  return std::any_of(w.begin(), w.end(), [&](const std::string& s) { return contains(s, sub); });
}

const Experiment& excitation_run() {
  static const Experiment e = run_experiment(test_plant(true, 0));
  return e;
}

}  // namespace

TEST_CASE("fit reads a log with a BOM, quotes, units in the header, any case and , or tab separators as the plain log",
          "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  const std::string plain = plain_log(e.trace);
  LogReadOptions lo;
  lo.gear_ratio = e.setup->problem.robot.gear_ratio;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary ref = fit_log(parse_log(plain, "plain.csv", lo), e.setup->model, o);
  struct Variant {
    const char* what;
    std::string text;
  };
  const Variant variants[] = {
      {"UTF-8 byte order mark", "\xEF\xBB\xBF" + plain},
      {"CRLF line ends",
       [&] {
         std::string c;
         for (char ch : plain) c += ch == '\n' ? std::string("\r\n") : std::string(1, ch);
         return c;
       }()},
      {"quoted header", rewrite_log(plain, R"("t","q1","q2","q3","dq1","dq2","dq3","tau1","tau2","tau3")", ',')},
      {"name[unit] header", rewrite_log(plain,
                                        "t[s],q1[rad],q2[rad],q3[rad],dq1[rad/s],dq2[rad/s],dq3[rad/s],tau1[Nm],"
                                        "tau2[Nm],tau3[Nm]",
                                        ',')},
      {"name (unit) header, N m spelled out",
       rewrite_log(plain,
                   "t (s),q1 (rad),q2 (rad),q3 (rad),dq1 (rad/s),dq2 (rad/s),dq3 (rad/s),tau1 (N m),tau2 (N m),"
                   "tau3 (N m)",
                   ',')},
      {"upper-case names", rewrite_log(plain, "T,Q1,Q2,Q3,DQ1,DQ2,DQ3,TAU1,TAU2,TAU3", ',')},
      {"semicolons", rewrite_log(plain, "t;q1;q2;q3;dq1;dq2;dq3;tau1;tau2;tau3", ';')},
      {"semicolons and decimal commas", rewrite_log(plain, "t;q1;q2;q3;dq1;dq2;dq3;tau1;tau2;tau3", ';', true)},
      {"tabs, quoted, units", rewrite_log(plain,
                                          "\"t [s]\"\t\"Q1 [rad]\"\t\"Q2 [rad]\"\t\"Q3 [rad]\"\tdq1\tdq2\tdq3\t"
                                          "Tau1\tTau2\tTau3",
                                          '\t')},
      {"everything at once: BOM, quoted, upper case, units, semicolons",
       rewrite_log(
           plain,
           R"("T[s]";"Q1[rad]";"Q2[rad]";"Q3[rad]";"DQ1[rad/s]";"DQ2[rad/s]";"DQ3[rad/s]";"TAU1[Nm]";"TAU2[Nm]";"TAU3[Nm]")",
           ';', false, "\xEF\xBB\xBF")},
  };
  for (const auto& v : variants) {
    INFO(v.what);
    const LogData log = parse_log(v.text, "variant.csv", lo);
    CHECK(log.warnings.empty());
    const FitSummary s = fit_log(log, e.setup->model, o);
    check_same_fit(ref, s, 1e-9, 1e-9);  // the same numbers: the same fit
  }
  // Units in the header convert like a units line: t in ms, q in degrees, tau motor side (the numbers rewritten).
  std::string conv =
      "t[ms],q1[deg],q2[deg],q3[deg],dq1[deg/s],dq2[deg/s],dq3[deg/s],tau1[motor_Nm],tau2[motor_Nm],tau3[motor_Nm]\n";
  const double rg = lo.gear_ratio, d = 180.0 / M_PI;
  for (std::size_t k = 0; k < e.trace.t.size(); ++k) {
    const Vec3 &q = e.trace.q[k], &v = e.trace.qdot[k], &t = e.trace.tau[k];
    conv += fmt::format("{},{},{},{},{},{},{},{},{},{}\n", e.trace.t[k] * 1e3, q[0] * d, q[1] * d, q[2] * d, v[0] * d,
                        v[1] * d, v[2] * d, t[0] / rg, t[1] / rg, t[2] / rg);
  }
  const LogData cl = parse_log(conv, "units.csv", lo);
  CHECK(cl.units.t == "ms");
  CHECK(cl.units.q == "deg");
  CHECK(cl.units.dq == "deg/s");
  CHECK(cl.units.tau == "motor_Nm");
  CHECK(cl.units.from_header);
  // One rounding per conversion and per printed digit: 1e-9 relative on the bounds; measured 3e-7 on the parameters
  // (Coulomb friction), so 1e-6 as in the degrees test above.
  check_same_fit(ref, fit_log(cl, e.setup->model, o), 1e-9, 1e-6);
}

TEST_CASE("A log whose header lacks a required column lists the columns it has", "[fit]") {
  TempDir dir;
  const std::string plain = plain_log(excitation_run().trace, 10);
  const std::string log = dir.write("time.csv", rewrite_log(plain, "Time,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3", ','));
  const auto r = test::run_cli({"fit", log, "--problem", test::data_path(kExcitationProblem)});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK(contains(r.err,
                 log + ":1: missing required column 't': the header has 10 columns: Time, q1, q2, q3, dq1, dq2, dq3, "
                       "tau1, tau2, tau3"));
  // A column twice (names are case-insensitive) and a unit stated twice differently are errors at their cell.
  CHECK_THROWS_WITH(
      parse_log(rewrite_log(plain, "t,q1,q2,Q1,dq1,dq2,dq3,tau1,tau2,tau3", ','), "dup.csv", LogReadOptions{}),
      Catch::Contains("dup.csv:1:4: column 'q1' appears twice"));
  CHECK_THROWS_WITH(
      parse_log("# units: q=deg\n" + rewrite_log(plain, "t,q1[rad],q2,q3,dq1,dq2,dq3,tau1,tau2,tau3", ','), "two.csv",
                LogReadOptions{}),
      Catch::Contains("two.csv:2:2: header column 'q1[rad]' says rad, the units line (line 1) says deg"));
  CHECK_THROWS_WITH(
      parse_log(rewrite_log(plain, "t,q1[rad],q2[deg],q3,dq1,dq2,dq3,tau1,tau2,tau3", ','), "mix.csv",
                LogReadOptions{}),
      Catch::Contains("mix.csv:1:3: header column 'q2[deg]' says deg, header column 'q1[rad]' (line 1) says rad"));
  CHECK_THROWS_WITH(
      parse_log(rewrite_log(plain, "t[h],q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3", ','), "hour.csv", LogReadOptions{}),
      Catch::Contains("hour.csv:1:1: unknown unit 'h' for t: expected s, ms, us or ns"));
  CHECK_THROWS_WITH(parse_log("\"t,q1,q2,q3\n0,0,0,0\n", "quote.csv", LogReadOptions{}),
                    Catch::Contains("quote.csv:1:1: a quote opened here is not closed"));
}

TEST_CASE("A line without a line break is refused at its line, not read forever", "[fit]") {
  TempDir dir;
  const std::string huge = dir.write("noline.csv", "t,q1,q2,q3\n" + std::string(70000, '1'));
  CHECK_THROWS_WITH(read_log(huge, LogReadOptions{}),
                    Catch::Contains("noline.csv:2: the line is longer than 65536 bytes"));
  CHECK_THROWS_WITH(parse_log("t,q1,q2,q3\n" + std::string(70000, '1'), "p.csv", LogReadOptions{}),
                    Catch::Contains("p.csv:2: the line is longer than 65536 bytes"));
  // A device that never ends a line: the first 64 KiB are enough to refuse it.
  const auto t0 = std::chrono::steady_clock::now();
  CHECK_THROWS_WITH(read_log("/dev/zero", LogReadOptions{}),
                    Catch::Contains("/dev/zero:1: the line is longer than 65536 bytes"));
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 5.0);
  const auto r = test::run_cli({"fit", "/dev/zero", "--problem", test::data_path(kExcitationProblem)});
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK_THROWS_WITH(parse_log(std::string("t,q1,q2,q3\n0,0,\0,0\n", 19), "nul.csv", LogReadOptions{}),
                    Catch::Contains("nul.csv:2:5: a NUL byte"));
  CHECK_THROWS_WITH(parse_log("\xFF\xFEt", "u16.csv", LogReadOptions{}),
                    Catch::Contains("u16.csv:1:1: the file is UTF-16"));
}

TEST_CASE("A 100 Hz log warns that the window spans too much of the motion, and a window given in seconds sets it",
          "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary fast = fit_log(parse_log(plain_log(e.trace), "1kHz.csv", LogReadOptions{}), e.setup->model, o);
  INFO(fast.FullReport());
  CHECK_FALSE(has_warning(fast.warnings, "filter window"));
  CHECK(fast.window_share < o.max_window_share);
  // Decimated to 100 Hz: the default 25-sample window is 250 ms.
  const std::string slow_text = plain_log(e.trace, 10);
  const FitSummary slow = fit_log(parse_log(slow_text, "100Hz.csv", LogReadOptions{}), e.setup->model, o);
  INFO(slow.FullReport());
  CHECK(slow.period == Approx(0.01).epsilon(1e-9));
  CHECK(slow.window_share > o.max_window_share);
  CHECK(has_warning(slow.warnings,
                    "100Hz.csv: the filter window of 25 samples (250 ms at the log's 10 ms period) spans"));
  // The CLI prints it on stderr and in --json.
  const std::string path = dir.write("100Hz.csv", slow_text);
  const auto r = test::run_cli({"fit", path, "--problem", test::data_path(kExcitationProblem), "--json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(contains(r.err, "deltatune fit: warning: " + path + ": the filter window of 25 samples"));
  const auto j = nlohmann::json::parse(r.out);
  REQUIRE(j["warnings"].is_array());
  bool in_json = false;
  for (const auto& w : j["warnings"])
    in_json = in_json || contains(w.get<std::string>(), "the filter window of 25 samples");
  CHECK(in_json);
  // --window-s: 25 ms at 1 kHz is the default window; 70 ms at 100 Hz is 7 samples.
  const std::string fast_path = dir.write("1kHz.csv", plain_log(e.trace));
  const auto a = test::run_cli({"fit", fast_path, "--problem", test::data_path(kExcitationProblem), "--json"});
  const auto b = test::run_cli(
      {"fit", fast_path, "--problem", test::data_path(kExcitationProblem), "--json", "--window-s", "0.025"});
  REQUIRE(a.exit_code == 0);
  REQUIRE(b.exit_code == 0);
  const auto ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  CHECK(jb["options"]["window"] == 25);
  CHECK(jb["bounds"]["l_d"]["value"].get<double>() == ja["bounds"]["l_d"]["value"].get<double>());
  const auto c =
      test::run_cli({"fit", path, "--problem", test::data_path(kExcitationProblem), "--json", "--window-s", "0.07"});
  INFO(c.describe());
  CHECK(nlohmann::json::parse(c.out)["options"]["window"] == 7);
  const auto bad = test::run_cli({"fit", path, "--problem", test::data_path(kExcitationProblem), "--window-s", "-1"});
  CHECK(bad.exit_code == 2);
  CHECK(contains(bad.err, "--window-s -1: expected a duration > 0 s"));
}

TEST_CASE("One glitch sample is reported with its row: rejected by default, excluded on request, never used", "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  const std::string problem = test::data_path(kExcitationProblem);
  const std::string plain = plain_log(e.trace);
  std::vector<std::string> lines = csv_lines(plain);
  const int glitch_line = 1201;  // file line; column 3 is q2
  const double true_q2 = cell_value(lines[glitch_line - 1], 2);
  lines[glitch_line - 1] = set_cell(lines[glitch_line - 1], 2, fmt::format("{}", true_q2 + 0.2));
  const std::string glitched = join_lines(lines);
  // Used as is, the glitch inflates l_d many times (what the screening prevents).
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary clean = fit_log(parse_log(plain, "clean.csv", LogReadOptions{}), e.setup->model, o);
  const FitSummary used = fit_log(parse_log(glitched, "glitch.csv", LogReadOptions{}), e.setup->model, o);
  REQUIRE(clean.l_d);
  REQUIRE(used.l_d);
  INFO("l_d clean " << clean.l_d->value << " N m, with the glitch used " << used.l_d->value << " N m");
  CHECK(used.l_d->value > 3 * clean.l_d->value);

  const std::string path = dir.write("glitch.csv", glitched);
  const std::string out = dir.file("never.yaml");
  const auto r = test::run_cli({"fit", path, "--problem", problem, "--out", out});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK(contains(r.err, fmt::format("{}:{}:3: q2 = ", path, glitch_line)));
  CHECK(contains(r.err, "is a glitch"));
  CHECK_FALSE(std::filesystem::exists(out));

  const auto x = test::run_cli({"fit", path, "--problem", problem, "--outliers", "exclude", "--json"});
  INFO(x.describe());
  REQUIRE(x.exit_code == 0);
  CHECK(contains(x.err, fmt::format("warning: {}:{}:3: q2 = ", path, glitch_line)));
  const auto j = nlohmann::json::parse(x.out);
  CHECK(contains(j["warnings"][0].get<std::string>(), "excluded"));
  // The command's l_d carries fit --safety (default kFitVmSafety) over the log's max ||d||, which fit_log gives.
  const double ld = j["bounds"]["l_d"]["value"].get<double>() / kFitVmSafety;
  CHECK(rel_err(ld, clean.l_d->value) < 0.02);
  CHECK(rel_err(ld, e.max_d) < 0.10);  // the fit's target against the run's true max ||d||

  // A torque glitch (a spike well inside the range check) is found the same way.
  lines = csv_lines(plain);
  lines[800] = set_cell(lines[800], 8, "4.5");  // line 801, tau2
  const auto t = test::run_cli({"fit", dir.write("tau.csv", join_lines(lines)), "--problem", problem});
  CHECK(t.exit_code == 2);
  CHECK(contains(t.err, ":801:9: tau2 = 4.5 N m (SI joint side) is a glitch"));

  // No glitch is found on clean logs: this one, the chattering paper gains', and an encoder log.
  GlitchOptions go;
  go.max_accel_step = 2.0 * e.setup->problem.plant.loop.torque_limit / e.setup->model.I_b();
  go.torque_floor = 0.5 * e.setup->problem.plant.loop.torque_limit;
  CHECK(find_glitches(parse_log(plain, "clean.csv", LogReadOptions{}), go).empty());
  const Experiment chatter = run_experiment(test_plant(false, 0), true);
  CHECK(find_glitches(parse_log(plain_log(chatter.trace), "chatter.csv", LogReadOptions{}), go).empty());
  const Trace enc =
      encoder_log(excitation_run().trace, 4096, e.setup->problem.robot.gear_ratio, e.setup->problem.period());
  CHECK(find_glitches(parse_log(plain_log(enc), "encoder.csv", LogReadOptions{}), go).empty());
}

TEST_CASE("Mislabelled units are warned about, naming the unit the data look like", "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  const std::string problem = test::data_path(kExcitationProblem);
  const std::string plain = plain_log(e.trace);
  const double rg = e.setup->problem.robot.gear_ratio;
  // Radians labelled degrees.
  const LogData deg = parse_log("# units: q=deg\n" + plain, "deg.csv", LogReadOptions{});
  CHECK(has_warning(deg.warnings, "deg.csv: q1..q3 are labelled deg but every value is within +-pi"));
  CHECK(has_warning(deg.warnings, "they look like rad"));
  CHECK(parse_log(plain, "rad.csv", LogReadOptions{}).warnings.empty());
  const auto rd =
      test::run_cli({"fit", dir.write("deg.csv", "# units: q=deg, dq=rad/s\n" + plain), "--problem", problem});
  INFO(rd.describe());
  CHECK(contains(rd.err, "they look like rad"));
  // Joint-side N m labelled motor_Nm: twelve times the torque. The CLI's range check refuses it, naming Nm ...
  const auto rt =
      test::run_cli({"fit", dir.write("motor.csv", "# units: tau=motor_Nm\n" + plain), "--problem", problem});
  INFO(rt.describe());
  CHECK(rt.exit_code == 2);
  CHECK(rt.err_lines() == 1);
  CHECK(contains(rt.err, "read as Nm it would be in range: if that is its unit, state tau=Nm"));
  // ... and without the range check the fit warns, comparing the torques with the nominal model's.
  LogReadOptions lo;
  lo.gear_ratio = rg;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary m = fit_log(parse_log("# units: tau=motor_Nm\n" + plain, "motor.csv", lo), e.setup->model, o);
  REQUIRE(m.torque_scale);
  CHECK(*m.torque_scale == Approx(rg).epsilon(0.3));
  CHECK(has_warning(m.warnings, "they look like Nm"));
  const FitSummary ok = fit_log(parse_log(plain, "plain.csv", lo), e.setup->model, o);
  REQUIRE(ok.torque_scale);
  CHECK(*ok.torque_scale == Approx(1.0).epsilon(0.5));
  CHECK(ok.warnings.empty());
}

TEST_CASE("With t in ms, dq is read in the log's angle unit per ms unless its unit is stated", "[fit]") {
  // The rule (README, log.hpp): without a dq unit, dq is the derivative of the logged q with respect to the logged
  // t. A robot logging t in ms and dq in rad/s states dq=rad/s (or dq1 [rad/s]); if it does not, the fit says so.
  const Experiment& e = excitation_run();
  const std::string plain = plain_log(e.trace);
  std::vector<std::string> lines = csv_lines(plain);
  for (std::size_t i = 1; i < lines.size(); ++i)
    lines[i] = set_cell(lines[i], 0, fmt::format("{}", e.trace.t[i - 1] * 1e3));
  const std::string ms = join_lines(lines);
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary ref = fit_log(parse_log(plain, "s.csv", LogReadOptions{}), e.setup->model, o);
  const LogData stated = parse_log("# units: t=ms, dq=rad/s\n" + ms, "ms.csv", LogReadOptions{});
  CHECK(stated.units.dq == "rad/s");
  CHECK((*stated.qdot)[100][0] == e.trace.qdot[100][0]);
  const FitSummary s = fit_log(stated, e.setup->model, o);
  check_same_fit(ref, s, 1e-9, 1e-6);
  REQUIRE(s.velocity_scale);
  CHECK(*s.velocity_scale == Approx(1.0).epsilon(0.05));
  CHECK(s.warnings.empty());
  // Not stated: dq is read per ms, 1000 times the derivative of q; the fit names rad/s.
  const LogData unstated = parse_log("# units: t=ms\n" + ms, "ms.csv", LogReadOptions{});
  CHECK(unstated.units.dq == "rad/ms");
  CHECK((*unstated.qdot)[100][0] == Approx(1e3 * e.trace.qdot[100][0]).epsilon(1e-12));
  const FitSummary u = fit_log(unstated, e.setup->model, o);
  REQUIRE(u.velocity_scale);
  CHECK(*u.velocity_scale == Approx(1000.0).epsilon(0.05));
  CHECK(has_warning(u.warnings, "they look like rad/s"));
  // The CLI's speed range check refuses it first, with the same advice.
  TempDir dir;
  const auto r = test::run_cli(
      {"fit", dir.write("ms.csv", "# units: t=ms\n" + ms), "--problem", test::data_path(kExcitationProblem)});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(contains(r.err, "state dq=rad/s"));
}

TEST_CASE("A log with a dropped sample fits like the full log with the resample option", "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  const std::string problem = test::data_path(kExcitationProblem);
  const std::string plain = plain_log(e.trace);
  std::vector<std::string> lines = csv_lines(plain);
  lines.erase(lines.begin() + 1000);  // line 1001 dropped: 2 ms between lines 1000 and 1001
  const std::string gap = dir.write("gap.csv", join_lines(lines));
  const auto r = test::run_cli({"fit", gap, "--problem", problem});
  CHECK(r.exit_code == 2);
  CHECK(contains(r.err, gap + ":1001:1: sample period 0.002 s"));
  CHECK(contains(r.err, "--resample"));
  const auto a = test::run_cli({"fit", dir.write("full.csv", plain), "--problem", problem, "--json"});
  const auto b = test::run_cli({"fit", gap, "--problem", problem, "--json", "--resample"});
  INFO(b.describe());
  REQUIRE(a.exit_code == 0);
  REQUIRE(b.exit_code == 0);
  CHECK(contains(b.err,
                 "resampled onto a uniform 1 ms grid: 2581 samples from 2580 (largest gap 2 ms, ending at line 1001"));
  const auto ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  CHECK(jb["log"]["samples"] == ja["log"]["samples"]);
  for (const char* k : {"l_d", "mu", "K_c", "V_m"}) {
    INFO(k);
    CHECK(rel_err(jb["bounds"][k]["value"].get<double>(), ja["bounds"][k]["value"].get<double>()) < 0.01);
  }
  for (int j = 0; j < kFitParams; ++j) {
    const double pa = ja["identification"]["parameters"][j]["value"].get<double>();
    const double pb = jb["identification"]["parameters"][j]["value"].get<double>();
    INFO(kFitParamNames[j] << ": full " << pa << ", resampled " << pb);
    CHECK(rel_err(pb, pa) < 0.01);
  }
  // A gap of 100 periods is a pause or a time stamp error, not dropped samples: refused at its line.
  lines = csv_lines(plain);
  lines.erase(lines.begin() + 1000, lines.begin() + 1100);
  const auto p = test::run_cli({"fit", dir.write("pause.csv", join_lines(lines)), "--problem", problem, "--resample"});
  INFO(p.describe());
  CHECK(p.exit_code == 2);
  CHECK(p.err_lines() == 1);
  CHECK(contains(p.err, "pause.csv:1001:1: a gap of 0.101 s (101 sample periods of 1 ms) before this line"));
}

// ------------------------------------------------------------------------------------------------------------------
// Long logs

namespace deltatune::test {
// Bytes allocated through operator new and not yet freed, and their peak since the last reset (the reset returns the
// old peak and starts the new one at the live bytes), counted in test_sim.cpp beside heap_allocations(). Eigen's
// dynamic matrices use malloc directly: not counted.
long long heap_live_bytes();
long long heap_peak_bytes_reset();
long long heap_peak_bytes();
}  // namespace deltatune::test

namespace {

// A log of n samples at the trace's period: the excitation trace played forwards and backwards in turn (so that q is
// continuous where the passes meet), columns t, q, dq, tau as plain_log writes them.
std::string long_log(const Trace& tr, std::size_t n) {
  const std::size_t M = tr.t.size(), cycle = 2 * (M - 1);
  const double h = tr.t[1] - tr.t[0];
  std::string csv = "t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3\n";
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t c = k % cycle, u = c < M ? c : cycle - c;
    csv += fmt::format("{:.6f},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g}\n",
                       static_cast<double>(k) * h, tr.q[u][0], tr.q[u][1], tr.q[u][2], tr.qdot[u][0], tr.qdot[u][1],
                       tr.qdot[u][2], tr.tau[u][0], tr.tau[u][1], tr.tau[u][2]);
  }
  return csv;
}

}  // namespace

TEST_CASE("The fit's memory grows by at most 200 B per sample of the log, so a 1 GiB log fits in 2 GB", "[fit]") {
  if (!test::counting_heap_allocations()) {
    WARN("heap bytes are not counted under AddressSanitizer: the Release suite runs this test");
    return;
  }
  const Experiment& e = excitation_run();
  TempDir dir;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  o.max_identification_samples = 8000;  // both logs below are longer: the identification's part is the same
  o.max_series_samples = 4000;
  LogReadOptions lo;
  lo.gear_ratio = e.setup->problem.robot.gear_ratio;
  // Peak heap bytes (operator new: every std::vector of the reader and of the fit) of reading and fitting n samples.
  struct Run {
    std::size_t n = 0, bytes = 0;
    long long peak = 0;
  };
  auto run = [&](std::size_t n) {
    const std::string text = long_log(e.trace, n);
    const std::string path = dir.write(fmt::format("long{}.csv", n), text);
    Run r{n, text.size(), 0};
    const long long base = test::heap_live_bytes();
    test::heap_peak_bytes_reset();
    {
      const LogData log = read_log(path, lo);
      const FitSummary s = fit_log(log, e.setup->model, o);
      REQUIRE(s.samples == n);
      CHECK(s.identification_stride == (n + 7999) / 8000);
      CHECK(s.series.stride == (n + 3999) / 4000);
    }
    r.peak = test::heap_peak_bytes() - base;
    return r;
  };
  const Run a = run(30000), b = run(90000);
  const double per_sample = static_cast<double>(b.peak - a.peak) / static_cast<double>(b.n - a.n);
  const double fixed = static_cast<double>(a.peak) - per_sample * static_cast<double>(a.n);
  // At these logs' bytes per line, the samples of a 1 GiB log and the peak the same growth predicts for it.
  const double line_bytes = static_cast<double>(b.bytes) / static_cast<double>(b.n);
  const double gib_samples = 1073741824.0 / line_bytes;
  INFO("peak " << a.peak << " B for " << a.n << " samples, " << b.peak << " B for " << b.n << ": " << per_sample
               << " B per sample, fixed " << fixed << " B; " << line_bytes << " B per line: 1 GiB = " << gib_samples
               << " samples, predicted peak " << (fixed + per_sample * gib_samples) / 1e9 << " GB");
  // The log's own storage is t, q, dq, tau (80 B) and a line number (4 B) per sample: the counter sees at least that.
  CHECK(per_sample >= 84.0);
  CHECK(per_sample <= 200.0);
  CHECK(fixed + per_sample * gib_samples < 2e9);
}

TEST_CASE(
    "The block-wise filters give savgol_filter's numbers exactly, a long log is identified on a subsample it names",
    "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  const std::string path = dir.write("trace.csv", trace_to_csv(e.trace));
  LogReadOptions lo;
  lo.gear_ratio = e.setup->problem.robot.gear_ratio;
  const LogData log = read_log(path, lo);
  const std::size_t N = log.size();
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary s = fit_log(log, e.setup->model, o);
  REQUIRE(s.termination == FitSummary::Termination::success);
  CHECK(s.identification_stride == 1);
  CHECK(s.identification_samples == N);
  CHECK(s.series.stride == 1);
  // The whole-signal filters of savgol.hpp on the log's columns: the fit's matched torque and V_m are theirs, bit for
  // bit.
  std::vector<double> y(N);
  std::vector<Vec3> qd(N), tau(N);
  for (int j = 0; j < 3; ++j) {
    for (std::size_t k = 0; k < N; ++k) y[k] = log.q[k][j];
    const std::vector<double> d1 = savgol_filter(y, o.filter, 1, log.period);
    for (std::size_t k = 0; k < N; ++k) y[k] = (*log.tau)[k][j];
    const std::vector<double> m = savgol_matched_input(y, o.filter, o.torque_hold);
    for (std::size_t k = 0; k < N; ++k) qd[k][j] = d1[k], tau[k][j] = m[k];
  }
  double vmax = 0;
  for (const Vec3& v : qd) vmax = std::max(vmax, v.norm());
  CHECK(s.V_m.value == vmax);
  REQUIRE(s.series.tau_measured.size() == N);
  std::size_t differ = 0;
  for (std::size_t k = 0; k < N; ++k) differ += s.series.tau_measured[k] == tau[k] ? 0 : 1;
  CHECK(differ == 0);

  // Every 4th sample for the identification, every 10th in the series: the parameters stay within the 5% of the
  // full-data test, the bounds that do not depend on them are the same, and the report says what was done.
  o.max_identification_samples = (N + 3) / 4;
  o.max_series_samples = (N + 9) / 10;
  const FitSummary q = fit_log(log, e.setup->model, o);
  INFO(param_table(q, e.truth) << q.FullReport());
  REQUIRE(q.termination == FitSummary::Termination::success);
  CHECK(q.identification_stride == 4);
  CHECK(q.identification_samples == (N + 3) / 4);
  CHECK(contains(q.FullReport(),
                 fmt::format("on every 4th sample of the log, {} of {} samples 4 ms apart", (N + 3) / 4, N)));
  for (int j = 0; j < kFitParams; ++j) CHECK(rel_err(q.parameters[j].value, e.truth[j]) < 0.05);
  CHECK(q.mu.value == s.mu.value);
  CHECK(q.K_c.value == s.K_c.value);
  CHECK(q.V_m.value == s.V_m.value);
  CHECK(q.series.stride == 10);
  REQUIRE(q.series.t.size() == (N + 9) / 10);
  for (std::size_t i = 0; i < q.series.t.size(); i += 97) CHECK(q.series.t[i] == log.t[10 * i]);
  CHECK(q.series.d_norm.size() == q.series.t.size());
}

TEST_CASE("fit reports its progress pass by pass, and stops when the callback says so", "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  LogReadOptions lo;
  lo.gear_ratio = e.setup->problem.robot.gear_ratio;
  const LogData log = read_log(dir.write("trace.csv", trace_to_csv(e.trace)), lo);
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  std::vector<FitProgress> seen;
  o.progress = [&](const FitProgress& p) {
    seen.push_back(p);
    return true;
  };
  (void)fit_log(log, e.setup->model, o);
  // The stages in order, each pass counting up to the log's samples.
  std::vector<std::string> stages;
  for (const auto& p : seen)
    if (stages.empty() || stages.back() != p.stage) stages.push_back(p.stage);
  CHECK(stages == std::vector<std::string>{"speeds", "filters", "identification", "bounds"});
  for (const char* st : {"speeds", "filters", "bounds"}) {
    std::size_t last = 0;
    for (const auto& p : seen)
      if (p.stage == st) {
        CHECK(p.done > last);
        CHECK(p.total == log.size());
        last = p.done;
      }
    CHECK(last == log.size());
  }
  // A callback that says stop: FitInterrupted naming the stage.
  o.progress = [](const FitProgress& p) { return p.stage != "bounds"; };
  try {
    (void)fit_log(log, e.setup->model, o);
    FAIL("no FitInterrupted");
  } catch (const FitInterrupted& x) {
    CHECK(contains(x.what(), "interrupted during the bounds"));
  }
}

TEST_CASE("read_log streams the file: lines across its read blocks, CRLF and no final line break read as parse_log",
          "[fit]") {
  const Experiment& e = excitation_run();
  TempDir dir;
  // Comment lines of 60000 bytes put the header and the data across the reader's 1 MiB blocks.
  std::string text;
  for (int i = 0; i < 40; ++i) text += "# " + std::string(60000, 'c' + i % 3) + "\r\n";
  std::string data = plain_log(e.trace);
  for (std::size_t p = data.find('\n'); p != std::string::npos; p = data.find('\n', p + 2)) data.replace(p, 1, "\r\n");
  text += data.substr(0, data.size() - 2);  // no line break after the last row
  REQUIRE(text.size() > (std::size_t(2) << 20));
  LogReadOptions lo;
  lo.gear_ratio = e.setup->problem.robot.gear_ratio;
  const LogData a = read_log(dir.write("blocks.csv", text), lo), b = parse_log(text, "blocks.csv", lo);
  REQUIRE(a.size() == e.trace.t.size());
  CHECK(a.header_line == 41);
  CHECK(a.t == b.t);
  CHECK(a.q == b.q);
  CHECK(*a.tau == *b.tau);
  CHECK(a.line == b.line);
  CHECK(a.line.back() == 41 + static_cast<int>(e.trace.t.size()));
  // A line over the limit in the second block is refused at its line, as parse_log refuses it.
  const std::string bad = text + "\n" + std::string(70000, '7') + "\n";
  const std::string bad_path = dir.write("long_line.csv", bad);
  std::string from_file, from_text;
  try {
    (void)read_log(bad_path, lo);
  } catch (const InputError& x) {
    from_file = x.what();
  }
  try {
    (void)parse_log(bad, bad_path, lo);
  } catch (const InputError& x) {
    from_text = x.what();
  }
  const int line = 42 + static_cast<int>(e.trace.t.size());
  CHECK(contains(from_file, fmt::format("{}:{}: the line is longer than 65536 bytes", bad_path, line)));
  CHECK(from_file == from_text);
}

// ------------------------------------------------------------------------------------------------------------------
// No guessed units, and torques that agree with the model joint by joint

namespace {

// A log of a run written in other units: t_written = t_offset + t_factor t, q and dq (per second) times q_factor,
// tau in N m joint side; every number printed exactly (shortest round trip).
std::string log_in_units(const Trace& tr, double t_factor, double t_offset, double q_factor, bool with_dq) {
  std::string csv = with_dq ? "t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3\n" : "t,q1,q2,q3,tau1,tau2,tau3\n";
  for (std::size_t k = 0; k < tr.t.size(); ++k) {
    const Vec3 q = tr.q[k] * q_factor, v = tr.qdot[k] * q_factor;
    csv += fmt::format("{},{},{},{}", t_offset + tr.t[k] * t_factor, q[0], q[1], q[2]);
    if (with_dq) csv += fmt::format(",{},{},{}", v[0], v[1], v[2]);
    csv += fmt::format(",{},{},{}\n", tr.tau[k][0], tr.tau[k][1], tr.tau[k][2]);
  }
  return csv;
}

// The InputError message of parsing text, "" when it parses.
std::string log_error(const std::string& text, const LogReadOptions& lo) {
  try {
    (void)parse_log(text, "u.csv", lo);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// The InputError message of fitting a log, "" when it fits.
std::string fit_error(const LogData& log, const Experiment& e, const FitOptions& o) {
  try {
    (void)fit_log(log, e.setup->model, o);
  } catch (const InputError& err) {
    return err.what();
  }
  return "";
}

// The plain log with the torque columns (7, 8, 9) of each data row rewritten: tau_i' = sign[i] tau_{order[i]}.
std::string rewired_log(const std::string& plain, const std::array<int, 3>& order, const Vec3& sign) {
  std::vector<std::string> lines = csv_lines(plain);
  for (std::size_t i = 1; i < lines.size(); ++i) {
    const std::string row = lines[i];
    for (int j = 0; j < 3; ++j)
      lines[i] = set_cell(lines[i], 7 + j, fmt::format("{}", sign[j] * cell_value(row, 7 + order[j])));
  }
  return join_lines(lines);
}

}  // namespace

// The measurements behind LogCheckOptions and FitOptions::max_residual_share, asserted with margin: the statistics
// of right logs and of wrong ones must stay on their side of the thresholds.
TEST_CASE("Log consistency statistics separate correct and noisy logs from flipped and permuted ones", "[fit][units]") {
  const Experiment& e = excitation_run();
  const double rg = e.setup->problem.robot.gear_ratio;
  LogReadOptions lo;
  lo.gear_ratio = rg;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const Experiment noisy = run_experiment(test_plant(true, 4096));
  const Trace enc = encoder_log(noisy.trace, 4096, rg, noisy.trace.t[1] - noisy.trace.t[0]);
  struct Case {
    std::string what, text;
  } cases[] = {{"correct", plain_log(e.trace)},
               {"encoder 4096", plain_log(enc)},
               {"flip 1", rewired_log(plain_log(e.trace), {0, 1, 2}, Vec3(-1, 1, 1))},
               {"flip 2", rewired_log(plain_log(e.trace), {0, 1, 2}, Vec3(1, -1, 1))},
               {"flip 3", rewired_log(plain_log(e.trace), {0, 1, 2}, Vec3(1, 1, -1))},
               {"swap 12", rewired_log(plain_log(e.trace), {1, 0, 2}, Vec3(1, 1, 1))},
               {"swap 13", rewired_log(plain_log(e.trace), {2, 1, 0}, Vec3(1, 1, 1))},
               {"swap 23", rewired_log(plain_log(e.trace), {0, 2, 1}, Vec3(1, 1, 1))}};
  for (const auto& c : cases) {
    const LogData log = parse_log(c.text, "m.csv", lo);
    // The same filtered signals as fit_log.
    std::vector<double> y(log.size());
    std::vector<Vec3> q(log.size()), qd(log.size()), qdd(log.size()), tau(log.size());
    for (int j = 0; j < 3; ++j) {
      for (std::size_t k = 0; k < log.size(); ++k) y[k] = log.q[k][j];
      const auto a = savgol_filter(y, o.filter, 0, log.period), b = savgol_filter(y, o.filter, 1, log.period),
                 cc = savgol_filter(y, o.filter, 2, log.period);
      for (std::size_t k = 0; k < log.size(); ++k) y[k] = (*log.tau)[k][j];
      const auto t = savgol_matched_input(y, o.filter, o.torque_hold);
      for (std::size_t k = 0; k < log.size(); ++k) q[k][j] = a[k], qd[k][j] = b[k], qdd[k][j] = cc[k], tau[k][j] = t[k];
    }
    const LogConsistency m = measure_log_consistency(e.setup->model, q, qd, qdd, tau);
    INFO(fmt::format(
        "{}: similarity {:.3f} {:.3f} {:.3f}; residual as logged {:.4f}, best {:.4f} order {}{}{} signs {} {} {}",
        c.what, m.similarity[0], m.similarity[1], m.similarity[2], m.residual_as_logged, m.residual_best,
        m.best_order[0], m.best_order[1], m.best_order[2], m.best_sign[0], m.best_sign[1], m.best_sign[2]));
    // Measured: right logs 0.88-0.92 per joint with the best order as logged; a flipped joint -0.88..-0.92; a
    // transposition leaves 0.22-0.25 of the residual as logged in the right order.
    const bool right = c.what == "correct" || c.what == "encoder 4096";
    const bool flip = c.what.rfind("flip", 0) == 0;
    for (int j = 0; j < 3; ++j)
      if (right || (flip && j != c.what.back() - '1')) CHECK(m.similarity[j] > 0.5);
    if (flip) CHECK(m.similarity[c.what.back() - '1'] < -0.5);
    if (right) CHECK(m.residual_best == m.residual_as_logged);
    else CHECK(m.residual_best < 0.3 * m.residual_as_logged);
  }  // The identification's residual share (max_residual_share) on logs that are right.
  TempDir dir;
  FitOptions none = o;
  none.periodic = FitOptions::Periodic::none;
  const Experiment sgn = run_experiment(test_plant(true, 0), true);
  const Experiment quiet = run_experiment(test_plant(false, 0));
  const auto share = [&](const char* what, const FitSummary& f) {
    INFO(fmt::format("{}: residual {:.4g} N m of torque RMS {:.4g} N m = {:.4f}", what, f.residual_rms, f.torque_rms,
                     f.residual_rms / f.torque_rms));
    // Measured: 0.0016-0.0185 on right logs, 0.23 with the sine left unmodelled (parameters 100-360% off).
    const bool biased = std::string(what) == "periodic none";
    if (biased) CHECK(f.residual_rms > 2 * o.max_residual_share * f.torque_rms);
    else CHECK(f.residual_rms < 0.5 * o.max_residual_share * f.torque_rms);
    for (const auto& P : f.parameters)
      if (biased) CHECK(P.status != FitParameter::Status::identified);
  };
  share("correct", fit_trace(e.trace, e, dir, o));
  share("no sine", fit_trace(quiet.trace, quiet, dir, o));
  share("encoder 4096", fit_trace(enc, noisy, dir, o));
  share("paper sgn gains", fit_trace(sgn.trace, sgn, dir, o));
  share("periodic none", fit_trace(e.trace, e, dir, none));
}

TEST_CASE("A time column in ms, us or ns without a unit is refused naming it, stating it gives the SI fit",
          "[fit][units]") {
  const Experiment& e = excitation_run();
  LogReadOptions lo;
  lo.gear_ratio = e.setup->problem.robot.gear_ratio;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary ref =
      fit_log(parse_log(log_in_units(e.trace, 1.0, 0.0, 1.0, false), "si.csv", lo), e.setup->model, o);
  REQUIRE(ref.l_d);
  struct Case {
    const char* unit;
    double factor, offset, tol;
  } cases[] = {{"ms", 1e3, 0.0, 1e-9},
               {"us", 1e6, 0.0, 1e-9},
               // ROS's %time: ns since the epoch. At 1.7e18 a double resolves 256 ns, 2.6e-4 of the 1 ms period:
               // the median period, and V_m with it, moves by that much.
               {"ns", 1e9, 1.7e18, 1e-3}};
  for (const auto& c : cases)
    for (bool with_dq : {false, true}) {
      INFO(c.unit << (with_dq ? " with dq" : " without dq"));
      const std::string text = log_in_units(e.trace, c.factor, c.offset, 1.0, with_dq);
      const std::string err = log_error(text, lo);
      INFO(err);
      CHECK(contains(err, "u.csv:1:1: t has no unit"));
      CHECK(contains(err, fmt::format("read in {} it is {}", c.unit, c.offset == 0 ? "1 ms" : "")));
      CHECK(contains(err, fmt::format("add the line '# units: t={}'", c.unit)));
      CHECK(contains(err, "dq=rad/s") == with_dq);
      CHECK(err.find('\n') == std::string::npos);
      // The advice, followed: the line it names (and dq=rad/s for the velocities, which are per second).
      const std::string line = fmt::format("# units: t={}{}\n", c.unit, with_dq ? ", dq=rad/s" : "");
      const LogData log = parse_log(line + text, "u.csv", lo);
      const FitSummary s = fit_log(log, e.setup->model, o);
      REQUIRE(s.l_d);
      CHECK(s.V_m.value == Approx(ref.V_m.value).epsilon(c.tol));
      CHECK(s.l_d->value == Approx(ref.l_d->value).epsilon(c.tol));
      CHECK(s.warnings.empty());
    }
  // A period that no unit makes a servo's is refused too, asking for the unit.
  const std::string slow = log_in_units(e.trace, 1e3, 0.0, 1.0, false);
  // A unit stated is taken as written, even with a 1 s period: the check is for unitless columns only.
  CHECK(log_error("# units: t=s\n" + slow, lo).empty());
  // No unit gives a servo's period: 1 s per sample read as s, and 1000 s, 1e6 s read in ms ... none fits.
  const std::string err = log_error(log_in_units(e.trace, 1e6, 0.0, 1.0, false), lo);
  CHECK(contains(err, "read in us it is 1 ms"));
  CHECK(contains(log_error(log_in_units(e.trace, 1e15, 0.0, 1.0, false), lo), "no unit gives a period in that range"));
}

TEST_CASE("Joint angles logged motor side or in degrees without a unit are refused naming every unit that fits",
          "[fit][units]") {
  const Experiment& e = excitation_run();
  const double rg = e.setup->problem.robot.gear_ratio, d = 180.0 / M_PI;
  LogReadOptions lo;
  lo.gear_ratio = rg;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const FitSummary ref =
      fit_log(parse_log(log_in_units(e.trace, 1.0, 0.0, 1.0, true), "si.csv", lo), e.setup->model, o);
  REQUIRE(ref.l_d);
  // The truth: the largest |q| of the run, and each unit's factor; a unit is "in range" when the run's largest
  // angle read in it is within [0.05, pi] rad (log.cpp: min_plausible), recounted here from the trace.
  double qmax = 0;
  for (const Vec3& q : e.trace.q) qmax = std::max(qmax, q.cwiseAbs().maxCoeff());
  const std::pair<const char*, double> units[] = {{"motor_rad", rg}, {"deg", d}, {"motor_deg", rg * d}};
  for (const auto& [unit, factor] : units)
    for (bool with_dq : {false, true}) {
      INFO(unit << (with_dq ? " with dq" : " without dq"));
      const std::string text = log_in_units(e.trace, 1.0, 0.0, factor, with_dq);
      const std::string err = log_error(text, lo);
      INFO(err);
      CHECK(contains(err, "is outside the physical range |q| <= 3.141592653589793 rad"));
      CHECK(contains(err, fmt::format("'# units: q={}'", unit)));
      CHECK(err.find('\n') == std::string::npos);
      // Every other unit the message offers must also fit the largest angle, and every one that fits is offered.
      for (const auto& [other, f2] : units) {
        const double read = qmax * factor / f2;
        const bool fits = read <= M_PI && read >= 0.05;
        CHECK(contains(err, fmt::format("'# units: q={}'", other)) == fits);
      }
      const FitSummary s =
          fit_log(parse_log(fmt::format("# units: q={}\n", unit) + text, "u.csv", lo), e.setup->model, o);
      REQUIRE(s.l_d);
      CHECK(s.V_m.value == Approx(ref.V_m.value).epsilon(1e-9));
      CHECK(s.l_d->value == Approx(ref.l_d->value).epsilon(1e-9));
      CHECK(s.warnings.empty());
    }
  // Motor-side radians: motor_rad is named first, and when deg fits as well the message says how to tell them
  // apart (the first sample read in each).
  const std::string err = log_error(log_in_units(e.trace, 1.0, 0.0, rg, false), lo);
  INFO(err);
  CHECK(contains(err, "read as motor_rad"));
  if (contains(err, "'# units: q=deg'")) {
    CHECK(contains(err, "the range alone cannot tell which"));
    CHECK(contains(err, fmt::format("{:.4g} rad as motor_rad", e.trace.q[0][0])));
    CHECK(contains(err, fmt::format("{:.4g} rad as deg", e.trace.q[0][0] * rg / d)));
  }
}

TEST_CASE("A decimal comma in a ','-separated log or trajectory is named", "[fit][units]") {
  CHECK_THROWS_WITH(parse_log("t,q1,q2,q3\n0,0,5,0,6,0,7\n", "dc.csv", LogReadOptions{}),
                    Catch::Contains("dc.csv:2:5: expected 4 cells") && Catch::Contains("a decimal comma?"));
  CHECK_THROWS_WITH(parse_trajectory_csv("t,x,y,z\n0,0,0,-0,4\n", "dc.csv", "cartesian"),
                    Catch::Contains("dc.csv:2:") && Catch::Contains("a decimal comma?"));
  // An extra cell that is not a decimal comma gets no such hint.
  CHECK_THROWS_WITH(parse_log("t,q1,q2,q3\n0,0.5,0.6,0.7,1\n", "x.csv", LogReadOptions{}),
                    !Catch::Contains("decimal comma"));
}

TEST_CASE("A flipped torque sign or permuted joints are refused naming the joint, a correct or noisy log is not",
          "[fit][units]") {
  const Experiment& e = excitation_run();
  const double rg = e.setup->problem.robot.gear_ratio;
  LogReadOptions lo;
  lo.gear_ratio = rg;
  FitOptions o;
  o.coulomb_velocity = e.plant.coulomb_velocity;
  const std::string plain = plain_log(e.trace);
  CHECK(fit_error(parse_log(plain, "ok.csv", lo), e, o).empty());
  const Experiment noisy = run_experiment(test_plant(true, 4096));
  const Trace enc = encoder_log(noisy.trace, 4096, rg, noisy.trace.t[1] - noisy.trace.t[0]);
  CHECK(fit_error(parse_log(plain_log(enc), "enc.csv", lo), noisy, o).empty());
  for (int j = 0; j < 3; ++j) {
    Vec3 sign = Vec3::Ones();
    sign[j] = -1;
    const std::string err = fit_error(parse_log(rewired_log(plain, {0, 1, 2}, sign), "flip.csv", lo), e, o);
    INFO(err);
    CHECK(contains(err, fmt::format("flip.csv:1:{}: joint {}'s torque tau{} runs against", 8 + j, j + 1, j + 1)));
    CHECK(contains(err, fmt::format("negate tau{}", j + 1)));
  }
  const std::array<std::array<int, 3>, 3> swaps = {{{1, 0, 2}, {2, 1, 0}, {0, 2, 1}}};
  for (const auto& P : swaps) {
    const std::string err = fit_error(parse_log(rewired_log(plain, P, Vec3::Ones()), "perm.csv", lo), e, o);
    INFO(err);
    int a = -1, b = -1;
    for (int i = 0; i < 3; ++i)
      if (P[i] != i) (a < 0 ? a : b) = i;
    CHECK(contains(err, fmt::format("the torques of joints {} and {} match", a + 1, b + 1)));
    CHECK(contains(err, fmt::format("tau{} -> tau{}", b + 1, a + 1)));
  }
  // Through the CLI: exit 2, one line, no bounds file.
  TempDir dir;
  const std::string out = (std::filesystem::path(dir.path()) / "b.yaml").string();
  const auto r = test::run_cli({"fit", dir.write("f.csv", rewired_log(plain, {0, 1, 2}, Vec3(1, -1, 1))), "--problem",
                                test::data_path(kExcitationProblem), "--out", out});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK(contains(r.err, "joint 2's torque"));
  CHECK(!std::filesystem::exists(out));
}
