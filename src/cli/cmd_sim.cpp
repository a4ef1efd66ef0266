// `simulate`, `compare` and `model`: single runs of the foundation.
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <memory>
#include <sstream>

#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>

#include "cli_common.hpp"
#include "report_option.hpp"
#include "tune_run.hpp"

namespace fs = std::filesystem;
using namespace deltatune;

namespace {

std::vector<double> parse_list3(const std::string& s, const char* opt) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t pos = 0;
      v.push_back(std::stod(item, &pos));
      if (pos != item.size()) throw std::invalid_argument("");
    } catch (const std::exception&) {
      throw InputError(fmt::format("{}: expected three comma-separated numbers, got '{}'", opt, s));
    }
  }
  if (v.size() != 3) throw InputError(fmt::format("{}: expected three comma-separated numbers, got '{}'", opt, s));
  for (double x : v)
    if (!std::isfinite(x)) throw InputError(fmt::format("{}: expected three finite numbers, got '{}'", opt, s));
  return v;
}

// "none (feedback (10) only)", or what fed forward and from which model (one line).
std::string feedforward_line(const Feedforward& ff) {
  if (!ff.enabled()) return "none (feedback (10) only)";
  return ff.describe() + fmt::format(", {} timing; tau = tau_ff + (10), saturated as a sum", to_string(ff.timing));
}

// The feedforward of a run for summary.json / --json: kind, model ("nominal" or the bounds file) and its parameters.
json feedforward_json(const Feedforward& ff) {
  json j{{"kind", to_string(ff.kind)}, {"model", ff.source}, {"timing", to_string(ff.timing)}};
  if (ff.model) {
    const FeedforwardModel& m = *ff.model;
    j["parameters"] = {{"I_b", m.I_b},
                       {"m_nt", m.m_nt},
                       {"k_b", m.k_b},
                       {"viscous", {m.viscous[0], m.viscous[1], m.viscous[2]}},
                       {"coulomb", {m.coulomb[0], m.coulomb[1], m.coulomb[2]}},
                       {"coulomb_velocity", m.coulomb_velocity}};
    j["units"] = {{"I_b", "kg m^2"}, {"m_nt", "kg"}, {"k_b", "N m"}, {"viscous", "N m s/rad"}, {"coulomb", "N m"},
                  {"coulomb_velocity", "rad/s"}};
  }
  return j;
}

// The table is built by the report module, so that a report shows exactly these cells (one builder for the console and the report).
void print_metrics_table(const std::vector<ControllerRun>& runs) { fmt::print("{}", report::metrics_table(runs).to_text()); }

