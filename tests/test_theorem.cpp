// The theorem module (docs/design.md §8): bound estimation against independent evaluations of the model, the
// algebra of (15)-(17) on hand-computed cases, the single-gain suggestions, the Lyapunov function (18) and the
// simulation evidence. Every tolerance states its reason.

#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/certificate.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <random>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using Catch::Matchers::Contains;

namespace {

// Rounding of the few floating operations between an estimate and an independent re-evaluation of the same
// point (eigen/SVD solvers differ by a few ulps): 1e-12 relative is far above that and far below any real gap.
constexpr double kRoundRel = 1e-12;

const ProblemSetup& case1() {
  static const ProblemSetup s(load_problem(test::data_path("problems/paper-case1.yaml")));
  return s;
}

// Independent evaluations (Eigen's iterative solvers, not the estimator's helpers).
struct Truth {
  double lmin, lmax, g, c;  // c = ||C(q, v)|| for the given unit v
};
Truth truth(const DeltaModel& m, const Vec3& q, const Vec3& v) {
  DeltaData d;
  REQUIRE(compute_dynamics(m, d, q, v) == KinStatus::ok);
  Eigen::SelfAdjointEigenSolver<Mat3> es(d.M);
  Eigen::JacobiSVD<Mat3> svd(d.C);
  return {es.eigenvalues()[0], es.eigenvalues()[2], d.G.norm(), svd.singularValues()[0]};
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v(n(rng), n(rng), n(rng));
  return v.normalized();
}

// Bounds with round numbers for the hand-computed cases (SI): beta_2 = 0.01 kg m^2, K_c = 0.002 kg m^2/rad,
// V_m = 10 rad/s, K_G = 0.5 N m, mu = K_c V_m = 0.02 N m s/rad, l_d = 0.3 N m.
TheoremBounds hand_bounds() {
  TheoremBounds b;
  auto set = [](BoundEstimate& e, double v) {
    e.value = e.raw = v;
    e.source = "given";
  };
  set(b.beta_1, 0.005);
  set(b.beta_2, 0.01);
  set(b.K_c, 0.002);
  set(b.V_m, 10.0);
  set(b.K_G, 0.5);
  set(b.mu, 0.02);
  b.l_d.emplace();
  set(*b.l_d, 0.3);
  return b;
}
constexpr double kHandAlpha = 100.0;  // alpha_traj [rad/s^2]

// A gain set that passes all three with these bounds (lambda = 0.5):
//   (15) rhs = 100*0.01 + 0.002*100 + 0.5*0.01*10 + 0.5 + 0.3 = 2.05 N m       < H = 2.1
//   (16) rhs = 2*0.5*0.02 + 2*0.25*0.02 + 0.5*10 = 5.03                       < 2*0.5*K_pmin = 6
//   (17) rhs = 2*0.5*0.02 + 2*0.02 + 0.5*10 = 5.06                            < 2*K_dmin = 6
Gains hand_gains() {
  Gains g;
  g.K_p0 = 8, g.K_d0 = 4, g.K_pmin = 6, g.K_pmax = 20, g.K_dmin = 3, g.K_dmax = 10;
  g.lambda = 0.5, g.alpha_1 = 1, g.alpha_2 = 1, g.delta_1 = 0.01, g.delta_2 = 0.01, g.H = 2.1;
  return g;
}

// Applies a suggested change, nudged by 1e-9 relative to the strict side of its threshold.
Gains applied(Gains g, const GainChange& c) {
  const double v = c.relation == ">" ? c.threshold * (1 + 1e-9) + 1e-300 : c.threshold * (1 - 1e-9);
  gain_ref(g, gain_index(c.gain)) = v;
  return g;
}

}  // namespace

