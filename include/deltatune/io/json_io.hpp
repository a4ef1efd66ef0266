#pragma once
// JSON documents of the library's results: the one writer of every command's --json output (and of `export
// --format json`). Keys keep the order they are written in (nlohmann::ordered_json). Units are SI unless a key's
// suffix names another (`_mm`, `_deg`, `_db`); a non-finite number is written as null (JSON has no NaN).

#include <deltatune/control/controller.hpp>
#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/fit/fit.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/robot/workspace.hpp>
#include <deltatune/sim/compare.hpp>
#include <deltatune/sim/effective_law.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/sim/problem.hpp>
#include <deltatune/sim/sample_statistics.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/theorem/advice.hpp>
#include <deltatune/theorem/certify.hpp>
#include <deltatune/theorem/margins_job.hpp>
#include <deltatune/tune/tune_job.hpp>
#include <deltatune/tune/tune_rounds.hpp>
#include <deltatune/verdict/verdict.hpp>

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <vector>

namespace deltatune {

using Json = nlohmann::ordered_json;

/// The document as text, indented by 2, with a final newline. Invalid UTF-8 in a string (a note or a path from an
/// input file) becomes U+FFFD instead of an exception.
std::string json_text(const Json& j);

// ---- common types
Json vec_json(const Vec3& v);
/// A JSON number, or null for a non-finite value (no NaN is ever printed as a result).
Json jnum(double v);
Json mat_json(const Mat3& m);
Json gains_json(const Gains& g);
Json metrics_json(const Metrics& m);

// ---- certify, bounds, margins, export
/// One bound: {value, unit, source, method, samples, safety, raw, argmax_q, argmax_t}.
Json bound_json(const BoundEstimate& e);
/// Every bound by name, l_d null when unknown, and alpha_traj (null without a lambda).
Json bounds_json(const TheoremBounds& b, std::optional<double> alpha, double alpha_t, std::optional<double> lambda);
Json region_json(const TheoremBounds& b);
Json inequality_json(const InequalityCheck& c);
Json evidence_json(const SimulationEvidence& ev);
Json samples_json(const SampleStatistics& st, const Problem& pb);
Json loop_json(const LoopMargins& l);
/// The margins in full (certify's "margins"): targets, loop, box, operating point, worst, chatter.
Json margins_json(const MarginAnalysis& m);
/// The margins in one level (tune's "margins"): enforced (the config's constraints.margins were on; else the
/// targets are the defaults, shown and not enforced), holds and the worst figures.
Json margins_summary_json(const MarginAnalysis& m, bool enforced);
Json delay_sweep_json(const DelaySweep& sw);
/// `certify --json` (deltatune-certificate/1, theorem/certificate.hpp): the job's result on its problem and gains,
/// "holds" and "verdict" (verdict_json) the verdict's, "verdict_text" its one line (verdict_line).
Json certificate_json(const VerdictResult& v, const ProblemSetup& setup, const std::string& problem_file,
                      const GainsFile& gains);
/// `bounds --json` (deltatune-bounds/1).
Json bounds_document_json(const TheoremBounds& b, const ProblemSetup& setup, const std::string& problem_file,
                          std::optional<double> alpha, double alpha_t, std::optional<double> lambda);

/// What `export` says of a gain set: where it came from and, with a problem, the loop and the certify job's result.
struct ExportProvenance {
  std::string source, note, seed;  ///< the gains file, its note, the seed named in the note ("" when none)
  std::optional<std::string> problem, problem_file;
  LoopOptions loop;  ///< with a problem: its loop (the base plant's, the one the margins are for)
  std::optional<VerdictResult> verdict;      ///< with a problem: the verdict (judge(), certify's defaults)
  std::optional<EffectiveLaw> effective_law; ///< with a problem: what the gains act as along its runs
  std::vector<std::string> lines;            ///< one line each, the comments of the YAML and the header
};
/// `export --format json` (deltatune-gains/1), as text (json_text).
std::string export_json_text(const GainsFile& gf, ControllerType type, const ExportProvenance& p);

// ---- verdict
/// The one verdict, the same in every document that has one (certify, tune, export):
/// {"holds": bool, "parts": {"theorem"|"margins"|"simulation"|"spec": {"status": "holds"|"fails"|"not_checked",
///  "why", "check_with" (null when all checked), "misses": [..], "numbers": [{"name", "value", "unit", "source"}]}}}.
Json verdict_json(const Verdict& v);

// ---- tune, fit, falsify
/// One round of tune --falsify-rounds.
Json falsify_round_json(const FalsifyRound& r);
/// Where tune's gains went: the gains file written (empty when none), or the write's error and a fallback copy.
struct TuneJsonFiles {
  std::string gains_file;
  bool write_failed = false;
  std::string write_error;     ///< "PATH: cannot write: REASON"
  std::string fallback_file;   ///< the copy in $TMPDIR, empty when it failed too
};
/// `tune --json`: the search's numbers, the tuned gains, their re-check and the scenarios before and after, then
/// the tuned gains' effective law (when counted) and the advice on them.
Json tune_json(const std::string& problem, const TuneJobResult& run, const std::vector<FalsifyRound>& rounds,
               const TuneJsonFiles& files);

/// What `fit --json` states beside the summary: the command line's choices the summary does not hold.
struct FitJsonCommand {
  std::string problem_file;
  std::string torque_hold;  ///< --torque-hold
  std::string periodic;     ///< --periodic
  std::string out;          ///< the bounds file written, empty when none
};
Json fit_bound_json(const FitBound& b, const char* unit);
/// `fit --json` (schema deltatune-fit/1).
Json fit_json(const FitSummary& s, const FitJsonCommand& command);

/// The clauses of one falsify case: value, bound and robustness rho of each.
Json falsify_clauses_json(const std::vector<ClauseValue>& cs);
/// One falsify search: its numbers and its worst case, the point keyed by the set's dimension names.
Json falsify_result_json(const FalsifyTarget& t, const FalsifyResult& r);
/// What `falsify --json` states beside the result: the command line's inputs.
struct FalsifyJsonCommand {
  std::string problem, problem_file, gains_file, out;
  ControllerType controller = ControllerType::npdsmc;
  long budget = 0;
};
/// `falsify --json`; baseline (the random search at the same budget) and samples (the problem's sampled plants)
/// may be null.
Json falsify_json(const FalsifyJsonCommand& command, const FalsifyTarget& t, const FalsifyResult& r,
                  const FalsifyResult* baseline, const SampleStatistics* samples);

// ---- margins (frequency response)

/// One loop's margins, every frequency in rad/s (null for an infinite figure: no crossing below pi/T).
Json margins_loop_json(const LoopMargins& l);
/// What `margins --json` states beside the result: the command line's inputs.
struct MarginsJsonCommand {
  std::string problem, problem_file, gains_file;
  ControllerType controller = ControllerType::npdsmc;
};
/// `margins --json` (schema deltatune-margins/1): the loop, the box, the targets, the operating point, the worst
/// loop of each margin (the unstable loop first when there is one), the loop the figures draw, the worst figures
/// and the verdict.
Json margins_command_json(const MarginsJsonCommand& command, const MarginsJobResult& r);

// ---- step responses

/// One response's summary: final_value, peak, peak_time_s, overshoot_pct, settling_time_s (null when not settled).
Json step_summary_json(const StepSummary& s);
/// The margins document's "step_responses": the samples and period, each linear loop's reference and disturbance
/// summaries, the robot linearised at rest (its modes' J and weights; null when the pose has none), and the
/// nonlinear runs' (joint, step size, status) with theirs.
Json step_responses_json(const StepResponses& s);

// ---- simulate, compare, model, workspace

/// The feedforward of a run: kind, model ("nominal" or the bounds file), timing, and its parameters (with units)
/// when it has a model.
Json feedforward_json(const Feedforward& ff);
/// What `simulate --json` (and summary.json) states beside the run: the command line's inputs.
struct SimulateJsonCommand {
  std::string problem, problem_file, gains_file;
  ControllerType controller = ControllerType::npdsmc;
};
/// `simulate --json` and summary.json: the inputs, the gains in SI, the sim options, status and metrics of one run
/// of `duration` s.
Json simulate_json(const SimulateJsonCommand& command, const Scenario& scenario, const Gains& si,
                   const Feedforward& ff, const SimOptions& options, const SimResult& result, double duration);

/// `compare --json`: the metrics of each law's run (with the paper's or the given gains).
/// With `verdicts` (one per run, judge_each()): each controller's "verdict" (verdict_json) and "verdict_text".
Json compare_json(const std::string& problem, const std::string& scenario, const std::vector<ControllerRun>& runs,
                  const std::vector<VerdictResult>* verdicts = nullptr);
/// `compare --tuned --json`: each law's run with its tuned gains, and how its tune went (tunes[i] for runs[i]).
Json compare_tuned_json(const std::string& problem, const std::string& scenario, std::uint64_t seed,
                        const std::vector<ControllerRun>& runs, const std::vector<TuneSummary>& tunes);
/// `compare --readings --json`: the readings (a ranking is null when a run did not finish), and the problem's
/// paper_results (null when it has none) with their ranking (paper_ranking, null when a law is missing).
Json compare_readings_json(const std::string& problem, const std::string& problem_file, const Scenario& scenario,
                           const ReadingsResult& readings, const std::optional<PaperResults>& paper);

/// `model`: x, J, Jdot, M, C, G of the model at (q, qdot), with their units.
Json model_json(const Vec3& q, const Vec3& qdot, KinStatus status, const DeltaData& d);

/// Where the trajectory of a problem goes, in `workspace --json`.
struct WorkspaceTrajectoryJson {
  double z_min = 0, z_max = 0, max_radius = 0, max_condition = 0;
};
/// `workspace --json`: the axis range, the reach per height, the slice at z (its cond J grid, null where
/// unreachable; at_z its reach radii) and the trajectory's extent.
Json workspace_json(const std::string& problem, double max_condition, const WorkspaceAxis& axis,
                    const std::vector<WorkspaceLevel>& levels, double z, const WorkspaceSlice& slice,
                    const WorkspaceLevel& at_z, const WorkspaceTrajectoryJson& trajectory);

// ---- bench

// The figures of bench/bench.hpp (declared here only: the command line's files need not see that header).
struct ScaleBenchResult;
struct FalsifyBenchResult;
struct FitBenchResult;
struct TuneBenchResult;
struct IntegratorBenchResult;
struct DefaultBenchResult;

/// `bench --scale --json`: the runs with their speed-up against the first.
Json bench_scale_json(const ScaleBenchResult& r);
/// `bench --falsify --json`.
Json bench_falsify_json(const FalsifyBenchResult& r);
/// `bench --fit --json`.
Json bench_fit_json(const FitBenchResult& r);
/// `bench --tune --json`: evaluations, wall time and evaluations/s of each run, keyed `<scalar|batched>_<threads>`.
Json bench_tune_json(const TuneBenchResult& r);
/// `bench --integrators --json`.
Json bench_integrators_json(const IntegratorBenchResult& r);
/// `bench --json`.
Json bench_default_json(const DefaultBenchResult& r);

// ---- effective law, advice
/// What the gains act as along the runs (sim/effective_law.hpp): {kind, runs, control_steps, k_p and k_d (each
/// {share: {at_min, at_max, floor, power}, clamped, constant, lo, hi}), switching, boundary_layer {phi,
/// s_inside, max_abs_s} (null without sat), saturated, effective {k_p, k_d, k_p_formula, k_d_formula} (null when a
/// gain function varies), inert}.
Json effective_law_json(const EffectiveLaw& law);
/// The advice (theorem/advice.hpp): {margins: [{kind, kp_scale, kd_scale, phi_scale, change, gains_si, worst_pm_deg,
/// worst_gm_db, worst_ms, worst_delay_margin_periods, holds}], theorem: {dominant: [text], h_above_limit,
/// h_limit_text, knobs: [{knob, margins: [(15), (16), (17)], text}], a_max_meeting_15 (null when none)}}.
Json advice_json(const std::vector<MarginAdvice>& margins, const TheoremAdvice& theorem);

}  // namespace deltatune
