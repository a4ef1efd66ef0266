#pragma once
// The certify job: one gain set checked against the theorem (15)-(17) on one problem (docs/design.md §8, §11), as
// `certify` and `export --problem` run it. Options in, CertifyResult out; no printing, no file is read or written
// (the caller loads the problem, the gains file and any bounds file).
//
//   bounds   estimated over the region (CertifyOptions::bounds), then the bounds file's values, then the given V_m
//            and l_d (in that order: what is given last wins);
//   l_d      the first of: given, the bounds file's, the one the gains file records (tune writes "l_d X N m SOURCE"
//            into its note), simulated (with simulate only: kSimulatedLdFactor x max ||d(t)|| over the scenarios,
//            then the bounds' safety); none otherwise, and (15) is then not checkable (NOT CERTIFIED);
//   verdict  the algebra (15)-(17), the sampled-data margins (unless margins is off) and, with simulate,
//            Assumptions 1 and 2 along every scenario and the delay sweep: Certificate::overall_holds().
//
// Bad input (a gain beyond kMaxBoundValue in SI, a V_m below the reference's own peak speed, a region the bounds
// cannot be estimated over) throws InputError naming the file and key; options that fail IsValid throw
// std::invalid_argument.

#include <deltatune/sim/experiment.hpp>
#include <deltatune/sim/sample_statistics.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/theorem/margins.hpp>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

class Cluster;  // parallel/cluster.hpp

/// A simulated l_d is this factor times the largest ||d(t)|| of (3) seen over the simulated scenarios [-].
inline constexpr double kSimulatedLdFactor = 1.2;

/// l_d from simulation evidence: raw = kSimulatedLdFactor x ev.max_d_norm, value = raw x safety (the bounds'
/// safety factor, as for every upper bound); source "simulated". Assumption 2 then holds by construction.
BoundEstimate simulated_l_d(const SimulationEvidence& ev, double safety);

/// The l_d a gains file records in its note ("... l_d 0.4157 N m simulated ..." as tune writes it), or none.
struct RecordedLd {
  double value = 0;    ///< [N m], as written (4 significant digits from tune)
  std::string source;  ///< how it was obtained: "simulated", "fitted" or "given"
};
std::optional<RecordedLd> recorded_l_d(const GainsFile& gf);

/// Where the l_d of a certificate came from.
enum class LdOrigin { none, given, bounds_file, recorded, simulated };
const char* to_string(LdOrigin o);  ///< "none", "given", "bounds_file", "recorded", "simulated"

/// A bound the caller gives, and who gave it: the bound's method reads "given (BY)" and errors name BY
/// (the CLI passes "--ld", "--vm").
struct GivenBound {
  double value = 0;  ///< raw, SI joint side, in [0, kMaxBoundValue]
  std::string by;
};

struct CertifyOptions {
  BoundsOptions bounds;                      ///< region, tube and velocity margins, samples, safety
  std::optional<BoundsFile> bounds_file;     ///< its values override the estimates (loaded by the caller)
  std::optional<GivenBound> V_m, l_d;        ///< given bounds: override the estimates and the bounds file
  bool use_recorded_l_d = true;              ///< take the gains file's recorded l_d when none is given
  std::optional<ControllerType> controller;  ///< the law; default the gains file's, else NPD-SMC
  bool margins = true;                       ///< the sampled-data margins are part of the verdict
  MarginTargets targets;
  bool simulate = false;             ///< Assumptions 1 and 2 along every scenario, the delay sweep, the sampled plants
  bool traces = false;               ///< with simulate: keep one traced run per named scenario (for a report's figures)
  const Cluster* cluster = nullptr;  ///< every rank calls certify; the simulations are shared out
  std::string tube_margin_key = "tube_margin";  ///< how an error names the tube margin (the CLI's "--tube-margin")
  /// False and *why ("l_d: ...", "margins.pm_deg = ...") when an option is out of its range.
  bool IsValid(std::string* why) const;
};

/// One named scenario's traced run, as collect_evidence simulates it (exact d(t)).
struct ScenarioTrace {
  std::string scenario;
  Trace trace;
};

struct CertifyResult {
  ControllerType controller = ControllerType::npdsmc;
  Gains gains_si;       ///< the law's SI gains (as simulated)
  Gains theorem_gains;  ///< what the theorem sees (theorem_gains(controller, gains_si))
  TheoremBounds bounds;
  double alpha_t = 0;                       ///< when alpha_traj (certificate.alpha_traj) is reached [s]
  Certificate certificate;                  ///< with margins, assumptions and delay sweep as the options asked
  std::optional<SampleStatistics> samples;  ///< with simulate, on a problem with sampled plants
  std::vector<ScenarioTrace> traces;        ///< with simulate and traces
  LdOrigin l_d_origin = LdOrigin::none;
  std::string l_d_text;               ///< one line: where l_d came from ("given by --ld", "unknown: ...")
  std::vector<std::string> notes;     ///< standard notes, the certificate's, the bounds', the law's, ...
  std::string feedforward_statement;  ///< what the theorem covers with feedforward on; empty when off
  std::string verdict;                ///< "CERTIFIED: ..." or "NOT CERTIFIED: ..."
  bool holds = false;                 ///< certificate.overall_holds()
  int exit_code() const { return holds ? 0 : 1; }
};

/// The bounds certify uses, before any recorded or simulated l_d: estimated over the region, then the bounds
/// file's values, then the given V_m and l_d; V_m checked against the reference's peak joint speed (InputError).
TheoremBounds certify_bounds(const ProblemSetup& setup, const CertifyOptions& options);

/// Runs the job (see the header comment). setup.problem.sim is run with the gains file's feedforward.
CertifyResult certify(const ProblemSetup& setup, const GainsFile& gains, const CertifyOptions& options);

/// The verdict text of a certificate on its bounds ("CERTIFIED: ..." / "NOT CERTIFIED: <what fails>.").
std::string verdict_text(const Certificate& c, const TheoremBounds& b);

}  // namespace deltatune