int cmd_simulate(const std::string& problem_path, const std::string& gains_path_in, const std::string& controller,
                 const std::string& scenario_name, const std::string& out_dir, bool as_json, const ReportFlag& report_flag) {
  ProblemSetup setup(load_problem(problem_path));
  const ControllerType type = parse_controller_option(controller);
  const std::string gains_path = gains_path_in.empty() ? default_gains_path(type) : gains_path_in;
  const GainsFile gf = load_gains_for(gains_path, setup.problem.robot.gear_ratio, type);
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  SimOptions opt = setup.problem.sim;
  const std::string report_dir = prepare_report_dir(report_flag, setup.problem.name, "simulate");
  opt.record_trace = !out_dir.empty() || !report_dir.empty();
  opt.feedforward = gf.feedforward;
  if (!out_dir.empty()) check_out_dir(out_dir);
  const SimResult res = simulate(setup.model, setup.trajectory, type, gf.si, sc, opt);

  json summary{{"problem", setup.problem.name},
               {"problem_file", problem_path},
               {"controller", to_string(type)},
               {"gains_file", gains_path},
               {"gains_si", gains_json(gf.si)},
               {"feedforward", feedforward_json(gf.feedforward)},
               {"scenario", sc.name},
               {"disturbance_seed", sc.plant.disturbance.seed},
               {"period_s", opt.period},
               {"substeps", opt.substeps},
               {"integrator", to_string(opt.integrator)},
               {"status", to_string(res.status)},
               {"message", res.message},
               {"end_time_s", res.end_time},
               {"duration_s", setup.trajectory.duration()},
               {"metrics", metrics_json(res.metrics)}};
  if (!out_dir.empty()) {
    write_file_atomic((fs::path(out_dir) / "trace.csv").string(), trace_to_csv(*res.trace));
    write_file_atomic((fs::path(out_dir) / "summary.json").string(), summary.dump(2) + "\n");
  }
  if (as_json) {
    fmt::print("{}\n", summary.dump(2));
  } else {
    fmt::print("Problem {} ({}), scenario {}, controller {}, gains {}\n", setup.problem.name, problem_path, sc.name,
               display_name(type), gains_path);
    fmt::print("Control period {} ms, {} x {} sub-steps, trajectory {:.3f} s, path {:.3f} m, peak speed {:.2f} m/s\n",
               opt.period * 1e3, to_string(opt.integrator), opt.substeps, setup.trajectory.duration(),
               setup.trajectory.path_length(), setup.trajectory.peak_speed());
    fmt::print("Feedforward: {}\n", feedforward_line(gf.feedforward));
    std::vector<ControllerRun> runs{{display_name(type), type, gains_path, gf.si, res, gf.feedforward}};
    print_metrics_table(runs);
    fmt::print("{}\n", report::metrics_line(res.metrics));
    if (!out_dir.empty()) fmt::print("Wrote {}/trace.csv and {}/summary.json\n", out_dir, out_dir);
  }
  if (!report_dir.empty()) {
    report::RunReportInput in;
    in.command = "simulate";
    in.command_line = command_text({"deltatune simulate", problem_path, gains_path_in.empty() ? "" : "--gains " + gains_path_in,
                                    "--controller " + controller, scenario_name.empty() ? "" : "--scenario " + scenario_name,
                                    "--report " + report_dir});
    in.setup = &setup;
    in.scenario = sc.name;
    in.runs.push_back({display_name(type), type, gains_path, gf.si, res, gf.feedforward});
    in.notes.push_back(fmt::format("Disturbance seed {}", sc.plant.disturbance.seed));
    in.notes.push_back("Feedforward: " + feedforward_line(gf.feedforward));
    write_cli_report(report::run_report(in), report_dir, as_json);
  }
  // A run that does not finish is a failed check (exit 1; its status is in summary.json); a run that finishes
  // with more than kSaturationWarning of its steps at the torque limit gets a warning on stderr.
  constexpr double kSaturationWarning = 0.05;
  if (res.status != SimStatus::ok) {
    fmt::print(stderr, "deltatune simulate: the run did not finish: {} ({})\n", to_string(res.status), res.message);
    return 1;
  }
  if (res.metrics.saturated_fraction > kSaturationWarning)
    fmt::print(stderr, "deltatune simulate: warning: {:.1f} % of the control steps have a joint at the torque limit\n",
               100.0 * res.metrics.saturated_fraction);
  return 0;
}

