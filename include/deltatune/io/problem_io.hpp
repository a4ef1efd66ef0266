#pragma once
// Problem and gains files (YAML), with validation that names the file, line and key of every error.
// Every key is documented with its unit in problems/README.md. Unknown keys are rejected.

#include <deltatune/control/controller.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/sim/monte_carlo.hpp>
#include <deltatune/sim/uncertainty.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace deltatune {

/// A bad input: the message is one line, "FILE:LINE: KEY: what was expected". CLI maps it to exit code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An output the system would not take (a full disk, no permission on the file, an I/O error): the input was
/// fine, so this is not an InputError. The message is one line, "PATH: cannot write: REASON". CLI exit code 4.
class OutputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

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
  PlantSpec plant;           ///< the base plant; scenarios override its keys
  std::vector<Scenario> scenarios;  ///< at least one; the first is the nominal scenario; sampled ones last
  MonteCarloSpec monte_carlo;       ///< optional `monte_carlo:` (count 0 when absent); its scenarios are in `scenarios`
  SimOptions sim;            ///< period, substeps, integrator from `control:` and `simulation:`
  TrajectorySpec trajectory;
  std::optional<JointBox> joint_box;  ///< optional `region: box:` for `bounds --region box`
  std::optional<PaperResults> paper_results;  ///< optional `paper_results:`: published figures to compare against
  UncertaintySet uncertainty;  ///< optional `uncertainty:`: what `falsify` searches (empty when absent)
  Spec spec;                   ///< optional `spec:`: what `falsify` checks (empty when absent)

  const Scenario& scenario(const std::string& name) const;  ///< throws InputError listing valid names
};

/// Reads and validates a problem file, including trajectory feasibility (throws InputError).
Problem load_problem(const std::string& path);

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

/// Reads a gains file; gear_ratio is the problem robot's (for motor-side units). Throws InputError, also for a
/// feedforward_model bounds file that cannot be read as a model (naming the gains file's line and that file's).
GainsFile load_gains(const std::string& path, double gear_ratio);

/// Gains file text (SI units) in exactly the format of configs/: load_gains reads it back unchanged. With a
/// feedforward (kind not none) it writes `feedforward:` and `feedforward_model:`; a model file's path is written
/// relative to the folder of out_path when given (the file being written), else as in ff.source.
std::string gains_to_yaml(const Gains& si, std::optional<ControllerType> controller, const std::string& note,
                          const Feedforward& ff = {}, const std::string& out_path = "");

/// Writes content to path through a temporary file in the same folder and a rename, so a reader never
/// sees a half-written file; every write, the close and the rename are checked. An existing device or FIFO
/// (/dev/null, /dev/stdout) is written in place. Throws OutputError "PATH: cannot write: REASON" when the system
/// refuses a write (ENOSPC, EACCES, EIO, ...), leaving no temporary behind; a path that leads nowhere (a folder,
/// a missing folder, a file where a folder should be) is an InputError.
void write_file_atomic(const std::string& path, const std::string& content);
/// Several files (path, content) as one output: all are written to temporaries first and renamed only when every
/// one was written, so a failure in one leaves none of them written.
void write_files_atomic(const std::vector<std::pair<std::string, std::string>>& files);

/// trace.csv: t, xd,yd,zd, x,y,z, q1..q3, qd1..qd3 (desired), dq1..dq3, tau1..tau3, d1..d3, s1..s3, and with
/// feedforward tauff1..tauff3 (its part of tau, before saturation).
std::string trace_to_csv(const Trace& trace);

}  // namespace deltatune
