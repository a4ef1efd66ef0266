// Sampled-data margins: closed forms, the continuous-time limit, and the delay-augmented state matrix of the
// sampled loop (built here independently of the library's transfer function and polynomial).

#include <deltatune/control/controller.hpp>
#include <deltatune/theorem/margins.hpp>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <random>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;

namespace {

// The sampled loop as the simulator runs it, in regulation (q_d = 0): x = (q, qdot) advanced exactly under the
// zero-order hold, u_k = -(k_p q_(k-d) + k_d v_(k-d)), v measured or (q_k - q_(k-1)) / T. State: the last d + 2
// plant states, newest first.
Eigen::MatrixXd augmented(const LoopOptions& lp, double J, double kp, double kd) {
  const double T = lp.period;
  const int h = lp.delay_steps + 2, n = 2 * h;
  Eigen::Matrix2d A;
  A << 1, T, 0, 1;
  Eigen::Vector2d B(T * T / (2 * J), T / J);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n);
  M.block<2, 2>(0, 0) = A;
  const int d = lp.delay_steps;  // u_k reads block d (x_(k-d)) and, for the backward difference, block d + 1
  Eigen::RowVectorXd K = Eigen::RowVectorXd::Zero(n);
  if (!lp.backward_difference()) {
    K(2 * d) = kp;
    K(2 * d + 1) = kd;
  } else {
    K(2 * d) = kp + kd / T;
    K(2 * (d + 1)) = -kd / T;
  }
  M.topRows(2) -= B * K;
  for (int i = 1; i < h; ++i) M.block<2, 2>(2 * i, 2 * (i - 1)) = Eigen::Matrix2d::Identity();
  return M;
}

double eig_radius(const Eigen::MatrixXd& M) {
  Eigen::EigenSolver<Eigen::MatrixXd> es(M, false);
  return es.eigenvalues().cwiseAbs().maxCoeff();
}

LoopOptions loop(int delay, bool bd = false, double T = 1e-3) {
  LoopOptions l;
  l.period = T;
  l.delay_steps = delay;
  l.encoder_counts = bd ? 4096 : 0;  // an encoder: the velocity by backward difference
  return l;
}

}  // namespace

TEST_CASE("margins: ZOH double integrator with k_d = 0 is unstable for every k_p, root product 1 + k_p T^2/(2J)",
          "[margins]") {
  const double J = 0.005, T = 1e-3;
  for (double kp : {0.1, 1.0, 50.0, 300.0, 3000.0}) {
    const std::vector<double> c = characteristic_polynomial(loop(0), J, kp, 0.0);
    REQUIRE(c.size() == 3);
    // Product of the roots of a z^2 + b z + c is c / a.
    CHECK(c[2] / c[0] == Approx(1.0 + kp * T * T / (2 * J)).epsilon(1e-13));
    const double rho = spectral_radius(loop(0), J, kp, 0.0);
    CHECK(rho > 1.0);
    CHECK(rho == Approx(eig_radius(augmented(loop(0), J, kp, 0.0))).epsilon(1e-10));
  }
}

TEST_CASE("margins: the spectral radius equals the augmented state matrix's, for both sensors and delays 0..4",
          "[margins]") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int checked = 0;
  for (int d = 0; d <= 4; ++d)
    for (bool bd : {false, true})
      for (int r = 0; r < 6; ++r) {
        const double J = 0.004 + 0.004 * u(rng), kp = 10 + 400 * u(rng), kd = 0.1 + 4 * u(rng);
        const LoopOptions l = loop(d, bd);
        CHECK(spectral_radius(l, J, kp, kd) == Approx(eig_radius(augmented(l, J, kp, kd))).epsilon(1e-9));
        ++checked;
      }
  REQUIRE(checked == 60);
}

TEST_CASE("margins: as T -> 0 with no delay the phase margin tends to the continuous PD's atan(k_d w_c / k_p)",
          "[margins]") {
  const double J = 0.005;
  for (auto [kp, kd] : {std::pair{100.0, 1.0}, std::pair{300.0, 0.5}, std::pair{20.0, 2.0}}) {
    // |k_p + j k_d w| = J w^2  <=>  J^2 w^4 - k_d^2 w^2 - k_p^2 = 0.
    const double w2 = (kd * kd + std::sqrt(kd * kd * kd * kd + 4 * J * J * kp * kp)) / (2 * J * J);
    const double wc = std::sqrt(w2), pm = std::atan(kd * wc / kp) * 180.0 / M_PI;
    const LoopMargins m = loop_margins(loop(0, false, 1e-7), J, kp, kd, 0);
    CHECK(m.wc == Approx(wc).epsilon(1e-3));
    CHECK(m.pm_deg == Approx(pm).margin(0.05));
    // The sampled loop loses about w_c T / 2 (the hold) of phase: at T = 1 ms the margin is smaller.
    const LoopMargins s = loop_margins(loop(0, false, 1e-3), J, kp, kd, 0);
    CHECK(s.pm_deg < m.pm_deg);
  }
}

