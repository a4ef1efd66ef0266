#pragma once
// The one verdict on a gain set for a problem (docs/design.md §8): what `certify`, `tune` (for its start gains and
// its result) and `export` say of it, computed by judge() alone. Four parts, each holds, fails or not_checked, with
// one sentence why, the option that checks it when it was not checked, and the source of every number it used:
//
//   theorem     (15)-(17) on the certify job's bounds (theorem/certify.hpp), with l_d and V_m and where they came
//               from: --ld, a bounds file (fitted), the gains file's recorded value (tune writes "l_d X N m SOURCE"
//               into its note), or simulated from these gains' own runs, and then "by construction" in words;
//               not_checked when l_d is unknown ((15) needs it);
//   margins     the sampled-data margins against their targets (not_checked with margins off);
//   simulation  Assumptions 1 and 2 along every scenario and the delay sweep (not_checked without simulate);
//   spec        the problem's `spec:` on its named scenarios, its Monte Carlo plants (the share that meets it, with
//               its 95 % interval) and, with a falsify budget, a search of its `uncertainty:` set (budget stated);
//               not_checked without a spec or without simulate; fails when any named scenario, any sampled plant or
//               the search's worst case misses it (rho < 0, every clause of sim/uncertainty.hpp).
//
//   holds = the theorem part holds and no other part fails (a part not checked does not fail the verdict; the
//           output names it and the option that checks it).
//
// When the spec fails and the feedforward is off, judge() also measures what would meet it: the same gains with
// inverse-dynamics feedforward on the nominal model, searched with the same budget and seed (SpecEvidence::
// with_feedforward); the spec part's `why` names the figure.

#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/sim/effective_law.hpp>
#include <deltatune/sim/sample_statistics.hpp>
#include <deltatune/theorem/advice.hpp>
#include <deltatune/theorem/certify.hpp>

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace deltatune {

enum class PartStatus { holds, fails, not_checked };
const char* to_string(PartStatus s);  ///< "holds", "fails", "not_checked"

/// One number a part used, and where it came from.
struct VerdictNumber {
  std::string name;    ///< e.g. "l_d", "worst_pm_deg", "spec_share"
  double value = 0;
  std::string unit;    ///< "N m", "deg", "-", ...
  std::string source;  ///< e.g. "recorded in the gains file's note (simulated by tune: by construction)"
};

struct VerdictPart {
  PartStatus status = PartStatus::not_checked;
  std::string why;                  ///< one sentence
  std::string check_with;           ///< what would check it (or the rest of it): "--simulate"; empty when all checked
  std::vector<std::string> misses;  ///< short names of what fails: "PM 35.8 deg", "(15)", "spec rho -0.255"
  std::vector<VerdictNumber> numbers;
};

struct Verdict {
  bool holds = false;  ///< the theorem part holds and no other part fails
  VerdictPart theorem, margins, simulation, spec;
  /// Every short miss of the four parts, in part order ("PM 35.8 deg", "GM 5.0 dB", "(15)").
  std::vector<std::string> misses() const;
  /// "holds" or "misses PM 35.8 deg, (15)" (the start gains' note beside a tune's result).
  std::string short_text() const;
};

/// The spec part's evidence (judge() simulates it).
struct SpecRun {
  std::string scenario;
  double rho = 0;
  std::string binding;
};
struct SpecEvidence {
  bool has_spec = false, has_uncertainty = false;
  std::vector<SpecRun> named;                ///< every named (not sampled) scenario against the spec
  std::optional<SampleStatistics> samples;   ///< the Monte Carlo plants, when the problem has them
  long budget = 0;                           ///< the falsify budget (0: the set not searched)
  std::uint64_t seed = 1;
  std::optional<FalsifyResult> search;       ///< the worst case found in the uncertainty set
  std::string search_point;                  ///< its point, dimension by dimension
  std::optional<FalsifyResult> with_feedforward;  ///< the same search with inverse-dynamics feedforward (see above)
};

struct VerdictOptions {
  CertifyOptions certify;     ///< the certify job's options (simulate checks the simulation and the spec parts)
  long falsify_budget = 0;    ///< with simulate: evaluations of the search of the uncertainty set, 0: none
  std::uint64_t seed = 1;     ///< the search's seed
  int threads = 1;            ///< the search's threads (the result does not depend on them)
  bool measure_feedforward = true;  ///< when the spec search fails with feedforward off: measure it with
  const std::atomic<bool>* stop = nullptr;
  /// How the output names the options that check a part: the simulation and the spec, and the search's budget.
  std::string simulate_option = "--simulate", budget_option = "--falsify-budget N";
  /// Also what the gains act as along the problem's named scenarios (sim/effective_law.hpp) and the advice that
  /// meets what failed (theorem/advice.hpp); off where the caller computes them itself (the tune job).
  bool explain = true;
  bool IsValid(std::string* why) const;  ///< certify's options valid, budget in 0..kMaxFalsifyBudget
};

struct VerdictResult {
  CertifyResult certify;  ///< the certify job's result the theorem, margins and simulation parts read
  SpecEvidence spec;
  Verdict verdict;
  std::optional<EffectiveLaw> effective_law;  ///< with explain
  std::vector<MarginAdvice> margin_advice;    ///< with explain: the gain changes that meet the missed margins
  std::optional<TheoremAdvice> theorem_advice;  ///< with explain: (15)-(17)'s dominant terms and their knobs
  int exit_code() const { return verdict.holds ? 0 : 1; }
};

/// Runs the certify job and the spec's simulations and assembles the verdict. Throws what certify() throws, and
/// std::invalid_argument for options that fail IsValid.
VerdictResult judge(const ProblemSetup& setup, const GainsFile& gains, const VerdictOptions& options);

/// The verdict of a certify result and its spec evidence (pure: what judge() returns as `verdict`).
Verdict assemble_verdict(const CertifyResult& r, const SpecEvidence& spec, const VerdictOptions& options);

/// The overall one-line verdict: "CERTIFIED: ..." or "NOT CERTIFIED: ...", then which parts were not checked and
/// what checks them.
std::string verdict_line(const VerdictResult& r);

/// The verdict as text, the same on every console (certify, tune, export) and in export's comments: five lines,
/// "theorem     holds        WHY", margins, simulation, spec (a part not checked names what checks it), then
/// "VERDICT: " + verdict_line(r).
std::vector<std::string> verdict_lines(const VerdictResult& r);

/// The verdict of each gain set on one problem (`compare`): judge() with `options`, the law of each set its own.
std::vector<VerdictResult> judge_each(const ProblemSetup& setup,
                                      const std::vector<std::pair<ControllerType, GainsFile>>& sets,
                                      const VerdictOptions& options);

}  // namespace deltatune
