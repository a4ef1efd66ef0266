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
#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/log_repair.hpp>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <fmt/format.h>
#include <memory>

#include <deltatune/report/reports.hpp>

#include "cli_common.hpp"
#include "report_option.hpp"

namespace fs = std::filesystem;

namespace deltatune {
namespace {

struct FitArgs {
  std::string log, problem, out, identify = "all", loss = "huber", reference = "nominal", torque_hold = "zoh",
      periodic = "auto", outliers = "reject";
  double quantile = 0.999, min_speed = FitOptions{}.min_speed, coulomb_velocity = 0, window_s = 0;
  int window = SavGolSpec{}.window, order = SavGolSpec{}.order;
  long long max_id_samples = static_cast<long long>(FitOptions{}.max_identification_samples);
  bool no_hf = false, json = false, resample = false;
  CLI::Option* coulomb_opt = nullptr;
  CLI::Option* window_s_opt = nullptr;
  ReportFlag report;  // fit --report [DIR]
};

FitJsonCommand fit_json_command(const FitArgs& a) { return {a.problem, a.torque_hold, a.periodic, a.out}; }

// The odd number of samples closest to a window of S seconds at period T (at least 3).
int window_samples(double S, double T) {
  const double n = std::round((S / T - 1.0) / 2.0);
  return 2 * static_cast<int>(std::clamp(n, 1.0, 1e6)) + 1;
}

// Glitches on q and tau: rejected (exit 2 naming the first) or, with --outliers exclude, replaced and warned about.
void screen_glitches(LogData& log, const FitArgs& a, const Problem& pb) {
  GlitchOptions go;
  // A reversal of the whole drive range on the arm inertia: the largest acceleration step the robot can make.
  go.max_accel_step = 2.0 * pb.plant.torque_limit / DeltaModel(pb.robot).I_b();
  // A torque peak can be a single sample at a low sample rate: a spike below half the drive limit is not called a
  // glitch.
  go.torque_floor = 0.5 * pb.plant.torque_limit;
  const std::vector<LogGlitch> g = find_glitches(log, go);
  if (g.empty()) return;
  if (a.outliers == "exclude" && g.size() <= go.max_glitches) {
    exclude_glitches(log, g);
    return;
  }
  std::string more;
  for (std::size_t i = 1; i < g.size() && i <= 5; ++i) more += fmt::format("{}{}", i == 1 ? "" : ", ", g[i].line);
  if (g.size() > 6) more += ", ...";
  throw InputError(fmt::format(
      "{}{}: {}", describe_glitch(log, g[0]),
      g.size() > 1 ? fmt::format(" (and {}{} more, lines {})", g.size() > go.max_glitches ? "at least " : "", g.size() - 1, more)
                   : std::string(),
      g.size() > go.max_glitches ? std::string("too many to be glitches: the channel is noisy or not a position/torque")
                                 : std::string("expected a sample consistent with its neighbours: fix the row, or pass "
                                               "--outliers exclude to replace it by its neighbours' value")));
}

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

// Reads the log with the problem's physical ranges, resamples it (--resample) and screens it for glitches.
LogData read_fit_log(const FitArgs& a, const Problem& pb) {
  LogReadOptions lo;
  lo.gear_ratio = pb.robot.gear_ratio;
  // With --window-s the window in samples is known only once the period is: fit_log checks the length then.
  lo.min_samples = a.window_s_opt && a.window_s_opt->count() > 0 ? 5 : static_cast<std::size_t>(a.window);
  // A torque above twice the drive's peak is not physical: the usual cause is a units mistake (motor vs joint side
  // differ by r_g = 12).
  lo.max_abs_tau = 2.0 * pb.plant.torque_limit;
  lo.max_abs_qdot = pb.sim.max_joint_speed;
  if (a.resample) lo.max_jitter = std::numeric_limits<double>::infinity();
  LogData log = read_log(a.log, lo);
  if (a.resample && log.jitter > 1e-6) log = resample_log(log, a.torque_hold == "zoh" ? InputHold::zoh : InputHold::sample);
  screen_glitches(log, a, pb);
  return log;
}

int run_fit(FitArgs& a) {
  const Problem pb = load_problem(a.problem);
  const std::string report_dir = prepare_report_dir(a.report, pb.name, "fit");
  const DeltaModel model(pb.robot);

  FitOptions o;
  o.filter = {a.window, a.order};
  try {
    o.identify = parse_identify_list(a.identify);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("--identify: {}", e.what()));
  }
  try {
    o.loss = parse_robust_loss(a.loss);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("--loss: {}", e.what()));
  }
  try {
    parse_periodic(a.periodic, o);
  } catch (const std::invalid_argument& e) {
    throw InputError(fmt::format("--periodic: {}", e.what()));
  }
  if (a.reference == "nominal") o.reference = ReferenceModel::nominal;
  else if (a.reference == "identified") o.reference = ReferenceModel::identified;
  else throw InputError(fmt::format("--reference {}: expected nominal or identified", a.reference));
  if (a.torque_hold == "zoh") o.torque_hold = InputHold::zoh;
  else if (a.torque_hold == "sample") o.torque_hold = InputHold::sample;
  else throw InputError(fmt::format("--torque-hold {}: expected zoh or sample", a.torque_hold));
  o.quantile = a.quantile;
  o.min_speed = a.min_speed;
  o.coulomb_velocity = a.coulomb_opt && a.coulomb_opt->count() > 0 ? a.coulomb_velocity : pb.plant.coulomb_velocity;
  o.torque_limit = pb.plant.torque_limit;
  o.torque_hf_correction = !a.no_hf;
  std::string err;
  if (!o.IsValid(&err)) {
    // Name the option the user typed.
    const std::string key = err.substr(0, err.find_first_of(" :"));
    std::string opt = key == "filter" ? (err.find("order") != std::string::npos ? "--order" : "--window") : "--" + key;
    for (char& c : opt) c = c == '_' ? '-' : c;
    throw InputError(fmt::format("{}: {}", opt, err));
  }
  check_out_file(a.out, "--out");
  if (a.outliers != "reject" && a.outliers != "exclude")
    throw InputError(fmt::format("--outliers {}: expected reject or exclude", a.outliers));
  if (a.window_s_opt && a.window_s_opt->count() > 0 && !(a.window_s > 0 && std::isfinite(a.window_s)))
    throw InputError(fmt::format("--window-s {}: expected a duration > 0 s", a.window_s));

