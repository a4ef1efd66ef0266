// The report of `tune` (reports.hpp): built from the tune job's result, simulating nothing.
#include <deltatune/report/reports.hpp>

#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/tables.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "report_detail.hpp"

namespace deltatune::report {

namespace {

// "Tuning run": the run's numbers, the bounds, the margins of the result with its Nyquist curve and delay sweep.
void add_run_section(Document& doc, const TuneReportInput& in, const std::string& law) {
  const ProblemSetup& setup = *in.setup;
  const TuneConfig& cfg = *in.config;
  const TuneSummary& s = *in.summary;
  Section& run = doc.add_section("Tuning run");
  run.list(
      {fmt::format("Problem {} ({}), controller {}, config {}", setup.problem.name, setup.problem.path, law,
                   in.config_path),
       fmt::format("Seed {}, {} thread(s), {} evaluations in {:.2f} s, termination: {}", s.seed, s.threads,
                   s.evaluations, s.wall_s, to_string(s.termination)),
       s.message,
       fmt::format(
           "Bounds: beta_2 {:.4g} kg m^2, K_c {:.4g} kg m^2/rad, K_G {:.4g} N m, V_m {:.4g} rad/s, mu {:.4g} N m s/rad "
           "({}); l_d {:.4g} N m ({})",
           in.bounds->beta_2.value, in.bounds->K_c.value, in.bounds->K_G.value, in.bounds->V_m.value,
           in.bounds->mu.value, in.bounds->mu.source, s.best_result.l_d_used, s.l_d_source),
       s.feasible ? (in.gains_written.empty() ? std::string("A feasible gain set was found.")
                                              : "Tuned gains written to " + in.gains_written)
                  : "No feasible gain set found; tightest: " + s.tightest});
  if (s.margins) {
    const MarginAnalysis& m = *s.margins;
    run.list(
        {fmt::format(
             "Sampled-data margins of the result (T {:.3g} ms, delay {} periods, J in [{:.4g}, {:.4g}] kg m^2, "
             "worst case over the gain box): PM {:.1f} deg, GM {:.2f} dB, M_s {:.3f}, delay margin {:.2f} periods, "
             "stable at delay {} + {}: {}. Targets PM >= {:.0f} deg, GM >= {:.1f} dB, M_s <= {:.2g}: {}.",
             1e3 * m.loop.period, m.loop.delay_steps, m.J_lo, m.J_hi, m.worst_pm_deg, m.worst_gm_db, m.worst_ms,
             m.worst_delay_margin_periods, m.loop.delay_steps, m.targets.extra_delay,
             m.worst_spectral_radius_extra < 1.0 ? "yes" : "no", m.targets.pm_deg, m.targets.gm_db, m.targets.ms,
             cfg.margins ? (m.holds ? "met" : "missed") : "not enforced (constraints.margins: off)"),
         fmt::format("{} of {} evaluations were not simulated: their margins failed by far.", s.skipped,
                     s.evaluations)});
    if (cfg.feedforward.kind != FeedforwardKind::none)
      run.paragraph(
          "Feedforward under the tuned feedback (every candidate was simulated with it; it does not change the "
          "margins): " +
          cfg.feedforward.describe() + ".");
    run.figure(nyquist_figure(
        m, "tune_nyquist",
        fmt::format("Nyquist curve of the tuned {} loop, least stable case (unstable first, else binding), {}", law,
                    setup.problem.name)));
    // The nonlinear check beside it: the tuned gains with each scenario's delay raised one period at a time.
    if (in.runs->delay_sweep)
      run.figure(delay_sweep_figure(*in.runs->delay_sweep, "tune_delay_sweep",
                                    fmt::format("Delay sweep of the tuned {} gains, {}", law, setup.problem.name),
                                    sweep_colors(setup.problem, *in.runs->delay_sweep)));
  }
}

// "Counterexample-guided rounds" (tune --falsify-rounds).
void add_rounds_section(Document& doc, const TuneReportInput& in) {
  Section& cg = doc.add_section("Counterexample-guided rounds");
  cg.table(falsify_rounds_table(in.rounds));
  std::vector<std::string> points;
  for (const FalsifyRound& r : in.rounds)
    if (r.feasible)
      points.push_back(fmt::format("Round {}: lowest rho {:+.4f} at {}{}", r.round, r.worst_rho, r.point,
                                   r.note.empty() ? "" : ". " + r.note));
  cg.list(points);
}

// "Results": the scenarios before and after, the gains, the certificate and the assumptions.
void add_results_section(Document& doc, const TuneReportInput& in) {
  const TuneConfig& cfg = *in.config;
  const TuneSummary& s = *in.summary;
  Section& res = doc.add_section("Results");
  res.table(tune_scenario_table(s));
  {
    TextTable g;
    g.name = "tune_gains";
    g.caption = "Gains, SI joint side: the start point and the result";
    g.columns = {{"gain", 8, true, ""}, {"start", 12, false, " ", "start_si"}, {"tuned", 12, false, " ", "tuned_si"},
                 {"range", 0, true, "  "}};
    for (int i = 0; i <= kPhiIndex; ++i) {
      std::string range = "fixed";
      for (const FreeGain& fg : cfg.free)
        if (fg.index == i) range = fmt::format("[{:.4g}, {:.4g}] {}", fg.lo, fg.hi, fg.log_scale ? "log" : "linear");
      g.rows.push_back({tunable_name(i), fmt::format("{:.5g}", gain_value(cfg.start, i)),
                        fmt::format("{:.5g}", gain_value(s.best, i)), range});
    }
    res.table(g);
  }
  res.table(certificate_lines_table(*in.certificate));
  if (in.evidence && in.bounds->l_d)
    res.paragraph(fmt::format(
        "Assumption 1 (max ||qdot|| {:.4g} <= V_m {:.4g} rad/s): {}; Assumption 2 (max ||d|| {:.4g} <= l_d {:.4g} N "
        "m): {}",
        in.evidence->max_qdot_norm, in.bounds->V_m.value, in.evidence->assumption_1 ? "holds" : "FAILS",
        in.evidence->max_d_norm, in.bounds->l_d->value, in.evidence->assumption_2.value_or(false) ? "holds" : "FAILS"));
}

// The cost of every evaluation and the best feasible so far.
Figure cost_figure(const TuneSummary& s, const std::string& where, const std::string& law) {
  Figure f;
  f.name = "tune_cost";
  f.title = fmt::format("Tuning cost against evaluations, {}", where);
  f.caption =
      "objective of every evaluation (feasible and infeasible points) and the best feasible cost so far; log scale";
  DataTable& t = f.data;
  t.columns = {"eval", "cost_m", "feasible", "cost_feasible_m", "cost_infeasible_m", "best_feasible_m"};
  double best = kNaN;
  for (const Evaluation& e : s.history) {
    const bool ok = e.feasible && std::isfinite(e.cost);
    if (ok && (!std::isfinite(best) || e.cost < best)) best = e.cost;
    t.rows.push_back(
        {static_cast<double>(e.index), e.cost, e.feasible ? 1.0 : 0.0, ok ? e.cost : kNaN, ok ? kNaN : e.cost, best});
  }
  Panel p;
  p.xlabel = "evaluation [-]";
  p.ylabel = "cost J [m]";
  p.logscale_y = true;
  Series inf = line("infeasible evaluation", "#bbbbbb", 0, 4);
  inf.style = SeriesStyle::points;
  Series fe = line("feasible evaluation", "#1f77b4", 0, 3);
  fe.style = SeriesStyle::points;
  Series b = line("best feasible so far", series_color(law), 0, 5, 2.0);
  b.style = SeriesStyle::steps;
  p.series = {inf, fe, b};
  f.panels.push_back(p);
  f.height_px = 440;
  return f;
}

// The scaled margin of every constraint per evaluation.
Figure constraints_figure(const TuneSummary& s, const std::string& where) {
  Figure f;
  f.name = "tune_constraints";
  f.title = fmt::format("Constraint margins against evaluations, {}", where);
  f.caption =
      "scaled margin -c of each constraint (c <= 0 is feasible, so points above the zero line satisfy it); "
      "(15)-(17) are scaled by |lhs| + |rhs|; pm, gm, ms by their targets, stability and extra_delay are "
      "1 - spectral radius (configs/README.md)";
  DataTable& t = f.data;
  t.add_column("eval");
  for (const auto& nme : s.constraint_names) t.add_column("margin_" + nme);
  for (const Evaluation& e : s.history) {
    std::vector<double> row{static_cast<double>(e.index)};
    for (std::size_t i = 0; i < s.constraint_names.size(); ++i)
      row.push_back(i < e.constraints.size() ? -e.constraints[i] : kNaN);
    t.rows.push_back(std::move(row));
  }
  // Three panels of at most a few series each: the theorem's inequalities, the other constraints on the gains, the
  // sampled-data margins. Each constraint keeps one colour.
  static const char* const cc[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
                                   "#17becf", "#bcbd22", "#d62728", "#7f7f7f", "#aec7e8", "#ffbb78"};
  const char* groups[3] = {"theorem (15)-(17)", "gain orderings, saturation, Assumption 1", "sampled-data margins"};
  auto group_of = [](const std::string& nme) {
    if (nme == "c15" || nme == "c16" || nme == "c17") return 0;
    if (nme == "order_p" || nme == "order_d" || nme == "saturation" || nme == "assumption_1") return 1;
    return 2;
  };
  for (int g = 0; g < 3; ++g) {
    Panel p;
    p.title = groups[g];
    p.xlabel = "evaluation [-]";
    p.ylabel = "-c [-] (> 0 holds)";
    p.key = "outside right top";
    for (std::size_t i = 0; i < s.constraint_names.size(); ++i) {
      if (group_of(s.constraint_names[i]) != g) continue;
      Series sr = line(s.constraint_names[i], cc[i % 12], 0, static_cast<int>(i) + 1);
      sr.style = SeriesStyle::points;
      sr.point_size = 0.5;
      p.series.push_back(sr);
    }
    if (p.series.empty()) continue;
    p.lines.push_back(RefLine{"0 (boundary)", "#000000", 0.0, false, 1});
    f.panels.push_back(p);
  }
  f.height_px = 260 + 240 * static_cast<int>(f.panels.size());
  return f;
}

// "Before and after": the tracking error with the start gains and the tuned gains (the job's traced runs).
void add_before_after_section(Document& doc, const TuneReportInput& in, const std::string& law,
                              const std::string& where) {
  const ProblemSetup& setup = *in.setup;
  const TuneConfig& cfg = *in.config;
  Section& ba = doc.add_section("Before and after");
  const SimResult& before = in.runs->before;
  const SimResult& after = in.runs->after;
  std::vector<Curve> curves{{"before (start gains)", kBeforeColor, &*before.trace},
                            {"after (tuned gains)", series_color(law), &*after.trace}};
  std::size_t n = std::max(before.trace->t.size(), after.trace->t.size());
  const int k = in.stride > 0 ? in.stride : auto_stride(n);
  ba.paragraph(
      fmt::format("Scenario {}: tracking error with the start gains ({}, RMSE {:.4f} mm, {}) and the tuned gains (RMSE "
                  "{:.4f} mm, {}). {}",
                  in.runs->scenario, cfg.start_source, 1e3 * before.metrics.rmse, sim_status_text(before),
                  1e3 * after.metrics.rmse, sim_status_text(after), stride_text(k, setup.problem.period())));
  {
    std::vector<std::vector<int>> cols;
    Figure f;
    f.name = "tune_error";
    f.title = fmt::format("Tracking error before and after tuning, {}, scenario {}", where, in.runs->scenario);
    f.caption = "e = x_d - x per axis in mm against time, start gains and tuned gains";
    std::vector<std::pair<std::string, Quantity>> qs;
    for (int a = 0; a < 3; ++a)
      qs.push_back({"e_" + axis_name(a) + "_mm",
                    [a](const Trace& tr, std::size_t i) { return 1e3 * (tr.x_d[i][a] - tr.x[i][a]); }});
    f.data = time_table(curves, qs, k, cols);
    for (int a = 0; a < 3; ++a) {
      Panel p;
      p.title = "axis " + axis_name(a);
      p.xlabel = "t [s]";
      p.ylabel = fmt::format("e_{} [mm]", axis_name(a));
      for (std::size_t c = 0; c < curves.size(); ++c)
        p.series.push_back(line(curves[c].label, curves[c].color, 0, cols[c][a]));
      f.panels.push_back(p);
    }
    ba.figure(f);
  }
}

}  // namespace

Document tune_report(const TuneReportInput& in) {
  if (!in.setup || !in.config || !in.summary || !in.bounds || !in.certificate || !in.runs)
    throw std::invalid_argument("tune_report: setup, config, summary, bounds, certificate and runs are required");
  const std::string law = display_name(in.config->controller);
  const std::string where = fmt::format("{}, {}", in.setup->problem.name, law);
  Document doc;
  doc.title = fmt::format("deltatune tune: {} for {}", law, in.setup->problem.name);
  doc.command = in.command_line;
  add_run_section(doc, in, law);
  if (!in.rounds.empty()) add_rounds_section(doc, in);
  add_results_section(doc, in);
  if (in.verdict) {
    Section& vs = doc.add_section("Verdict");
    if (in.start_verdict)
      vs.paragraph(fmt::format("Start gains ({}): {}; tuned gains: {}.", in.config->start_source,
                               in.start_verdict->verdict.short_text(), in.verdict->verdict.short_text()));
    std::vector<std::string> lines = verdict_lines(*in.verdict);
    vs.paragraph(lines.back());
    lines.pop_back();
    vs.list(lines);
  }
  Section& prog = doc.add_section("Search progress");
  prog.figure(cost_figure(*in.summary, where, law));
  if (!in.summary->constraint_names.empty()) prog.figure(constraints_figure(*in.summary, where));
  add_before_after_section(doc, in, law, where);
  doc.add_section("Files").list(
      {"index.html and report.md: this report (the same content).",
       "tune_scenarios.csv, tune_gains.csv, certificate.csv: the tables above.",
       "tune_cost.csv and tune_constraints.csv: one row per evaluation (the tuning history).",
       "NAME.png, NAME.csv, NAME.gp per figure: the image, its numbers and the gnuplot script that draws it."});
  return doc;
}

}  // namespace deltatune::report
