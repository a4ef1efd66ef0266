// `certify --report`: the certify job's result (theorem/certify.hpp) as a document. Nothing is simulated here: the
// traces are the job's (CertifyOptions::traces).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <functional>
#include <optional>
#include <stdexcept>

#include "report_detail.hpp"

namespace deltatune::report {

namespace {

constexpr double kMinBarPct = 3.0;  ///< the least drawn height of a bar [%]

// Scaled margin (lhs - rhs) / (|lhs| + |rhs|), in [-1, 1]: the same scaling as tune's constraints c15-c17 (with the
// sign flipped), so one bar chart shows (16) at +99 % next to (15) at +20 % without one flattening the other.
Figure margins_bar_figure(const Certificate& cert, const std::string& law, const std::string& problem) {
  Figure f;
  f.name = "certify_margins";
  f.title = fmt::format("Margins of the theorem's inequalities, {} gains, {}", law, problem);
  f.caption =
      "margin lhs - rhs of (15), (16), (17) scaled by |lhs| + |rhs| (as tune's constraints), in percent: above zero "
      "the "
      "inequality holds (green), below it fails (red); grey: (15) without l_d, whose margin is then the l_d budget. "
      "A bar "
      "is drawn at least 3 % tall, so a small failure stays visible (the true value is in scaled_margin_pct and under "
      "each bar)";
  f.data.columns = {"index",         "scaled_margin_pct", "holds_pct", "fails_pct",
                    "unchecked_pct", "margin_si",         "lhs_si",    "rhs_si"};
  Panel p;
  bool any[3] = {false, false, false};
  for (std::size_t i = 0; i < cert.inequalities.size(); ++i) {
    const auto& q = cert.inequalities[i];
    const double den = std::abs(q.lhs) + std::abs(q.rhs);
    const double pct = den > 0 ? 100.0 * q.margin / den : 0.0;
    const int kind = q.holds ? 0 : (q.checkable ? 1 : 2);
    any[kind] = true;
    // The drawn height: at least kMinBarPct, on the side of the verdict (a failing margin of -0.01 % is a red bar).
    const double drawn = (kind == 0 ? 1.0 : -1.0) * std::max(std::abs(pct), kMinBarPct);
    f.data.rows.push_back({static_cast<double>(i + 1), pct, kind == 0 ? drawn : kNaN, kind == 1 ? drawn : kNaN,
                           kind == 2 ? drawn : kNaN, q.margin, q.lhs, q.rhs});
    if (kind != 0)
      p.marks.push_back(
          {static_cast<double>(i + 1), drawn, kind == 1 ? "FAILS" : "?", kind == 1 ? kBoundColor : "#555555"});
    p.xtics.push_back({static_cast<double>(i + 1), fmt::format("({})\n{:+.4g} {}", q.id, q.margin, q.unit)});
  }
  p.ylabel = "(lhs - rhs) / (|lhs| + |rhs|) [%]";
  // An absolute width: a relative one is taken from a series' own point spacing, and a series with one valid point
  // (the one failing inequality) then gets a bar of zero width.
  p.box_width = 0.6;
  p.y_min = -100;
  p.y_max = 100;
  const char* titles[3] = {"holds", "fails", "not checkable (l_d unknown)"};
  const char* colors[3] = {"#2ca02c", kBoundColor, "#999999"};
  for (int kind = 0; kind < 3; ++kind)
    if (any[kind]) {
      Series bar = line(titles[kind], colors[kind], 0, 2 + kind);
      bar.style = SeriesStyle::boxes;
      p.series.push_back(bar);
    }
  RefLine z;
  z.title = "0 (boundary)";
  p.lines.push_back(z);
  p.key = "outside right top";
  p.xlabel = "inequality and its margin lhs - rhs";
  f.panels.push_back(p);
  f.height_px = 460;
  return f;
}

void add_inequalities(Document& doc, const Certificate& cert, const std::string& law, const std::string& problem) {
  Section& iq = doc.add_section("Inequalities (15)-(17)");
  iq.table(certify_inequalities_table(cert));
  iq.table(certify_terms_table(cert));
  std::vector<std::string> fixes;
  for (const auto& q : cert.inequalities)
    if (!q.holds && !q.suggestion.empty()) fixes.push_back(fmt::format("({}) fix: {}", q.id, q.suggestion));
  if (!fixes.empty()) iq.list(fixes);
  iq.figure(margins_bar_figure(cert, law, problem));
}

void add_margins(Document& doc, const Certificate& cert, const std::string& law, const Problem& pb) {
  const std::string& problem = pb.name;
  if (!cert.margins) return;
  const MarginAnalysis& m = *cert.margins;
  Section& ms = doc.add_section("Sampled-data margins");
  ms.paragraph(
      fmt::format("Linearised loop at T = {:.3g} ms, delay {} period(s), J in [{:.4g}, {:.4g}] kg m^2, incremental "
                  "gains k_p in [{:.4g}, "
                  "{:.4g}] N m/rad and k_d in [{:.4g}, {:.4g}] N m s/rad. Worst over the box: GM {:.2f} dB, PM {:.1f} "
                  "deg at {:.4g} rad/s, "
                  "delay margin {:.2f} periods, M_s {:.3f}, disk margin {:.3f}, spectral radius {:.4f} (with {} more "
                  "period(s): {:.4f}). "
                  "Targets PM >= {:.3g} deg, GM >= {:.3g} dB, M_s <= {:.3g}: {}.",
                  1e3 * m.loop.period, m.loop.delay_steps, m.J_lo, m.J_hi, m.kp_lo, m.kp_hi, m.kd_lo, m.kd_hi,
                  m.worst_gm_db, m.worst_pm_deg, m.worst_wc, m.worst_delay_margin_periods, m.worst_ms,
                  m.worst_disk_alpha, m.worst_spectral_radius, m.targets.extra_delay, m.worst_spectral_radius_extra,
                  m.targets.pm_deg, m.targets.gm_db, m.targets.ms, m.holds ? "met" : "missed"));
  if (!m.failures.empty()) ms.list(m.failures);
  ms.figure(
      nyquist_figure(m, "certify_nyquist",
                     fmt::format("Nyquist curve of the least stable loop (unstable first, else binding), {} gains, {}",
                                 law, problem)));
  if (cert.delay_sweep)
    ms.figure(delay_sweep_figure(*cert.delay_sweep, "certify_delay_sweep",
                                 fmt::format("Delay sweep, {} gains, {}", law, problem),
                                 sweep_colors(pb, *cert.delay_sweep)));
}

void add_bounds(Document& doc, const TheoremBounds& b, const Certificate& cert) {
  Section& bs = doc.add_section("Bounds");
  TextTable t;
  t.name = "certify_bounds";
  t.caption = "The theorem's constants over the region, as certify used them";
  t.columns = {{"bound", 0, true, ""},     {"value", 12, false, " ", "value_si"}, {"unit", 0, true, "  "},
               {"source", 0, true, "  "}, {"safety", 0, false, "  ", "safety"},    {"how", 0, true, "  "}};
  for_each_bound(b, [&](const char* n, const BoundEstimate* e) {
    if (e)
      t.rows.push_back({n, g6(e->value), e->unit, e->source, fmt::format("{:.3g}", e->safety), e->method});
    else
      t.rows.push_back({n, "unknown", "N m", "-", "-", kUnknownLdHint});
  });
  t.rows.push_back({"alpha_traj", g6(cert.alpha_traj), "rad/s^2", "estimated", "1",
                    "max ||qddot_d + lambda qdot_d|| over the trajectory"});
  bs.table(t);
}

TextTable evidence_table(const SimulationEvidence& ev) {
  TextTable t;
  t.name = "certify_evidence";
  t.caption = "Assumptions 1 and 2 along every simulated scenario (d(t) from (3) exactly, V from (18))";
  t.columns = {{"scenario", 0, true, ""},
               {"status", 0, true, "  "},
               {"max ||qdot|| [rad/s]", 0, false, " ", "max_qdot_norm_rad_s"},
               {"A1", 0, true, "  "},
               {"max ||d|| [N m]", 0, false, " ", "max_d_norm_Nm"},
               {"A2", 0, true, "  "},
               {"Vdot > 0 [%]", 0, false, " ", "vdot_positive_pct"},
               {"RMSE [mm]", 0, false, " ", "rmse_mm"},
               {"max ||q~||_inf [rad]", 0, false, " ", "max_q_tilde_inf_rad"}};
  for (const auto& e : ev.scenarios)
    if (!e.sampled)  // the sampled (Monte Carlo) plants: the "Sampled plants" section
      t.rows.push_back({e.scenario, to_string(e.status), g6(e.max_qdot_norm), e.assumption_1 ? "ok" : "FAIL",
                        g6(e.max_d_norm), e.assumption_2 ? (*e.assumption_2 ? "ok" : "FAIL") : "?",
                        fmt::format("{:.3g}", 100.0 * e.vdot_positive_fraction), fmt::format("{:.4f}", 1e3 * e.rmse_m),
                        fmt::format("{:.3g}", e.max_q_tilde_inf)});
  return t;
}

// A norm per scenario as window maxima (line) with the window's min-max band: the assumptions are about the
// maximum, and a plotting stride could step over a peak (the joint speed ripples at the control rate under sgn).
Figure norm_figure(const std::vector<Curve>& curves, int w, const std::string& name, const std::string& title,
                   const std::string& caption, const std::string& col, const std::string& ylabel, const Quantity& get,
                   const std::optional<RefLine>& bound) {
  std::vector<std::vector<int>> cols;
  Figure f;
  f.name = name;
  f.title = title;
  f.caption = caption;
  f.data = window_table(curves, {{col, get}}, w, cols);
  Panel p;
  p.xlabel = "t [s]";
  p.ylabel = ylabel;
  p.key = "outside right top";
  for (std::size_t c = 0; c < curves.size(); ++c) {
    Series band = line("", curves[c].color, 0, cols[c][0] + 1);
    band.style = SeriesStyle::band;
    band.y2 = cols[c][0] + 2;
    p.series.push_back(band);
  }
  for (std::size_t c = 0; c < curves.size(); ++c)
    p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][0] + 2, 1.3));
  if (bound) p.lines.push_back(*bound);
  f.panels.push_back(p);
  f.height_px = 440;
  return f;
}

