#pragma once
// Two closed-loop runs compared field by field, bit for bit (the batched simulator against simulate(), and any
// other pair of runs that must be the same computation).

#include <deltatune/sim/simulator.hpp>

#include <catch2/catch.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iterator>
#include <string>
#include <utility>

namespace deltatune::test {

inline bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Largest |a - b| / max(|b|, 1e-300) over the trace's joint and plate positions (0 when identical); -1 when the
// traces differ in length.
inline double worst_position_difference(const Trace& a, const Trace& b) {
  if (a.q.size() != b.q.size() || a.x.size() != b.x.size()) return -1;
  double w = 0;
  for (std::size_t k = 0; k < a.q.size(); ++k)
    for (int j = 0; j < 3; ++j) {
      w = std::max(w, std::abs(a.q[k][j] - b.q[k][j]) / std::max(std::abs(b.q[k][j]), 1e-300));
      w = std::max(w, std::abs(a.x[k][j] - b.x[k][j]) / std::max(std::abs(b.x[k][j]), 1e-300));
    }
  return w;
}

// Every field of two runs, exactly: status, message, steps, end time, every metric, every trace column.
inline void require_same_run(const SimResult& lane, const SimResult& ref, const std::string& what) {
  INFO(what << ": lane '" << lane.message << "' vs reference '" << ref.message << "'");
  REQUIRE(lane.status == ref.status);
  REQUIRE(lane.message == ref.message);
  REQUIRE(lane.steps == ref.steps);
  REQUIRE(same_bits(lane.end_time, ref.end_time));
  const Metrics& a = lane.metrics;
  const Metrics& b = ref.metrics;
  const double pa[] = {a.rmse_x,        a.rmse_y,
                       a.rmse_z,        a.rmse,
                       a.max_error,     a.max_settled_error,
                       a.rms_torque,    a.peak_torque,
                       a.chattering,    a.saturated_fraction,
                       a.max_qdot_norm, a.max_d_norm,
                       a.final_error};
  const double pb[] = {b.rmse_x,        b.rmse_y,
                       b.rmse_z,        b.rmse,
                       b.max_error,     b.max_settled_error,
                       b.rms_torque,    b.peak_torque,
                       b.chattering,    b.saturated_fraction,
                       b.max_qdot_norm, b.max_d_norm,
                       b.final_error};
  for (std::size_t i = 0; i < std::size(pa); ++i) {
    INFO("metric " << i << ": " << fmt::format("{:.17g} vs {:.17g}", pa[i], pb[i]));
    REQUIRE(same_bits(pa[i], pb[i]));
  }
  REQUIRE(lane.trace.has_value() == ref.trace.has_value());
  if (!ref.trace) return;
  const Trace& x = *lane.trace;
  const Trace& y = *ref.trace;
  INFO("worst relative position difference " << worst_position_difference(x, y));
  REQUIRE(x.t == y.t);
  for (auto [u, v] : {std::pair{&x.x_d, &y.x_d},
                      {&x.x, &y.x},
                      {&x.q_d, &y.q_d},
                      {&x.qdot_d, &y.qdot_d},
                      {&x.qddot_d, &y.qddot_d},
                      {&x.q, &y.q},
                      {&x.qdot, &y.qdot},
                      {&x.tau, &y.tau},
                      {&x.d, &y.d},
                      {&x.s, &y.s},
                      {&x.tau_ff, &y.tau_ff}}) {
    REQUIRE(u->size() == v->size());
    std::size_t first_difference = u->size();  // one check per column: the first sample that differs in any bit
    for (std::size_t k = 0; k < u->size() && first_difference == u->size(); ++k)
      if (std::memcmp((*u)[k].data(), (*v)[k].data(), 3 * sizeof(double)) != 0) first_difference = k;
    REQUIRE(first_difference == u->size());
  }
}

}  // namespace deltatune::test