TEST_CASE("Bound estimates are at least the model's value at 3000 random points of the tube", "[theorem]") {
  const auto& s = case1();
  const BoundsOptions opt;  // defaults: tube, 0.05 rad
  const TheoremBounds b = estimate_bounds(s.model, s.trajectory, opt, std::nullopt);
  std::mt19937_64 rng(20240603);  // fixed seed: reproducible points
  std::uniform_int_distribution<std::size_t> pick(0, s.trajectory.size() - 1);
  std::uniform_real_distribution<double> off(-opt.tube_margin, opt.tube_margin);
  double worst_c = 0;
  for (int n = 0; n < 3000; ++n) {
    const Vec3 q = s.trajectory[pick(rng)].q + Vec3(off(rng), off(rng), off(rng));
    const Truth t = truth(s.model, q, random_unit(rng));
    CHECK(t.lmin >= b.beta_1.value * (1 - kRoundRel));
    CHECK(t.lmax <= b.beta_2.value * (1 + kRoundRel));
    CHECK(t.g <= b.K_G.value * (1 + kRoundRel));
    CHECK(t.c <= b.K_c.value * (1 + kRoundRel));
    worst_c = std::max(worst_c, t.c);
  }
  // The estimates are values at evaluated points: re-evaluating there gives them back.
  const Truth at_kc = truth(s.model, b.K_c.argmax_q, b.K_c.argmax_qdot);
  CHECK(at_kc.c == Approx(b.K_c.value).epsilon(kRoundRel));
  CHECK(truth(s.model, b.beta_2.argmax_q, Vec3::UnitX()).lmax == Approx(b.beta_2.value).epsilon(kRoundRel));
  CHECK(truth(s.model, b.beta_1.argmax_q, Vec3::UnitX()).lmin == Approx(b.beta_1.value).epsilon(kRoundRel));
  CHECK(truth(s.model, b.K_G.argmax_q, Vec3::UnitX()).g == Approx(b.K_G.value).epsilon(kRoundRel));
  // Argmax points lie inside the tube: within the margin (inf-norm) of some trajectory sample (+ the 1 ms linear
  // interpolation, whose deviation from a sample is below the sample spacing |qdot_d| T < 0.01 rad).
  for (const BoundEstimate* e : {&b.beta_1, &b.beta_2, &b.K_c, &b.K_G}) {
    double dmin = HUGE_VAL;
    for (const auto& smp : s.trajectory.samples()) dmin = std::min(dmin, (e->argmax_q - smp.q).cwiseAbs().maxCoeff());
    CHECK(dmin <= opt.tube_margin + 0.01);
  }
  CHECK(b.beta_1.value > 0);
  CHECK(b.beta_1.value <= b.beta_2.value);
  CHECK(b.mu.value == Approx(b.K_c.value * b.V_m.value).epsilon(1e-15));
  CHECK(b.K_c.method.find("LN_BOBYQA") != std::string::npos);
  CHECK(b.K_c.samples > 0);
  CHECK_FALSE(b.l_d.has_value());
  // Random sampling approaches the maximum from below; refinement should be at least as good as 3000 points.
  CHECK(worst_c <= b.K_c.value);
}

TEST_CASE("Bound estimates agree with a brute-force fine grid to 0.1% on a small joint box of the default robot",
          "[theorem]") {
  const auto& s = case1();
  const Vec3 q0 = s.trajectory[0].q;
  JointBox box;
  box.lo = q0 - Vec3::Constant(0.05);
  box.hi = q0 + Vec3::Constant(0.05);
  BoundsOptions opt;
  opt.region = Region::box;
  opt.samples = 1000;  // a coarse 10^3 grid: the refinement has to do the work
  const TheoremBounds b = estimate_bounds(s.model, s.trajectory, opt, box);

  // Brute force: 41^3 configurations for M and G; 13^3 configurations x 3000 hemisphere directions for C.
  double lmin = HUGE_VAL, lmax = 0, gmax = 0, cmax = 0;
  const int n = 41;
  DeltaData d;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Vec3 q = box.lo + (box.hi - box.lo).cwiseProduct(Vec3(i, j, k) / (n - 1.0));
        REQUIRE(compute_dynamics(s.model, d, q, Vec3::Zero()) == KinStatus::ok);
        Eigen::SelfAdjointEigenSolver<Mat3> es(d.M);
        lmin = std::min(lmin, es.eigenvalues()[0]);
        lmax = std::max(lmax, es.eigenvalues()[2]);
        gmax = std::max(gmax, d.G.norm());
      }
  std::vector<Vec3> dirs;
  const int nd = 3000;
  for (int i = 0; i < nd; ++i) {  // Fibonacci hemisphere, written out independently of the library
    const double z = (i + 0.5) / nd, r = std::sqrt(1 - z * z), ph = i * M_PI * (3 - std::sqrt(5.0));
    dirs.emplace_back(r * std::cos(ph), r * std::sin(ph), z);
  }
  const int nc = 13;
  for (int i = 0; i < nc; ++i)
    for (int j = 0; j < nc; ++j)
      for (int k = 0; k < nc; ++k) {
        const Vec3 q = box.lo + (box.hi - box.lo).cwiseProduct(Vec3(i, j, k) / (nc - 1.0));
        Mat3 Cj[3];
        for (int a = 0; a < 3; ++a) {
          compute_dynamics(s.model, d, q, Vec3::Unit(a));
          Cj[a] = d.C;
        }
        Eigen::SelfAdjointEigenSolver<Mat3> es;
        for (const Vec3& v : dirs) {
          const Mat3 C = v[0] * Cj[0] + v[1] * Cj[1] + v[2] * Cj[2];
          es.computeDirect(C.transpose() * C, Eigen::EigenvaluesOnly);
          cmax = std::max(cmax, std::sqrt(std::max(0.0, es.eigenvalues()[2])));
        }
      }
  INFO("beta_1 " << b.beta_1.value << " grid " << lmin << "; beta_2 " << b.beta_2.value << " grid " << lmax << "; K_G "
                 << b.K_G.value << " grid " << gmax << "; K_c " << b.K_c.value << " grid " << cmax);
  // Never worse than the grid (up to rounding; computeDirect for C is accurate to ~1e-13 relative here), and
  // within 0.1% of it (the required accuracy; the grid itself approaches the true extremum from its side).
  CHECK(b.beta_1.value <= lmin * (1 + kRoundRel));
  CHECK(b.beta_1.value >= lmin * (1 - 1e-3));
  CHECK(b.beta_2.value >= lmax * (1 - kRoundRel));
  CHECK(b.beta_2.value <= lmax * (1 + 1e-3));
  CHECK(b.K_G.value >= gmax * (1 - kRoundRel));
  CHECK(b.K_G.value <= gmax * (1 + 1e-3));
  CHECK(b.K_c.value >= cmax * (1 - 1e-10));
  CHECK(b.K_c.value <= cmax * (1 + 1e-3));
  // The argmax lies in the box.
  for (const BoundEstimate* e : {&b.beta_1, &b.beta_2, &b.K_c, &b.K_G}) {
    CHECK((e->argmax_q - box.lo).minCoeff() >= 0);
    CHECK((box.hi - e->argmax_q).minCoeff() >= 0);
  }
}

