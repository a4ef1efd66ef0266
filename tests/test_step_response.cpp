// Step responses of the linearised loop and of the simulator, against independent truth: the final values of a PD
// loop (1, and 1/k_p per N m), the closed-loop transfer function expanded by long division from
// characteristic_polynomial, the decay rate against the spectral radius, summaries of hand-made sequences, and the
// simulator's final values beside the linear ones for small steps.

#include <deltatune/io/problem_io.hpp>
#include <deltatune/theorem/margins_job.hpp>
#include <deltatune/theorem/step_response.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <string>
#include <vector>

#include "test_helpers.hpp"
#include "test_loop_options.hpp"

using namespace deltatune;
using namespace deltatune::test;

namespace {

using test::loop_1ms;

// The paper-case1 operating point at J_lo (tuned gains): PM 45 deg, spectral radius 0.879 at delay 1.
constexpr double kJ = 0.004763, kKp = 150.5, kKd = 1.674;

// The first n samples of the impulse response of num(z) / den(z) (coefficients highest power first, deg num <=
// deg den), by long division in powers of z^-1.
std::vector<double> impulse_response(std::vector<double> num, const std::vector<double>& den, int n) {
  const std::size_t m = den.size() - 1;
  num.insert(num.begin(), den.size() - num.size(), 0.0);  // same degree
  std::vector<double> h;
  std::vector<double> rem = num;
  for (int k = 0; k < n; ++k) {
    const double c = rem[0] / den[0];
    h.push_back(c);
    for (std::size_t i = 0; i <= m; ++i) rem[i] -= c * den[i];
    rem.erase(rem.begin());
    rem.push_back(0.0);
  }
  return h;
}

// The step response of num/den: the running sum of its impulse response.
std::vector<double> step_of(const std::vector<double>& num, const std::vector<double>& den, int n) {
  std::vector<double> h = impulse_response(num, den, n);
  for (int k = 1; k < n; ++k) h[k] += h[k - 1];
  return h;
}

// T^2 (z + 1) z^s times `gain`, highest power first.
std::vector<double> numerator(double T, int s, double gain) {
  std::vector<double> c{gain * T * T, gain * T * T};
  c.insert(c.end(), s, 0.0);
  return c;
}

}  // namespace

TEST_CASE("step: a PD loop's reference step ends at 1 and its disturbance step at 1/k_p per N m", "[step]") {
  for (int d : {0, 1, 2})
    for (bool bd : {false, true}) {
      const LoopOptions lp = loop_1ms(d, bd);
      INFO("delay " << d << ", backward difference " << bd);
      REQUIRE(spectral_radius(lp, kJ, kKp, kKd) < 1.0);
      const int n = step_horizon({spectral_radius(lp, kJ, kKp, kKd)});
      const StepResponse r = linear_step_response(lp, kJ, kKp, kKd, StepInput::reference, n);
      const StepResponse w = linear_step_response(lp, kJ, kKp, kKd, StepInput::disturbance, n);
      CHECK(r.y.front() == 0.0);
      CHECK(r.summary.final_value == Approx(1.0).epsilon(1e-5));
      // At rest u = k_p (0 - q) + w = 0: q = w / k_p.
      CHECK(w.summary.final_value == Approx(1.0 / kKp).epsilon(1e-5));
      CHECK(r.summary.settled);
      CHECK(w.summary.settled);
    }
}

TEST_CASE("step: the disturbance response is the transfer function T^2 (z+1) z^s / P(z) expanded", "[step]") {
  for (int d : {0, 1, 3})
    for (bool bd : {false, true}) {
      const LoopOptions lp = loop_1ms(d, bd);
      INFO("delay " << d << ", backward difference " << bd);
      const int n = 300;
      const std::vector<double> P = characteristic_polynomial(lp, kJ, kKp, kKd);
      // P = 2J z^s (z - 1)^2 + N(z): its degree is s + 2.
      const int s = static_cast<int>(P.size()) - 3;
      CHECK(s == d + (bd ? 1 : 0));
      const std::vector<double> truth = step_of(numerator(lp.period, s, 1.0), P, n);
      const StepResponse w = linear_step_response(lp, kJ, kKp, kKd, StepInput::disturbance, n);
      for (int k = 0; k < n; ++k) CHECK(w.y[k] == Approx(truth[k]).margin(1e-12 / kKp));
    }
}

