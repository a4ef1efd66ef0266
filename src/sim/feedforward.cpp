#include <deltatune/sim/feedforward.hpp>
#include <deltatune/base/name_table.hpp>

#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr NameOf<FeedforwardKind> kFeedforwardNames[] = {{FeedforwardKind::none, "none"},
                                                         {FeedforwardKind::gravity, "gravity"},
                                                         {FeedforwardKind::inverse_dynamics, "inverse_dynamics"}};
}  // namespace

const char* to_string(FeedforwardKind k) { return name_in(kFeedforwardNames, k); }

FeedforwardKind parse_feedforward_kind(const std::string& n) {
  if (const FeedforwardKind* k = value_in(kFeedforwardNames, n)) return *k;
  throw std::invalid_argument(
      fmt::format("unknown feedforward '{}': expected {}", n, names_in(kFeedforwardNames, ", ", " or ")));
}

const char* to_string(FeedforwardTiming t) { return t == FeedforwardTiming::sample ? "sample" : "midpoint"; }

FeedforwardModel FeedforwardModel::of(const DeltaModel& m) {
  FeedforwardModel f;
  f.I_b = m.I_b();
  f.m_nt = m.m_nt();
  f.k_b = m.arm_gravity_lever();
  return f;
}

std::string Feedforward::describe() const {
  if (kind == FeedforwardKind::none) return "none";
  if (!model) return fmt::format("{} from the nominal model", to_string(kind));
  const FeedforwardModel& m = *model;
  std::string s = fmt::format("{} from {} (I_b = {:.4g} kg m^2, m_nt = {:.4g} kg, k_b = {:.4g} N m", to_string(kind),
                              source, m.I_b, m.m_nt, m.k_b);
  if (kind == FeedforwardKind::inverse_dynamics && m.has_friction())
    s += fmt::format(", viscous [{:.3g}, {:.3g}, {:.3g}] N m s/rad, coulomb [{:.3g}, {:.3g}, {:.3g}] N m", m.viscous[0],
                     m.viscous[1], m.viscous[2], m.coulomb[0], m.coulomb[1], m.coulomb[2]);
  return s + ")";
}

Vec3 feedforward_torque(FeedforwardKind kind, const FeedforwardModel& m, double g, const DynamicsTerms& t,
                        const Vec3& qd, const Vec3& qdd) {
  switch (kind) {
    case FeedforwardKind::none: return Vec3::Zero();
    case FeedforwardKind::gravity: return m.m_nt * g * t.Jt_ez - m.k_b * t.cos_q;  // G^(q_d)
    case FeedforwardKind::inverse_dynamics: {
      // Exactly DynamicsTerms::torque with the lumped parameters, plus (R1)'s friction at qdot_d.
      Vec3 tau = m.I_b * qdd + m.m_nt * (t.JtJ * qdd + t.Jt_Jdot_qdot + g * t.Jt_ez) - m.k_b * t.cos_q;
      if (m.has_friction())
        for (int i = 0; i < 3; ++i)
          tau[i] += m.viscous[i] * qd[i] + m.coulomb[i] * std::tanh(qd[i] / m.coulomb_velocity);
      return tau;
    }
  }
  return Vec3::Zero();
}

}  // namespace deltatune