TEST_CASE("A robot with zero plate and forearm mass has C = 0, so K_c = mu = 0 exactly", "[theorem]") {
  DeltaParams p;
  p.plate_mass = 0;
  p.forearm_mass = 0;
  p.payload = 0;
  const DeltaModel m(p);
  REQUIRE(m.m_nt() == 0.0);
  const Trajectory traj(m, case1().problem.trajectory, 1e-3);
  BoundsOptions opt;
  opt.samples = 500;
  const TheoremBounds b = estimate_bounds(m, traj, opt, std::nullopt);
  CHECK(b.K_c.value == 0.0);
  CHECK(b.mu.value == 0.0);
  CHECK(b.V_m.value > 0);  // the path still moves
  // M = I_b I exactly, so both eigenvalue bounds are I_b (to the eigen-solver's rounding).
  CHECK(b.beta_1.value == Approx(m.I_b()).epsilon(1e-14));
  CHECK(b.beta_2.value == Approx(m.I_b()).epsilon(1e-14));
  // With mu = 0 every mu term of (16) and (17) vanishes, so (16) reduces to 2 lambda K_pmin > lambda K_dmax and (17)
  // to 2 K_dmin > lambda K_dmax (certificate.cpp: terms 2 lambda mu, 2 lambda^2 mu | 2 mu, then lambda K_dmax); with
  // K_dmax -> 0 these approach K_pmin > 0 and K_dmin > 0.
  Gains g = hand_gains();
  g.K_dmin = g.K_dmax = 1e-6;
  const Certificate c = check_theorem(g, b, 1.0);
  for (int i : {1, 2}) {
    const InequalityCheck& q = c.inequalities[i];
    INFO("(" << q.id << ")");
    REQUIRE(q.terms.size() == 3);
    CHECK(q.terms[0].second == 0.0);
    CHECK(q.terms[1].second == 0.0);
    CHECK(q.terms[2].first == "lambda K_dmax");
    CHECK(q.rhs == g.lambda * g.K_dmax);  // 0 + 0 + lambda K_dmax: exact
    CHECK(q.holds);
  }
  CHECK(c.inequalities[1].lhs == 2 * g.lambda * g.K_pmin);
  CHECK(c.inequalities[2].lhs == 2 * g.K_dmin);
  CHECK(c.inequalities[1].margin == 2 * g.lambda * g.K_pmin - g.lambda * g.K_dmax);
  CHECK(c.inequalities[2].margin == 2 * g.K_dmin - g.lambda * g.K_dmax);
}

