#include <fmt/format.h>

#include <deltatune/report/falsify_report.hpp>
#include <deltatune/report/falsify_text.hpp>

namespace deltatune::report {

std::string falsify_set_text(const FalsifyTarget& t) {
  std::string s = fmt::format("Uncertainty set ({} dimensions, over the problem's plant):\n", t.set.dims.size());
  for (const UncertainDimension& d : t.set.dims) {
    if (d.param == UncertainParam::disturbance_family) {
      std::string kinds;
      for (double c : d.choices) kinds += (kinds.empty() ? "" : ", ") + dimension_value(d, c).substr(d.name.size() + 1);
      s += fmt::format("  {:<34} one of {{{}}}\n", d.name, kinds);
    } else if (!d.choices.empty()) {
      std::string vals;
      for (double c : d.choices) vals += fmt::format("{}{:.0f}", vals.empty() ? "" : ", ", c);
      s += fmt::format("  {:<34} one of {{{}}} {}\n", d.name, vals, d.unit);
    } else if (d.is_integer()) {
      s += fmt::format("  {:<34} {:.0f} .. {:.0f} {}\n", d.name, d.lo, d.hi, d.unit);
    } else {
      s += fmt::format("  {:<34} [{:.6g}, {:.6g}] {}\n", d.name, d.lo, d.hi, d.unit);
    }
  }
  const Spec& sp = t.spec;
  std::string clauses;
  auto add = [&](const std::string& c) { clauses += (clauses.empty() ? "" : "; ") + c; };
  if (sp.max_error) add(fmt::format("max_error {:.4g} mm after {:.4g} s", 1e3 * *sp.max_error, sp.settle_time));
  if (sp.rmse) add(fmt::format("rmse {:.4g} mm", 1e3 * *sp.rmse));
  if (sp.max_saturated_fraction) add(fmt::format("max_saturated_fraction {:.4g}", *sp.max_saturated_fraction));
  if (sp.l_d) add(fmt::format("assumption_2 ||d|| <= {:.4g} N m ({})", *sp.l_d, sp.l_d_source));
  s += fmt::format("Spec: {}; every run must complete\n", clauses);
  return s;
}

std::string falsify_result_text(const FalsifyTarget& t, const FalsifyJobResult& j, const std::string& out,
                                std::uint64_t seed, std::uint64_t mc_seed) {
  const FalsifyResult& r = j.result;
  std::string s =
      fmt::format("\n{} evaluations in {:.2f} s ({:.0f} per s), termination {}: {}\n", r.evaluations, r.wall_s,
                  r.wall_s > 0 ? r.evaluations / r.wall_s : 0.0, to_string(r.termination), r.message);
  s += fmt::format("Worst case:\n  {}\n", point_text(t.set, r.worst.values, "\n  "));
  s += fmt::format("  run {}{}\n", to_string(r.worst.run.status),
                   r.worst.run.message.empty() ? "" : ": " + r.worst.run.message);
  s += falsify_clause_table(r.worst.clauses).to_text();
  if (j.baseline)
    s += fmt::format("Random baseline (same budget and seed): lowest rho {:+.4f} ({}); optimiser {:+.4f}\n",
                     j.baseline->worst.rho, j.baseline->worst.binding, r.worst.rho);
  if (const auto& m = j.samples)
    s += fmt::format(
        "Sampled plants (monte_carlo: {} of them, seed {}): {} meet the spec: {:.2f} %, 95 % Wilson "
        "interval [{:.2f}, {:.2f}] %\n",
        m->runs.size(), mc_seed, m->meeting, 100.0 * m->fraction, 100.0 * m->ci_lo, 100.0 * m->ci_hi);
  if (r.counterexample())
    s += fmt::format("\nCOUNTEREXAMPLE: rho {:+.4f} < 0, clause {} violated{}\n", r.worst.rho, r.worst.binding,
                     out.empty() ? " (--out FILE writes it as a scenario)" : "");
  else
    s += fmt::format("\nNo counterexample in {} evaluations: lowest rho {:+.4f} ({}). A finite search, not a proof.\n",
                     r.evaluations, r.worst.rho, r.worst.binding);
  if (!out.empty()) s += fmt::format("Wrote {} (the worst case as a scenario, seed {})\n", out, seed);
  return s;
}

}  // namespace deltatune::report
