#include <deltatune/report/falsify_report.hpp>
#include <deltatune/report/reports.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <stdexcept>

namespace deltatune::report {

namespace {

constexpr const char* kOptimiserColor = "#1f77b4";
constexpr const char* kRandomColor = "#ff7f0e";
constexpr const char* kNominalColor = "#2ca02c";
constexpr const char* kWorstColor = "#d62728";

Series curve(std::string title, const char* color, int x, int y, SeriesStyle style = SeriesStyle::lines) {
  Series s;
  s.title = std::move(title);
  s.color = color;
  s.x = x;
  s.y = y;
  s.style = style;
  return s;
}

// The lowest rho so far per evaluation, for the optimiser and (when given) the baseline.
Figure rho_figure(const FalsifyResult& r, const FalsifyResult* base) {
  Figure f;
  f.name = "falsify_rho";
  f.title = "Robustness found against evaluations";
  f.caption = fmt::format(
      "The lowest robustness rho = min over clauses of (bound - value) / bound after each evaluation: below 0 the "
      "specification is violated. {}",
      base ? "Optimiser and uniform random sampling at the same budget and seed." : "");
  const std::vector<double> a = r.worst_so_far();
  const std::vector<double> b = base ? base->worst_so_far() : std::vector<double>{};
  f.data.add_column("evaluation");
  const int ca = f.data.add_column(fmt::format("{}_rho", to_string(r.method)));
  const int cb = base ? f.data.add_column("random_rho") : -1;
  const std::size_t n = std::max(a.size(), b.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<double> row{static_cast<double>(i + 1), i < a.size() ? a[i] : nan};
    if (base) row.push_back(i < b.size() ? b[i] : nan);
    f.data.rows.push_back(row);
  }
  Panel p;
  p.xlabel = "evaluations";
  p.ylabel = "lowest rho so far [-]";
  p.series.push_back(curve(r.method == FalsifyMethod::optimiser ? "optimiser (NLopt)" : "random", kOptimiserColor, 0,
                           ca, SeriesStyle::steps));
  if (base) p.series.push_back(curve("random baseline", kRandomColor, 0, cb, SeriesStyle::steps));
  RefLine zero;
  zero.title = "rho = 0 (violation below)";
  zero.value = 0.0;
  p.lines.push_back(zero);
  f.panels.push_back(p);
  f.height_px = 420;
  return f;
}

// ||x - x_d|| of the nominal run and the worst case [mm].
Figure error_figure(const FalsifyReportInput& in) {
  const Trace& a = *in.nominal.trace;
  const Trace& b = *in.worst.trace;
  const std::size_t n = std::max(a.t.size(), b.t.size());
  const int k = auto_stride(n);
  Figure f;
  f.name = "falsify_error";
  f.title = "Tracking error, nominal and worst case";
  f.caption = "Norm of the end-effector tracking error along the run on the problem's first scenario and on the worst "
              "case found (a run that stopped early ends where it stopped).";
  f.data.add_column("t_s");
  f.data.add_column(in.nominal_name + "_e_mm");
  f.data.add_column("worst_e_mm");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t j = 0; j < n; j += static_cast<std::size_t>(k)) {
    const double t = j < a.t.size() ? a.t[j] : b.t[j];
    f.data.rows.push_back({t, j < a.t.size() ? 1e3 * (a.x[j] - a.x_d[j]).norm() : nan,
                           j < b.t.size() ? 1e3 * (b.x[j] - b.x_d[j]).norm() : nan});
  }
  Panel p;
  p.xlabel = "t [s]";
  p.ylabel = "||x - x_d|| [mm]";
  p.series.push_back(curve(in.nominal_name, kNominalColor, 0, 1));
  p.series.push_back(curve("worst case", kWorstColor, 0, 2));
  const Spec& spec = in.target->spec;
  if (spec.max_error) {
    RefLine l;
    l.title = fmt::format("max_error {:.4g} mm", 1e3 * *spec.max_error);
    l.value = 1e3 * *spec.max_error;
    l.color = "#7f7f7f";
    p.lines.push_back(l);
    if (spec.settle_time > 0) {
      RefLine s;
      s.title = fmt::format("settle_time {:.4g} s", spec.settle_time);
      s.value = spec.settle_time;
      s.vertical = true;
      s.dash = 2;
      p.lines.push_back(s);
    }
  }
  // The y range holds the data and the bound with headroom, so the bound line never sits on the frame.
  double top = 0;
  for (const auto& row : f.data.rows)
    for (std::size_t c = 1; c < row.size(); ++c)
      if (std::isfinite(row[c])) top = std::max(top, row[c]);
  for (const RefLine& l : p.lines)
    if (!l.vertical) top = std::max(top, l.value);
  if (top > 0) {
    p.y_min = 0;
    p.y_max = 1.12 * top;
  }
  p.key = "outside right top";
  f.panels.push_back(p);
  f.height_px = 420;
  return f;
}

Figure torque_figure(const FalsifyReportInput& in) {
  const Trace& b = *in.worst.trace;
  const int k = auto_stride(b.t.size());
  Figure f;
  f.name = "falsify_torque";
  f.title = "Joint torques of the worst case";
  f.caption = "Applied joint torques (after saturation) on the worst case, with the plant's torque limit.";
  f.data.add_column("t_s");
  for (int i = 1; i <= 3; ++i) f.data.add_column(fmt::format("tau{}_Nm", i));
  for (std::size_t j = 0; j < b.t.size(); j += static_cast<std::size_t>(k))
    f.data.rows.push_back({b.t[j], b.tau[j][0], b.tau[j][1], b.tau[j][2]});
  Panel p;
  p.xlabel = "t [s]";
  p.ylabel = "tau [N m]";
  const char* colors[3] = {"#1f77b4", "#ff7f0e", "#2ca02c"};
  for (int i = 0; i < 3; ++i) p.series.push_back(curve(fmt::format("tau_{}", i + 1), colors[i], 0, i + 1));
  const double lim = in.result->worst.plant.loop.torque_limit;
  for (double s : {lim, -lim}) {
    RefLine l;
    l.title = s > 0 ? fmt::format("torque limit +-{:.4g} N m", lim) : "";
    l.value = s;
    l.color = "#d62728";
    p.lines.push_back(l);
  }
  if (std::isfinite(lim) && lim > 0) {
    p.y_min = -1.12 * lim;
    p.y_max = 1.12 * lim;
  }
  p.key = "outside right top";
  f.panels.push_back(p);
  f.height_px = 420;
  return f;
}

TextTable clause_table(const std::vector<ClauseValue>& clauses) {
  TextTable t;
  t.name = "falsify_clauses";
  t.caption = "The worst case's clauses: rho = (bound - value) / bound, violated below 0.";
  t.columns = {{"clause", 26, true, "  "},          {"value", 12, false, " ", "value"},
               {"bound", 12, false, " ", "bound"},         {"unit", 6, true},
               {"rho", 9, false, " ", "rho"},              {"", 10, true, " ", "verdict"}};
  for (const ClauseValue& c : clauses) {
    const bool length = c.unit == "m";  // tracking errors in mm, as every console table prints them
    const double scale = length ? 1e3 : 1.0;
    t.rows.push_back({c.name, fmt::format("{:.5g}", scale * c.value), fmt::format("{:.5g}", scale * c.bound),
                      length ? "mm" : c.unit, fmt::format("{:+.4f}", c.rho), c.rho < 0 ? "VIOLATED" : "holds"});
  }
  return t;
}

}  // namespace

