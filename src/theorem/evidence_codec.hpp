#pragma once
// A ScenarioEvidence as bytes, field by field (it holds strings), for the spread of certify --simulate's runs
// over ranks (parallel/spread.hpp finds these overloads by argument-dependent lookup). Header-only, internal.
#include <deltatune/theorem/certificate.hpp>

#include "../parallel/spread.hpp"

#include <string>

namespace deltatune {

inline void encode(std::string& out, const ScenarioEvidence& e) {
  using detail::encode;
  encode(out, e.scenario);
  encode(out, e.sampled);
  encode(out, e.status);
  encode(out, e.message);
  encode(out, e.steps);
  for (double v : {e.max_qdot_norm, e.t_max_qdot, e.max_d_norm, e.t_max_d, e.vdot_positive_fraction, e.max_vdot,
                   e.t_max_vdot, e.V_start, e.V_max, e.V_end, e.rmse_m, e.final_error_m, e.rms_joint_error_rad,
                   e.final_joint_error_rad, e.max_q_tilde_inf})
    encode(out, v);
  encode(out, e.assumption_1);
  encode(out, e.assumption_2);
  encode(out, e.inside_region);
}
inline void decode(const std::string& in, std::size_t& pos, ScenarioEvidence& e) {
  using detail::decode;
  decode(in, pos, e.scenario);
  decode(in, pos, e.sampled);
  decode(in, pos, e.status);
  decode(in, pos, e.message);
  decode(in, pos, e.steps);
  for (double* v : {&e.max_qdot_norm, &e.t_max_qdot, &e.max_d_norm, &e.t_max_d, &e.vdot_positive_fraction, &e.max_vdot,
                    &e.t_max_vdot, &e.V_start, &e.V_max, &e.V_end, &e.rmse_m, &e.final_error_m, &e.rms_joint_error_rad,
                    &e.final_joint_error_rad, &e.max_q_tilde_inf})
    decode(in, pos, *v);
  decode(in, pos, e.assumption_1);
  decode(in, pos, e.assumption_2);
  decode(in, pos, e.inside_region);
}

}  // namespace deltatune