// "; paper (SOURCE): +16.5% and +32.9%" from the problem's paper_results, or "" when it has no NPD, PD-SMC and
// NPD-SMC entries.
std::string paper_improvements(const Problem& pb) {
  if (!pb.paper_results) return "";
  const PaperResult* npd = pb.paper_results->find(ControllerType::npd);
  const PaperResult* pdsmc = pb.paper_results->find(ControllerType::pdsmc);
  const PaperResult* npdsmc = pb.paper_results->find(ControllerType::npdsmc);
  if (!npd || !pdsmc || !npdsmc) return "";
  return fmt::format("; paper ({}): {:+.1f}% and {:+.1f}%", pb.paper_results->source, improvement_percent(npdsmc->rmse, npd->rmse),
                     improvement_percent(npdsmc->rmse, pdsmc->rmse));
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

// compare --readings: the paper's three gain sets under each unit reading, on the problem's nominal plant (or
// --scenario), beside the paper's measured RMSE from the problem's `paper_results:`.
int cmd_compare_readings(const std::string& problem_path, const std::string& scenario_name, bool as_json) {
  if (!cli_cluster().leader()) return 0;  // a few runs: rank 0 alone
  ProblemSetup setup(load_problem(problem_path));
  const double rg = setup.problem.robot.gear_ratio;
  struct Reading {
    const char* name;
    const char* files;    // where the gains come from
    const char* suffix;   // configs/paper-LAW{suffix}.yaml
    bool numbers_as_si;   // use the file's user numbers as SI joint side (joint_rad, joint_rad_s, joint_Nm)
  };
  const Reading readings[] = {
      {"all joint degrees", "configs/paper-*-degrees.yaml", "-degrees", false},
      {"proportional per degree, derivative per rad/s", "configs/paper-*.yaml", "", false},
      {"all SI", "configs/paper-*.yaml numbers as joint_rad, joint_rad_s, joint_Nm", "", true},
  };
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  SimOptions sim_opt = setup.problem.sim;
  sim_opt.record_trace = false;
  struct Row {
    const Reading* reading;
    std::vector<ControllerRun> runs;
  };
  std::vector<Row> rows;
  for (const Reading& rd : readings) {
    std::vector<std::pair<ControllerType, GainsFile>> sets;
    for (ControllerType t : kPaperLaws) {
      GainsFile gf = load_gains_for(resolve_data_path(fmt::format("configs/paper-{}{}.yaml", to_string(t), rd.suffix)), rg, t);
      if (rd.numbers_as_si) {
        gf.units = GainUnits{};  // joint_rad, joint_rad_s, joint_Nm: every scale 1
        gf.si = to_si(gf.user, gf.units);
      }
      sets.emplace_back(t, std::move(gf));
    }
    rows.push_back({&rd, compare_controllers(setup, sc, sets, sim_opt)});
  }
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
    json j{{"problem", setup.problem.name},
           {"problem_file", problem_path},
           {"scenario", sc.name},
           {"delay_steps", sc.plant.delay_steps},
           {"delay_kind", to_string(sc.plant.delay_kind)},
           {"units", {{"rmse", "m"}, {"peak_torque", "N m"}, {"chattering", "N m"}}},
           {"readings", json::array()}};
    for (const Row& row : rows) {
      json r{{"name", row.reading->name}, {"gains", row.reading->files}, {"controllers", json::array()}};
      for (const auto& run : row.runs) {
        const Metrics& m = run.result.metrics;
        r["controllers"].push_back({{"name", to_string(run.type)}, {"gains_file", run.gains_path},
                                    {"status", to_string(run.result.status)}, {"rmse_x", m.rmse_x}, {"rmse_y", m.rmse_y},
                                    {"rmse_z", m.rmse_z}, {"rmse", m.rmse}, {"peak_torque", m.peak_torque},
                                    {"chattering", m.chattering}});
      }
      r["ranking"] = all_ok(row.runs) ? json(ranking(rmse3(row.runs))) : json(nullptr);
      j["readings"].push_back(r);
    }
    if (paper) {
      json pj{{"source", paper->source}, {"controllers", json::array()}};
      for (const auto& [type, res] : paper->laws) {
        json c{{"name", to_string(type)}, {"rmse", res.rmse}};
        if (res.rmse_x) c["rmse_x"] = *res.rmse_x;
        if (res.rmse_y) c["rmse_y"] = *res.rmse_y;
        if (res.rmse_z) c["rmse_z"] = *res.rmse_z;
        pj["controllers"].push_back(c);
      }
      pj["ranking"] = paper_complete ? json(ranking({pres[0]->rmse, pres[1]->rmse, pres[2]->rmse})) : json(nullptr);
      j["paper_results"] = pj;
    } else {
      j["paper_results"] = nullptr;
    }
    fmt::print("{}\n", j.dump(2));
    return 0;
  }

  fmt::print("Readings of the paper's gains, problem {} ({}), scenario {} (delay {} control periods, {})\n", setup.problem.name,
             problem_path, sc.name, sc.plant.delay_steps, to_string(sc.plant.delay_kind));
  for (const Row& row : rows) fmt::print("  {:<46} {}\n", row.reading->name, row.reading->files);
  fmt::print("  {:<46} {}\n", "paper", paper ? paper->source : std::string("- (the problem has no paper_results:)"));
  fmt::print("{:<46} {:>27}  {:>27}\n", "", "RMSE [mm]", "chattering [N m]");
  fmt::print("{:<46} {:>9}{:>9}{:>9}  {:>9}{:>9}{:>9}  {}\n", "reading", "NPD", "PD-SMC", "NPD-SMC", "NPD", "PD-SMC", "NPD-SMC",
             "ranking (lowest RMSE first)");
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
  for (const PaperResult* r : pres) pl += fmt::format("{:>9}", r ? fmt::format("{:.3f}", r->rmse * 1e3) : std::string("-"));
  pl += fmt::format("  {:>9}{:>9}{:>9}  {}", "-", "-", "-",
                    paper_complete ? ranking({pres[0]->rmse, pres[1]->rmse, pres[2]->rmse}) : std::string("-"));
  fmt::print("{}\n", pl);
  if (any_failed) fmt::print("* the run did not finish (diverged or left the model); its RMSE is up to the end of the run\n");
  fmt::print("Chattering index: mean |delta tau| per control step. The paper does not report one.\n");
  return 0;
}

