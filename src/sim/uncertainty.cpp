#include <deltatune/sim/uncertainty.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <stdexcept>

namespace deltatune {

int UncertainDimension::count() const {
  if (!choices.empty()) return static_cast<int>(choices.size());
  if (is_integer()) return static_cast<int>(std::llround(hi - lo)) + 1;
  return 0;
}

double UncertainDimension::value_of(int i) const {
  const int n = count();
  i = std::clamp(i, 0, std::max(0, n - 1));
  return choices.empty() ? lo + i : choices[static_cast<std::size_t>(i)];
}

double UncertainDimension::value_at(double u) const {
  u = std::clamp(std::isfinite(u) ? u : 0.0, 0.0, 1.0);
  if (!is_discrete()) return lo + u * (hi - lo);
  const int n = count();
  return value_of(std::min(n - 1, static_cast<int>(std::floor(u * n))));
}

double UncertainDimension::coordinate_of(double value) const {
  if (!is_discrete()) return hi > lo ? std::clamp((value - lo) / (hi - lo), 0.0, 1.0) : 0.5;
  const int n = count();
  int best = 0;
  for (int i = 1; i < n; ++i)
    if (std::abs(value_of(i) - value) < std::abs(value_of(best) - value)) best = i;
  return (best + 0.5) / n;
}

std::vector<double> UncertaintySet::values_at(const std::vector<double>& u) const {
  std::vector<double> v(dims.size());
  for (std::size_t i = 0; i < dims.size(); ++i) v[i] = dims[i].value_at(i < u.size() ? u[i] : 0.5);
  return v;
}

namespace {

// The disturbance kind a family dimension belongs to; none for the others.
DisturbanceKind family_of(UncertainParam p) {
  switch (p) {
    case UncertainParam::sine_amplitude:
    case UncertainParam::sine_frequency:
    case UncertainParam::sine_phase: return DisturbanceKind::sine;
    case UncertainParam::step_amplitude:
    case UncertainParam::step_onset: return DisturbanceKind::step;
    case UncertainParam::noise_amplitude:
    case UncertainParam::noise_bandwidth: return DisturbanceKind::noise;
    default: return DisturbanceKind::none;
  }
}

}  // namespace

bool UncertaintySet::acts(std::size_t i, const std::vector<double>& v) const {
  const DisturbanceKind fam = family_of(dims.at(i).param);
  if (fam == DisturbanceKind::none) return true;
  for (std::size_t j = 0; j < dims.size() && j < v.size(); ++j)
    if (dims[j].param == UncertainParam::disturbance_family)
      return static_cast<DisturbanceKind>(std::lround(v[j])) == fam;
  return true;
}

PlantSpec UncertaintySet::plant_at(const PlantSpec& base, const std::vector<double>& v,
                                   std::uint64_t noise_seed) const {
  if (v.size() != dims.size())
    throw std::invalid_argument(fmt::format("uncertainty point has {} values: expected {}", v.size(), dims.size()));
  PlantSpec p = base;
  // The disturbance: the family dimension picks the kind; with one family given, that family acts.
  DisturbanceKind family = DisturbanceKind::none;
  double sine_a = 0, sine_f = 1, sine_ph = 0, step_a = 0, step_t = 0, noise_a = 0, noise_bw = 20;
  bool has_sine = false, has_step = false, has_noise = false;
  for (std::size_t i = 0; i < dims.size(); ++i) {
    const double x = v[i];
    switch (dims[i].param) {
      case UncertainParam::payload: p.payload = x; break;
      case UncertainParam::plate_mass_scale: p.plate_mass_scale = x; break;
      case UncertainParam::arm_mass_scale: p.arm_mass_scale = x; break;
      case UncertainParam::motor_inertia_scale: p.motor_inertia_scale = x; break;
      case UncertainParam::viscous: p.viscous = Vec3::Constant(x); break;
      case UncertainParam::coulomb: p.coulomb = Vec3::Constant(x); break;
      case UncertainParam::delay_steps: p.loop.delay_steps = static_cast<int>(std::lround(x)); break;
      case UncertainParam::encoder_counts: p.loop.encoder_counts = static_cast<int>(std::lround(x)); break;
      case UncertainParam::disturbance_family: family = static_cast<DisturbanceKind>(std::lround(x)); break;
      case UncertainParam::sine_amplitude: sine_a = x; has_sine = true; break;
      case UncertainParam::sine_frequency: sine_f = x; has_sine = true; break;
      case UncertainParam::sine_phase: sine_ph = x; has_sine = true; break;
      case UncertainParam::step_amplitude: step_a = x; has_step = true; break;
      case UncertainParam::step_onset: step_t = x; has_step = true; break;
      case UncertainParam::noise_amplitude: noise_a = x; has_noise = true; break;
      case UncertainParam::noise_bandwidth: noise_bw = x; has_noise = true; break;
      case UncertainParam::initial_error_1: p.initial_error[0] = x; break;
      case UncertainParam::initial_error_2: p.initial_error[1] = x; break;
      case UncertainParam::initial_error_3: p.initial_error[2] = x; break;
    }
  }
  const int families = (has_sine ? 1 : 0) + (has_step ? 1 : 0) + (has_noise ? 1 : 0);
  if (families == 1)
    family = has_sine ? DisturbanceKind::sine : has_step ? DisturbanceKind::step : DisturbanceKind::noise;
  if (families > 0) {
    Disturbance d;
    d.kind = family;
    switch (family) {
      case DisturbanceKind::sine:
        d.amplitude = Vec3::Constant(sine_a);
        d.frequency = sine_f;
        d.phase = sine_ph;
        break;
      case DisturbanceKind::step:
        d.amplitude = Vec3::Constant(step_a);
        d.start = step_t;
        break;
      case DisturbanceKind::noise:
        d.amplitude = Vec3::Constant(noise_a);
        d.bandwidth = noise_bw;
        d.seed = noise_seed;
        break;
      case DisturbanceKind::none: break;
    }
    p.disturbance = d;
  }
  return p;
}

namespace {

ClauseValue clause(const char* name, const char* unit, double value, double bound) {
  ClauseValue c{name, unit, value, bound, 0.0};
  c.rho = std::isfinite(value) ? (bound - value) / bound : -std::numeric_limits<double>::infinity();
  return c;
}

}  // namespace

std::vector<ClauseValue> evaluate_spec(const Spec& spec, const SimResult& run, double duration) {
  std::vector<ClauseValue> out;
  const Metrics& m = run.metrics;
  if (spec.max_error) out.push_back(clause("max_error", "m", m.max_settled_error, *spec.max_error));
  if (spec.rmse) out.push_back(clause("rmse", "m", m.rmse, *spec.rmse));
  if (spec.max_saturated_fraction)
    out.push_back(clause("max_saturated_fraction", "-", m.saturated_fraction, *spec.max_saturated_fraction));
  if (spec.l_d) out.push_back(clause("assumption_2", "N m", m.max_d_norm, *spec.l_d));
  const double done = duration > 0 ? std::clamp(run.end_time / duration, 0.0, 1.0) : 1.0;
  ClauseValue c{"completes", "-", run.status == SimStatus::ok ? 1.0 : done, 1.0, 1.0};
  if (run.status != SimStatus::ok) c.rho = -1.0 - (1.0 - done);
  out.push_back(c);
  return out;
}

double robustness(const std::vector<ClauseValue>& clauses, std::string* binding) {
  double rho = std::numeric_limits<double>::infinity();
  for (const ClauseValue& c : clauses)
    if (c.rho < rho) {
      rho = c.rho;
      if (binding) *binding = c.name;
    }
  return rho;
}

}  // namespace deltatune
