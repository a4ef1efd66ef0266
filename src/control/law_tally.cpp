#include <deltatune/control/law_tally.hpp>

#include <algorithm>
#include <cmath>

namespace deltatune {

const char* to_string(GainRegion r) {
  switch (r) {
    case GainRegion::at_min: return "at_min";
    case GainRegion::at_max: return "at_max";
    case GainRegion::floor: return "floor";
    case GainRegion::power: return "power";
  }
  return "?";
}

void LawCounts::merge(const LawCounts& o) {
  samples += o.samples;
  steps += o.steps;
  for (int i = 0; i < 4; ++i) {
    kp[i] += o.kp[i];
    kd[i] += o.kd[i];
  }
  s_inside += o.s_inside;
  saturated_steps += o.saturated_steps;
  max_abs_e = std::max(max_abs_e, o.max_abs_e);
  max_abs_ed = std::max(max_abs_ed, o.max_abs_ed);
  max_abs_s = std::max(max_abs_s, o.max_abs_s);
  power_e_lo = std::min(power_e_lo, o.power_e_lo);
  power_e_hi = std::max(power_e_hi, o.power_e_hi);
  power_ed_lo = std::min(power_ed_lo, o.power_ed_lo);
  power_ed_hi = std::max(power_ed_hi, o.power_ed_hi);
}

LawCounter::LawCounter(const Gains& g, const GainSchedule& s)
    : g_(g), p_(s.proportional()), d_(s.derivative()), p_const_(constant_region(p_)),
      d_const_(constant_region(d_)), sat_(g.switching == Switching::sat) {}

// The constant case of GainSchedule (alpha = 1 or K_0 = 0): the one gain clamp(K_0 delta^(alpha - 1)).
GainRegion LawCounter::constant_region(const GainSchedule::Piece& p) {
  if (!p.constant) return GainRegion::power;  // unused
  const double raw = p.K0 * std::pow(p.delta, p.alpha - 1.0);
  if (raw > p.kmax) return GainRegion::at_max;
  if (raw < p.kmin) return GainRegion::at_min;
  return p.alpha == 1.0 ? GainRegion::power : GainRegion::floor;  // alpha = 1: K_0 for every x
}

GainRegion LawCounter::region(const GainSchedule::Piece& p, GainRegion constant, double x) {
  if (p.constant) return constant;
  const double xd = std::max(x, p.delta);
  const bool decreasing = p.alpha < 1.0;  // K_max below x_lo, K_min above x_hi (else the other way round)
  if (xd <= p.x_lo) return decreasing ? GainRegion::at_max : GainRegion::at_min;
  if (xd >= p.x_hi) return decreasing ? GainRegion::at_min : GainRegion::at_max;
  return x <= p.delta ? GainRegion::floor : GainRegion::power;
}

void LawCounter::add(LawCounts& c, const Vec3& e, const Vec3& ed, bool saturated) const {
  ++c.steps;
  c.saturated_steps += saturated ? 1 : 0;
  for (int i = 0; i < 3; ++i) {
    const double ae = std::abs(e[i]), aed = std::abs(ed[i]), as = std::abs(ed[i] + g_.lambda * e[i]);
    const GainRegion rp = kp_region(ae), rd = kd_region(aed);
    ++c.kp[static_cast<int>(rp)];
    ++c.kd[static_cast<int>(rd)];
    if (rp == GainRegion::power) {
      c.power_e_lo = std::min(c.power_e_lo, ae);
      c.power_e_hi = std::max(c.power_e_hi, ae);
    }
    if (rd == GainRegion::power) {
      c.power_ed_lo = std::min(c.power_ed_lo, aed);
      c.power_ed_hi = std::max(c.power_ed_hi, aed);
    }
    if (sat_ && as < g_.phi) ++c.s_inside;
    c.max_abs_e = std::max(c.max_abs_e, ae);
    c.max_abs_ed = std::max(c.max_abs_ed, aed);
    c.max_abs_s = std::max(c.max_abs_s, as);
  }
  c.samples += 3;
}

}  // namespace deltatune
