// The time-only parts of w(t) made once (src/sim/disturbance_signal.hpp): the values simulate() computed before,
// the statistics the AR(1) must have, the sine at any instant, and the memo's bound.
#include <deltatune/sim/simulator.hpp>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <random>

#include "../src/sim/disturbance_signal.hpp"

using namespace deltatune;

namespace {

Disturbance noise_of(double bandwidth, std::uint64_t seed) {
  Disturbance d;
  d.kind = DisturbanceKind::noise;
  d.amplitude = Vec3(0.05, 0.02, 0.1);
  d.bandwidth = bandwidth;
  d.seed = seed;
  return d;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

}  // namespace

TEST_CASE("The noise realisation is the seeded AR(1) draw by draw, with the amplitude and the corner it is given",
          "[sim][disturbance]") {
  const double T = 1e-3;
  const Disturbance d = noise_of(20.0, 7);
  const std::size_t N = 200000;
  detail::clear_disturbance_signals();
  const auto w = detail::noise_realisation(d, T, N);
  REQUIRE(w->size() == N);
  // Draw by draw: the recursion as the simulator has always run it, from the same generator.
  std::mt19937_64 rng(d.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double e = std::exp(-2.0 * M_PI * d.bandwidth * T), b = std::sqrt(1.0 - e * e);
  Vec3 n;
  for (int i = 0; i < 3; ++i) n[i] = d.amplitude[i] * normal(rng);
  long differ = 0;
  for (std::size_t k = 0; k < 1000; ++k) {
    for (int i = 0; i < 3; ++i) differ += !same_bits((*w)[k][i], n[i]);
    for (int i = 0; i < 3; ++i) n[i] = e * n[i] + b * d.amplitude[i] * normal(rng);
  }
  CHECK(differ == 0);
  // Statistics (independent of the code): stationary standard deviation = amplitude, lag-one correlation = e.
  for (int i = 0; i < 3; ++i) {
    double s2 = 0, s11 = 0;
    for (std::size_t k = 0; k + 1 < N; ++k) {
      s2 += (*w)[k][i] * (*w)[k][i];
      s11 += (*w)[k][i] * (*w)[k + 1][i];
    }
    const double sd = std::sqrt(s2 / (N - 1)), rho = s11 / s2;
    INFO("joint " << i);
    CHECK(sd == Approx(d.amplitude[i]).epsilon(0.05));  // ~1000 independent samples at a 20 Hz corner over 200 s
    CHECK(rho == Approx(e).margin(0.005));
  }
  // Found again: the same object; made afresh: the same values; another seed: other values.
  CHECK(detail::noise_realisation(d, T, N) == w);
  detail::clear_disturbance_signals();
  const auto again = detail::noise_realisation(d, T, N);
  CHECK(again != w);
  CHECK(std::memcmp(again->data(), w->data(), N * sizeof(Vec3)) == 0);
  const auto other = detail::noise_realisation(noise_of(20.0, 8), T, N);
  CHECK(!same_bits((*other)[5][0], (*w)[5][0]));
}

TEST_CASE("The sine signal is the library's sin at every instant, held or not, in any order", "[sim][disturbance]") {
  Disturbance d;
  d.kind = DisturbanceKind::sine;
  d.amplitude = Vec3::Constant(0.2);
  d.frequency = 2.0;
  d.phase = 0.7;
  d.start = 0.05;
  const double T = 1e-3;
  const std::size_t N = 3000;
  for (Integrator integ : {Integrator::verlet, Integrator::rk4, Integrator::semi_implicit_euler}) {
    for (int nsub : {1, 3}) {
      const detail::SineSignal sig(d, T, nsub, integ, N);
      INFO(to_string(integ) << " x " << nsub);
      auto ref = [&](double t) { return std::sin(2.0 * M_PI * d.frequency * (t - d.start) + d.phase); };
      // The instants the simulators use, in their order, each computed as they compute it.
      std::size_t cursor = 0;
      long differ = 0;
      const double h = T / nsub;
      for (std::size_t k = 0; k < N; ++k) {
        const double t = static_cast<double>(k) * T;
        differ += !same_bits(sig.at(t, cursor), ref(t));
        for (int jsub = 0; jsub < nsub; ++jsub) {
          const double ts = t + jsub * h;
          for (double te : {ts, ts + 0.5 * h, ts + h}) differ += !same_bits(sig.at(te, cursor), ref(te));
        }
      }
      // Instants it does not hold, and going backwards.
      std::mt19937_64 rng(3);
      std::uniform_real_distribution<double> u(-1.0, 4.0);
      for (int i = 0; i < 2000; ++i) {
        const double t = u(rng);
        differ += !same_bits(sig.at(t, cursor), ref(t));
      }
      CHECK(differ == 0);
    }
  }
}

TEST_CASE("The memo of signals stays within its budget and keeps handed-out signals valid", "[sim][disturbance]") {
  detail::clear_disturbance_signals();
  const std::size_t N = 100000;  // 2.4 MB a realisation: 40 of them are half as much again as the budget
  const auto first = detail::noise_realisation(noise_of(10.0, 1), 1e-3, N);
  const Vec3 first_value = (*first)[N - 1];
  for (std::uint64_t seed = 2; seed <= 40; ++seed) {
    (void)detail::noise_realisation(noise_of(10.0, seed), 1e-3, N);
    CHECK(detail::disturbance_signals_bytes() <= detail::kDisturbanceSignalsBudget);
  }
  CHECK(detail::disturbance_signals_bytes() > detail::kDisturbanceSignalsBudget / 2);
  // The first was let go (oldest out) but its holder still reads it; asked for again, it is made with the same values.
  CHECK((*first)[N - 1] == first_value);
  const auto remade = detail::noise_realisation(noise_of(10.0, 1), 1e-3, N);
  CHECK(remade != first);
  CHECK((*remade)[N - 1] == first_value);
  detail::clear_disturbance_signals();
  CHECK(detail::disturbance_signals_bytes() == 0);
}
