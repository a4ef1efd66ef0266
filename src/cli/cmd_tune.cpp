// `tune`: search gains with NLopt under the theorem's constraints and the sampled-data margins, and `compare --tuned`'s
// engine.
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tune_rounds.hpp>
#include <deltatune/tune/tuner.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fmt/format.h>
#include <functional>
#include <memory>
#include <unistd.h>

#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/report/tune_text.hpp>

#include "cli_common.hpp"
#include "falsify_run.hpp"
#include "report_option.hpp"
#include "tune_run.hpp"

namespace fs = std::filesystem;

namespace deltatune {

namespace {


struct TuneArgs {
  std::string problem, config, bounds, controller, out, history, feedforward, feedforward_model;
  long budget = 0;
  int threads = 1;
  std::uint64_t seed = 1;
  std::optional<double> pm_deg, gm_db, ms;  // margin targets replacing the config's
  std::optional<double> vm, ld;             // given V_m [rad/s] and l_d [N m], as certify's --vm and --ld
  std::optional<int> extra_delay;
  int falsify_rounds = 0;      // counterexample-guided rounds; 0 = off
  long falsify_budget = 500;   // evaluations of each round's falsify
  bool json = false;
  bool quiet = false;
  ReportFlag report;
};


/// Where the gains went when the gains file (or the --history that goes with it) could not be written.
struct TuneWrite {
  bool ok = true;
  std::string error;     ///< the writer's "PATH: cannot write: REASON"
  std::string fallback;  ///< a copy of the gains file in $TMPDIR, empty when none was due or it failed too
};

/// A copy of the gains in $TMPDIR (or /tmp) when the gains file could not be written, so a long search is not
/// lost; the file name carries the process id. Returns its path, or empty when that write failed too.
std::string save_fallback_gains(const std::string& problem_name, const std::string& law, const Gains& g,
                                ControllerType controller, const std::string& note, const Feedforward& ff) {
  std::error_code ec;
  const fs::path dir = fs::temp_directory_path(ec);
  if (ec) return {};
  const std::string path =
      (dir / fmt::format("deltatune-tune-{}-{}-{}.yaml", safe_file_name(problem_name), law, ::getpid())).string();
  try {
    write_file_atomic(path, gains_to_yaml(g, controller, note, ff, path));
  } catch (const std::exception&) {
    return {};
  }
  return path;
}

/// The one line of a failed write: the writer's reason and where the gains are instead. `printed` says where on
/// standard output they were printed.
std::string lost_write_line(const TuneWrite& w, bool gains_due, const char* printed, bool report) {
  const std::string where = !gains_due ? "no gains file was due (no feasible gain set)"
                            : fmt::format("the tuned gains are {}{}", printed,
                                          w.fallback.empty() ? " (no copy could be saved in $TMPDIR either)"
                                                             : fmt::format(" and saved to {}", w.fallback));
  return fmt::format("{}; {}{}", w.error, where, report ? "; the --report was not written" : "");
}

}  // namespace

TuneJobOptions read_tune_job_options(const ProblemSetup& setup, const std::string& config_path) {
  TuneJobOptions o;
  o.config = load_tune_config(config_path, setup.problem.robot.gear_ratio);
  o.config_path = config_path;
  o.stop = &stop_requested();
  o.cluster = spread_cluster();
  return o;
}

namespace {

// The progress line on stderr, at most every 0.1 s after the last one (at *last s, -1 before the first).
std::function<void(long, long, double, bool, double)> progress_line(
    std::shared_ptr<double> last = std::make_shared<double>(-1.0)) {
  return [last](long evals, long total, double best, bool feasible, double wall) {
    if (wall - *last < 0.1 && evals < total) return;
    *last = wall;
    const double eta = evals > 0 ? wall / static_cast<double>(evals) * static_cast<double>(total - evals) : 0.0;
    // An infeasible best's cost carries the constraints' penalty, not an RMSE: only a feasible one is shown.
    fmt::print(stderr, "\r  tune: {:>5}/{} evaluations, {}, {:.1f} s, ETA {:.1f} s   ", evals, total,
               feasible ? fmt::format("best feasible {:.4e} m", best) : std::string("no feasible gain set yet"), wall,
               eta);
  };
}

}  // namespace

TuneJobResult run_tune_job_cli(const ProblemSetup& setup, TuneJobOptions o, bool progress) {
  if (progress) o.progress = progress_line();
  const StopOnSignals stop_on_signals;
  TuneJobResult run = run_tune_job(setup, o);
  if (progress) fmt::print(stderr, "\n");
  return run;
}

namespace {

// One round's line on standard output (tune --falsify-rounds).
void print_round_line(const FalsifyRound& fr) {
  if (!fr.falsified_run) {
    fmt::print("Round {}: {}: the rounds stop here\n", fr.round, fr.feasible ? "interrupted" : "no feasible gain set");
    return;
  }
  fmt::print("Round {}: nominal RMSE {:.4f} mm ({} evaluations); falsify ({} evaluations): lowest rho {:+.4f} ({}){}\n",
             fr.round, 1e3 * fr.nominal_rmse, fr.tune_evaluations, fr.falsify_evaluations, fr.worst_rho, fr.binding,
             !fr.added.empty()  ? fmt::format(" -> scenario {} added: {}", fr.added, fr.point)
             : !fr.note.empty() ? " -> " + fr.note
             : fr.counterexample ? " -> still falsified after the last round"
                                 : " -> no counterexample");
}

// --falsify-rounds: the library's rounds (tune/tune_rounds.hpp), each round's line printed as it ends.
TuneRoundsResult run_rounds_cli(ProblemSetup& setup, const TuneJobOptions& job, bool progress, const TuneArgs& a) {
  TuneRoundsOptions o;
  o.tune = job;
  o.rounds = a.falsify_rounds;
  o.falsify_budget = a.falsify_budget;
  const auto last = std::make_shared<double>(-1.0);  // each round's tune starts a new progress line
  if (progress) o.tune.progress = progress_line(last);
  o.on_round = [&](const FalsifyRound& fr, const TuneJobResult&) {
    *last = -1.0;
    if (progress) fmt::print(stderr, "\n");
    if (!a.json) print_round_line(fr);
  };
  const StopOnSignals stop_on_signals;
  return run_tune_rounds(setup, o);
}

// The default out/ folder is this command's own choice (and git-ignored, so absent in a fresh checkout): made
// here, and removed again if the command ends (by an error or without a gains file) leaving it empty. A folder
// the user names must already exist (check_out_file).
struct RemoveIfEmpty {
  fs::path dir;
  ~RemoveIfEmpty() {
    std::error_code ec;
    if (!dir.empty() && fs::is_empty(dir, ec) && !ec) fs::remove(dir, ec);
  }
};

// The command line's checks before any work.
void check_tune_args(const TuneArgs& a) {
  check_tune_options(a.budget, a.threads);
  if (a.falsify_rounds < 0 || a.falsify_rounds > kMaxFalsifyRounds)
    throw InputError(fmt::format("--falsify-rounds {}: expected 0 (off) to {}", a.falsify_rounds, kMaxFalsifyRounds));
  // 0 without rounds: the verdict does not search the uncertainty set.
  if (a.falsify_rounds > 0 || a.falsify_budget != 0)
    check_falsify_options(a.falsify_budget, a.threads, "--falsify-budget");
}

// The job's options: the config read, the command line's overrides of it (checked as the options they came from),
// a bounds file read.
TuneJobOptions tune_job_options(const ProblemSetup& setup, const TuneArgs& a, const std::string& config,
                                const std::optional<ControllerType>& ctl) {
  TuneJobOptions o = read_tune_job_options(setup, config);
  o.controller = ctl;
  o.budget = a.budget;
  o.threads = a.threads;
  o.seed = a.seed;
  o.with_evidence = cli_cluster().leader();
  o.with_verdicts = true;  // every rank: the verdicts' simulations are shared out
  o.verdict_falsify_budget = a.falsify_budget;
  o.pm_deg = a.pm_deg;
  o.gm_db = a.gm_db;
  o.ms = a.ms;
  o.extra_delay = a.extra_delay;
  if (a.pm_deg || a.gm_db || a.ms || a.extra_delay) check_margin_options(*o.effective_config().margins);
  // --feedforward and --feedforward-model override the config's (and its start file's) feedforward.
  if (!a.feedforward.empty()) {
    try {
      o.feedforward_kind = parse_feedforward_kind(a.feedforward);
    } catch (const std::invalid_argument& e) {
      throw InputError(std::string("--feedforward: ") + e.what());
    }
  }
  if (a.feedforward_model == "nominal") {
    o.feedforward_model = Feedforward{};
  } else if (!a.feedforward_model.empty()) {
    if (!fs::is_regular_file(a.feedforward_model))
      throw InputError(fmt::format("--feedforward-model {}: no such file (expected nominal or a bounds file from `fit "
                                   "--out`)", a.feedforward_model));
    Feedforward ff;
    try {
      ff.model = load_feedforward_model(a.feedforward_model);
    } catch (const InputError& e) {
      throw InputError(fmt::format("--feedforward-model: {}", e.what()));
    }
    ff.source = a.feedforward_model;
    o.feedforward_model = ff;
  }
  if (!a.bounds.empty()) o.bounds_file = load_bounds(a.bounds);
  if (a.vm) o.V_m = GivenBound{*a.vm, "--vm"};
  if (a.ld) o.l_d = GivenBound{*a.ld, "--ld"};
  return o;
}

/// The gains file (when a feasible set exists) and --history: one output, neither written unless both can be.
struct TuneOutputs {
  std::vector<std::pair<std::string, std::string>> files;
  std::string problem, note;
  const TuneJobResult* run = nullptr;

