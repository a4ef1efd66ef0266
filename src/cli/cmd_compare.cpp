// `compare`: NPD vs PD-SMC vs NPD-SMC on one scenario (the paper's Tables 2 and 3), with the paper's gains, each
// law tuned first (--tuned), or the paper's gains under each unit reading (--readings).
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <deltatune/base/escape.hpp>
#include <deltatune/io/problem_io.hpp>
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

// The laws of a readings table, in the paper's column order.
constexpr ControllerType kPaperLaws[3] = {ControllerType::npd, ControllerType::pdsmc, ControllerType::npdsmc};

// "NPD-SMC < NPD < PD-SMC": the laws sorted by RMSE, lowest first.
std::string ranking(const std::array<double, 3>& rmse) {
  std::array<int, 3> idx{0, 1, 2};
  std::stable_sort(idx.begin(), idx.end(), [&](int a, int b) { return rmse[a] < rmse[b]; });
  return fmt::format("{} < {} < {}", display_name(kPaperLaws[idx[0]]), display_name(kPaperLaws[idx[1]]),
                     display_name(kPaperLaws[idx[2]]));
}

// One unit reading of the paper's gains: where they come from and how their numbers are read.
struct Reading {
  const char* name;
  const char* files;   // where the gains come from
  const char* suffix;  // configs/paper-LAW{suffix}.yaml
  bool numbers_as_si;  // use the file's user numbers as SI joint side (joint_rad, joint_rad_s, joint_Nm)
};
constexpr Reading kReadings[] = {
    {"all joint degrees", "configs/paper-*-degrees.yaml", "-degrees", false},
    {"proportional per degree, derivative per rad/s", "configs/paper-*.yaml", "", false},
    {"all SI", "configs/paper-*.yaml numbers as joint_rad, joint_rad_s, joint_Nm", "", true},
};

struct Row {
  const Reading* reading;
  std::vector<ControllerRun> runs;
};

// The three laws under each reading, on one scenario.
std::vector<Row> run_readings(const ProblemSetup& setup, const std::string& scenario) {
  const double rg = setup.problem.robot.gear_ratio;
  std::vector<Row> rows;
  for (const Reading& rd : kReadings) {
    CompareOptions opt;
    opt.scenario = scenario;
    for (ControllerType t : kPaperLaws) {
      GainsFile gf =
          load_gains_for(resolve_data_path(fmt::format("configs/paper-{}{}.yaml", to_string(t), rd.suffix)), rg, t);
      if (rd.numbers_as_si) {
        gf.units = GainUnits{};  // joint_rad, joint_rad_s, joint_Nm: every scale 1
        gf.si = to_si(gf.user, gf.units);
      }
      opt.sets.emplace_back(t, std::move(gf));
    }
    rows.push_back({&rd, run_compare(setup, opt).runs});
  }
  return rows;
}

