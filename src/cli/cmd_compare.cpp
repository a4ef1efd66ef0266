// `compare`: NPD vs PD-SMC vs NPD-SMC on one scenario (the paper's Tables 2 and 3), with the paper's gains, each
// law tuned first (--tuned), or the paper's gains under each unit reading (--readings).
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <deltatune/base/escape.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/compare_text.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/sim/compare.hpp>
#include <deltatune/tune/compare_tuned.hpp>
#include <deltatune/verdict/verdict.hpp>
#include <memory>

#include "cli_common.hpp"
#include "report_option.hpp"
#include "run_print.hpp"
#include "tune_run.hpp"

using namespace deltatune;

namespace {

// compare --readings: the paper's three gain sets under each unit reading, on the problem's nominal plant (or
// --scenario), beside the paper's measured RMSE from the problem's `paper_results:`.
int cmd_compare_readings(const std::string& problem_path, const std::string& scenario_name, bool as_json) {
  if (!cli_cluster().leader()) return 0;  // a few runs: rank 0 alone
  const ProblemSetup setup(load_problem(problem_path));
  const ReadingsResult rr = run_compare_readings(
      setup, scenario_name, paper_gains_readings(setup.problem.robot.gear_ratio, resolve_data_path));
  if (as_json)
    fmt::print("{}", json_text(compare_readings_json(setup.problem.name, problem_path,
                                                        setup.problem.scenario(rr.scenario), rr,
                                                        setup.problem.paper_results)));
  else
    fmt::print("{}", report::readings_text(rr, setup, problem_path));
  return 0;
}

struct CompareArgs {
  std::string problem, scenario, npd, pdsmc, npdsmc, config;
  std::vector<std::string> gains, labels;  ///< --gains FILE and --label NAME, repeated
  bool json = false, tuned = false, readings = false, simulate = false;
  long budget = 0, falsify_budget = 0;
  int threads = 1;
  std::uint64_t seed = 1;
  ReportFlag report;
};

// The gain sets to compare: --gains files (each file's law, default NPD-SMC, labels from the files or --label), else
// the three laws with --npd/--pdsmc/--npdsmc or the paper's sets.
void compare_sets(const CompareArgs& a, double rg, CompareOptions& opt) {
  if (a.gains.empty()) {
    if (!a.labels.empty()) throw InputError("--label: names a --gains file; give --gains FILE for each label");
    for (const auto& [type, path] : {std::pair{ControllerType::npd, a.npd}, std::pair{ControllerType::pdsmc, a.pdsmc},
                                     std::pair{ControllerType::npdsmc, a.npdsmc}})
      opt.sets.emplace_back(type, load_gains_for(path.empty() ? default_gains_path(type) : path, rg, type));
    return;
  }
  if (!a.npd.empty() || !a.pdsmc.empty() || !a.npdsmc.empty())
    throw InputError("--gains: cannot be combined with --npd, --pdsmc or --npdsmc (each --gains file states its law)");
  if (!a.labels.empty() && a.labels.size() != a.gains.size())
    throw InputError(fmt::format("--label: {} labels for {} --gains files, expected one per file", a.labels.size(),
                                 a.gains.size()));
  for (const std::string& path : a.gains) {
    GainsFile gf = load_gains(path, rg);
    const ControllerType t = gf.controller.value_or(ControllerType::npdsmc);
    opt.sets.emplace_back(t, std::move(gf));
  }
  opt.labels = a.labels.empty() ? gains_labels(opt.sets) : a.labels;
  for (std::size_t i = 0; i < opt.labels.size(); ++i)
    for (std::size_t k = 0; k < i; ++k)
      if (opt.labels[i].empty() || opt.labels[k] == opt.labels[i])
        throw InputError(fmt::format("--label '{}': expected distinct, non-empty labels", opt.labels[i]));
}

int cmd_compare(const CompareArgs& a) {
  if (!cli_cluster().leader()) return 0;  // a few runs: rank 0 alone
  const std::string& problem_path = a.problem;
  const std::string& scenario_name = a.scenario;
  const bool as_json = a.json;
  ProblemSetup setup(load_problem(problem_path));
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "compare");
  CompareOptions opt;
  opt.scenario = scenario_name;
  opt.record_trace = !report_dir.empty();
  compare_sets(a, setup.problem.robot.gear_ratio, opt);
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  const CompareResult cr = run_compare(setup, opt);
  const std::vector<ControllerRun>& runs = cr.runs;
  VerdictOptions vo;  // as certify: the theorem and the margins; --simulate and --falsify-budget add the rest
  vo.explain = false;
  vo.certify.simulate = a.simulate;
  vo.falsify_budget = a.falsify_budget;
  if (std::string why; !vo.IsValid(&why))  // name the option as the user wrote it
    throw InputError(why.rfind("falsify_budget", 0) == 0 ? "--falsify-budget" + why.substr(14) : "compare: " + why);
  const std::vector<VerdictResult> verdicts = judge_each(setup, opt.sets, vo);
  const std::string result_line = report::compare_result_line(cr, setup.problem);  // also in the report
  auto write_report = [&] {
    if (report_dir.empty()) return;
    report::RunReportInput in;
    in.command = "compare";
    std::vector<std::string> words{"deltatune compare", problem_path,
                                   scenario_name.empty() ? "" : "--scenario " + scenario_name,
                                   a.npd.empty() ? "" : "--npd " + a.npd, a.pdsmc.empty() ? "" : "--pdsmc " + a.pdsmc,
                                   a.npdsmc.empty() ? "" : "--npdsmc " + a.npdsmc};
    for (const auto& g : a.gains) words.push_back("--gains " + g);
    for (const auto& l : a.labels) words.push_back("--label " + l);
    words.push_back("--report " + report_dir);
    in.command_line = command_text(words);
    in.setup = &setup;
    in.scenario = sc.name;
    in.runs = runs;
    for (const auto& r : runs)
      in.notes.push_back(fmt::format("{} feedforward: {}", r.label, feedforward_line(r.feedforward)));
    if (!result_line.empty()) in.result_lines.push_back(result_line);
    for (const VerdictResult& v : verdicts) in.verdicts.push_back(verdict_line(v));
    write_cli_report(report::run_report(in), report_dir, as_json);
  };

