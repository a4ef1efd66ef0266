#pragma once
// Runs built from a problem: the nominal model and the sampled trajectory together, and the controller
// comparison behind `compare` (the analogue of the paper's Tables 2 and 3).

#include <deltatune/sim/problem.hpp>
#include <deltatune/sim/simulator.hpp>

#include <memory>
#include <string>
#include <vector>

namespace deltatune {

/// What every simulation of one problem shares: the nominal model and the sampled trajectory (read-only). The one
/// place the trajectory is sampled (at the loop's period); the constructor checks what needs the samples and throws
/// InputError naming the problem file: every sample reachable, not singular, cond(J) under the limit (the
/// Trajectory's checks); the nominal model's inverse-dynamics torque M qddot + C qdot + G within the plant's torque
/// limit at every sample (unless trajectory.torque_check is off); spec.settle_time before the trajectory's end.
struct ProblemSetup {
  Problem problem;
  DeltaModel model;
  Trajectory trajectory;
  explicit ProblemSetup(Problem p);
};

struct ControllerRun {
  std::string label;        ///< e.g. "NPD-SMC"
  ControllerType type;
  std::string gains_path;   ///< where the gains came from
  Gains gains_si;
  SimResult result;
  Feedforward feedforward;  ///< what fed forward in this run (the gains file's; none by default)
};

/// Paper-style display name: "NPD", "PD-SMC", "NPD-SMC", "PD".
const char* display_name(ControllerType c);

/// Relative RMSE improvement of `better` over `other`, (other - better) / other, in percent.
double improvement_percent(double better_rmse, double other_rmse);

/// One run per (controller, gains) pair on the given scenario; each run feeds forward as its gains file says
/// (GainsFile::feedforward replaces options.feedforward).
std::vector<ControllerRun> compare_controllers(const ProblemSetup& setup, const Scenario& scenario,
                                               const std::vector<std::pair<ControllerType, GainsFile>>& sets,
                                               SimOptions options);

}  // namespace deltatune