  const LogData log = read_fit_log(a, pb);
  if (a.window_s_opt && a.window_s_opt->count() > 0) {
    o.filter.window = window_samples(a.window_s, log.period);
    if (!o.IsValid(&err))
      throw InputError(fmt::format("--window-s {}: {} samples at the log's {:.6g} ms period: {}", a.window_s,
                                   o.filter.window, log.period * 1e3, err));
  }
  if (a.max_id_samples < 0) throw InputError(fmt::format("--max-id-samples {}: expected >= 0 (0 = every sample)", a.max_id_samples));
  o.max_identification_samples = static_cast<std::size_t>(a.max_id_samples);
  const bool tty = ::isatty(2) != 0;
  o.progress = progress_line(tty);
  FitSummary s;
  {
    const StopOnSignals stop_on_signals;
    try {
      s = fit_log(log, model, o);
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
    in.command_line = command_text({"deltatune fit", a.log, "--problem " + a.problem, a.out.empty() ? "" : "--out " + a.out,
                                    a.identify != "all" ? "--identify " + a.identify : "", a.reference != "nominal" ? "--reference " + a.reference : "",
                                    "--report " + report_dir});
    in.problem_name = pb.name;
    in.problem_file = a.problem;
    in.summary = &s;
    in.console_text = s.FullReport();
    in.bounds_written = s.termination == FitSummary::Termination::success ? a.out : "";
    write_cli_report(report::fit_report(in), report_dir, a.json);
  };

  if (s.termination != FitSummary::Termination::success) {
    if (a.json) fmt::print("{}", json_text(fit_json(s, fit_json_command(a))));
    else fmt::print("{}{}\nNo bounds file written.\n", s.FullReport(), s.message);
    write_report();
    return 1;
  }
  if (!a.out.empty()) write_file_atomic(a.out, bounds_to_yaml(fit_bounds_file(s, a.problem)));
  if (a.json) {
    fmt::print("{}", json_text(fit_json(s, fit_json_command(a))));
    write_report();
    return 0;
  }
  fmt::print("deltatune fit: problem {} ({}), gear ratio {} (motor-side units)\n", pb.name, a.problem, pb.robot.gear_ratio);
  fmt::print("{}", s.FullReport());
  if (!a.out.empty())
    fmt::print("Wrote {} (bounds file for certify --bounds and tune --bounds)\n", a.out);
  else
    fmt::print("No --out given: no bounds file written.\n");
  write_report();
  return 0;
}

const bool registered = register_command(40, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<FitArgs>();
  auto* c = app.add_subcommand("fit", "Identify model parameters and fit the bounds mu, K_c, V_m, l_d from a log (Ceres)");
  c->add_option("log", a->log,
                "Log CSV (, ; or tab): t, q1..q3 [+ tau1..tau3, dq1..dq3, qd1..qd3]; units as q1[deg] in the header or "
                "'# units: q=deg, tau=motor_Nm'")
      ->required();
  c->add_option("--problem", a->problem, "Problem file (YAML): the nominal model, gear ratio, drive limit")->required();
  c->add_option("--out", a->out, "Write the bounds file (YAML) here");
  c->add_option("--identify", a->identify, "all | none | comma list of I_b, m_nt, k_b, viscous, coulomb")->capture_default_str();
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
  c->add_option("--torque-hold", a->torque_hold, "Logged torque is zoh (held over the period) | sample")->capture_default_str();
  a->coulomb_opt = c->add_option("--coulomb-velocity", a->coulomb_velocity,
                                 "v_c of the Coulomb model tanh(qdot / v_c) [rad/s] (default: the problem's plant value)");
  c->add_option("--periodic", a->periodic,
                "Periodic disturbance modelled in the identification: auto (found in the residual) | none | list of Hz")
      ->capture_default_str();
  c->add_option("--max-id-samples", a->max_id_samples,
                "A longer log is identified on every s-th sample, s = ceil(samples / this) (0 = every sample)")
      ->capture_default_str();
  c->add_flag("--no-hf-correction", a->no_hf, "Do not add the torque content above the filter cut-off to d(t)");
  c->add_flag("--json", a->json, "Print the summary as JSON");
  add_report_option(c, a->report);
  cmds.push_back({c, [a] { return run_fit(*a); }});
});

}  // namespace
}  // namespace deltatune
