#include <deltatune/sim/model_job.hpp>

#include <deltatune/base/errors.hpp>

#include <fmt/format.h>

#include <cmath>

namespace deltatune {

namespace {

void check_model_q(const Vec3& q, const Problem& pb) {
  for (int i = 0; i < 3; ++i) {
    const double lo = pb.joint_box ? pb.joint_box->lo[i] : -M_PI, hi = pb.joint_box ? pb.joint_box->hi[i] : M_PI;
    if (q[i] >= lo && q[i] <= hi) continue;
    const std::string range = pb.joint_box
                                  ? fmt::format("the joint box region.box of {}, [{:.6g}, {:.6g}] rad", pb.path, lo, hi)
                                  : std::string("a joint angle's range [-pi, pi] rad");
    const double deg = q[i] * M_PI / 180.0;
    throw InputError(
        fmt::format("--q: q{} = {:.6g} rad is outside {}: expected joint angles in rad, joint side{}", i + 1, q[i],
                    range, deg >= lo && deg <= hi ? fmt::format(" (if it is in degrees, pass {:.6g})", deg) : ""));
  }
}

}  // namespace

ModelAt model_at(const Problem& pb, const Vec3& q, const Vec3& qd) {
  check_model_q(q, pb);
  const DeltaModel model(pb.robot);
  ModelAt m;
  m.status = compute_dynamics(model, m.data, q, qd);
  if (m.status == KinStatus::unreachable || m.status == KinStatus::parallel_singular)
    throw InputError(fmt::format("--q: the model is not defined at q = ({}, {}, {}) rad: {}", q[0], q[1], q[2],
                                 to_string(m.status)));
  return m;
}

}  // namespace deltatune
