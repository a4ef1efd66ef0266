#pragma once
// A problem: the robot, the plant and its scenarios, the loop's options, the trajectory, and what is asked of the
// gains (spec, uncertainty, region, published results); and a gains file's contents. The types only: io/problem_io
// reads and writes them (every key is documented with its unit in problems/README.md).

#include <deltatune/base/errors.hpp>
#include <deltatune/control/controller.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/sim/feedforward.hpp>
#include <deltatune/sim/monte_carlo.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/sim/uncertainty.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace deltatune {

/// A joint-space box [lo, hi] per joint [rad], for the theorem's bounds region.
struct JointBox {
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
};

/// A published result for one law on this problem (e.g. the paper's Table 2), all in m.
struct PaperResult {
  double rmse = 0;                               ///< RMSE (34) [m]
  std::optional<double> rmse_x, rmse_y, rmse_z;  ///< (35) per axis [m], when given
};

/// The optional `paper_results:` block: where the figures come from, and the RMSE per law.
struct PaperResults {
  std::string source;  ///< free text naming the publication and table
  std::vector<std::pair<ControllerType, PaperResult>> laws;  ///< in file order, each law at most once
  const PaperResult* find(ControllerType c) const;            ///< nullptr when the block has no entry for c
};

struct Problem {
  std::string name;          ///< from the file's `name:` key
  std::string path;          ///< file it was read from
  DeltaParams robot;
  std::vector<std::string> joint_names;  ///< optional `robot.joint_names`: the robot controller's 3 joints (export)
  PlantSpec plant;           ///< the base plant (its loop holds control.period); scenarios override its keys
  std::vector<Scenario> scenarios;  ///< at least one; the first is the nominal scenario; sampled ones last
  MonteCarloSpec monte_carlo;       ///< optional `monte_carlo:` (count 0 when absent); its scenarios are in `scenarios`
  SimOptions sim;            ///< substeps, integrator from `control:`, and `simulation:`
  TrajectorySpec trajectory;
  std::optional<JointBox> joint_box;  ///< optional `region: box:` for `bounds --region box`
  std::optional<PaperResults> paper_results;  ///< optional `paper_results:`: published figures to compare against
  UncertaintySet uncertainty;  ///< optional `uncertainty:`: what `falsify` searches (empty when absent)
  Spec spec;                   ///< optional `spec:`: what `falsify` checks (empty when absent)

  const Scenario& scenario(const std::string& name) const;  ///< throws InputError listing valid names
  /// The control period T_s [s] (`control.period`): plant.loop.period, which every scenario's plant shares.
  double period() const { return plant.loop.period; }
};

struct GainsFile {
  std::string path;
  std::optional<ControllerType> controller;  ///< which law the gains are for, if stated
  GainUnits units;
  Gains user;   ///< as written
  Gains si;     ///< converted to SI joint side
  std::string note;  ///< free-text `note:` (the unit assumption and its justification)
  /// `feedforward:` and `feedforward_model:` (nominal, or a bounds file from `fit --out`, relative to this file's
  /// folder; source then holds the resolved path and model its parameters). Default none.
  Feedforward feedforward;
};

}  // namespace deltatune