  if (as_json) {
    fmt::print("{}", json_text(compare_json(setup.problem.name, sc.name, runs, &verdicts)));
    write_report();
    return 0;
  }
  fmt::print("{}", report::compare_text(cr, verdicts, setup, problem_path));
  write_report();
  return 0;
}

// compare --tuned: each law tuned with the same config, budget and seed, then run on the same scenario.
int cmd_compare_tuned(const std::string& problem_path, const std::string& scenario_name, const std::string& config_in,
                      long budget, int threads, std::uint64_t seed, bool as_json, const ReportFlag& report_flag) {
  check_tune_options(budget, threads);
  const ProblemSetup setup(load_problem(problem_path));
  const std::string report_dir = prepare_report_dir(report_flag, setup.problem.name, "compare-tuned");
  const std::string config = config_in.empty() ? resolve_data_path("configs/tune-default.yaml") : config_in;
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  CompareTunedOptions opt;
  opt.job = read_tune_job_options(setup, config);
  opt.job.budget = budget;
  opt.job.threads = threads;
  opt.job.seed = seed;
  opt.scenario = sc.name;
  opt.record_trace = !report_dir.empty();
  if (!as_json) opt.on_tune_start = [](ControllerType t) { fmt::print(stderr, "tuning {} ...\n", display_name(t)); };
  opt.tune = [](const ProblemSetup& s, const TuneJobOptions& o) { return run_tune_job_cli(s, o); };
  const CompareTunedResult ct = run_compare_tuned(setup, opt);
  const std::vector<ControllerRun>& runs = ct.runs;
  const std::vector<TuneJobResult>& tunes = ct.tunes;
  const std::string result_line = report::compare_tuned_result_line(ct);  // under the table, also in the report
  auto write_report = [&] {
    if (report_dir.empty()) return;
    report::RunReportInput in;
    in.command = "compare --tuned";
    in.command_line = command_text(
        {"deltatune compare", problem_path, "--tuned", scenario_name.empty() ? "" : "--scenario " + scenario_name,
         config_in.empty() ? "" : "--config " + config_in, budget ? fmt::format("--budget {}", budget) : "",
         fmt::format("--seed {}", seed), "--report " + report_dir});
    in.setup = &setup;
    in.scenario = sc.name;
    in.runs = runs;
    for (std::size_t i = 0; i < runs.size(); ++i)
      in.notes.push_back(fmt::format("{} tuned with config {}, seed {}: {} evaluations, {}, mean cost {:.4f} mm",
                                     runs[i].label, config, seed, tunes[i].summary.evaluations,
                                     tunes[i].summary.feasible ? "feasible" : "NO feasible set found",
                                     1e3 * tunes[i].summary.best_result.cost));
    if (!result_line.empty()) in.result_lines.push_back(result_line);
    write_cli_report(report::run_report(in), report_dir, as_json);
  };
  if (!cli_cluster().leader()) return 0;  // an MPI worker: the tunes are done, rank 0 prints and writes
  if (as_json) {
    std::vector<TuneSummary> summaries;
    for (const TuneJobResult& tr : tunes) summaries.push_back(tr.summary);
    fmt::print("{}", json_text(compare_tuned_json(setup.problem.name, sc.name, seed, runs, summaries)));
    write_report();
    return 0;
  }
  fmt::print("{}", report::compare_tuned_text(ct, setup, problem_path, config, seed));
  write_report();
  return 0;
}

