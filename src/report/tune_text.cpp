// The text `tune` prints of its result (report/tune_text.hpp).
#include <deltatune/report/tune_text.hpp>

#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <fmt/format.h>

#include <cmath>
#include <string>
#include <vector>

namespace deltatune::report {

// One line on the sampled-data margins of the result: the worst case over J x the gain box.
static std::string margins_line(const MarginAnalysis& m, bool enforced) {
  const int d = m.loop.delay_steps, x = m.targets.extra_delay;
  return fmt::format(
      "worst PM {:.1f} deg, GM {:.2f} dB, M_s {:.3f}, delay margin {:.2f} periods; stable at delay {} + {}: {} "
      "(targets PM >= {:.0f} deg, GM >= {:.1f} dB, M_s <= {:.2g}; {})",
      m.worst_pm_deg, m.worst_gm_db, m.worst_ms, m.worst_delay_margin_periods, d, x,
      m.worst_spectral_radius_extra < 1.0 ? "yes" : "NO", m.targets.pm_deg, m.targets.gm_db, m.targets.ms,
      enforced ? (m.holds ? "met" : "MISSED") : "not enforced: constraints.margins off");
}

/// The margin targets the result sits on (within 0.5 deg, 0.1 dB, 0.02), e.g. "PM 45.0 deg at its target 45".
static std::string binding_margins(const MarginAnalysis& m) {
  const MarginTargets& t = m.targets;
  std::vector<std::string> v;
  if (std::abs(m.worst_pm_deg - t.pm_deg) < 0.5)
    v.push_back(fmt::format("PM {:.1f} deg at its target {:g}", m.worst_pm_deg, t.pm_deg));
  if (std::abs(m.worst_gm_db - t.gm_db) < 0.1)
    v.push_back(fmt::format("GM {:.2f} dB at its target {:g}", m.worst_gm_db, t.gm_db));
  if (std::abs(m.worst_ms - t.ms) < 0.02) v.push_back(fmt::format("M_s {:.3f} at its target {:g}", m.worst_ms, t.ms));
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// The tuned gains' verdict, and when the spec fails with the margins binding, one line on why and what meets it.
static std::string tune_verdict_text(const TuneJobResult& run) {
  std::string out;
  const VerdictResult& v = *run.verdict;
  out += fmt::format("\nVerdict of the tuned gains (as `certify --simulate` on the gains file):\n");
  const std::vector<std::string> lines = verdict_lines(v);
  for (std::size_t i = 0; i + 1 < lines.size(); ++i) out += fmt::format("  {}\n", lines[i]);
  out += fmt::format("{}\n", lines.back());
  const auto& m = run.summary.margins;
  const std::string binding = m ? binding_margins(*m) : "";
  if (v.verdict.spec.status != PartStatus::fails || binding.empty()) return out;
  const auto& ff = v.spec.with_feedforward;
  out += fmt::format("The spec fails where the margins bind ({}): more feedback gain would break them{}\n", binding,
             ff ? fmt::format("; the same gains with inverse-dynamics feedforward {} it (lowest rho {:+.4f} over "
                              "the same search): tune --feedforward inverse_dynamics",
                              ff->worst.rho >= 0 ? "meet" : "still miss", ff->worst.rho)
                : std::string("; feedforward or looser margin targets may meet it"));
  return out;
}

/// The text result of tune on standard output: bounds, evaluations, tables, the tuned gains and their
/// certificate (everything but the lines about the files written).
std::string tune_result_text(const TuneJobResult& run, const std::vector<FalsifyRound>& rounds) {
  std::string out;
  const TuneSummary& s = run.summary;
  out += fmt::format(
      "Bounds: beta_2 {:.4g} kg m^2, K_c {:.4g} kg m^2/rad, K_G {:.4g} N m, V_m {:.4g} rad/s, mu {:.4g} N m s/rad "
      "({}); l_d {:.4g} N m ({})\n",
      run.bounds.beta_2.value, run.bounds.K_c.value, run.bounds.K_G.value, run.bounds.V_m.value, run.bounds.mu.value,
      run.bounds.mu.source, s.best_result.l_d_used, s.l_d_source);
  out += fmt::format("{} evaluations{} in {:.2f} s ({:.0f} per s), termination: {}\n", s.evaluations,
             run.cfg.margins ? fmt::format(" ({} not simulated: margins failed by far)", s.skipped) : "", s.wall_s,
             s.wall_s > 0 ? s.evaluations / s.wall_s : 0.0, to_string(s.termination));
  out += fmt::format("  {}\n", s.message);
  // Tables from the report module: a --report shows the same cells (one builder for both).
  if (!rounds.empty()) out += fmt::format("\n{}", falsify_rounds_table(rounds).to_text());
  out += fmt::format("\n{}", tune_scenario_table(s).to_text());
  if (run.start_verdict && run.verdict)
    out += fmt::format("  start ({}: {}); tuned: {}\n", run.cfg.start_source, run.start_verdict->verdict.short_text(),
               run.verdict->verdict.short_text());
  if (run.cfg.feedforward.kind != FeedforwardKind::none)
    out += fmt::format("\nFeedforward under the tuned feedback: {}\n", run.cfg.feedforward.describe());
  out += fmt::format("\nTuned gains (SI, joint side):");
  for (int i = 0; i <= kPhiIndex; ++i)
    out += fmt::format("{}{} {:.5g}", i % 6 == 0 ? "\n  " : ", ", tunable_name(i), gain_value(s.best, i));
  out += fmt::format(" ({})", s.best.switching == Switching::sat ? "sat(s/phi)" : "sgn(s): phi unused");
  out += fmt::format("\n\nCertificate of the result (certify's own code, l_d {:.4g} N m {}):\n", s.best_result.l_d_used,
             s.l_d_source);
  out += fmt::format("{}", certificate_lines_table(run.certificate).to_text());
  out += fmt::format(
      "  Assumption 1 (max ||qdot|| {:.4g} <= V_m {:.4g} rad/s): {}; Assumption 2 (max ||d|| {:.4g} <= l_d {:.4g} N "
      "m): {}\n",
      run.evidence.max_qdot_norm, run.bounds.V_m.value, run.evidence.assumption_1 ? "holds" : "FAILS",
      run.evidence.max_d_norm, run.bounds.l_d->value, run.evidence.assumption_2.value_or(false) ? "holds" : "FAILS");
  if (s.margins) out += fmt::format("  Margins (sampled loop, T {:.3g} ms): {}\n", 1e3 * s.margins->loop.period,
                            margins_line(*s.margins, run.cfg.margins.has_value()));
  if (run.verdict) out += tune_verdict_text(run);
  return out;
}

}  // namespace deltatune::report