TEST_CASE("step: the delay-0 reference step, its overshoot and final value, from the closed-loop transfer function",
          "[step]") {
  // Measured velocity, no delay: Y/R = k_p T^2 (z + 1) / P(z), a ZOH second-order loop with a zero at -1.
  for (double kp : {50.0, 150.5, 600.0}) {
    const LoopOptions lp = loop_1ms(0, false);
    INFO("k_p " << kp);
    const int n = 2000;
    const std::vector<double> truth = step_of(numerator(lp.period, 0, kp), characteristic_polynomial(lp, kJ, kp, kKd),
                                              n);
    const StepResponse r = linear_step_response(lp, kJ, kp, kKd, StepInput::reference, n);
    for (int k = 0; k < n; ++k) REQUIRE(r.y[k] == Approx(truth[k]).margin(1e-12));
    double peak = 0;
    for (double v : truth) peak = std::max(peak, v);
    CHECK(r.summary.peak == Approx(peak).epsilon(1e-12));
    CHECK(r.summary.overshoot_pct == Approx(100.0 * (peak - truth.back()) / truth.back()).epsilon(1e-9));
    CHECK(r.summary.final_value == Approx(1.0).epsilon(1e-9));
  }
  // The same loop in continuous time, J s^2 + k_d s + k_p with zeta = k_d / (2 sqrt(J k_p)): the overshoot of the
  // sampled loop at 1 kHz is near exp(-pi zeta / sqrt(1 - zeta^2)) for a loop much slower than the sampling. The
  // numerator k_p only (derivative on the measurement), so the continuous closed form applies.
  const double kp = 2.0, kd = 0.062;  // w_n = 20 rad/s, w_n T = 0.02, zeta = 0.32
  const double zeta = kd / (2.0 * std::sqrt(kJ * kp));
  const StepResponse r = linear_step_response(loop_1ms(0, false), kJ, kp, kd, StepInput::reference, 3000);
  CHECK(r.summary.overshoot_pct == Approx(100.0 * std::exp(-M_PI * zeta / std::sqrt(1 - zeta * zeta))).epsilon(0.03));
}

TEST_CASE("step: the response decays as the closed loop's spectral radius", "[step]") {
  for (int d : {0, 1, 2}) {
    const LoopOptions lp = loop_1ms(d, false);
    const double rho = spectral_radius(lp, kJ, kKp, kKd);
    INFO("delay " << d << ", rho " << rho);
    const StepResponse r = linear_step_response(lp, kJ, kKp, kKd, StepInput::reference, 400);
    // The local maxima of |y - 1| from the 20th sample on, while above rounding: log|peak| against k is a line of
    // slope log(rho) (a dominant pair of poles). A real dominant pole has no maxima: then every sample is on it.
    std::vector<double> ks, ls;
    for (int pass = 0; pass < 2 && ks.size() < 5; ++pass) {
      ks.clear();
      ls.clear();
      for (int k = 20; k + 1 < 400; ++k) {
        const double a = std::abs(r.y[k] - 1.0), b = std::abs(r.y[k - 1] - 1.0), c = std::abs(r.y[k + 1] - 1.0);
        if ((pass == 1 || (a > b && a >= c)) && a > 1e-11) {
          ks.push_back(k);
          ls.push_back(std::log(a));
        }
      }
    }
    INFO(ks.size() << " points");
    REQUIRE(ks.size() >= 5);
    double mk = 0, ml = 0;
    for (std::size_t i = 0; i < ks.size(); ++i) mk += ks[i] / ks.size(), ml += ls[i] / ks.size();
    double sxy = 0, sxx = 0;
    for (std::size_t i = 0; i < ks.size(); ++i) sxy += (ks[i] - mk) * (ls[i] - ml), sxx += (ks[i] - mk) * (ks[i] - mk);
    CHECK(sxy / sxx == Approx(std::log(rho)).epsilon(0.03));
  }
}

TEST_CASE("step: the summary of hand-made responses", "[step]") {
  // 0, 0.5, 1.2, 1.05, 0.99, then 1 for 20 samples: peak 1.2 at sample 2, overshoot 20 %, in the 2 % band from
  // sample 3 (1.05 is not: |0.05| > 0.02), so from sample 4 on.
  std::vector<double> y{0, 0.5, 1.2, 1.05, 0.99};
  y.insert(y.end(), 20, 1.0);
  const StepSummary s = step_summary(y, 1e-3);
  CHECK(s.final_value == 1.0);
  CHECK(s.peak == 1.2);
  CHECK(s.peak_time_s == Approx(2e-3));
  CHECK(s.overshoot_pct == Approx(20.0));
  CHECK(s.settled);
  CHECK(s.settling_time_s == Approx(4e-3));
  // A monotone rise: no overshoot, the peak is the final value.
  const StepSummary m = step_summary({0, 0.5, 0.9, 0.99, 1, 1, 1, 1, 1, 1, 1, 1}, 0.5);
  CHECK(m.overshoot_pct == 0.0);
  CHECK(m.settling_time_s == Approx(1.5));
  // A negative final value: the peak is the most negative sample.
  const StepSummary n = step_summary({0, -2, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1}, 1.0);
  CHECK(n.peak == -2.0);
  CHECK(n.overshoot_pct == Approx(100.0));
  // Still moving at the end (an unstable loop): not settled.
  const StepSummary u = step_summary({0, 1, -2, 4, -8, 16, -32, 64, -128, 256}, 1.0);
  CHECK_FALSE(u.settled);
  CHECK(std::isnan(u.settling_time_s));
}