int cmd_compare(const std::string& problem_path, const std::string& scenario_name, const std::string& npd_path,
                const std::string& pdsmc_path, const std::string& npdsmc_path, bool as_json, const ReportFlag& report_flag) {
  if (!cli_cluster().leader()) return 0;  // a few runs: rank 0 alone
  ProblemSetup setup(load_problem(problem_path));
  const std::string report_dir = prepare_report_dir(report_flag, setup.problem.name, "compare");
  const double rg = setup.problem.robot.gear_ratio;
  std::vector<std::pair<ControllerType, GainsFile>> sets;
  sets.emplace_back(ControllerType::npd, load_gains_for(npd_path.empty() ? default_gains_path(ControllerType::npd) : npd_path, rg, ControllerType::npd));
  sets.emplace_back(ControllerType::pdsmc, load_gains_for(pdsmc_path.empty() ? default_gains_path(ControllerType::pdsmc) : pdsmc_path, rg, ControllerType::pdsmc));
  sets.emplace_back(ControllerType::npdsmc, load_gains_for(npdsmc_path.empty() ? default_gains_path(ControllerType::npdsmc) : npdsmc_path, rg, ControllerType::npdsmc));
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  SimOptions sim_opt = setup.problem.sim;
  sim_opt.record_trace = !report_dir.empty();
  const auto runs = compare_controllers(setup, sc, sets, sim_opt);
  std::string result_line;  // the line under the table, also in the report
  if (runs[0].result.status == SimStatus::ok && runs[1].result.status == SimStatus::ok && runs[2].result.status == SimStatus::ok) {
    result_line = fmt::format("NPD-SMC changes RMSE by {:+.1f}% vs NPD and {:+.1f}% vs PD-SMC (positive = NPD-SMC better{})",
                              improvement_percent(runs[2].result.metrics.rmse, runs[0].result.metrics.rmse),
                              improvement_percent(runs[2].result.metrics.rmse, runs[1].result.metrics.rmse),
                              paper_improvements(setup.problem));
  } else {
    result_line = "At least one run did not finish, so no improvement percentages are given.";
  }
  auto write_report = [&] {
    if (report_dir.empty()) return;
    report::RunReportInput in;
    in.command = "compare";
    in.command_line = command_text({"deltatune compare", problem_path, scenario_name.empty() ? "" : "--scenario " + scenario_name,
                                    npd_path.empty() ? "" : "--npd " + npd_path, pdsmc_path.empty() ? "" : "--pdsmc " + pdsmc_path,
                                    npdsmc_path.empty() ? "" : "--npdsmc " + npdsmc_path, "--report " + report_dir});
    in.setup = &setup;
    in.scenario = sc.name;
    in.runs = runs;
    for (const auto& r : runs) in.notes.push_back(fmt::format("{} feedforward: {}", r.label, feedforward_line(r.feedforward)));
    in.result_lines.push_back(result_line);
    write_cli_report(report::run_report(in), report_dir, as_json);
  };

  if (as_json) {
    json j{{"problem", setup.problem.name}, {"scenario", sc.name}, {"controllers", json::array()}};
    for (const auto& r : runs) {
      const Metrics& m = r.result.metrics;
      j["controllers"].push_back({{"name", to_string(r.type)}, {"gains_file", r.gains_path},
                                  {"feedforward", feedforward_json(r.feedforward)},
                                  {"status", to_string(r.result.status)}, {"rmse_x", m.rmse_x}, {"rmse_y", m.rmse_y},
                                  {"rmse_z", m.rmse_z}, {"rmse", m.rmse}, {"peak_torque", m.peak_torque},
                                  {"rms_torque", m.rms_torque}, {"chattering", m.chattering}});
    }
    fmt::print("{}\n", j.dump(2));
    write_report();
    return 0;
  }
  fmt::print("Tracking performance, problem {} ({}), scenario {}\n", setup.problem.name, problem_path, sc.name);
  fmt::print("Trajectory {:.3f} s, path {:.3f} m, peak speed {:.2f} m/s, a_max {} m/s^2; control {} ms, {} x {}\n",
             setup.trajectory.duration(), setup.trajectory.path_length(), setup.trajectory.peak_speed(),
             setup.problem.trajectory.a_max, setup.problem.sim.period * 1e3, to_string(setup.problem.sim.integrator),
             setup.problem.sim.substeps);
  for (const auto& r : runs)
    fmt::print("  {:<8} gains {}; feedforward: {}\n", r.label, r.gains_path, feedforward_line(r.feedforward));
  print_metrics_table(runs);
  fmt::print("{}\n", result_line);
  write_report();
  return 0;
}