// compare --readings: the paper's three gain sets under each unit reading, on the problem's nominal plant (or
// --scenario), beside the paper's measured RMSE from the problem's `paper_results:`.
int cmd_compare_readings(const std::string& problem_path, const std::string& scenario_name, bool as_json) {
  if (!cli_cluster().leader()) return 0;  // a few runs: rank 0 alone
  ProblemSetup setup(load_problem(problem_path));
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  const std::vector<Row> rows = run_readings(setup, sc.name);
  const std::optional<PaperResults>& paper = setup.problem.paper_results;
  auto all_ok = [](const std::vector<ControllerRun>& runs) {
    for (const auto& r : runs)
      if (r.result.status != SimStatus::ok) return false;
    return true;
  };
  auto rmse3 = [](const std::vector<ControllerRun>& runs) {
    return std::array<double, 3>{runs[0].result.metrics.rmse, runs[1].result.metrics.rmse, runs[2].result.metrics.rmse};
  };
  const PaperResult* pres[3] = {nullptr, nullptr, nullptr};
  if (paper)
    for (int i = 0; i < 3; ++i) pres[i] = paper->find(kPaperLaws[i]);
  const bool paper_complete = pres[0] && pres[1] && pres[2];

  if (as_json) {
    std::vector<CompareReadingJson> rj;
    for (const Row& row : rows)
      rj.push_back({row.reading->name, row.reading->files, row.runs,
                    all_ok(row.runs) ? std::optional<std::string>(ranking(rmse3(row.runs))) : std::nullopt});
    const std::optional<std::string> paper_ranking =
        paper_complete ? std::optional<std::string>(ranking({pres[0]->rmse, pres[1]->rmse, pres[2]->rmse}))
                       : std::nullopt;
    const json j = compare_readings_json(setup.problem.name, problem_path, sc, rj, paper, paper_ranking);
    fmt::print("{}\n", j.dump(2));
    return 0;
  }

  fmt::print("Readings of the paper's gains, problem {} ({}), scenario {} (delay {} control periods, {})\n",
             setup.problem.name, problem_path, sc.name, sc.plant.loop.delay_steps, to_string(sc.plant.loop.delay_kind));
  for (const Row& row : rows) fmt::print("  {:<46} {}\n", row.reading->name, row.reading->files);
  fmt::print("  {:<46} {}\n", "paper", paper ? paper->source : std::string("- (the problem has no paper_results:)"));
  fmt::print("{:<46} {:>27}  {:>27}\n", "", "RMSE [mm]", "chattering [N m]");
  fmt::print("{:<46} {:>9}{:>9}{:>9}  {:>9}{:>9}{:>9}  {}\n", "reading", "NPD", "PD-SMC", "NPD-SMC", "NPD", "PD-SMC",
             "NPD-SMC", "ranking (lowest RMSE first)");
  bool any_failed = false;
  for (const Row& row : rows) {
    std::string line = fmt::format("{:<46} ", row.reading->name);
    for (const auto& run : row.runs) {
      const bool ok = run.result.status == SimStatus::ok;
      any_failed = any_failed || !ok;
      line += fmt::format("{:>9}", fmt::format("{:.3f}{}", run.result.metrics.rmse * 1e3, ok ? "" : "*"));
    }
    line += "  ";
    for (const auto& run : row.runs) line += fmt::format("{:>9.3f}", run.result.metrics.chattering);
    line += "  " + (all_ok(row.runs) ? ranking(rmse3(row.runs)) : std::string("-"));
    fmt::print("{}\n", line);
  }
  std::string pl = fmt::format("{:<46} ", "paper, measured");
  for (const PaperResult* r : pres)
    pl += fmt::format("{:>9}", r ? fmt::format("{:.3f}", r->rmse * 1e3) : std::string("-"));
  pl += fmt::format("  {:>9}{:>9}{:>9}  {}", "-", "-", "-",
                    paper_complete ? ranking({pres[0]->rmse, pres[1]->rmse, pres[2]->rmse}) : std::string("-"));
  fmt::print("{}\n", pl);
  if (any_failed)
    fmt::print("* the run did not finish (diverged or left the model); its RMSE is up to the end of the run\n");
  fmt::print("Chattering index: mean |delta tau| per control step. The paper does not report one.\n");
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

// The line under the table: NPD-SMC against the other two for the paper's laws, else each set against the first.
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
  const std::string result_line = compare_result_line(cr, setup.problem);  // also in the report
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
    const json j = compare_json(setup.problem.name, sc.name, runs, &verdicts);
    fmt::print("{}\n", j.dump(2));
    write_report();
    return 0;
  }
  fmt::print("Tracking performance, problem {} ({}), scenario {}\n", setup.problem.name, problem_path, sc.name);
  fmt::print("Trajectory {:.3f} s, path {:.3f} m, peak speed {:.2f} m/s, a_max {:.4g} m/s^2; control {:.4g} ms, "
             "{} x {}\n",
             setup.trajectory.duration(), setup.trajectory.path_length(), setup.trajectory.peak_speed(),
             setup.problem.trajectory.a_max, setup.problem.period() * 1e3, to_string(setup.problem.sim.integrator),
             setup.problem.sim.substeps);
  std::size_t width = 8;  // the labels aligned whatever their lengths
  for (const auto& r : runs) width = std::max(width, r.label.size());
  for (const auto& r : runs)
    fmt::print("  {:<{}} gains {}; feedforward: {}\n", r.label, width, r.gains_path, feedforward_line(r.feedforward));
  print_metrics_table(runs);
  if (!result_line.empty()) fmt::print("{}\n", result_line);
  for (std::size_t i = 0; i < runs.size(); ++i)
    fmt::print("  {:<{}} verdict: {}\n", runs[i].label, width, printable_label(verdict_line(verdicts[i])));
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
  std::string result_line;  // the line under the table, also in the report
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
      in.notes.push_back(fmt::format("{} tuned with config {}, seed {}: {} evaluations, {}, mean cost {:.4e} m",
                                     runs[i].label, config, seed, tunes[i].summary.evaluations,
                                     tunes[i].summary.feasible ? "feasible" : "NO feasible set found",
                                     tunes[i].summary.best_result.cost));
    if (!result_line.empty()) in.result_lines.push_back(result_line);
    write_cli_report(report::run_report(in), report_dir, as_json);
  };
  if (!cli_cluster().leader()) return 0;  // an MPI worker: the tunes are done, rank 0 prints and writes
  if (as_json) {
    std::vector<TuneSummary> summaries;
    for (const TuneJobResult& tr : tunes) summaries.push_back(tr.summary);
    const json j = compare_tuned_json(setup.problem.name, sc.name, seed, runs, summaries);
    fmt::print("{}\n", j.dump(2));
    write_report();
    return 0;
  }
  fmt::print("Tracking performance with TUNED gains, problem {} ({}), scenario {}\n", setup.problem.name, problem_path,
             sc.name);
  fmt::print(
      "Each law tuned by `tune` with config {}, the same budget and seed {}, constraints as its structure allows:\n",
      config, seed);
  fmt::print(
      "NPD-SMC (15)-(17); PD-SMC (15)-(17) with K_p = K_p0, K_d = K_d0; NPD (16)-(17) only (it has no H for (15)).\n");
  for (std::size_t i = 0; i < runs.size(); ++i)
    fmt::print("  {:<8} {} evaluations, {}, tuned over all {} scenarios (mean cost {:.4e} m)\n", runs[i].label,
               tunes[i].summary.evaluations, tunes[i].summary.feasible ? "feasible" : "NO feasible set found",
               setup.problem.scenarios.size(), tunes[i].summary.best_result.cost);
  print_metrics_table(runs);
  result_line =
      fmt::format("NPD-SMC changes RMSE by {:+.1f}% vs NPD and {:+.1f}% vs PD-SMC (positive = NPD-SMC better)",
                  ct.improvement_vs_npd, ct.improvement_vs_pdsmc);
  fmt::print("{}\n", result_line);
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