TEST_CASE("step: the horizon covers the slowest stable loop", "[step]") {
  CHECK(step_horizon({0.879}) == static_cast<int>(std::ceil(std::log(1e-6) / std::log(0.879))));
  CHECK(step_horizon({0.5, 0.95}) == static_cast<int>(std::ceil(std::log(1e-6) / std::log(0.95))));
  CHECK(step_horizon({0.1}) == 50);
  CHECK(step_horizon({0.99999}) == 20000);
  CHECK(step_horizon({1.2}) == 200);
  CHECK(step_horizon({0.879, 1.2}) == step_horizon({0.879}));
}

TEST_CASE("step: the simulator's small steps end where the linear loop's do", "[step]") {
  ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  const GainsFile gf = load_gains(data_path("configs/tuned-paper-case1.yaml"), setup.problem.robot.gear_ratio);
  MarginsJobOptions o;
  o.si = gf.si;
  const MarginsJobResult r = run_margins_job(setup, o);
  const StepResponses& s = r.steps;
  REQUIRE(s.loops.size() >= 2);
  CHECK(s.loops[0].role == "operating lo");
  CHECK(s.loops[1].role == "operating hi");
  const double kp = r.analysis.kp_op;
  for (const LoopStepResponses& l : s.loops) {
    CHECK(l.reference.y.size() == static_cast<std::size_t>(s.n));
    CHECK(l.reference.summary.final_value == Approx(1.0).epsilon(1e-4));
    CHECK(l.disturbance.summary.final_value == Approx(1.0 / l.loop.k_p).epsilon(1e-4));
  }
  REQUIRE(s.reference.status == SimStatus::ok);
  REQUIRE(s.disturbance.status == SimStatus::ok);
  CHECK(s.reference.size == Approx(0.1 * setup.problem.plant.loop.torque_limit / kp));
  CHECK(s.disturbance.size == Approx(0.1 * setup.problem.plant.loop.torque_limit));
  // The simulator's joint 1 ends where a loop of slope k_p does, within 2 %: its static stiffness is k_p plus the
  // slope of the gravity torque (fed forward at q_d, not at q) and the other joints' loops hold them, so the
  // difference is of order |dG/dq| / k_p (0.1 % here); the reference step ends at its setpoint for any stiffness.
  const StepSummary& nr = s.reference.response.summary;
  const StepSummary& nd = s.disturbance.response.summary;
  CHECK(nr.final_value == Approx(1.0).epsilon(0.02));
  CHECK(nd.final_value == Approx(1.0 / kp).epsilon(0.02));
  // The whole curve against the linearisation of the coupled robot at rest: M(q_0) = V diag(lambda) V^T with the same
  // k_p, k_d on every joint decouples into scalar loops of inertia lambda_i (margins.hpp), and a step on joint 1 is
  // seen on joint 1 as sum_i V_1i^2 y(lambda_i). It differs from the simulator by what the linearisation leaves
  // out: K_d(e') between K_dmin and K_dmax (3 % apart), the gravity torque's slope, the velocity-squared terms
  // (measured: 0.06 % of the final value for the reference step, 0.11 % for the disturbance; 1 % allowed).
  DynamicsTerms terms;
  REQUIRE(dynamics_terms(setup.model, setup.trajectory[0].q, Vec3::Zero(), terms) == KinStatus::ok);
  Mat3 M;
  Vec3 h;
  terms.assemble(setup.model, M, h);
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(M);
  for (StepInput input : {StepInput::reference, StepInput::disturbance}) {
    std::vector<double> modal(s.n, 0.0);
    for (int i = 0; i < 3; ++i) {
      const double lambda = eig.eigenvalues()[i], w = eig.eigenvectors()(0, i) * eig.eigenvectors()(0, i);
      CHECK(lambda >= r.beta_1 * (1 - 1e-9));  // the inertia range covers the robot at rest
      CHECK(lambda <= r.beta_2 * (1 + 1e-9));
      const StepResponse y = linear_step_response(r.loop, lambda, kp, r.analysis.kd_op, input, s.n);
      for (int k = 0; k < s.n; ++k) modal[k] += w * y.y[k];
    }
    const StepResponse& sim = input == StepInput::reference ? s.reference.response : s.disturbance.response;
    REQUIRE(sim.y.size() == modal.size());
    // The job's own linearisation at rest (the curve the figure draws) is this sum.
    REQUIRE(s.at_rest.ok);
    const StepResponse& lib = input == StepInput::reference ? s.at_rest.reference : s.at_rest.disturbance;
    REQUIRE(lib.y.size() == modal.size());
    for (int k = 0; k < s.n; ++k) CHECK(lib.y[k] == Approx(modal[k]).margin(1e-12 * std::abs(modal.back())));
    double worst = 0;
    for (int k = 0; k < s.n; ++k) worst = std::max(worst, std::abs(sim.y[k] - modal[k]));
    INFO(to_string(input) << ": max |simulated - modal| " << worst << " of a final value " << modal.back());
    CHECK(worst <= 0.01 * std::abs(modal.back()));
  }
}