// compare --tuned: each law tuned with the same config, budget and seed, then run on the same scenario.
int cmd_compare_tuned(const std::string& problem_path, const std::string& scenario_name, const std::string& config_in,
                      long budget, int threads, std::uint64_t seed, bool as_json, const ReportFlag& report_flag) {
  check_tune_options(budget, threads);
  const ProblemSetup setup(load_problem(problem_path));
  const std::string report_dir = prepare_report_dir(report_flag, setup.problem.name, "compare-tuned");
  SimOptions sim_opt = setup.problem.sim;
  sim_opt.record_trace = !report_dir.empty();
  const std::string config = config_in.empty() ? resolve_data_path("configs/tune-default.yaml") : config_in;
  const Scenario& sc = scenario_name.empty() ? setup.problem.scenarios.front() : setup.problem.scenario(scenario_name);
  std::vector<ControllerRun> runs;
  std::vector<TuneJobResult> tunes;
  std::string result_line;  // the line under the table, also in the report
  auto write_report = [&] {
    if (report_dir.empty()) return;
    report::RunReportInput in;
    in.command = "compare --tuned";
    in.command_line = command_text({"deltatune compare", problem_path, "--tuned", scenario_name.empty() ? "" : "--scenario " + scenario_name,
                                    config_in.empty() ? "" : "--config " + config_in, budget ? fmt::format("--budget {}", budget) : "",
                                    fmt::format("--seed {}", seed), "--report " + report_dir});
    in.setup = &setup;
    in.scenario = sc.name;
    in.runs = runs;
    for (std::size_t i = 0; i < runs.size(); ++i)
      in.notes.push_back(fmt::format("{} tuned with config {}, seed {}: {} evaluations, {}, mean cost {:.4e} m", runs[i].label,
                                     config, seed, tunes[i].summary.evaluations,
                                     tunes[i].summary.feasible ? "feasible" : "NO feasible set found", tunes[i].summary.best_result.cost));
    if (!result_line.empty()) in.result_lines.push_back(result_line);
    write_cli_report(report::run_report(in), report_dir, as_json);
  };
  for (ControllerType t : {ControllerType::npd, ControllerType::pdsmc, ControllerType::npdsmc}) {
    if (!as_json) fmt::print(stderr, "tuning {} ...\n", display_name(t));
    TuneJobOptions job = read_tune_job_options(setup, config);
    job.controller = t;
    job.budget = budget;
    job.threads = threads;
    job.seed = seed;
    TuneJobResult tr = run_tune_job_cli(setup, job);
    ControllerRun r{display_name(t), t, "(tuned)", tr.summary.best, {}, {}};
    r.result = simulate(setup.model, setup.trajectory, t, tr.summary.best, sc, sim_opt);
    runs.push_back(std::move(r));
    tunes.push_back(std::move(tr));
  }
  if (!cli_cluster().leader()) return 0;  // an MPI worker: the tunes are done, rank 0 prints and writes
  if (as_json) {
    json j{{"problem", setup.problem.name}, {"scenario", sc.name}, {"tuned", true}, {"seed", seed}, {"controllers", json::array()}};
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const Metrics& m = runs[i].result.metrics;
      const TuneSummary& ts = tunes[i].summary;
      j["controllers"].push_back({{"name", to_string(runs[i].type)}, {"status", to_string(runs[i].result.status)},
                                  {"feasible", ts.feasible}, {"evaluations", ts.evaluations}, {"rmse_x", m.rmse_x},
                                  {"rmse_y", m.rmse_y}, {"rmse_z", m.rmse_z}, {"rmse", m.rmse}, {"peak_torque", m.peak_torque},
                                  {"rms_torque", m.rms_torque}, {"chattering", m.chattering}, {"gains_si", gains_json(ts.best)}});
    }
    fmt::print("{}\n", j.dump(2));
    write_report();
    return 0;
  }
  fmt::print("Tracking performance with TUNED gains, problem {} ({}), scenario {}\n", setup.problem.name, problem_path, sc.name);
  fmt::print("Each law tuned by `tune` with config {}, the same budget and seed {}, constraints as its structure allows:\n",
             config, seed);
  fmt::print("NPD-SMC (15)-(17); PD-SMC (15)-(17) with K_p = K_p0, K_d = K_d0; NPD (16)-(17) only (it has no H for (15)).\n");
  for (std::size_t i = 0; i < runs.size(); ++i)
    fmt::print("  {:<8} {} evaluations, {}, tuned over all {} scenarios (mean cost {:.4e} m)\n", runs[i].label,
               tunes[i].summary.evaluations, tunes[i].summary.feasible ? "feasible" : "NO feasible set found",
               setup.problem.scenarios.size(), tunes[i].summary.best_result.cost);
  print_metrics_table(runs);
  const double n = runs[2].result.metrics.rmse;
  result_line = fmt::format("NPD-SMC changes RMSE by {:+.1f}% vs NPD and {:+.1f}% vs PD-SMC (positive = NPD-SMC better)",
                            improvement_percent(n, runs[0].result.metrics.rmse), improvement_percent(n, runs[1].result.metrics.rmse));
  fmt::print("{}\n", result_line);
  write_report();
  return 0;
}

