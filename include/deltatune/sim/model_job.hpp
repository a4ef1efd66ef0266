#pragma once
// The `model` job: the nominal model of a problem's robot at one state (x, J, Jdot, M, C, G), with the state checked
// against the problem's joint region.

#include <deltatune/robot/delta_model.hpp>
#include <deltatune/sim/problem.hpp>

namespace deltatune {

struct ModelAt {
  KinStatus status = KinStatus::ok;
  DeltaData data;
};

/// Evaluates the problem's nominal model at (q, qdot). InputError "--q: ..." when a q_i is outside the problem's
/// region.box (or [-pi, pi] without one; naming the value in degrees when that reading fits) or the model is not
/// defined there (unreachable, parallel singular).
ModelAt model_at(const Problem& pb, const Vec3& q, const Vec3& qdot);

}  // namespace deltatune