std::optional<RefLine> bound_line(const char* symbol, const std::optional<BoundEstimate>& e, const char* unit) {
  if (!e) return std::nullopt;
  RefLine l;
  l.title = fmt::format("{} = {:.4g} {}", symbol, e->value, unit);
  l.color = kBoundColor;
  l.value = e->value;
  return l;
}

void add_evidence(Document& doc, const CertifyResult& r, const ProblemSetup& setup, const std::string& law) {
  if (!r.certificate.assumptions) return;
  const TheoremBounds& b = r.bounds;
  const std::string& pb = setup.problem.name;
  Section& es = doc.add_section("Simulation evidence");
  es.table(evidence_table(*r.certificate.assumptions));
  // The traces behind the evidence: the job's traced runs of the named scenarios.
  std::vector<Curve> curves;
  std::size_t n = 0;
  std::vector<std::string> names;
  for (const auto& t : r.traces) names.push_back(t.scenario);
  const std::vector<std::string> colors = scenario_colors(setup.problem, names);
  for (std::size_t i = 0; i < r.traces.size(); ++i) {
    curves.push_back({r.traces[i].scenario, colors[i], &r.traces[i].trace});
    n = std::max(n, r.traces[i].trace.t.size());
  }
  const double period = setup.problem.period();
  const int w = envelope_window(n, period);
  es.paragraph(fmt::format(
      "Assumption 1 asks ||qdot(t)|| <= V_m = {} rad/s along the motion and Assumption 2 ||d(t)|| <= l_d{}. "
      "Both are shown as the maximum over consecutive {:.4g} ms windows (line, so no peak is skipped) with the "
      "window's min-max band.",
      g6(b.V_m.value), b.l_d ? " = " + g6(b.l_d->value) + " N m" : std::string(" (l_d unknown)"), w * period * 1e3));
  es.figure(norm_figure(
      curves, w, "certify_qdot", fmt::format("Assumption 1: ||qdot(t)|| against V_m, {} gains, {}", law, pb),
      "joint speed norm per scenario (window max and min-max band) and the bound V_m", "qdot_norm_radps",
      "||qdot|| [rad/s]", [](const Trace& tr, std::size_t i) { return tr.qdot[i].norm(); },
      bound_line("V_m", b.V_m, "rad/s")));
  es.figure(norm_figure(
      curves, w, "certify_d", fmt::format("Assumption 2: ||d(t)|| against l_d, {} gains, {}", law, pb),
      b.l_d ? "lumped disturbance norm per scenario (window max and min-max band) and the bound l_d"
            : "lumped disturbance norm per scenario (window max and min-max band); l_d is unknown, so no bound "
              "is drawn",
      "d_norm_Nm", "||d|| [N m]", [](const Trace& tr, std::size_t i) { return tr.d[i].norm(); },
      bound_line("l_d", b.l_d, "N m")));
}

