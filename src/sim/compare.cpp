#include <deltatune/sim/compare.hpp>

#include <deltatune/base/check.hpp>

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>

namespace deltatune {

bool CompareOptions::IsValid(std::string* why) const {
  if (sets.empty()) {
    if (why) *why = "CompareOptions::sets: expected at least one law with its gains";
    return false;
  }
  if (!labels.empty() && labels.size() != sets.size()) {
    if (why)
      *why = fmt::format("CompareOptions::labels: {} labels for {} sets, expected one per set", labels.size(),
                         sets.size());
    return false;
  }
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i].empty()) {
      if (why) *why = fmt::format("CompareOptions::labels[{}]: empty, expected a name", i);
      return false;
    }
    for (std::size_t k = 0; k < i; ++k)
      if (labels[k] == labels[i]) {
        if (why) *why = fmt::format("CompareOptions::labels: '{}' twice, expected distinct labels", labels[i]);
        return false;
      }
  }
  return true;
}

std::vector<std::string> gains_labels(const std::vector<std::pair<ControllerType, GainsFile>>& sets) {
  std::vector<std::string> out;
  for (const auto& [type, gf] : sets) {
    int same_law = 0;
    for (const auto& other : sets) same_law += other.first == type ? 1 : 0;
    std::string l = same_law == 1 ? display_name(type) : std::filesystem::path(gf.path).stem().string();
    if (l.empty()) l = display_name(type);
    const std::string base = l;
    for (int k = 2; std::find(out.begin(), out.end(), l) != out.end(); ++k) l = fmt::format("{} ({})", base, k);
    out.push_back(l);
  }
  return out;
}

CompareResult run_compare(const ProblemSetup& setup, const CompareOptions& options) {
  std::string why;
  DELTATUNE_DEMAND(options.IsValid(&why), why.c_str());
  const Scenario& sc =
      options.scenario.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(options.scenario);
  SimOptions sim_opt = setup.problem.sim;
  sim_opt.record_trace = options.record_trace;
  CompareResult r;
  r.scenario = sc.name;
  r.runs = compare_controllers(setup, sc, options.sets, sim_opt);
  for (std::size_t i = 0; i < options.labels.size(); ++i) r.runs[i].label = options.labels[i];
  r.all_finished = true;
  for (const ControllerRun& run : r.runs) r.all_finished = r.all_finished && run.result.status == SimStatus::ok;
  r.paper_laws = r.runs.size() == 3 && r.runs[0].type == ControllerType::npd &&
                 r.runs[1].type == ControllerType::pdsmc && r.runs[2].type == ControllerType::npdsmc;
  if (r.paper_laws && r.all_finished) {
    const double n = r.runs[2].result.metrics.rmse;
    r.improvement_vs_npd = improvement_percent(n, r.runs[0].result.metrics.rmse);
    r.improvement_vs_pdsmc = improvement_percent(n, r.runs[1].result.metrics.rmse);
  }
  if (r.all_finished)
    for (const ControllerRun& run : r.runs)
      r.improvement_vs_first.push_back(improvement_percent(run.result.metrics.rmse, r.runs[0].result.metrics.rmse));
  return r;
}

std::string rmse_ranking(const std::array<double, 3>& rmse) {
  std::array<int, 3> idx{0, 1, 2};
  std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return rmse[a] < rmse[b]; });
  return fmt::format("{} < {} < {}", display_name(kPaperLaws[idx[0]]), display_name(kPaperLaws[idx[1]]),
                     display_name(kPaperLaws[idx[2]]));
}

ReadingsResult run_compare_readings(const ProblemSetup& setup, const std::string& scenario,
                                    const std::vector<GainsReading>& readings) {
  ReadingsResult r;
  for (const GainsReading& rd : readings) {
    DELTATUNE_DEMAND(rd.sets.size() == 3 && rd.sets[0].first == kPaperLaws[0] && rd.sets[1].first == kPaperLaws[1] &&
                         rd.sets[2].first == kPaperLaws[2],
                     "run_compare_readings: each reading holds NPD, PD-SMC and NPD-SMC in this order");
    CompareOptions opt;
    opt.scenario = scenario;
    opt.sets = rd.sets;
    CompareResult cr = run_compare(setup, opt);
    r.scenario = cr.scenario;
    ReadingRow row{rd.name, rd.files, std::move(cr.runs), std::nullopt};
    if (cr.all_finished)
      row.ranking = rmse_ranking(
          {row.runs[0].result.metrics.rmse, row.runs[1].result.metrics.rmse, row.runs[2].result.metrics.rmse});
    r.any_unfinished = r.any_unfinished || !cr.all_finished;
    r.rows.push_back(std::move(row));
  }
  if (const auto& paper = setup.problem.paper_results) {
    for (int i = 0; i < 3; ++i) r.paper[i] = paper->find(kPaperLaws[i]);
    if (r.paper[0] && r.paper[1] && r.paper[2])
      r.paper_ranking = rmse_ranking({r.paper[0]->rmse, r.paper[1]->rmse, r.paper[2]->rmse});
  }
  return r;
}

}  // namespace deltatune