TextTable falsify_clause_table(const std::vector<ClauseValue>& clauses) { return clause_table(clauses); }

Document falsify_report(const FalsifyReportInput& in) {
  if (!in.target || !in.result) throw std::invalid_argument("falsify report: no result");
  if (!in.nominal.trace || !in.worst.trace) throw std::invalid_argument("falsify report: the runs have no trace");
  const FalsifyResult& r = *in.result;
  Document d;
  d.title = fmt::format("deltatune falsify: {}", in.target->setup->problem.name);
  d.command = in.command_line;
  Section& s = d.add_section("Verdict");
  s.paragraph(
      r.counterexample()
          ? fmt::format("COUNTEREXAMPLE: the gains {} violate the specification on a plant of the uncertainty set "
                        "(rho {:+.4f}, clause {}), found in {} evaluations (seed {}).",
                        in.gains_path, r.worst.rho, r.worst.binding, r.evaluations, r.seed)
          : fmt::format("No counterexample in {} evaluations (seed {}): the lowest robustness found is {:+.4f} "
                        "({}). This is the outcome of a finite search, not a proof.",
                        r.evaluations, r.seed, r.worst.rho, r.worst.binding));
  s.table(clause_table(r.worst.clauses));
  Section& w = d.add_section("Worst case");
  std::vector<std::string> items;
  for (std::size_t i = 0; i < in.target->set.dims.size(); ++i) {
    const UncertainDimension& dim = in.target->set.dims[i];
    if (!in.target->set.acts(i, r.worst.values)) continue;
    // The value as the console writes it (dimension_value: "disturbance.family step", "payload 0.0834 kg").
    std::string range;
    if (dim.choices.empty()) {
      range = fmt::format("[{:.6g}, {:.6g}]", dim.lo, dim.hi);
    } else {
      for (double c : dim.choices) {
        const std::string v = dimension_value(dim, c);
        range += (range.empty() ? "one of {" : ", ") + v.substr(std::min(v.size(), dim.name.size() + 1));
      }
      range += "}";
    }
    items.push_back(fmt::format("{} (range {})", dimension_value(dim, r.worst.values[i]), range));
  }
  w.list(items);
  w.paragraph(fmt::format("Run status on the worst case: {}{}.", to_string(in.worst.status),
                          in.worst.message.empty() ? "" : " (" + in.worst.message + ")"));
  if (!in.worst_file.empty())
    w.paragraph(fmt::format("Written as a scenario to paste into the problem's `scenarios:` list: {}.", in.worst_file));
  w.figure(error_figure(in));
  w.figure(torque_figure(in));
  Section& sr = d.add_section("Search");
  sr.paragraph(fmt::format("Method {}, {} evaluations in {:.2f} s on {} thread(s), termination {}: {}.",
                           to_string(r.method), r.evaluations, r.wall_s, r.threads, to_string(r.termination),
                           r.message));
  if (in.baseline)
    sr.paragraph(
        fmt::format("Random baseline at the same budget and seed: lowest rho {:+.4f} ({}) in {} evaluations; the "
                    "optimiser's is {:+.4f}.",
                    in.baseline->worst.rho, in.baseline->worst.binding, in.baseline->evaluations, r.worst.rho));
  sr.figure(rho_figure(r, in.baseline));
  return d;
}

}  // namespace deltatune::report
