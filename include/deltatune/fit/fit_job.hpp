#pragma once
// The `fit` job: a log file and a problem in, a FitSummary out (fit.hpp's fit_log between them). Reading the log
// with the problem's physical ranges, resampling it, screening it for glitches, and the margin on V_m are the job's;
// no printing (progress through FitOptions::progress).
//
// V_m. fit_log's V_m is the filtered log's max ||qdot||; the run that made the log may exceed it (the filter rounds
// the peaks off) and a later run follows the reference, not the log. The job's V_m therefore covers all three:
//   V_m = safety * max( max ||qdot_filtered||, max ||qdot_unfiltered||, max ||qdot_d|| )
// with the unfiltered speed the logged dq (when logged) and the central differences (q_{k+1} - q_{k-1}) /
// (t_{k+1} - t_{k-1}), qdot_d the problem's reference, and safety kFitVmSafety = 1.2 by default (the margin
// certify's own estimate puts on the reference's peak, BoundsOptions::velocity_margin). V_m's note names each part.
//
// l_d. fit_log's l_d is the log's max ||d(t)||, which the run that made the log reaches exactly, so Assumption 2
// would hold on that run by rounding alone; the job's l_d is safety * max ||d(t)|| (the factor certify puts on a
// simulated l_d, kSimulatedLdFactor), its note naming the factor and the log's max.

#include <deltatune/fit/fit.hpp>
#include <deltatune/sim/experiment.hpp>
#include <optional>
#include <string>

namespace deltatune {

/// The default safety factor on fit's V_m (fit --safety) [-].
inline constexpr double kFitVmSafety = 1.2;

struct FitJobOptions {
  std::string log;                 ///< the log file (fit/log.hpp's format), or the name messages give log_text
  std::optional<std::string> log_text;  ///< the log's content, when it is not read from the file `log`
  FitOptions fit;                  ///< the fit's options, torque_limit and coulomb_velocity included
  std::optional<double> window_s;  ///< the filter window [s], rounded to an odd number of samples at the log's period
  bool resample = false;           ///< a log with dropped samples or jitter onto its median period
  bool exclude_glitches = false;   ///< replace glitches by their neighbours (warned) instead of refusing the log
  double safety = kFitVmSafety;    ///< V_m's and l_d's factor, in [1, 100]
  /// Every option in range; *why starts with the key ("safety 0.5: expected ...", "window_s ...", or FitOptions').
  bool IsValid(std::string* why) const;
};

/// The parts of the job's V_m [rad/s].
struct FitSpeedPeaks {
  double filtered = 0, unfiltered = 0, reference = 0;
};

/// Runs the job: InputError for a log that cannot be read or fails a check (naming its file and line),
/// FitInterrupted when the progress callback asks to stop, std::invalid_argument for invalid options.
FitSummary run_fit_job(const ProblemSetup& setup, const FitJobOptions& options);

/// The unfiltered and reference peaks of FitSpeedPeaks (filtered: fit_log's V_m), recounted from the samples.
FitSpeedPeaks speed_peaks(const LogData& log, const Trajectory& reference, double filtered);

}  // namespace deltatune
