#include <deltatune/sim/experiment.hpp>

#include <deltatune/base/errors.hpp>

#include <fmt/format.h>

#include <stdexcept>

namespace deltatune {

namespace {

// The nominal inverse-dynamics torque along the desired trajectory against the torque limit (joint side).
// The message names the sample that needs the most torque: for a file trajectory that is the line of a jump in its
// samples (the interpolation already rises a few samples before it).
void check_nominal_torque(const DeltaModel& model, const Trajectory& traj, double limit) {
  DeltaData d;
  double worst = limit;
  std::size_t worst_k = 0;
  Eigen::Index worst_j = -1;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const TrajectorySample& s = traj[k];
    if (compute_dynamics(model, d, s.q, s.qdot) != KinStatus::ok) continue;  // the trajectory check reports those
    const Vec3 tau = inverse_dynamics(d, s.qdot, s.qddot);
    Eigen::Index j = 0;
    if (const double m = tau.cwiseAbs().maxCoeff(&j); m > worst) worst = m, worst_k = k, worst_j = j;
  }
  if (worst_j < 0) return;
  // A file's samples have no v_max or a_max: the advice is to smooth or slow the samples at the line named.
  const std::string advice =
      traj.tabulated() ? "a jump or too fast a stretch in the file's samples near that line: smooth or slow them there"
                       : "lower a_max or v_max";
  throw std::invalid_argument(fmt::format(
      "{}: the nominal model needs |tau| = {:.3g} N m at joint {} to follow it, above plant.torque_limit {:.3g} N m "
      "({}, or set "
      "trajectory.torque_check: false to study it)",
      traj.where(static_cast<double>(worst_k) * traj.period(), traj[worst_k].x), worst, worst_j + 1, limit, advice));
}

// The problem's nominal model; a model error (std::invalid_argument) as an InputError naming the problem file.
DeltaModel model_of(const Problem& pb) {
  try {
    return DeltaModel(pb.robot);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("{}: {}", pb.path, e.what()));
  }
}

// The trajectory sampled at the loop's period, then checked against the torque limit and the spec's settle time.
Trajectory sampled_trajectory(const DeltaModel& model, const Problem& pb) {
  try {
    Trajectory traj(model, pb.trajectory, pb.period());
    if (pb.trajectory.torque_check) check_nominal_torque(model, traj, pb.plant.loop.torque_limit);
    if (pb.spec.max_error && !(pb.spec.settle_time < traj.duration()))
      throw InputError(fmt::format("{}: spec.settle_time: {} s is not before the end of the trajectory ({:.4g} s)",
                                   pb.path, pb.spec.settle_time, traj.duration()));
    return traj;
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("{}: {}", pb.path, e.what()));
  }
}

}  // namespace

ProblemSetup::ProblemSetup(Problem p)
    : problem(std::move(p)), model(model_of(problem)), trajectory(sampled_trajectory(model, problem)) {}

const char* display_name(ControllerType c) {
  switch (c) {
    case ControllerType::pd: return "PD";
    case ControllerType::npd: return "NPD";
    case ControllerType::pdsmc: return "PD-SMC";
    case ControllerType::npdsmc: return "NPD-SMC";
  }
  return "?";
}

double improvement_percent(double better, double other) { return other > 0 ? 100.0 * (other - better) / other : 0.0; }

std::vector<ControllerRun> compare_controllers(const ProblemSetup& setup, const Scenario& scenario,
                                               const std::vector<std::pair<ControllerType, GainsFile>>& sets,
                                               SimOptions options) {
  std::vector<ControllerRun> runs;
  for (const auto& [type, gf] : sets) {
    ControllerRun r{display_name(type), type, gf.path, gf.si, {}, gf.feedforward};
    options.feedforward = gf.feedforward;
    r.result = simulate(setup.model, setup.trajectory, type, gf.si, scenario, options);
    runs.push_back(std::move(r));
  }
  return runs;
}

}  // namespace deltatune