  TuneWrite write() const {
    TuneWrite w;
    try {
      write_files_atomic(files);
    } catch (const OutputError& e) {
      w.ok = false;
      w.error = e.what();
      const TuneSummary& s = run->summary;
      if (s.feasible)
        w.fallback = save_fallback_gains(problem, to_string(run->cfg.controller), s.best, run->cfg.controller, note,
                                         run->cfg.feedforward);
    }
    return w;
  }
};

TuneOutputs tune_outputs(const std::string& problem, const TuneJobResult& run, const std::string& out,
                         const std::string& history, std::size_t rounds, bool falsified) {
  TuneOutputs o;
  o.problem = problem;
  o.run = &run;
  const TuneSummary& s = run.summary;
  if (s.feasible) {
    o.note = tuned_gains_note(problem, s, rounds, falsified);
    o.files.emplace_back(out, gains_to_yaml(s.best, run.cfg.controller, o.note, run.cfg.feedforward, out));
  }
  if (!history.empty()) o.files.emplace_back(history, tune_history_csv(s, run.cfg));
  return o;
}

// --json: one document that states where the gains are: the files are written first, then it is printed.
void print_tune_json(const std::string& problem, const TuneJobResult& run, const std::vector<FalsifyRound>& rounds,
                     const TuneOutputs& outputs, const std::string& out, bool report) {
  const TuneWrite written = outputs.write();
  TuneJsonFiles files;
  files.gains_file = run.summary.feasible && written.ok ? out : "";
  files.write_failed = !written.ok;
  files.write_error = written.error;
  files.fallback_file = written.fallback;
  fmt::print("{}", json_text(tune_json(problem, run, rounds, files)));
  std::fflush(stdout);
  if (!written.ok)
    throw OutputError(
        lost_write_line(written, run.summary.feasible, "in the JSON on standard output (gains_si)", report));
}

// The text result, then the files written (a failed write loses nothing: the gains are printed above).
void print_tune_text(const TuneArgs& a, const TuneJobResult& run, const std::vector<FalsifyRound>& rounds,
                     const TuneOutputs& outputs, const std::string& out, bool report) {
  const TuneSummary& s = run.summary;
  fmt::print("{}", report::tune_result_text(run, rounds));
  if (run.effective_law)
    for (const std::string& l : effective_law_lines(*run.effective_law)) fmt::print("{}\n", l);
  for (const auto& l : theorem_advice_lines(run.theorem_advice)) fmt::print("{}\n", l);
  for (const auto& l : margin_advice_lines(run.cfg.margins ? s.margins : std::nullopt, run.margin_advice))
    fmt::print("{}\n", l);
  if (!s.feasible) fmt::print("\nNo gains file written: no feasible gain set found; tightest: {}\n", s.tightest);
  std::fflush(stdout);
  const TuneWrite written = outputs.write();
  if (!written.ok) throw OutputError(lost_write_line(written, s.feasible, "printed above on standard output", report));
  if (s.feasible)
    fmt::print("\nWrote {} (SI gains; `deltatune certify {} --gains {} --simulate{}` gives the verdict above)\n", out,
               a.problem, out, a.falsify_budget > 0 ? fmt::format(" --falsify-budget {}", a.falsify_budget) : "");
  if (!a.history.empty()) fmt::print("Wrote history {} ({} rows)\n", a.history, s.history.size());
}

// --report: the report of the job's result.
void write_tune_report(const TuneArgs& a, const ProblemSetup& setup, const TuneJobResult& run,
                       const std::vector<FalsifyRound>& rounds, const std::string& config, const std::string& out,
                       const std::string& report_dir) {
  report::TuneReportInput in;
  in.command_line = command_text({"deltatune tune", a.problem, a.config.empty() ? "" : "--config " + a.config,
                                  a.bounds.empty() ? "" : "--bounds " + a.bounds,
                                  a.vm ? fmt::format("--vm {}", *a.vm) : "", a.ld ? fmt::format("--ld {}", *a.ld) : "",
                                  a.controller.empty() ? "" : "--controller " + a.controller,
                                  a.budget ? fmt::format("--budget {}", a.budget) : "",
                                  a.threads != 1 ? fmt::format("--threads {}", a.threads) : "",
                                  fmt::format("--seed {}", a.seed), "--report " + report_dir});
  in.setup = &setup;
  in.config = &run.cfg;
  in.config_path = config;
  in.summary = &run.summary;
  in.bounds = &run.bounds;
  in.certificate = &run.certificate;
  in.evidence = &run.evidence;
  in.gains_written = run.summary.feasible ? out : "";
  in.rounds = rounds;
  in.start_verdict = run.start_verdict ? &*run.start_verdict : nullptr;
  in.verdict = run.verdict ? &*run.verdict : nullptr;
  in.runs = &*run.report_runs;  // the job's runs (before/after, delay sweep), with the tuned loop's feedforward
  write_cli_report(report::tune_report(in), report_dir, a.json);
}

int cmd_tune(const TuneArgs& a) {
  // From the start: a Ctrl-C (or mpirun's SIGTERM) during the set-up stops the search at its first check.
  const StopOnSignals stop_on_signals;
  check_tune_args(a);
  ProblemSetup setup(load_problem(a.problem));
  if (a.falsify_rounds > 0)
    (void)falsify_target(setup, ControllerType::npdsmc, Gains{}, Feedforward{});  // has a set and a spec
  const std::string config = a.config.empty() ? resolve_data_path("configs/tune-default.yaml") : a.config;
  std::optional<ControllerType> ctl;
  if (!a.controller.empty()) ctl = parse_controller_option(a.controller);
  const std::string out = a.out.empty() ? fmt::format("out/tune-{}-{}.yaml", safe_file_name(setup.problem.name),
                                                      ctl ? to_string(*ctl) : "npdsmc")
                                        : a.out;
  RemoveIfEmpty created_out;
  if (a.out.empty() && cli_cluster().leader()) {
    std::error_code ec;
    const fs::path dir = fs::path(out).parent_path();
    if (!fs::exists(dir, ec) && fs::create_directories(dir, ec)) created_out.dir = dir;
  }
  check_out_file(out, "--out");
  check_out_file(a.history, "--history");
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "tune");

