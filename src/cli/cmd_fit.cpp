// `fit`: model parameters and the theorem's bounds from an experiment log (docs/design.md §10).
// Parsing, calling the fit library, printing and exit codes only.
//
//   deltatune fit LOG.csv --problem PROBLEM [--out bounds.yaml] [--identify PARAMS|none] [--quantile Q]
//                 [--window N] [--order P] [--min-speed V] [--loss huber|cauchy|none] [--reference nominal|identified]
//                 [--torque-hold zoh|sample] [--coulomb-velocity V] [--periodic auto|none|F,...] [--no-hf-correction]
//                 [--window-s S] [--resample] [--outliers reject|exclude] [--max-id-samples N] [--json]
//
// Warnings (a window too long for the motion, units that look mislabelled, a resampling, excluded glitches) go to
// stderr, one line each, and into --json's "warnings" and the bounds file's provenance.
//
// Exit codes: 0 fitted (and written with --out), 1 the identification failed (nothing written), 2 bad input
// (nothing written), 130 interrupted by Ctrl-C (nothing written). On a terminal a progress line on stderr says
// which pass over the log the fit is in.
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deltatune/fit/fit_job.hpp>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/reports.hpp>
#include <filesystem>
#include <limits>
#include <memory>

#include "cli_common.hpp"
#include "report_option.hpp"

namespace fs = std::filesystem;