TEST_CASE("A single-point path gives V_m = alpha_traj = 0", "[theorem]") {
  const auto& s = case1();
  TrajectorySpec spec = s.problem.trajectory;
  spec.segments.clear();
  spec.hold_end = 0.05;
  const Trajectory traj(s.model, spec, 1e-3);
  REQUIRE(traj.size() > 1);
  BoundsOptions opt;
  opt.samples = 500;
  const TheoremBounds b = estimate_bounds(s.model, traj, opt, std::nullopt);
  CHECK(b.V_m.value == 0.0);
  CHECK(b.mu.value == 0.0);
  CHECK(alpha_traj(traj, 0.5) == 0.0);
  CHECK(alpha_traj(traj, 50.0) == 0.0);
  CHECK(b.K_c.value > 0);  // the region (a box around one point) still has Coriolis terms
  // Zero margin too: the region is the single point itself.
  opt.tube_margin = 0;
  const TheoremBounds b0 = estimate_bounds(s.model, traj, opt, std::nullopt);
  const Truth t = truth(s.model, traj[0].q, Vec3::UnitX());
  CHECK(b0.beta_2.value == Approx(t.lmax).epsilon(kRoundRel));
  CHECK(b0.K_G.value == Approx(t.g).epsilon(kRoundRel));
}

TEST_CASE("alpha_traj is the largest ||qddot_d + lambda qdot_d|| over the samples", "[theorem]") {
  const auto& s = case1();
  for (double lambda : {0.0, 0.5, 5.0, 50.0}) {
    double best = 0;
    for (const auto& smp : s.trajectory.samples()) best = std::max(best, (smp.qddot + lambda * smp.qdot).norm());
    double t = -1;
    const double a = alpha_traj(s.trajectory, lambda, &t);
    CHECK(a == best);
    CHECK(t >= 0);
    CHECK(t <= s.trajectory.duration());
    // The returned time is a sample time, and the sample there attains the maximum.
    const double kt = t / s.trajectory.period();
    const auto k = static_cast<std::size_t>(std::llround(kt));
    CHECK(std::abs(kt - static_cast<double>(k)) < 1e-9);
    REQUIRE(k < s.trajectory.size());
    CHECK((s.trajectory[k].qddot + lambda * s.trajectory[k].qdot).norm() == a);
  }
  CHECK(alpha_traj(s.trajectory, 50.0) > alpha_traj(s.trajectory, 0.5));
}

TEST_CASE("A region that contains a singularity or leaves the workspace is rejected naming the key", "[theorem]") {
  const auto& s = case1();
  BoundsOptions opt;
  opt.region = Region::box;
  opt.samples = 64;
  JointBox wide;  // q from -1.5 to 1.5 rad: arms folded up and stretched down reach singular / unreachable poses
  wide.lo = Vec3::Constant(-1.5);
  wide.hi = Vec3::Constant(1.5);
  CHECK_THROWS_WITH(estimate_bounds(s.model, s.trajectory, opt, wide), Contains("region.box") && Contains("q = ("));
  CHECK_THROWS_WITH(estimate_bounds(s.model, s.trajectory, opt, std::nullopt), Contains("region.box"));
  BoundsOptions tube;
  tube.tube_margin = 1.0;
  tube.samples = 500;
  CHECK_THROWS_WITH(estimate_bounds(s.model, s.trajectory, tube, std::nullopt), Contains("tube_margin"));
  BoundsOptions bad;
  bad.safety = 0.5;
  CHECK_THROWS_WITH(estimate_bounds(s.model, s.trajectory, bad, std::nullopt), Contains("safety"));
  bad = BoundsOptions{};
  bad.tube_margin = -0.1;
  std::string err;
  CHECK_FALSE(bad.is_valid(&err));
  CHECK_THAT(err, Contains("tube_margin"));
}

TEST_CASE("The safety factor multiplies every upper bound once and divides beta_1", "[theorem]") {
  const auto& s = case1();
  BoundsOptions opt;
  opt.samples = 500;
  const TheoremBounds b1 = estimate_bounds(s.model, s.trajectory, opt, std::nullopt);
  opt.safety = 1.5;
  TheoremBounds b2 = estimate_bounds(s.model, s.trajectory, opt, std::nullopt);
  // Same sampling and refinement, so the raw values agree to the last bits; 1e-12 covers the product rounding.
  CHECK(b2.beta_1.value == Approx(b1.beta_1.value / 1.5).epsilon(kRoundRel));
  for (auto [a, c] : {std::pair{&b1.beta_2, &b2.beta_2}, {&b1.K_c, &b2.K_c}, {&b1.K_G, &b2.K_G}, {&b1.V_m, &b2.V_m},
                      {&b1.mu, &b2.mu}}) {
    CHECK(c->value == Approx(1.5 * a->value).epsilon(kRoundRel));
    CHECK(c->safety == 1.5);
  }
  give_bound(b2, "l_d", 0.2, "--ld");
  CHECK(b2.l_d->value == Approx(0.3).epsilon(1e-15));
  CHECK(b2.l_d->source == "given");
  CHECK_THROWS_WITH(give_bound(b2, "l_d", -1, "--ld"), Contains("--ld"));
}

