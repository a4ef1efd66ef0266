#include <deltatune/sim/experiment.hpp>

namespace deltatune {

ProblemSetup::ProblemSetup(Problem p)
    : problem(std::move(p)), model(problem.robot), trajectory(model, problem.trajectory, problem.period()) {}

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