namespace deltatune {
namespace {

struct FitArgs {
  std::string log, problem, out, identify = "all", loss = "huber", reference = "nominal", torque_hold = "zoh",
                                 periodic = "auto", outliers = "reject";
  double safety = kFitVmSafety, quantile = 0.999, min_speed = FitOptions{}.min_speed, coulomb_velocity = 0,
         window_s = 0;
  int window = SavGolSpec{}.window, order = SavGolSpec{}.order;
  long long max_id_samples = static_cast<long long>(FitOptions{}.max_identification_samples);
  bool no_hf = false, json = false, resample = false;
  CLI::Option* coulomb_opt = nullptr;
  CLI::Option* window_s_opt = nullptr;
  ReportFlag report;  // fit --report [DIR]
};

FitJsonCommand fit_json_command(const FitArgs& a) { return {a.problem, a.torque_hold, a.periodic, a.out}; }

// The fit's progress on a terminal: one line on stderr, overwritten, at most every 0.2 s; false (stop) once Ctrl-C
// was pressed. Off a terminal it only watches for Ctrl-C.
std::function<bool(const FitProgress&)> progress_line(bool tty) {
  auto last = std::make_shared<std::chrono::steady_clock::time_point>();
  return [tty, last](const FitProgress& p) {
    if (stop_requested().load()) return false;
    const auto now = std::chrono::steady_clock::now();
    if (!tty || (now - *last < std::chrono::milliseconds(200) && p.done != p.total)) return true;
    *last = now;
    if (p.total > 0)
      fmt::print(stderr, "\r\033[Kdeltatune fit: {} {} of {} samples ({:.0f}%)", p.stage, p.done, p.total,
                 100.0 * static_cast<double>(p.done) / static_cast<double>(p.total));
    else
      fmt::print(stderr, "\r\033[Kdeltatune fit: {} (Ceres)...", p.stage);
    std::fflush(stderr);
    return true;
  };
}

// The option as the user typed it of a "key ..." error of the fit's options.
std::string option_of(const std::string& err) {
  const std::string key = err.substr(0, err.find_first_of(" :"));
  std::string opt = key == "filter" ? (err.find("order") != std::string::npos ? "--order" : "--window") : "--" + key;
  for (char& c : opt) c = c == '_' ? '-' : c;
  return opt;
}

// The job's options from the command line's (the names are checked here, the ranges by the job's IsValid).
FitJobOptions job_options(const FitArgs& a, const Problem& pb) {
  FitJobOptions j;
  FitOptions& o = j.fit;
  o.filter = {a.window, a.order};
  auto parsed = [](const char* opt, auto parse) {
    try {
      return parse();
    } catch (const std::invalid_argument& e) {
      throw InputError(fmt::format("{}: {}", opt, e.what()));
    }
  };
  o.identify = parsed("--identify", [&] { return parse_identify_list(a.identify); });
  o.loss = parsed("--loss", [&] { return parse_robust_loss(a.loss); });
  parsed("--periodic", [&] { return parse_periodic(a.periodic, o), 0; });
  if (a.reference == "nominal")
    o.reference = ReferenceModel::nominal;
  else if (a.reference == "identified")
    o.reference = ReferenceModel::identified;
  else
    throw InputError(fmt::format("--reference {}: expected nominal or identified", a.reference));
  if (a.torque_hold == "zoh")
    o.torque_hold = InputHold::zoh;
  else if (a.torque_hold == "sample")
    o.torque_hold = InputHold::sample;
  else
    throw InputError(fmt::format("--torque-hold {}: expected zoh or sample", a.torque_hold));
  o.quantile = a.quantile;
  o.min_speed = a.min_speed;
  o.coulomb_velocity = a.coulomb_opt && a.coulomb_opt->count() > 0 ? a.coulomb_velocity : pb.plant.coulomb_velocity;
  o.torque_limit = pb.plant.loop.torque_limit;
  o.torque_hf_correction = !a.no_hf;
  if (a.max_id_samples < 0)
    throw InputError(fmt::format("--max-id-samples {}: expected >= 0 (0 = every sample)", a.max_id_samples));
  o.max_identification_samples = static_cast<std::size_t>(a.max_id_samples);
  j.log = a.log;
  if (a.window_s_opt && a.window_s_opt->count() > 0) j.window_s = a.window_s;
  j.resample = a.resample;
  if (a.outliers != "reject" && a.outliers != "exclude")
    throw InputError(fmt::format("--outliers {}: expected reject or exclude", a.outliers));
  j.exclude_glitches = a.outliers == "exclude";
  j.safety = a.safety;
  std::string err;
  if (j.IsValid(&err)) return j;
  // The job's own keys read as the option ("--window-s -1: ..."), the fit's as "--quantile: quantile 2: ...".
  const bool own = err.rfind("window_s ", 0) == 0 || err.rfind("safety ", 0) == 0;
  throw InputError(own ? option_error(err) : fmt::format("{}: {}", option_of(err), err));
}

int run_fit(FitArgs& a) {
  const Problem pb = load_problem(a.problem);
  const std::string report_dir = prepare_report_dir(a.report, pb.name, "fit");
  FitJobOptions job = job_options(a, pb);
  check_out_file(a.out, "--out");
  const ProblemSetup setup(pb);
  const bool tty = ::isatty(2) != 0;
  job.fit.progress = progress_line(tty);
  FitSummary s;
  {
    const StopOnSignals stop_on_signals;
    try {
      s = run_fit_job(setup, job);
    } catch (const FitInterrupted& e) {
      fmt::print(stderr, "{}deltatune fit: interrupted: {}; nothing written\n", tty ? "\r\033[K" : "", e.what());
      return 130;
    }
    if (tty) fmt::print(stderr, "\r\033[K");
  }
  for (const auto& w : s.warnings) fmt::print(stderr, "deltatune fit: warning: {}\n", w);
  const auto write_report = [&] {
    if (report_dir.empty()) return;
    report::FitReportInput in;
    in.command_line =
        command_text({"deltatune fit", a.log, "--problem " + a.problem, a.out.empty() ? "" : "--out " + a.out,
                      a.identify != "all" ? "--identify " + a.identify : "",
                      a.reference != "nominal" ? "--reference " + a.reference : "", "--report " + report_dir});
    in.problem_name = pb.name;
    in.problem_file = a.problem;
    in.summary = &s;
    in.console_text = s.FullReport();
    in.bounds_written = s.termination == FitSummary::Termination::success ? a.out : "";
    write_cli_report(report::fit_report(in), report_dir, a.json);
  };

  const bool ok = s.termination == FitSummary::Termination::success;
  if (ok && !a.out.empty()) write_file_atomic(a.out, bounds_to_yaml(fit_bounds_file(s, a.problem)));
  if (a.json) {
    fmt::print("{}", json_text(fit_json(s, fit_json_command(a))));
  } else if (!ok) {
    fmt::print("{}{}\nNo bounds file written.\n", s.FullReport(), s.message);
  } else {
    fmt::print("deltatune fit: problem {} ({}), gear ratio {} (motor-side units)\n{}", pb.name, a.problem,
               pb.robot.gear_ratio, s.FullReport());
    fmt::print("{}\n", a.out.empty() ? std::string("No --out given: no bounds file written.")
                                     : "Wrote " + a.out + " (bounds file for certify --bounds and tune --bounds)");
  }
  write_report();
  return ok ? 0 : 1;
}

const bool registered = register_command(40, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<FitArgs>();
  auto* c =
      app.add_subcommand("fit", "Identify model parameters and fit the bounds mu, K_c, V_m, l_d from a log (Ceres)");
  c->add_option("log", a->log,
                "Log CSV (, ; or tab): t, q1..q3 [+ tau1..tau3, dq1..dq3, qd1..qd3]; units as q1[deg] in the header or "
                "'# units: q=deg, tau=motor_Nm'")
      ->required();
  c->add_option("--problem", a->problem, "Problem file (YAML): the nominal model, gear ratio, drive limit")->required();
  c->add_option("--out", a->out, "Write the bounds file (YAML) here");
  c->add_option("--identify", a->identify, "all | none | comma list of I_b, m_nt, k_b, viscous, coulomb")
      ->capture_default_str();
  c->add_option("--quantile", a->quantile, "Q of the reported l_d quantile, in (0, 1)")->capture_default_str();
  auto* win = c->add_option("--window", a->window, "Savitzky-Golay window [samples], odd")->capture_default_str();
  a->window_s_opt = c->add_option("--window-s", a->window_s,
                                  "Savitzky-Golay window [s], rounded to the nearest odd number of samples")
                        ->excludes(win);
  c->add_flag("--resample", a->resample, "Resample a log with dropped samples or jitter onto its median period");
  c->add_option("--outliers", a->outliers,
                "A glitch in q or tau (one sample off its neighbours): reject (exit 2) | exclude (replace, warn)")
      ->capture_default_str();
  c->add_option("--order", a->order, "Savitzky-Golay polynomial order, 2..8")->capture_default_str();
  c->add_option("--min-speed", a->min_speed, "Rows with |qdot_i| below this are left out of the identification [rad/s]")
      ->capture_default_str();
  c->add_option("--loss", a->loss, "Robust loss of the identification: huber | cauchy | none")->capture_default_str();
  c->add_option("--reference", a->reference, "Model the bounds refer to: nominal (the problem's) | identified")
      ->capture_default_str();
  c->add_option("--torque-hold", a->torque_hold, "Logged torque is zoh (held over the period) | sample")
      ->capture_default_str();
  a->coulomb_opt =
      c->add_option("--coulomb-velocity", a->coulomb_velocity,
                    "v_c of the Coulomb model tanh(qdot / v_c) [rad/s] (default: the problem's plant value)");
  c->add_option("--periodic", a->periodic,
                "Periodic disturbance modelled in the identification: auto (found in the residual) | none | list of Hz")
      ->capture_default_str();
  c->add_option("--max-id-samples", a->max_id_samples,
                "A longer log is identified on every s-th sample, s = ceil(samples / this) (0 = every sample)")
      ->capture_default_str();
  c->add_option(
       "--safety", a->safety,
       "V_m = this x the largest of the log's filtered and unfiltered peak speeds and the reference's; l_d = this x "
       "the log's max ||d||; >= 1")
      ->capture_default_str();
  c->add_flag("--no-hf-correction", a->no_hf, "Do not add the torque content above the filter cut-off to d(t)");
  c->add_flag("--json", a->json, "Print the summary as JSON");
  add_report_option(c, a->report);
  cmds.push_back({c, [a] { return run_fit(*a); }});
});

}  // namespace
}  // namespace deltatune