TEST_CASE("A bounds file overrides the estimates and mu is rederived from K_c V_m when the file has none",
          "[theorem]") {
  const auto& s = case1();
  BoundsOptions opt;
  opt.samples = 500;
  TheoremBounds b = estimate_bounds(s.model, s.trajectory, opt, std::nullopt);
  const double Kc = b.K_c.value;
  BoundsFile f;
  f.path = "fit.yaml";
  f.values["V_m"] = BoundValue{20.0, BoundSource::fitted, "max ||qdot|| of the log"};
  f.values["l_d"] = BoundValue{0.4, BoundSource::fitted, ""};
  apply_bounds_file(b, f);
  CHECK(b.V_m.value == 20.0);
  CHECK(b.V_m.source == "fitted");
  CHECK(b.l_d->value == 0.4);
  CHECK(b.mu.source == "estimated");
  CHECK(b.mu.value == Approx(Kc * 20.0).epsilon(1e-15));
  f.values["mu"] = BoundValue{0.05, BoundSource::fitted, ""};
  apply_bounds_file(b, f);
  CHECK(b.mu.value == 0.05);
  CHECK(b.mu.source == "fitted");
  // Round trip through the file format.
  const BoundsFile out = to_bounds_file(b, "");
  CHECK(out.values.at("mu").value == 0.05);
  CHECK(out.values.at("K_c").source == BoundSource::estimated);
}

TEST_CASE("Hand-computed bounds: the passing gain set holds with the stated terms", "[theorem]") {
  const TheoremBounds b = hand_bounds();
  const Certificate c = check_theorem(hand_gains(), b, kHandAlpha);
  // The hand values above; 1e-12 covers the rounding of a handful of products and sums.
  const auto& c15 = c.inequalities[0];
  REQUIRE(c15.terms.size() == 5);
  CHECK(c15.terms[0].second == Approx(1.0).epsilon(1e-12));   // alpha beta_2
  CHECK(c15.terms[1].second == Approx(0.2).epsilon(1e-12));   // K_c V_m^2
  CHECK(c15.terms[2].second == Approx(0.05).epsilon(1e-12));  // lambda beta_2 V_m
  CHECK(c15.terms[3].second == Approx(0.5).epsilon(1e-12));   // K_G
  CHECK(c15.terms[4].second == Approx(0.3).epsilon(1e-12));   // l_d
  CHECK(c15.rhs == Approx(2.05).epsilon(1e-12));
  CHECK(c15.margin == Approx(0.05).epsilon(1e-10));
  CHECK(c15.relative_margin == Approx(0.05 / 2.05).epsilon(1e-10));
  CHECK(c.inequalities[1].lhs == Approx(6.0).epsilon(1e-12));
  CHECK(c.inequalities[1].rhs == Approx(5.03).epsilon(1e-12));
  CHECK(c.inequalities[2].lhs == Approx(6.0).epsilon(1e-12));
  CHECK(c.inequalities[2].rhs == Approx(5.06).epsilon(1e-12));
  CHECK(c.holds);
  for (const auto& q : c.inequalities) {
    CHECK(q.holds);
    CHECK(q.suggestion.empty());
  }
  const auto m = theorem_margins(hand_gains(), b, kHandAlpha);
  for (int i = 0; i < 3; ++i) CHECK(m[i] == Approx(c.inequalities[i].margin).epsilon(1e-14));
}

TEST_CASE("(15) alone fails by 0.01 N m and holds after the suggested H", "[theorem]") {
  const TheoremBounds b = hand_bounds();
  Gains g = hand_gains();
  g.H = 2.04;  // rhs 2.05
  const Certificate c = check_theorem(g, b, kHandAlpha);
  CHECK_FALSE(c.holds);
  CHECK_FALSE(c.inequalities[0].holds);
  CHECK(c.inequalities[1].holds);
  CHECK(c.inequalities[2].holds);
  CHECK(c.inequalities[0].margin == Approx(-0.01).epsilon(1e-9));
  REQUIRE_FALSE(c.inequalities[0].changes.empty());
  const GainChange& ch = c.inequalities[0].changes.front();
  CHECK(ch.gain == "H");
  CHECK(ch.relation == ">");
  CHECK(ch.threshold == Approx(2.05).epsilon(1e-12));
  CHECK(ch.unit == "N m");
  CHECK_THAT(c.inequalities[0].suggestion, Contains("H > 2.05 N m"));
  CHECK(check_theorem(applied(g, ch), b, kHandAlpha).holds);
  g.H = 2.05 * (1 - 1e-9);  // just below: still fails (the inequality is strict)
  CHECK_FALSE(check_theorem(g, b, kHandAlpha).inequalities[0].holds);
}

