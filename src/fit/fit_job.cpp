#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <deltatune/base/errors.hpp>
#include <deltatune/fit/fit_job.hpp>
#include <deltatune/fit/log_repair.hpp>
#include <limits>

namespace deltatune {

bool FitJobOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!fit.IsValid(why)) return false;
  if (window_s && !(*window_s > 0 && std::isfinite(*window_s)))
    return fail(fmt::format("window_s {}: expected a duration > 0 s", *window_s));
  if (!(safety >= 1 && safety <= 100)) return fail(fmt::format("safety {}: expected a factor in [1, 100]", safety));
  return true;
}

namespace {

// The odd number of samples closest to a window of S seconds at period T (at least 3).
int window_samples(double S, double T) {
  const double n = std::round((S / T - 1.0) / 2.0);
  return 2 * static_cast<int>(std::clamp(n, 1.0, 1e6)) + 1;
}

// Glitches on q and tau: rejected (InputError naming the first) or, with exclude_glitches, replaced and warned about.
void screen_glitches(LogData& log, const FitJobOptions& o, const Problem& pb, const DeltaModel& model) {
  GlitchOptions go;
  // A reversal of the whole drive range on the arm inertia: the largest acceleration step the robot can make.
  go.max_accel_step = 2.0 * pb.plant.loop.torque_limit / model.I_b();
  // A torque peak can be a single sample at a low sample rate: a spike below half the drive limit is not called a
  // glitch.
  go.torque_floor = 0.5 * pb.plant.loop.torque_limit;
  const std::vector<LogGlitch> g = find_glitches(log, go);
  if (g.empty()) return;
  if (o.exclude_glitches && g.size() <= go.max_glitches) {
    exclude_glitches(log, g);
    return;
  }
  std::string more;
  for (std::size_t i = 1; i < g.size() && i <= 5; ++i) more += fmt::format("{}{}", i == 1 ? "" : ", ", g[i].line);
  if (g.size() > 6) more += ", ...";
  const bool many = g.size() > go.max_glitches;
  throw InputError(
      fmt::format("{}{}: {}", describe_glitch(log, g[0]),
                  g.size() > 1 ? fmt::format(" (and {}{} more, lines {})", many ? "at least " : "", g.size() - 1, more)
                               : std::string(),
                  many ? std::string("too many to be glitches: the channel is noisy or not a position/torque")
                       : std::string("expected a sample consistent with its neighbours: fix the row, or pass "
                                     "--outliers exclude to replace it by its neighbours' value")));
}

// Reads the log with the problem's physical ranges, resamples it (resample) and screens it for glitches.
LogData read_fit_log(const FitJobOptions& o, const ProblemSetup& setup) {
  const Problem& pb = setup.problem;
  LogReadOptions lo;
  lo.gear_ratio = pb.robot.gear_ratio;
  // With window_s the window in samples is known only once the period is: fit_log checks the length then.
  lo.min_samples = o.window_s ? 5 : static_cast<std::size_t>(o.fit.filter.window);
  // A torque above twice the drive's peak is not physical: the usual cause is a units mistake (motor vs joint side
  // differ by r_g = 12).
  lo.max_abs_tau = 2.0 * pb.plant.loop.torque_limit;
  lo.max_abs_qdot = pb.sim.max_joint_speed;
  if (o.resample) lo.max_jitter = std::numeric_limits<double>::infinity();
  LogData log = o.log_text ? parse_log(*o.log_text, o.log, lo) : read_log(o.log, lo);
  if (o.resample && log.jitter > 1e-6) log = resample_log(log, o.fit.torque_hold);
  screen_glitches(log, o, pb, setup.model);
  return log;
}

}  // namespace

FitSpeedPeaks speed_peaks(const LogData& log, const Trajectory& reference, double filtered) {
  FitSpeedPeaks p;
  p.filtered = filtered;
  if (log.qdot)
    for (const Vec3& v : *log.qdot) p.unfiltered = std::max(p.unfiltered, v.norm());
  for (std::size_t k = 1; k + 1 < log.size(); ++k)
    p.unfiltered = std::max(p.unfiltered, ((log.q[k + 1] - log.q[k - 1]) / (log.t[k + 1] - log.t[k - 1])).norm());
  for (const TrajectorySample& s : reference.samples()) p.reference = std::max(p.reference, s.qdot.norm());
  return p;
}

FitSummary run_fit_job(const ProblemSetup& setup, const FitJobOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument("fit job options: " + why);
  const LogData log = read_fit_log(options, setup);
  FitOptions fo = options.fit;
  if (options.window_s) {
    fo.filter.window = window_samples(*options.window_s, log.period);
    if (!fo.IsValid(&why))
      throw InputError(fmt::format("--window-s {}: {} samples at the log's {:.6g} ms period: {}", *options.window_s,
                                   fo.filter.window, log.period * 1e3, why));
  }
  FitSummary s = fit_log(log, setup.model, fo);
  const FitSpeedPeaks p = speed_peaks(log, setup.trajectory, s.V_m.value);
  const double peak = std::max({p.filtered, p.unfiltered, p.reference});
  s.V_m.note = fmt::format(
      "{:g} x max(filtered {:.5g}, unfiltered {:.5g}, reference {:.5g} rad/s) (fit --safety); "
      "filtered: {}",
      options.safety, p.filtered, p.unfiltered, p.reference, s.V_m.note);
  s.V_m.value = options.safety * peak;
  if (s.l_d) {  // the run that made the log reaches its max ||d||: a later run needs the margin as V_m does
    s.l_d->note = fmt::format("{:g} x {:.5g} N m (fit --safety); {}", options.safety, s.l_d->value, s.l_d->note);
    s.l_d->value *= options.safety;
  }
  return s;
}

}  // namespace deltatune