const bool registered = register_command(11, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<CompareArgs>();
  auto* cmp = app.add_subcommand("compare", "NPD vs PD-SMC vs NPD-SMC with the paper's gains (Tables 2 and 3)");
  cmp->add_option("problem", a->problem, "Problem file (YAML)")->required();
  cmp->add_option("--scenario", a->scenario, "Scenario name (default: the first)");
  cmp->add_option("--npd", a->npd, "NPD gains file (default configs/paper-npd.yaml)");
  cmp->add_option("--pdsmc", a->pdsmc, "PD-SMC gains file (default configs/paper-pdsmc.yaml)");
  cmp->add_option("--npdsmc", a->npdsmc, "NPD-SMC gains file (default configs/paper-npdsmc.yaml)");
  cmp->add_option("--gains", a->gains,
                  "Gains file to compare, repeated (any laws, also two sets of one law; each file's controller:, "
                  "default NPD-SMC); replaces --npd/--pdsmc/--npdsmc");
  cmp->add_option("--label", a->labels,
                  "Label of each --gains set, repeated in the same order (default: the law, or the file name when "
                  "two sets share a law)");
  cmp->add_flag("--json", a->json, "Print JSON");
  cmp->add_flag("--simulate", a->simulate,
                "Each set's verdict as certify --simulate gives it (the assumptions, the delay sweep and the spec)");
  cmp->add_option("--falsify-budget", a->falsify_budget,
                  "With --simulate: evaluations of each set's search of the uncertainty set (the spec part)");
  cmp->add_flag("--tuned", a->tuned, "Tune each law first (same config, budget and seed) and compare the tuned gains");
  cmp->add_flag(
      "--readings", a->readings,
      "Run the paper's gain sets under each unit reading (configs/paper-*-degrees.yaml, configs/paper-*.yaml, "
      "the same numbers as SI) beside the problem's paper_results");
  cmp->add_option("--config", a->config, "With --tuned: tuning config (default configs/tune-default.yaml)");
  add_budget_option(cmp, a->budget, "With --tuned: evaluations per law (default: the config's)");
  cmp->add_option("--threads", a->threads, "With --tuned: worker threads")->capture_default_str();
  add_seed_option(cmp, a->seed, "With --tuned: random seed");
  add_report_option(cmp, a->report);
  cmds.push_back(
      {cmp, [a] {
         if (a->readings) {
           if (a->tuned) throw InputError("--readings: cannot be combined with --tuned");
           if (!a->npd.empty() || !a->pdsmc.empty() || !a->npdsmc.empty() || !a->gains.empty())
             throw InputError(
                 "--readings: runs the shipped configs/paper-*.yaml files; --npd, --pdsmc, --npdsmc and --gains do not "
                 "apply");
           if (a->report.given()) throw InputError("--readings: --report is not available with --readings");
           return cmd_compare_readings(a->problem, a->scenario, a->json);
         }
         if (a->tuned && (!a->gains.empty() || !a->labels.empty()))
           throw InputError("--tuned: tunes each law itself; --gains and --label do not apply");
         if (a->tuned)
           return cmd_compare_tuned(a->problem, a->scenario, a->config, a->budget, a->threads, a->seed, a->json,
                                    a->report);
         return cmd_compare(*a);
       }});
});

}  // namespace