// --q is in rad: an angle outside the problem's joint box (region.box), or outside +-pi without one, is not a joint
// angle of the robot (degrees, or a motor-side angle?) and is refused rather than evaluated periodically.
void check_model_q(const Vec3& q, const Problem& pb) {
  for (int i = 0; i < 3; ++i) {
    const double lo = pb.joint_box ? pb.joint_box->lo[i] : -M_PI, hi = pb.joint_box ? pb.joint_box->hi[i] : M_PI;
    if (q[i] >= lo && q[i] <= hi) continue;
    const std::string range = pb.joint_box ? fmt::format("the joint box region.box of {}, [{:.6g}, {:.6g}] rad", pb.path, lo, hi)
                                           : std::string("a joint angle's range [-pi, pi] rad");
    const double deg = q[i] * M_PI / 180.0;
    throw InputError(fmt::format("--q: q{} = {:.6g} rad is outside {}: expected joint angles in rad, joint side{}", i + 1,
                                 q[i], range,
                                 deg >= lo && deg <= hi ? fmt::format(" (if it is in degrees, pass {:.6g})", deg) : ""));
  }
}

int cmd_model(const std::string& problem_path, const std::string& q_s, const std::string& qd_s) {
  const Problem pb = load_problem(problem_path);
  const DeltaModel model(pb.robot);
  const auto qv = parse_list3(q_s, "--q");
  const auto qdv = qd_s.empty() ? std::vector<double>{0, 0, 0} : parse_list3(qd_s, "--qdot");
  const Vec3 q(qv[0], qv[1], qv[2]), qd(qdv[0], qdv[1], qdv[2]);
  check_model_q(q, pb);
  DeltaData d;
  const KinStatus st = compute_dynamics(model, d, q, qd);
  if (st == KinStatus::unreachable || st == KinStatus::parallel_singular)
    throw InputError(fmt::format("--q: the model is not defined at q = ({}, {}, {}) rad: {}", q[0], q[1], q[2], to_string(st)));
  json j{{"q", vec_json(q)}, {"qdot", vec_json(qd)}, {"status", to_string(st)}, {"x", vec_json(d.x)},
         {"J", mat_json(d.J)}, {"Jdot", mat_json(d.Jdot)}, {"M", mat_json(d.M)}, {"C", mat_json(d.C)},
         {"G", vec_json(d.G)},
         {"units", {{"x", "m"}, {"J", "m/rad"}, {"Jdot", "m/(rad s)"}, {"M", "kg m^2"}, {"C", "kg m^2/s"}, {"G", "N m"}}}};
  fmt::print("{}\n", j.dump(2));
  return 0;
}

}  // namespace