  const bool tty = ::isatty(2) && !a.quiet && !a.json;
  if (!a.json)
    fmt::print("Tuning {} for {} ({}), seed {}, {} thread(s){}, config {}\n", ctl ? display_name(*ctl) : "NPD-SMC",
               setup.problem.name, a.problem, a.seed, a.threads, ranks_text(), config);
  TuneJobOptions job = tune_job_options(setup, a, config, ctl);
  job.with_report_runs = !report_dir.empty() && cli_cluster().leader();
  std::vector<FalsifyRound> rounds;
  bool falsified = false;
  TuneJobResult run;
  if (a.falsify_rounds > 0) {
    TuneRoundsResult rr = run_rounds_cli(setup, job, tty, a);
    run = std::move(rr.last);
    rounds = std::move(rr.rounds);
    falsified = rr.falsified;
  } else {
    run = run_tune_job_cli(setup, job, tty);
  }
  if (!cli_cluster().leader()) return 0;  // an MPI worker: rank 0 prints and writes
  const TuneSummary& s = run.summary;
  // The result is printed before the files are written (with --json, after: the document names them), so a full
  // disk or a refused file never loses a long search's gains.
  const TuneOutputs outputs = tune_outputs(setup.problem.name, run, out, a.history, rounds.size(), falsified);
  if (a.json) print_tune_json(setup.problem.name, run, rounds, outputs, out, !report_dir.empty());
  else print_tune_text(a, run, rounds, outputs, out, !report_dir.empty());
  if (!report_dir.empty()) write_tune_report(a, setup, run, rounds, config, out, report_dir);
  if (s.termination == TuneTermination::interrupted) return 130;
  // Enforced margins must also hold on certify's finer grid (the search checks the corners of the gain box).
  const bool margins_ok = !run.cfg.margins || !s.margins || s.margins->holds;
  return s.feasible && run.certificate.holds && run.evidence.holds() && margins_ok && !falsified ? 0 : 1;
}

const bool registered = register_command(20, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<TuneArgs>();
  auto* t = app.add_subcommand("tune", "Search NPD-SMC gains with NLopt under the theorem's constraints (15)-(17)");
  t->add_option("problem", a->problem, "Problem file (YAML)")->required();
  t->add_option("--config", a->config, "Tuning config (default configs/tune-default.yaml)");
  t->add_option("--bounds", a->bounds,
                "Bounds file (from `fit` or `bounds --out`): fitted/given values override estimates");
  t->add_option("--vm", a->vm, "V_m, bound on ||qdot|| (7) [rad/s]: overrides the estimate and the bounds file");
  t->add_option("--ld", a->ld,
                "l_d, bound on the lumped disturbance ||d(t)|| (8) [N m]: overrides the config's, the bounds "
                "file's and the simulated one");
  t->add_option("--feedforward", a->feedforward,
                "none | gravity | inverse_dynamics under the tuned feedback (default: the config's)");
  t->add_option(
      "--feedforward-model", a->feedforward_model,
      "nominal | a bounds file from `fit --out`: the model the feedforward evaluates (default: the config's)");
  t->add_option("--controller", a->controller, "npdsmc | npd | pdsmc | pd (default: the config's)");
  add_budget_option(t, a->budget, "Evaluations (each simulates every scenario); default: the config's");
  t->add_option("--threads", a->threads, "Worker threads")->capture_default_str();
  add_seed_option(t, a->seed, "Random seed (printed and stored in the gains file)");
  t->add_option("--pm", a->pm_deg, "Phase margin target [deg] (default: the config's constraints.margins.pm_deg)");
  t->add_option("--gm", a->gm_db, "Gain margin target [dB] (default: the config's constraints.margins.gm_db)");
  t->add_option("--ms", a->ms, "Peak sensitivity target [-] (default: the config's constraints.margins.ms)");
  t->add_option("--extra-delay", a->extra_delay,
                "Periods of delay beyond the plant's that must stay stable (default: the config's "
                "constraints.margins.extra_delay)");
  t->add_option(
       "--falsify-rounds", a->falsify_rounds,
       "Counterexample-guided rounds: falsify each result over the problem's uncertainty set, add the worst case "
       "as a scenario, tune again from the last gains (0 = off)")
      ->capture_default_str();
  t->add_option("--falsify-budget", a->falsify_budget,
                "Evaluations of each round's falsify, and of the verdict's search of the uncertainty set")
      ->capture_default_str();
  t->add_option("--out", a->out, "Gains file to write (default out/tune-PROBLEM-CONTROLLER.yaml)");
  t->add_option("--history", a->history, "CSV with one row per evaluation");
  t->add_flag("--json", a->json, "Print a JSON summary");
  t->add_flag("--quiet", a->quiet, "No progress line");
  add_report_option(t, a->report);
  cmds.push_back({t, [a] { return cmd_tune(*a); }});
});

}  // namespace
}  // namespace deltatune
