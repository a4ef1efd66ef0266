#include <deltatune/report/compare_text.hpp>

#include <deltatune/base/escape.hpp>
#include <deltatune/report/tables.hpp>

#include <fmt/format.h>

#include <algorithm>

namespace deltatune::report {

namespace {

// "; paper (SOURCE): +16.5% and +32.9%" from the problem's paper_results, or "" when it has no NPD, PD-SMC and
// NPD-SMC entries.
std::string paper_improvements(const Problem& pb) {
  if (!pb.paper_results) return "";
  const PaperResult* npd = pb.paper_results->find(ControllerType::npd);
  const PaperResult* pdsmc = pb.paper_results->find(ControllerType::pdsmc);
  const PaperResult* npdsmc = pb.paper_results->find(ControllerType::npdsmc);
  if (!npd || !pdsmc || !npdsmc) return "";
  return fmt::format("; paper ({}): {:+.1f}% and {:+.1f}%", pb.paper_results->source,
                     improvement_percent(npdsmc->rmse, npd->rmse), improvement_percent(npdsmc->rmse, pdsmc->rmse));
}

// The width that aligns the run labels whatever their lengths (at least 8).
std::size_t label_width(const std::vector<ControllerRun>& runs) {
  std::size_t width = 8;
  for (const auto& r : runs) width = std::max(width, r.label.size());
  return width;
}

}  // namespace

std::string compare_result_line(const CompareResult& cr, const Problem& pb) {
  if (!cr.all_finished) return "At least one run did not finish, so no improvement percentages are given.";
  if (cr.paper_laws)
    return fmt::format("NPD-SMC changes RMSE by {:+.1f}% vs NPD and {:+.1f}% vs PD-SMC (positive = NPD-SMC better{})",
                       cr.improvement_vs_npd, cr.improvement_vs_pdsmc, paper_improvements(pb));
  if (cr.runs.size() < 2) return "";
  std::string l;
  for (std::size_t i = 1; i < cr.runs.size(); ++i)
    l += fmt::format("{}{} changes RMSE by {:+.1f}%", l.empty() ? "" : "; ", cr.runs[i].label,
                     cr.improvement_vs_first[i]);
  return l + fmt::format(" vs {} (positive = lower RMSE)", cr.runs[0].label);
}

std::string compare_text(const CompareResult& cr, const std::vector<VerdictResult>& verdicts,
                         const ProblemSetup& setup, const std::string& problem_file) {
  const Problem& pb = setup.problem;
  const Trajectory& traj = setup.trajectory;
  std::string t = fmt::format("Tracking performance, problem {} ({}), scenario {}\n", pb.name, problem_file,
                              cr.scenario);
  t += fmt::format("Trajectory {:.3f} s, path {:.3f} m, peak speed {:.2f} m/s, a_max {:.4g} m/s^2; control {:.4g} ms, "
                   "{} x {}\n",
                   traj.duration(), traj.path_length(), traj.peak_speed(), pb.trajectory.a_max, pb.period() * 1e3,
                   to_string(pb.sim.integrator), pb.sim.substeps);
  const std::size_t width = label_width(cr.runs);
  for (const auto& r : cr.runs)
    t += fmt::format("  {:<{}} gains {}; feedforward: {}\n", r.label, width, r.gains_path,
                     feedforward_line(r.feedforward));
  t += metrics_table(cr.runs).to_text();
  if (const std::string line = compare_result_line(cr, pb); !line.empty()) t += line + "\n";
  for (std::size_t i = 0; i < cr.runs.size() && i < verdicts.size(); ++i)
    t += fmt::format("  {:<{}} verdict: {}\n", cr.runs[i].label, width, printable_label(verdict_line(verdicts[i])));
  return t;
}

std::string compare_tuned_result_line(const CompareTunedResult& ct) {
  return fmt::format("NPD-SMC changes RMSE by {:+.1f}% vs NPD and {:+.1f}% vs PD-SMC (positive = NPD-SMC better)",
                     ct.improvement_vs_npd, ct.improvement_vs_pdsmc);
}

std::string compare_tuned_text(const CompareTunedResult& ct, const ProblemSetup& setup, const std::string& problem_file,
                               const std::string& config, std::uint64_t seed) {
  std::string t = fmt::format("Tracking performance with TUNED gains, problem {} ({}), scenario {}\n",
                              setup.problem.name, problem_file, ct.scenario);
  t += fmt::format(
      "Each law tuned by `tune` with config {}, the same budget and seed {}, constraints as its structure allows:\n",
      config, seed);
  t += "NPD-SMC (15)-(17); PD-SMC (15)-(17) with K_p = K_p0, K_d = K_d0; NPD (16)-(17) only (it has no H for (15)).\n";
  for (std::size_t i = 0; i < ct.runs.size(); ++i)
    t += fmt::format("  {:<8} {} evaluations, {}, tuned over all {} scenarios (mean cost {:.4f} mm)\n",
                     ct.runs[i].label, ct.tunes[i].summary.evaluations,
                     ct.tunes[i].summary.feasible ? "feasible" : "NO feasible set found",
                     setup.problem.scenarios.size(), 1e3 * ct.tunes[i].summary.best_result.cost);
  t += metrics_table(ct.runs).to_text();
  return t + compare_tuned_result_line(ct) + "\n";
}

std::string readings_text(const ReadingsResult& rr, const ProblemSetup& setup, const std::string& problem_file) {
  const Problem& pb = setup.problem;
  const Scenario& sc = pb.scenario(rr.scenario);
  std::string t = fmt::format(
      "Readings of the paper's gains, problem {} ({}), scenario {} (delay {} control periods, "
      "{})\n",
      pb.name, problem_file, sc.name, sc.plant.loop.delay_steps, to_string(sc.plant.loop.delay_kind));
  for (const ReadingRow& row : rr.rows) t += fmt::format("  {:<46} {}\n", row.name, row.files);
  t += fmt::format("  {:<46} {}\n", "paper",
                   pb.paper_results ? pb.paper_results->source : std::string("- (the problem has no paper_results:)"));
  t += fmt::format("{:<46} {:>27}  {:>27}\n", "", "RMSE [mm]", "chattering [N m]");
  t += fmt::format("{:<46} {:>9}{:>9}{:>9}  {:>9}{:>9}{:>9}  {}\n", "reading", "NPD", "PD-SMC", "NPD-SMC", "NPD",
                   "PD-SMC", "NPD-SMC", "ranking (lowest RMSE first)");
  for (const ReadingRow& row : rr.rows) {
    std::string line = fmt::format("{:<46} ", row.name);
    for (const auto& run : row.runs)
      line += fmt::format("{:>9}", fmt::format("{:.3f}{}", run.result.metrics.rmse * 1e3,
                                               run.result.status == SimStatus::ok ? "" : "*"));
    line += "  ";
    for (const auto& run : row.runs) line += fmt::format("{:>9.3f}", run.result.metrics.chattering);
    t += line + "  " + row.ranking.value_or("-") + "\n";
  }
  std::string pl = fmt::format("{:<46} ", "paper, measured");
  for (const PaperResult* r : rr.paper)
    pl += fmt::format("{:>9}", r ? fmt::format("{:.3f}", r->rmse * 1e3) : std::string("-"));
  t += pl + fmt::format("  {:>9}{:>9}{:>9}  {}\n", "-", "-", "-", rr.paper_ranking.value_or("-"));
  if (rr.any_unfinished)
    t += "* the run did not finish (diverged or left the model); its RMSE is up to the end of the run\n";
  return t + "Chattering index: mean |delta tau| per control step. The paper does not report one.\n";
}

}  // namespace deltatune::report