TEST_CASE("margins: scaling the gains by the reported gain margin puts a closed-loop eigenvalue on the unit circle",
          "[margins]") {
  int checked = 0;
  for (int d = 0; d <= 3; ++d)
    for (bool bd : {false, true})
      for (auto [J, kp, kd] :
           {std::tuple{0.0048, 100.0, 1.5}, std::tuple{0.0075, 60.0, 0.8}, std::tuple{0.005, 200.0, 3.0}}) {
        const LoopOptions l = loop(d, bd);
        const LoopMargins m = loop_margins(l, J, kp, kd, 1);
        if (!std::isfinite(m.gm_factor) || !m.stable()) continue;
        const double g = m.gm_factor;
        CHECK(eig_radius(augmented(l, J, g * kp, g * kd)) == Approx(1.0).margin(1e-6));
        // Just inside the margin the loop is stable, just beyond it is not.
        const double in = g > 1 ? g * 0.999 : g * 1.001, out = g > 1 ? g * 1.001 : g * 0.999;
        CHECK(eig_radius(augmented(l, J, in * kp, in * kd)) < 1.0);
        CHECK(eig_radius(augmented(l, J, out * kp, out * kd)) > 1.0);
        ++checked;
      }
  REQUIRE(checked >= 12);
}

TEST_CASE("margins: the delay margin in periods gives the first unstable integer delay of the eigenvalues",
          "[margins]") {
  int checked = 0;
  for (bool bd : {false, true})
    for (auto [J, kp, kd] : {std::tuple{0.0048, 40.0, 0.5}, std::tuple{0.0075, 100.0, 1.2},
                             std::tuple{0.006, 10.0, 0.3}, std::tuple{0.005, 150.0, 1.8}}) {
      const LoopOptions l = loop(0, bd);
      const LoopMargins m = loop_margins(l, J, kp, kd, 0);
      if (!m.stable() || m.delay_margin_periods <= 0) continue;
      const double frac = m.delay_margin_periods - std::floor(m.delay_margin_periods);
      if (frac < 1e-3 || frac > 1 - 1e-3) continue;  // an integer margin is marginal: nothing to compare
      int first = -1;
      for (int d = 0; d <= 40 && first < 0; ++d)
        if (eig_radius(augmented(loop(d, bd), J, kp, kd)) >= 1.0) first = d;
      REQUIRE(first >= 0);
      CHECK(first == static_cast<int>(std::ceil(m.delay_margin_periods)));
      ++checked;
    }
  REQUIRE(checked >= 6);
}

TEST_CASE("margins: M_s and the disk margin against a dense frequency sweep, and the disk's guarantees", "[margins]") {
  const LoopOptions l = loop(1);
  const double J = 0.0048, kp = 120, kd = 1.4;
  const LoopMargins m = loop_margins(l, J, kp, kd, 1);
  double ms = 0, dk = 0;
  for (int i = 1; i <= 200000; ++i) {
    const double w = M_PI / l.period * i / 200000.0;
    const std::complex<double> L = loop_response(l, J, kp, kd, w);
    ms = std::max(ms, 1.0 / std::abs(1.0 + L));
    dk = std::max(dk, std::abs((1.0 - L) / (2.0 * (1.0 + L))));
  }
  CHECK(m.ms == Approx(ms).epsilon(1e-6));
  CHECK(m.disk_alpha == Approx(1.0 / dk).epsilon(1e-6));
  // A disk margin alpha guarantees gains in [(2 - a)/(2 + a), (2 + a)/(2 - a)] and phase +-2 atan(a/2).
  CHECK(std::pow(10.0, m.gm_up_db / 20.0) >= m.disk_gain_hi * (1 - 1e-9));
  CHECK(m.pm_deg >= m.disk_phase_deg - 1e-6);
  CHECK(m.ms >= 1.0);
}

TEST_CASE("margins: the incremental gain range of (13) matches finite differences of K(e) e", "[margins]") {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int checked = 0;
  for (int r = 0; r < 40; ++r) {
    Gains g;
    g.K_p0 = 5 + 200 * u(rng);
    g.alpha_1 = r % 2 ? 0.2 + 0.7 * u(rng) : 1.1 + 0.5 * u(rng);  // away from 1: the clamps bind at finite errors
    g.delta_1 = 1e-3 + 0.05 * u(rng);
    g.K_pmin = 5 + 100 * u(rng);
    g.K_pmax = g.K_pmin * (1 + 20 * u(rng));
    const SlopeRange s = incremental_gain_range(g.K_p0, g.alpha_1, g.delta_1, g.K_pmin, g.K_pmax);
    // Sweep past the errors where a clamp starts to bind: K_0 e^(alpha - 1) = K_min or K_max.
    double e_end = 10;
    for (double k : {g.K_pmin, g.K_pmax})
      if (std::abs(g.alpha_1 - 1) > 1e-9) e_end = std::max(e_end, 10 * std::pow(k / g.K_p0, 1 / (g.alpha_1 - 1)));
    e_end = std::min(e_end, 1e150);
    double lo = 1e300, hi = -1e300;
    for (int i = 0; i < 40000; ++i) {
      const double e = 1e-6 * std::pow(e_end / 1e-6, i / 39999.0), h = 1e-7 * e;
      const double slope = (kp_gain(g, e + h) * (e + h) - kp_gain(g, e - h) * (e - h)) / (2 * h);
      lo = std::min(lo, slope);
      hi = std::max(hi, slope);
    }
    // The sweep approaches the open ends of the range (alpha K_min as e -> infinity) from inside.
    CHECK(lo >= s.lo * (1 - 1e-4));
    CHECK(hi <= s.hi * (1 + 1e-4));
    CHECK(lo <= s.lo * 1.02 + 1e-9);
    CHECK(hi >= s.hi * 0.98);
    CHECK(s.at_zero == Approx(kp_gain(g, 0.0)).epsilon(1e-12));
    ++checked;
  }
  REQUIRE(checked == 40);
}