void add_samples(Document& doc, const CertifyResult& r, const ProblemSetup& setup, const std::string& law) {
  if (!r.samples || r.samples->runs.empty()) return;
  const SampleStatistics& st = *r.samples;
  Section& ms = doc.add_section("Sampled plants (Monte Carlo)");
  ms.paragraph(
      fmt::format("{} of {} sampled plants ({}) {}: {:.2f} %, {:.0f} % Wilson interval [{:.2f}, {:.2f}] % (problem's "
                  "monte_carlo: count {}, seed {}).",
                  st.meeting, st.runs.size(), st.has_spec ? "simulated once each" : "no spec: counting finished runs",
                  st.has_spec ? "meet the problem's spec" : "finish", 100.0 * st.fraction, 100.0 * st.confidence,
                  100.0 * st.ci_lo, 100.0 * st.ci_hi, setup.problem.monte_carlo.count, setup.problem.monte_carlo.seed));
  ms.figure(sampled_cdf_figure(st, setup.problem.spec, "certify_sampled_cdf",
                               fmt::format("RMSE and peak torque over {} sampled plants, {} gains, {}", st.runs.size(),
                                           law, setup.problem.name)));
}

}  // namespace

Document certify_report(const CertifyReportInput& in) {
  if (!in.setup || !in.result) throw std::invalid_argument("certify_report: setup and result are required");
  const ProblemSetup& setup = *in.setup;
  const CertifyResult& r = *in.result;
  const Certificate& cert = r.certificate;
  const std::string law = display_name(r.controller);

  Document doc;
  doc.title = fmt::format("deltatune certify: {} gains {} for {}", law, in.gains_path, setup.problem.name);
  doc.command = in.command_line;
  Section& v = doc.add_section("Verdict");
  if (in.verdict) {
    std::vector<std::string> lines = verdict_lines(*in.verdict);
    v.paragraph(lines.back());
    lines.pop_back();
    v.list(lines);
  } else {
    v.paragraph(r.verdict.empty() ? std::string(r.holds ? "CERTIFIED" : "NOT CERTIFIED") : r.verdict);
  }
  if (!r.notes.empty()) v.list(r.notes);
  add_inequalities(doc, cert, law, setup.problem.name);
  add_margins(doc, cert, law, setup.problem);
  add_bounds(doc, r.bounds, cert);
  add_evidence(doc, r, setup, law);
  add_samples(doc, r, setup, law);
  doc.add_section("Files").list(
      {"index.html and report.md: this report (the same content).",
       "certify_inequalities.csv, certify_terms.csv, certify_bounds.csv (and certify_evidence.csv with --simulate): "
       "the tables.",
       "NAME.png, NAME.csv, NAME.gp per figure: the image, its numbers and the gnuplot script that draws it."});
  return doc;
}

}  // namespace deltatune::report