TEST_CASE("(16) alone fails by a small margin and holds after the suggested K_pmin", "[theorem]") {
  const TheoremBounds b = hand_bounds();
  Gains g = hand_gains();
  g.K_pmin = 5.02;  // 2 lambda K_pmin = 5.02 < 5.03
  const Certificate c = check_theorem(g, b, kHandAlpha);
  CHECK(c.inequalities[0].holds);
  CHECK_FALSE(c.inequalities[1].holds);
  CHECK(c.inequalities[2].holds);
  CHECK(c.inequalities[1].margin == Approx(-0.01).epsilon(1e-9));
  REQUIRE_FALSE(c.inequalities[1].changes.empty());
  const GainChange& ch = c.inequalities[1].changes.front();  // smallest relative change: K_pmin +0.2 %
  CHECK(ch.gain == "K_pmin");
  // K_pmin > mu (1 + lambda) + K_dmax / 2 = 0.03 + 5 = 5.03 N m/rad.
  CHECK(ch.threshold == Approx(5.03).epsilon(1e-12));
  CHECK(ch.unit == "N m/rad");
  CHECK_THAT(c.inequalities[1].suggestion, Contains("K_pmin > 5.03 N m/rad"));
  CHECK(check_theorem(applied(g, ch), b, kHandAlpha).holds);
  // The alternatives (K_dmax below 2 (K_pmin - mu (1 + lambda)) = 9.98, lambda below ...) fix (16) too.
  bool saw_kdmax = false;
  int n_valid = 0;
  for (const auto& alt : c.inequalities[1].changes) {
    if (!alt.valid_alone) continue;
    ++n_valid;
    saw_kdmax = saw_kdmax || alt.gain == "K_dmax";
    if (alt.gain == "K_dmax") CHECK(alt.threshold == Approx(9.98).epsilon(1e-12));
    CHECK(check_theorem(applied(g, alt), b, kHandAlpha).inequalities[1].holds);
  }
  CHECK(saw_kdmax);
  CHECK(n_valid >= 2);  // K_pmin and K_dmax at least
}

TEST_CASE("(17) alone fails by a small margin and holds after the suggested K_dmin", "[theorem]") {
  const TheoremBounds b = hand_bounds();
  Gains g = hand_gains();
  g.K_dmin = 2.52;  // 2 K_dmin = 5.04 < 5.06
  const Certificate c = check_theorem(g, b, kHandAlpha);
  CHECK(c.inequalities[0].holds);
  CHECK(c.inequalities[1].holds);
  CHECK_FALSE(c.inequalities[2].holds);
  CHECK(c.inequalities[2].margin == Approx(-0.02).epsilon(1e-9));
  REQUIRE_FALSE(c.inequalities[2].changes.empty());
  const GainChange& ch = c.inequalities[2].changes.front();
  CHECK(ch.gain == "K_dmin");
  // K_dmin > mu (1 + lambda) + lambda K_dmax / 2 = 0.03 + 2.5 = 2.53 N m s/rad.
  CHECK(ch.threshold == Approx(2.53).epsilon(1e-12));
  CHECK(ch.unit == "N m s/rad");
  CHECK_THAT(c.inequalities[2].suggestion, Contains("K_dmin > 2.53 N m s/rad"));
  CHECK(check_theorem(applied(g, ch), b, kHandAlpha).holds);
  int n_valid = 0;
  for (const auto& alt : c.inequalities[2].changes) {
    if (!alt.valid_alone) continue;
    ++n_valid;
    CHECK(check_theorem(applied(g, alt), b, kHandAlpha).inequalities[2].holds);
  }
  CHECK(n_valid > 0);
}

TEST_CASE("Every valid single-gain suggestion makes its inequality hold, over 500 random gain sets", "[theorem]") {
  const TheoremBounds b = hand_bounds();
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> logu(-2.0, 2.0);
  auto draw = [&](double base) { return base * std::pow(10.0, logu(rng)); };
  int checked = 0;
  for (int n = 0; n < 500; ++n) {
    Gains g = hand_gains();
    g.K_pmin = draw(5);
    g.K_pmax = g.K_pmin * (1 + std::abs(logu(rng)));
    g.K_dmin = draw(2);
    g.K_dmax = g.K_dmin * (1 + std::abs(logu(rng)));
    g.lambda = draw(1);
    g.H = draw(2);
    const Certificate c = check_theorem(g, b, kHandAlpha);
    for (int i = 0; i < 3; ++i) {
      const auto& q = c.inequalities[i];
      if (q.holds) continue;
      CHECK_FALSE(q.suggestion.empty());
      for (const auto& ch : q.changes) {
        const Gains g2 = applied(g, ch);
        INFO("inequality " << q.id << " change " << ch.gain << " " << ch.relation << " " << ch.threshold);
        CHECK(check_theorem(g2, b, kHandAlpha).inequalities[i].holds);
        std::string err;
        if (ch.valid_alone) CHECK(g2.is_valid(&err));
        ++checked;
      }
    }
  }
  CHECK(checked > 200);  // the draw must actually exercise the suggestions
}