namespace {
struct SimArgs {
  std::string problem, gains, controller = "npdsmc", scenario, out, q, qdot, npd, pdsmc, npdsmc, config;
  bool json = false, tuned = false, readings = false;
  long budget = 0;
  int threads = 1;
  std::uint64_t seed = 1;
  ReportFlag report_sim, report_cmp;
};

const bool registered = register_command(10, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<SimArgs>();
  auto* sim = app.add_subcommand("simulate", "One closed-loop run: metrics, and trace.csv + summary.json with --out");
  sim->add_option("problem", a->problem, "Problem file (YAML)")->required();
  sim->add_option("--gains", a->gains, "Gains file (YAML); default: the paper's set for the controller");
  sim->add_option("--controller", a->controller, "npdsmc | npd | pdsmc | pd")->capture_default_str();
  sim->add_option("--scenario", a->scenario, "Scenario name from the problem (default: the first)");
  sim->add_option("--out", a->out, "Output folder for trace.csv and summary.json");
  sim->add_flag("--json", a->json, "Print the summary as JSON");
  add_report_option(sim, a->report_sim);
  cmds.push_back({sim, [a] { return cmd_simulate(a->problem, a->gains, a->controller, a->scenario, a->out, a->json, a->report_sim); }});

  auto* cmp = app.add_subcommand("compare", "NPD vs PD-SMC vs NPD-SMC with the paper's gains (Tables 2 and 3)");
  cmp->add_option("problem", a->problem, "Problem file (YAML)")->required();
  cmp->add_option("--scenario", a->scenario, "Scenario name (default: the first)");
  cmp->add_option("--npd", a->npd, "NPD gains file (default configs/paper-npd.yaml)");
  cmp->add_option("--pdsmc", a->pdsmc, "PD-SMC gains file (default configs/paper-pdsmc.yaml)");
  cmp->add_option("--npdsmc", a->npdsmc, "NPD-SMC gains file (default configs/paper-npdsmc.yaml)");
  cmp->add_flag("--json", a->json, "Print JSON");
  cmp->add_flag("--tuned", a->tuned, "Tune each law first (same config, budget and seed) and compare the tuned gains");
  cmp->add_flag("--readings", a->readings,
                "Run the paper's gain sets under each unit reading (configs/paper-*-degrees.yaml, configs/paper-*.yaml, "
                "the same numbers as SI) beside the problem's paper_results");
  cmp->add_option("--config", a->config, "With --tuned: tuning config (default configs/tune-default.yaml)");
  add_budget_option(cmp, a->budget, "With --tuned: evaluations per law (default: the config's)");
  cmp->add_option("--threads", a->threads, "With --tuned: worker threads")->capture_default_str();
  add_seed_option(cmp, a->seed, "With --tuned: random seed");
  add_report_option(cmp, a->report_cmp);
  cmds.push_back({cmp, [a] {
                    if (a->readings) {
                      if (a->tuned) throw InputError("--readings: cannot be combined with --tuned");
                      if (!a->npd.empty() || !a->pdsmc.empty() || !a->npdsmc.empty())
                        throw InputError("--readings: runs the shipped configs/paper-*.yaml files; --npd, --pdsmc and --npdsmc do not apply");
                      if (a->report_cmp.given()) throw InputError("--readings: --report is not available with --readings");
                      return cmd_compare_readings(a->problem, a->scenario, a->json);
                    }
                    if (a->tuned)
                      return cmd_compare_tuned(a->problem, a->scenario, a->config, a->budget, a->threads, a->seed, a->json, a->report_cmp);
                    return cmd_compare(a->problem, a->scenario, a->npd, a->pdsmc, a->npdsmc, a->json, a->report_cmp);
                  }});

  auto* mdl = app.add_subcommand("model", "Evaluate x, J, Jdot, M, C, G of the nominal model at a state (JSON, SI)");
  mdl->add_option("problem", a->problem, "Problem file (YAML)")->required();
  mdl->add_option("--q", a->q, "Joint angles a,b,c [rad]")->required();
  mdl->add_option("--qdot", a->qdot, "Joint speeds a,b,c [rad/s] (default 0)");
  cmds.push_back({mdl, [a] { return cmd_model(a->problem, a->q, a->qdot); }});
});
}  // namespace
