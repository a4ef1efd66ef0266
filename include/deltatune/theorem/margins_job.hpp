#pragma once
// The job behind `deltatune margins`: the sampled-data margins of a gain set on a problem's loop (docs/design.md
// §11), with J in [beta_1, beta_2] estimated over the region exactly as certify does (or taken from a bounds
// file), and the worst loop of each margin. The figures draw the loops' frequency responses (frequency_response)
// and their step responses beside the simulator's (step_response.hpp).

#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/margins.hpp>
#include <deltatune/theorem/step_response.hpp>

#include <string>
#include <vector>

namespace deltatune {

struct MarginsJobOptions {
  ControllerType type = ControllerType::npdsmc;
  Gains si;                         ///< SI gains (joint side)
  MarginTargets targets;            ///< checked by is_valid
  BoundsOptions bounds;             ///< the region beta_1, beta_2 are estimated over (certify's defaults)
  const BoundsFile* bounds_file = nullptr;  ///< its values override the estimates (certify --bounds), may be null
  MarginSearch search{5};           ///< certify's search
  bool step_responses = true;       ///< also the linear and nonlinear step responses (step_response.hpp)
  /// Fills *error naming the key ("margins.pm_deg = 0: expected ...") when a target is out of range.
  bool is_valid(std::string* error) const;
};

struct MarginsJobResult {
  LoopOptions loop;                 ///< the problem's loop: the base plant's (PlantSpec::loop)
  double beta_1 = 0, beta_2 = 0;    ///< the inertia range used [kg m^2]
  MarginAnalysis analysis;          ///< analyse_margins(type, si, beta_1, beta_2, loop, targets, search)
  std::vector<WorstLoop> worst;     ///< worst_loops(analysis): the unstable loop first when there is one
  StepResponses steps;              ///< step_responses(setup, type, si, analysis), when asked for (else n = 0)
};

/// Runs the analysis. Throws std::invalid_argument (from estimate_bounds) for a region that cannot be estimated.
MarginsJobResult run_margins_job(const ProblemSetup& setup, const MarginsJobOptions& options);

}  // namespace deltatune
