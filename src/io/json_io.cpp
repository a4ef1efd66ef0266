#include <deltatune/io/json_io.hpp>

#include <cmath>

namespace deltatune {

std::string json_text(const Json& j) { return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n"; }

// ---- common types

Json vec_json(const Vec3& v) { return Json::array({v[0], v[1], v[2]}); }
Json jnum(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }
Json mat_json(const Mat3& m) {
  Json a = Json::array();
  for (int i = 0; i < 3; ++i) a.push_back({m(i, 0), m(i, 1), m(i, 2)});
  return a;
}
Json gains_json(const Gains& g) {
  Json j;
  for (int i = 0; i < 12; ++i) j[kGainNames[i]] = gain_value(g, i);
  j["switching"] = g.switching == Switching::sat ? "sat" : "sgn";
  j["boundary_layer"] = g.phi;
  return j;
}
Json metrics_json(const Metrics& m) {
  return Json{{"rmse_x", m.rmse_x}, {"rmse_y", m.rmse_y}, {"rmse_z", m.rmse_z}, {"rmse", m.rmse},
              {"max_error", m.max_error}, {"final_error", m.final_error}, {"rms_torque", m.rms_torque},
              {"peak_torque", m.peak_torque}, {"chattering", m.chattering}, {"saturated_fraction", m.saturated_fraction},
              {"max_qdot_norm", m.max_qdot_norm}, {"max_d_norm", m.max_d_norm}};
}

// ---- certify, bounds, margins, export

// ---- tune, fit, falsify

}  // namespace deltatune