TEST_CASE("Without l_d, (15) is not checkable, counts as failing, and its margin is the l_d budget", "[theorem]") {
  TheoremBounds b = hand_bounds();
  b.l_d.reset();
  const Certificate c = check_theorem(hand_gains(), b, kHandAlpha);
  const auto& c15 = c.inequalities[0];
  CHECK_FALSE(c15.checkable);
  CHECK_FALSE(c15.holds);
  CHECK_FALSE(c.holds);
  CHECK(c15.terms.size() == 4);
  CHECK(c15.margin == Approx(2.1 - 1.75).epsilon(1e-12));  // H - (rhs without l_d)
  CHECK_THAT(c15.suggestion, Contains("l_d"));
  CHECK_FALSE(c.notes.empty());
  CHECK(c.inequalities[1].holds);
  CHECK(c.inequalities[2].holds);
}

TEST_CASE("The paper's gains in joint degrees and the same gains written in SI give the same certificate",
          "[theorem]") {
  const auto& s = case1();
  const double rg = s.problem.robot.gear_ratio;
  const GainsFile deg = load_gains(test::data_path("configs/paper-npdsmc.yaml"), rg);
  test::TempDir dir;
  const std::string si_path = dir.write("si.yaml", gains_to_yaml(deg.si, ControllerType::npdsmc, "SI copy"));
  const GainsFile si = load_gains(si_path, rg);
  REQUIRE(si.units.position == "joint_rad");
  BoundsOptions opt;
  opt.samples = 500;
  TheoremBounds b = estimate_bounds(s.model, s.trajectory, opt, std::nullopt);
  give_bound(b, "l_d", 0.0, "--ld");
  const Certificate a = check_theorem(deg.si, b, alpha_traj(s.trajectory, deg.si.lambda));
  const Certificate c = check_theorem(si.si, b, alpha_traj(s.trajectory, si.si.lambda));
  CHECK(a.holds == c.holds);
  for (int i = 0; i < 3; ++i) {
    CHECK(a.inequalities[i].holds == c.inequalities[i].holds);
    // gains_to_yaml writes 17 significant digits, so the SI values round-trip to the last bit or two.
    CHECK(a.inequalities[i].margin == Approx(c.inequalities[i].margin).epsilon(1e-14));
  }
  // And the conversion is the docs/design.md §5 one: K_pmin 1.2 N m/deg = 1.2 * 180/pi N m/rad.
  CHECK(deg.si.K_pmin == Approx(1.2 * 180.0 / M_PI).epsilon(1e-15));
}

TEST_CASE("PD-SMC gains are seen by the theorem as fixed K_p0 and K_d0, and NPD has H = 0", "[theorem]") {
  Gains g = hand_gains();
  const Gains p = theorem_gains(ControllerType::pdsmc, g);
  CHECK(p.K_pmin == g.K_p0);
  CHECK(p.K_pmax == g.K_p0);
  CHECK(p.K_dmin == g.K_d0);
  CHECK(p.K_dmax == g.K_d0);
  CHECK(p.H == g.H);
  CHECK(theorem_gains(ControllerType::npd, g).H == 0.0);
  CHECK(theorem_gains(ControllerType::npdsmc, g).K_pmin == g.K_pmin);
}