TEST_CASE("margins: analyse_margins on a boundary-layer law adds lambda H/phi and H/phi and finds the worst corner",
          "[margins]") {
  Gains g;
  g.K_p0 = g.K_pmin = g.K_pmax = 80;
  g.K_d0 = g.K_dmin = g.K_dmax = 0.5;
  g.alpha_1 = g.alpha_2 = 1;
  g.delta_1 = 0.01;
  g.delta_2 = 0.1;
  g.lambda = 2;
  g.H = 2.4;
  g.switching = Switching::sat;
  g.phi = 3;
  const MarginAnalysis a = analyse_margins(ControllerType::npdsmc, g, 0.0048, 0.0075, loop(1), MarginTargets{}, {5});
  CHECK(a.kp_lo == Approx(80 + 2 * 2.4 / 3).epsilon(1e-12));
  CHECK(a.kd_hi == Approx(0.5 + 2.4 / 3).epsilon(1e-12));
  // The fixed-gain box has only J free: the lighter inertia has the higher crossover and the smaller PM.
  const LoopMargins lo = loop_margins(loop(1), 0.0048, a.kp_lo, a.kd_lo, 1);
  const LoopMargins hi = loop_margins(loop(1), 0.0075, a.kp_lo, a.kd_lo, 1);
  CHECK(a.worst_pm_deg == Approx(std::min(lo.pm_deg, hi.pm_deg)).epsilon(1e-12));
  CHECK(a.worst_ms == Approx(std::max(lo.ms, hi.ms)).epsilon(1e-12));
  CHECK(a.holds == a.failures.empty());
  // A relay law: no slope for H, a chattering prediction at or below the Nyquist frequency.
  g.switching = Switching::sgn;
  const MarginAnalysis r = analyse_margins(ControllerType::npdsmc, g, 0.0048, 0.0075, loop(1), MarginTargets{}, {2});
  REQUIRE(r.chatter.has_value());
  CHECK(r.kd_hi == Approx(0.5).epsilon(1e-12));
  if (r.chatter->predicted) {
    CHECK(r.chatter->frequency_hz <= 0.5 / 1e-3 + 1e-9);
    CHECK(r.chatter->amplitude_s > 0);
  }
}

TEST_CASE("margins: bad targets are named", "[margins]") {
  std::string e;
  MarginTargets t;
  t.pm_deg = 0;
  CHECK_FALSE(t.is_valid(&e, "constraints.margins"));
  CHECK(e.find("constraints.margins.pm_deg") != std::string::npos);
  t = MarginTargets{};
  t.gm_db = -1;
  CHECK_FALSE(t.is_valid(&e, "m"));
  CHECK(e.find("m.gm_db") != std::string::npos);
  t = MarginTargets{};
  t.ms = 0.9;
  CHECK_FALSE(t.is_valid(&e, "m"));
  CHECK(e.find("m.ms") != std::string::npos);
  CHECK(MarginTargets{}.is_valid(&e, "m"));
}

TEST_CASE("margins: the delay's kind leaves every figure unchanged, and an encoder means the backward difference",
          "[margins]") {
  LoopOptions l;
  CHECK_FALSE(l.backward_difference());  // an ideal sensor: measured velocity
  l.encoder_counts = 1;
  CHECK(l.backward_difference());
  // Both kinds feed back z^-d (the measurement kind's extra error is a function of the reference alone), so the
  // loop's figures agree exactly; and they are those of the augmented state matrix, built without the kind.
  for (int d : {0, 1, 3}) {
    LoopOptions a = loop(d, true), b = a;
    a.delay_kind = DelayKind::computation;
    b.delay_kind = DelayKind::measurement;
    const LoopMargins ma = loop_margins(a, 0.0048, 40.0, 0.5, 1), mb = loop_margins(b, 0.0048, 40.0, 0.5, 1);
    CHECK(ma.gm_db == mb.gm_db);
    CHECK(ma.pm_deg == mb.pm_deg);
    CHECK(ma.delay_margin_periods == mb.delay_margin_periods);
    CHECK(ma.ms == mb.ms);
    CHECK(ma.disk_alpha == mb.disk_alpha);
    CHECK(ma.spectral_radius == mb.spectral_radius);
    CHECK(mb.spectral_radius == Approx(eig_radius(augmented(loop(d, true), 0.0048, 40.0, 0.5))).epsilon(1e-9));
  }
}
