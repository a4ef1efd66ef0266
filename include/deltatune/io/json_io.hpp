#pragma once
// JSON documents of the library's results: the one writer of every command's --json output (and of `export
// --format json`). Keys keep the order they are written in (nlohmann::ordered_json). Units are SI unless a key's
// suffix names another (`_mm`, `_deg`, `_db`); a non-finite number is written as null (JSON has no NaN).

#include <deltatune/control/controller.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/sim/simulator.hpp>
#include <deltatune/theorem/certify.hpp>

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
Json margins_json(const MarginAnalysis& m, DelayKind kind);
/// The margins in one level (tune's "margins"): enforced (constraints.margins on), holds and the worst figures.
Json margins_summary_json(const MarginAnalysis& m, bool enforced);
Json delay_sweep_json(const DelaySweep& sw);
/// `certify --json` (deltatune-certificate/1, theorem/certificate.hpp): the job's result on its problem and gains.
Json certificate_json(const CertifyResult& r, const ProblemSetup& setup, const std::string& problem_file,
                      const GainsFile& gains);
/// `bounds --json` (deltatune-bounds/1).
Json bounds_document_json(const TheoremBounds& b, const ProblemSetup& setup, const std::string& problem_file,
                          std::optional<double> alpha, double alpha_t, std::optional<double> lambda);

/// What `export` says of a gain set: where it came from and, with a problem, the loop and the certify job's result.
struct ExportProvenance {
  std::string source, note, seed;  ///< the gains file, its note, the seed named in the note ("" when none)
  std::optional<std::string> problem, problem_file;
  double period = 0, torque_limit = 0;
  int delay_steps = 0;
  std::string delay_kind;
  std::optional<CertifyResult> certificate;  ///< with a problem: the certify job's result
  std::vector<std::string> lines;            ///< one line each, the comments of the YAML and the header
};
/// `export --format json` (deltatune-gains/1), as text (json_text).
std::string export_json_text(const GainsFile& gf, ControllerType type, const ExportProvenance& p);

// ---- tune, fit, falsify

}  // namespace deltatune