TEST_CASE("The closed-form integral of (18) matches quadrature of sigma K_p(sigma) and differentiates back",
          "[theorem]") {
  std::vector<Gains> shapes;
  Gains g;  // the paper's shape in SI: alpha_1 < 1, both clamps active
  g.K_p0 = 11.1, g.alpha_1 = 0.4, g.delta_1 = 0.0035, g.K_pmin = 68.75, g.K_pmax = 171.9;
  shapes.push_back(g);
  g.alpha_1 = 1.6, g.K_p0 = 500, g.K_pmin = 20, g.K_pmax = 80, g.delta_1 = 0.01;  // increasing gain, both clamps
  shapes.push_back(g);
  g.alpha_1 = 1.0, g.K_p0 = 50, g.K_pmin = 10, g.K_pmax = 100;  // constant K_p0
  shapes.push_back(g);
  g.alpha_1 = 0.5, g.K_p0 = 3, g.K_pmin = 0, g.K_pmax = 1e6, g.delta_1 = 0.02;  // no clamp reached
  shapes.push_back(g);
  for (const Gains& s : shapes) {
    for (double e : {1e-4, 0.003, 0.02, 0.1, 0.7, -0.05}) {
      // Composite Simpson on 20000 cells of [0, |e|]: the integrand is piecewise smooth with at most 3 kinks, each
      // costing O(h^2) locally, so the error is below ~1e-8 relative; 1e-6 leaves room.
      const int n = 20000;
      const double E = std::abs(e), h = E / n;
      double sum = 0;
      for (int i = 0; i < n; ++i) {
        const double a = i * h, m = a + 0.5 * h, b2 = a + h;
        sum += h / 6 * (a * kp_gain(s, a) + 4 * m * kp_gain(s, m) + b2 * kp_gain(s, b2));
      }
      INFO("alpha_1 " << s.alpha_1 << " e " << e);
      CHECK(kp_integral(s, e) == Approx(sum).epsilon(1e-6));
      // d/de of the integral is e K_p(e) (Leibniz rule used in (19)); central difference, h = 1e-7 |e|.
      const double dh = 1e-7 * E;
      const double deriv = (kp_integral(s, e + dh) - kp_integral(s, e - dh)) / (2 * dh);
      CHECK(deriv == Approx(e * kp_gain(s, e)).epsilon(1e-5));
    }
    CHECK(kp_integral(s, 0.0) == 0.0);
  }
}

TEST_CASE("Simulation evidence: a decaying error has Vdot <= 0 everywhere, a growing one Vdot > 0", "[theorem]") {
  const auto& s = case1();
  TheoremBounds b = hand_bounds();
  Gains g = hand_gains();
  g.lambda = 2.0;
  const double T = 1e-3;
  auto make = [&](double rate) {
    Trace tr;
    for (int k = 0; k < 400; ++k) {
      const double t = k * T;
      const Vec3 qd = s.trajectory[0].q;
      const Vec3 e = Vec3(0.01, -0.02, 0.015) * std::exp(rate * t);  // q~ = e, q~' = rate e
      tr.t.push_back(t);
      tr.q_d.push_back(qd);
      tr.qdot_d.push_back(Vec3::Zero());
      tr.qddot_d.push_back(Vec3::Zero());
      tr.q.push_back(qd - e);
      tr.qdot.push_back(-rate * e);
      tr.d.push_back(Vec3(0.1, 0.0, 0.0) * (k == 200 ? 5.0 : 1.0));  // one 0.5 N m spike at t = 0.2 s
      tr.x_d.push_back(Vec3::Zero()), tr.x.push_back(Vec3::Zero()), tr.tau.push_back(Vec3::Zero()),
          tr.s.push_back(Vec3::Zero());
    }
    return tr;
  };
  b.region = Region::tube;
  b.tube_margin = 0.05;  // the synthetic error starts at ||q~||_inf = 0.02 rad and decays: inside
  const ScenarioEvidence dec = evidence_from_trace(s.model, g, make(-5.0), T, b);
  CHECK(dec.max_q_tilde_inf == Approx(0.02).epsilon(1e-15));
  CHECK(dec.inside_region);
  CHECK(dec.vdot_positive_fraction == 0.0);
  CHECK(dec.V_end < dec.V_start);
  CHECK(dec.max_d_norm == Approx(0.5).epsilon(1e-15));
  CHECK(dec.t_max_d == Approx(0.2).epsilon(1e-12));
  REQUIRE(dec.assumption_2.has_value());
  CHECK_FALSE(*dec.assumption_2);  // 0.5 N m > l_d = 0.3 N m
  CHECK(dec.assumption_1);         // ||qdot|| = 5 ||e|| < 0.2 rad/s << V_m = 10 rad/s
  const ScenarioEvidence grow = evidence_from_trace(s.model, g, make(+3.0), T, b);
  CHECK_FALSE(grow.inside_region);  // 0.02 exp(3 * 0.399) = 0.066 rad > 0.05 rad
  CHECK(grow.vdot_positive_fraction == 1.0);
  CHECK(grow.max_vdot > 0);
  CHECK(grow.final_joint_error_rad == Approx(Vec3(0.01, -0.02, 0.015).norm() * std::exp(3.0 * 0.399)).epsilon(1e-12));
  b.l_d.reset();
  CHECK_FALSE(evidence_from_trace(s.model, g, make(-5.0), T, b).assumption_2.has_value());
}
