#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/log_checks.hpp>
#include <deltatune/sim/problem.hpp>

#include "log_bounds.hpp"
#include "log_signals.hpp"
#include "periodic.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <filesystem>
#include <fmt/format.h>
#include <numeric>
#include <set>
#include <stdexcept>

namespace deltatune {

const char* to_string(ReferenceModel r) { return r == ReferenceModel::nominal ? "nominal" : "identified"; }

const char* to_string(FitParameter::Status s) {
  switch (s) {
    case FitParameter::Status::identified: return "identified";
    case FitParameter::Status::at_bound: return "at_bound";
    case FitParameter::Status::not_excited: return "not_excited";
    case FitParameter::Status::not_requested: return "not_requested";
    case FitParameter::Status::no_torque: return "no_torque";
    case FitParameter::Status::unreliable: return "unreliable";
  }
  return "?";
}

const char* to_string(FitSummary::Termination t) {
  return t == FitSummary::Termination::success ? "success" : "identification_failed";
}

bool FitOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  std::string e;
  if (!filter.IsValid(&e, 2)) return fail("filter " + e);
  std::set<std::string> seen;
  for (const auto& g : identify) {
    if (std::find(std::begin(kFitGroups), std::end(kFitGroups), g) == std::end(kFitGroups))
      return fail(
          fmt::format("identify: unknown parameter '{}': expected a subset of I_b, m_nt, k_b, viscous, coulomb", g));
    if (!seen.insert(g).second) return fail(fmt::format("identify: '{}' is listed twice", g));
  }
  if (!(quantile > 0 && quantile < 1)) return fail(fmt::format("quantile = {}: expected a value in (0, 1)", quantile));
  if (!(coulomb_velocity > 0) || !std::isfinite(coulomb_velocity))
    return fail(fmt::format("coulomb_velocity = {} rad/s: expected > 0", coulomb_velocity));
  if (!(loss_scale >= 0) || !std::isfinite(loss_scale))
    return fail(fmt::format("loss_scale = {} N m: expected >= 0 (0 = automatic)", loss_scale));
  if (max_iterations < 1) return fail(fmt::format("max_iterations = {}: expected >= 1", max_iterations));
  if (!(rank_tolerance > 0 && rank_tolerance < 1))
    return fail(fmt::format("rank_tolerance = {}: expected a value in (0, 1)", rank_tolerance));
  if (!(max_relative_se > 0)) return fail(fmt::format("max_relative_se = {}: expected > 0", max_relative_se));
  if (!(mass_bound_factor > 1)) return fail(fmt::format("mass_bound_factor = {}: expected > 1", mass_bound_factor));
  if (!(torque_limit > 0)) return fail(fmt::format("torque_limit = {} N m: expected > 0", torque_limit));
  if (!(min_speed >= 0) || !std::isfinite(min_speed))
    return fail(fmt::format("min_speed = {} rad/s: expected >= 0", min_speed));
  if (!(hf_max_relative_se > 0)) return fail(fmt::format("hf_max_relative_se = {}: expected > 0", hf_max_relative_se));
  if (!(max_residual_share > 0)) return fail(fmt::format("max_residual_share = {}: expected > 0", max_residual_share));
  if (periodic == Periodic::given) {
    if (periodic_frequencies.empty()) return fail("periodic: no frequency given (expected auto, none or a list of Hz)");
    for (std::size_t a = 0; a < periodic_frequencies.size(); ++a) {
      const double f = periodic_frequencies[a];
      if (!(f > 0) || !std::isfinite(f)) return fail(fmt::format("periodic: frequency {} Hz: expected > 0", f));
      for (std::size_t b = 0; b < a; ++b)
        if (periodic_frequencies[b] == f) return fail(fmt::format("periodic: {} Hz is listed twice", f));
    }
  }
  if (max_periodic < 1 || max_periodic > 4) return fail(fmt::format("max_periodic = {}: expected 1..4", max_periodic));
  if (!(periodic_min_share > 0 && periodic_min_share < 1))
    return fail(fmt::format("periodic_min_share = {}: expected a value in (0, 1)", periodic_min_share));
  if (!(max_window_share > 0 && max_window_share < 1))
    return fail(fmt::format("max_window_share = {}: expected a value in (0, 1)", max_window_share));
  if (reference == ReferenceModel::identified && identify.empty())
    return fail("reference = identified needs identification (identify is none)");
  return true;
}

namespace {

// The items of a comma list, each trimmed of spaces ("a, b" -> {"a", "b"}; "a," -> {"a", ""}).
std::vector<std::string> comma_items(const std::string& list) {
  std::vector<std::string> out;
  std::size_t s = 0;
  while (s <= list.size()) {
    std::size_t c = list.find(',', s);
    if (c == std::string::npos) c = list.size();
    std::string item = list.substr(s, c - s);
    item.erase(0, item.find_first_not_of(' '));
    item.erase(item.find_last_not_of(' ') + 1);
    out.push_back(std::move(item));
    s = c + 1;
  }
  return out;
}

}  // namespace

std::vector<std::string> parse_identify_list(const std::string& list) {
  if (list == "none") return {};
  if (list == "all") return {std::begin(kFitGroups), std::end(kFitGroups)};
  std::vector<std::string> out;
  for (const std::string& item : comma_items(list)) {
    if (std::find(std::begin(kFitGroups), std::end(kFitGroups), item) == std::end(kFitGroups))
      throw std::invalid_argument(fmt::format(
          "unknown parameter '{}' in '{}': expected all, none, or a comma list of I_b, m_nt, k_b, viscous, coulomb",
          item, list));
    if (std::find(out.begin(), out.end(), item) != out.end())
      throw std::invalid_argument(fmt::format("'{}' is listed twice in '{}'", item, list));
    out.push_back(item);
  }
  return out;
}

void parse_periodic(const std::string& text, FitOptions& o) {
  o.periodic_frequencies.clear();
  o.periodic = text == "auto" ? FitOptions::Periodic::automatic
               : text == "none" ? FitOptions::Periodic::none
                                : FitOptions::Periodic::given;
  if (o.periodic != FitOptions::Periodic::given) return;
  for (const std::string& item : comma_items(text)) {
    std::size_t used = 0;
    double f = 0;
    try {
      f = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !(f > 0) || !std::isfinite(f))
      throw std::invalid_argument(
          fmt::format("'{}' in '{}': expected auto, none, or a comma list of frequencies > 0 Hz", item, text));
    o.periodic_frequencies.push_back(f);
  }
}

namespace {

using fit_detail::compute_bounds;
using fit_detail::detect_periodic;
using fit_detail::for_each_block;
using fit_detail::lumped_dynamics;
using fit_detail::periodic_columns;
using fit_detail::PeriodicSearch;
using fit_detail::report_progress;
using fit_detail::RowRef;
using fit_detail::savgol_cutoff_hz;
using fit_detail::SampleBlock;
using fit_detail::SampleGeometry;
using fit_detail::SignalFilter;

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Which of the nine parameters a group selects.
std::vector<int> group_indices(const std::string& g) {
  if (g == "I_b") return {0};
  if (g == "m_nt") return {1};
  if (g == "k_b") return {2};
  if (g == "viscous") return {3, 4, 5};
  return {6, 7, 8};
}

// ---- fit_log's stages ------------------------------------------------------------------------------------------

// The nine parameters at their nominal values, not requested.
void init_parameters(FitSummary& S, const double (&nominal_theta)[kFitParams]) {
  S.parameters.resize(kFitParams);
  for (int j = 0; j < kFitParams; ++j) {
    FitParameter& P = S.parameters[j];
    P.name = kFitParamNames[j];
    P.unit = kFitParamUnits[j];
    P.nominal = nominal_theta[j];
    P.value = nominal_theta[j];
    P.status = FitParameter::Status::not_requested;
  }
}

// The linear regression tau_i = Y_i theta of (R1), one row per (sample k, joint i) with |qdot_i| >= min_speed, on
// every stride-th sample of the log (FitOptions::max_identification_samples). RowRef::k and t index that subsample.
struct Regression {
  Regressor Y;
  Eigen::VectorXd y;
  std::vector<RowRef> rows;
  std::size_t stride = 1;
  std::vector<double> t;   // [s] of the subsample's samples
  double period = 0;       // [s] between them
  std::vector<double> y_rows, Y_rows;  // while building: y, and Y row by row
};

// Appends the rows of the block's samples that the subsample takes.
void add_regression_rows(const LogData& log, const SampleBlock& b, double g, const FitOptions& opt, Regression& R) {
  for (std::size_t n = 0; n < b.size; ++n) {
    const std::size_t k = b.k0 + n;
    if (k % R.stride != 0) continue;
    const std::size_t s = R.t.size();
    R.t.push_back(log.t[k]);
    // (R1): tau_i = Y_i theta.
    const SampleGeometry& geo = b.geo[n];
    const Vec3 mcol = geo.JtJ * b.qdd[n] + geo.JtJdot * b.qd[n] + g * geo.Jtez;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(b.qd[n][i]) < opt.min_speed) continue;
      double row[kFitParams] = {};
      row[0] = b.qdd[n][i];
      row[1] = mcol[i];
      row[2] = -std::cos(b.q[n][i]);
      row[3 + i] = b.qd[n][i];
      row[6 + i] = std::tanh(b.qd[n][i] / opt.coulomb_velocity);
      R.Y_rows.insert(R.Y_rows.end(), std::begin(row), std::end(row));
      R.y_rows.push_back(b.tau[n][i]);
      R.rows.push_back({s, i});
    }
  }
}

// The regressor and the right-hand side from the rows built (row-major: the rows are copied as they are).
void finish_regression(const LogData& log, Regression& R) {
  const auto rows = static_cast<Eigen::Index>(R.y_rows.size());
  R.Y = Eigen::Map<const Regressor>(R.Y_rows.data(), rows, kFitParams);
  R.y = Eigen::Map<const Eigen::VectorXd>(R.y_rows.data(), rows);
  std::vector<double>().swap(R.Y_rows);
  std::vector<double>().swap(R.y_rows);
  R.period = log.period * static_cast<double>(R.stride);
}

// Solver options: the requested parameters free, physical bounds, the robust loss.
LinearFitOptions solver_options(const std::vector<bool>& requested, const double (&nominal_theta)[kFitParams],
                                const FitOptions& opt) {
  LinearFitOptions lo;
  lo.free = requested;
  lo.theta0 = Eigen::Map<const Eigen::VectorXd>(nominal_theta, kFitParams);
  lo.lower = Eigen::VectorXd::Zero(kFitParams);  // masses, lever and friction are physically >= 0
  lo.upper.resize(kFitParams);
  for (int j = 0; j < 3; ++j) lo.upper[j] = opt.mass_bound_factor * nominal_theta[j];
  // A joint whose friction exceeded the drive limit at 1 rad/s (viscous) or at rest (Coulomb) could not move.
  for (int j = 3; j < 6; ++j) lo.upper[j] = opt.torque_limit / 1.0;
  for (int j = 6; j < 9; ++j) lo.upper[j] = opt.torque_limit;
  lo.loss = opt.loss;
  lo.loss_scale = opt.loss_scale;
  lo.max_iterations = opt.max_iterations;
  return lo;
}

// Holds parameter j at its nominal value, reported as not excited for the reason given.
void hold_parameter(FitSummary& S, LinearFitOptions& lo, int j, std::string why) {
  lo.free[j] = false;
  S.parameters[j].status = FitParameter::Status::not_excited;
  S.parameters[j].note = std::move(why);
}

// Excitation, before solving: zero columns, then near-collinear directions of the column-scaled regressor. Sets
// S.condition_number (0 when not finite).
void hold_unexcited(const Regressor& Y, LinearFitOptions& lo, FitSummary& S, const FitOptions& opt) {
  Eigen::VectorXd colnorm = Y.colwise().norm().transpose();
  for (int j = 0; j < kFitParams; ++j)
    if (lo.free[j] && !(colnorm[j] > 0))
      hold_parameter(S, lo, j, "its regressor column is zero along the log (no motion to excite it)");
  for (int pass = 0; pass < kFitParams; ++pass) {
    std::vector<int> F;
    for (int j = 0; j < kFitParams; ++j)
      if (lo.free[j]) F.push_back(j);
    if (F.empty()) break;
    Eigen::MatrixXd Gm(F.size(), F.size());
    for (std::size_t a = 0; a < F.size(); ++a)
      for (std::size_t b = 0; b <= a; ++b)
        Gm(a, b) = Gm(b, a) = Y.col(F[a]).dot(Y.col(F[b])) / (colnorm[F[a]] * colnorm[F[b]]);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Gm);
    const Eigen::VectorXd sv = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
    S.condition_number = sv[0] > 0 ? sv[sv.size() - 1] / sv[0] : std::numeric_limits<double>::infinity();
    if (sv[0] >= opt.rank_tolerance * sv[sv.size() - 1]) break;
    // The weakest direction: hold the parameter that dominates it, name the ones it is confused with.
    const Eigen::VectorXd v = es.eigenvectors().col(0);
    Eigen::Index worst = 0;
    v.cwiseAbs().maxCoeff(&worst);
    std::string with;
    for (Eigen::Index a = 0; a < v.size(); ++a)
      if (a != worst && std::abs(v[a]) > 0.1) with += (with.empty() ? "" : ", ") + std::string(kFitParamNames[F[a]]);
    hold_parameter(S, lo, F[worst],
                   fmt::format("collinear with {} along the log (scaled singular value {:.1e} of the largest); held "
                               "at nominal",
                               with.empty() ? "the other parameters" : with, sv[0] / sv[sv.size() - 1]));
  }
  if (!std::isfinite(S.condition_number)) S.condition_number = 0;
}

// --periodic F,...: each frequency below Nyquist, with a period in the log, and 1/T from the others. Over less than
// a period a sinusoid is a slow trend that (R1)'s gravity and friction terms also fit, and two frequencies closer
// than 1/T cannot be told apart over the log (the periodogram's resolution).
void check_given_frequencies(const std::vector<double>& freqs, double T, double h) {
  for (std::size_t a = 0; a < freqs.size(); ++a) {
    const double f = freqs[a];
    if (!(f < 0.5 / h))
      throw std::invalid_argument(
          fmt::format("periodic (--periodic): {} Hz is not below the log's Nyquist frequency {:.6g} Hz", f, 0.5 / h));
    if (f * T < 1.0)
      throw std::invalid_argument(
          fmt::format("periodic (--periodic): {} Hz has {:.3g} periods in the {:.4g} s log: expected at least one "
                      "({:.4g} Hz or more)",
                      f, f * T, T, 1.0 / T));
    for (std::size_t b = 0; b < a; ++b)
      if (std::abs(f - freqs[b]) * T < 1.0)
        throw std::invalid_argument(fmt::format(
            "periodic (--periodic): {} Hz and {} Hz are closer than 1/T = {:.4g} Hz: not separable over this log", f,
            freqs[b], 1.0 / T));
  }
}

// The periodic components to model (FitOptions::periodic): given, or found in the residual (notes of rejected
// peaks go to S.notes). shares: of the (R1)-only residual, NaN when given.
void select_periodic(const Regression& R, const LinearFitOptions& lo, const LogData& log, const FitOptions& opt,
                     FitSummary& S, std::vector<double>& freqs, std::vector<double>& shares) {
  const double h = log.period;
  if (opt.periodic == FitOptions::Periodic::given) {
    check_given_frequencies(opt.periodic_frequencies, log.t.back() - log.t.front(), h);
    freqs = opt.periodic_frequencies;
    shares.assign(freqs.size(), std::numeric_limits<double>::quiet_NaN());
  } else if (opt.periodic == FitOptions::Periodic::automatic) {
    // On a subsample (stride > 1) only frequencies below its Nyquist frequency can be told apart from their aliases.
    const double f_max = std::min(savgol_cutoff_hz(opt.filter, h), 0.5 / R.period);
    const PeriodicSearch ps = detect_periodic(R.Y, R.y, lo.free, R.rows, R.t, R.t.size(), R.period, f_max, opt);
    freqs = ps.frequencies;
    shares = ps.shares;
    S.notes.insert(S.notes.end(), ps.notes.begin(), ps.notes.end());
  }
}

// Six nuisance columns per periodic component, after the nine, free and bounded by twice the drive limit (a
// disturbance amplitude beyond that would have stalled the robot).
void add_periodic_columns(const std::vector<double>& freqs, const std::vector<RowRef>& rows,
                          const std::vector<double>& t, double torque_limit, Regressor& Y, LinearFitOptions& lo) {
  if (freqs.empty()) return;
  const Eigen::Index p_all = kFitParams + 6 * static_cast<Eigen::Index>(freqs.size());
  Y.conservativeResize(Eigen::NoChange, p_all);
  for (std::size_t m = 0; m < freqs.size(); ++m)
    periodic_columns(freqs[m], rows, t, Y, kFitParams + 6 * static_cast<Eigen::Index>(m));
  lo.free.resize(p_all, true);
  lo.nuisance.assign(p_all, false);
  std::fill(lo.nuisance.begin() + kFitParams, lo.nuisance.end(), true);
  lo.theta0.conservativeResize(p_all);
  lo.lower.conservativeResize(p_all);
  lo.upper.conservativeResize(p_all);
  lo.theta0.tail(p_all - kFitParams).setZero();
  lo.lower.tail(p_all - kFitParams).setConstant(-2.0 * torque_limit);
  lo.upper.tail(p_all - kFitParams).setConstant(2.0 * torque_limit);
}

// The solved physical parameters into S.parameters: value, standard error, identified or at its bound.
void record_parameters(const LinearFitResult& fr, const LinearFitOptions& lo, FitSummary& S) {
  for (int j = 0; j < kFitParams; ++j) {
    if (!lo.free[j]) continue;
    FitParameter& P = S.parameters[j];
    P.value = fr.theta[j];
    P.std_error = fr.std_error[j];
    P.status = fr.at_bound[j] ? FitParameter::Status::at_bound : FitParameter::Status::identified;
    if (fr.at_bound[j])
      P.note = fmt::format("on its bound [{:.4g}, {:.4g}] {}: the standard error ignores the bound", lo.lower[j],
                           lo.upper[j], P.unit);
    if (!fr.covariance_ok) P.note += (P.note.empty() ? "" : "; ") + std::string("covariance not computable");
  }
}

// The solved periodic components: amplitude and phase per joint, w_i = A_i sin(2 pi f t + phi_i), and a note.
void record_periodic(const LinearFitResult& fr, const std::vector<double>& freqs, const std::vector<double>& shares,
                     const FitOptions& opt, FitSummary& S) {
  for (std::size_t m = 0; m < freqs.size(); ++m) {
    PeriodicComponent pc;
    pc.frequency = freqs[m];
    pc.detected = opt.periodic == FitOptions::Periodic::automatic;
    pc.residual_share = shares[m];
    for (int i = 0; i < 3; ++i) {
      const int ja = kFitParams + 6 * static_cast<int>(m) + 2 * i, jb = ja + 1;
      const double a = fr.theta[ja], b = fr.theta[jb], A = std::hypot(a, b);
      pc.sin_coef[i] = a;
      pc.cos_coef[i] = b;
      pc.amplitude[i] = A;
      pc.phase[i] = std::atan2(b, a);
      // Delta method; the sin and cos columns are nearly orthogonal over >= 2 periods, so their covariance is
      // neglected.
      if (fr.std_error[ja] && fr.std_error[jb] && A > 0)
        pc.amplitude_se[i] = std::hypot(a * *fr.std_error[ja], b * *fr.std_error[jb]) / A;
    }
    S.periodic.push_back(pc);
  }
  if (S.periodic.empty()) return;
  std::string list;
  for (const auto& pc : S.periodic)
    list += fmt::format("{}{:.4g} Hz (amplitude {:.3g}, {:.3g}, {:.3g} N m)", list.empty() ? "" : "; ", pc.frequency,
                        pc.amplitude[0], pc.amplitude[1], pc.amplitude[2]);
  S.notes.push_back(fmt::format(
      "Periodic disturbance modelled in the identification ({}): {}. Its sine and cosine terms are nuisance "
      "parameters, so that it does not bias (R1)'s; it stays part of d(t) and l_d.",
      opt.periodic == FitOptions::Periodic::automatic ? "found in the residual, --periodic auto" : "--periodic", list));
}

// A residual this large is torque the model does not explain (an external disturbance, unmodelled dynamics). If it
// correlates with the motion, the estimates are biased beyond their standard errors.
void note_large_residual(const FitOptions& opt, FitSummary& S) {
  if (!(S.residual_rms > 0.1 * S.torque_rms)) return;
  S.notes.push_back(fmt::format(
      "The identification leaves a residual of RMS {:.3g} N m, {:.0f}% of the torque RMS {:.3g} N m: torque the "
      "model (R1) does not explain, such as an external disturbance. Where it correlates with the motion, the "
      "parameters are biased beyond their standard errors; identify on a log without external disturbance "
      "(the bounds do not depend on it with the nominal reference){}.",
      S.residual_rms, 100 * S.residual_rms / S.torque_rms, S.torque_rms,
      opt.periodic == FitOptions::Periodic::automatic && S.periodic.empty()
          ? "; --periodic auto found no periodic component that explains it (a periodic one needs at least four "
            "periods in the log), --periodic F models one at F Hz"
          : ""));
}

// A residual above FitOptions::max_residual_share of the torque RMS: no solved parameter is labelled identified.
void distrust_on_residual(const FitOptions& opt, FitSummary& S) {
  if (!(S.residual_rms > opt.max_residual_share * S.torque_rms)) return;
  for (FitParameter& P : S.parameters) {
    if (P.status != FitParameter::Status::identified) continue;
    P.status = FitParameter::Status::unreliable;
    P.note += fmt::format(
        "{}the residual RMS {:.3g} N m is {:.0f}% of the torque RMS (above {:.0f}%): the standard error "
        "does not bound this estimate's error",
        P.note.empty() ? "" : "; ", S.residual_rms, 100 * S.residual_rms / S.torque_rms, 100 * opt.max_residual_share);
  }
}

// Step 2 of fit.hpp: identification of (R1) with Ceres, on a log with torques and a non-empty --identify.
void identify(const LogData& log, Regression& R, const std::vector<bool>& requested,
              const double (&nominal_theta)[kFitParams], const FitOptions& opt, FitSummary& S) {
  S.identification_run = true;
  S.identification_rows = R.rows.size();
  S.identification_stride = R.stride;
  S.identification_samples = R.t.size();
  LinearFitOptions lo = solver_options(requested, nominal_theta, opt);
  hold_unexcited(R.Y, lo, S, opt);
  if (std::none_of(lo.free.begin(), lo.free.end(), [](bool b) { return b; })) {
    S.notes.push_back("No parameter was excited enough to identify: the nominal model is kept.");
    return;
  }
  std::vector<double> freqs, shares;
  select_periodic(R, lo, log, opt, S, freqs, shares);
  add_periodic_columns(freqs, R.rows, R.t, opt.torque_limit, R.Y, lo);

  // Solve; inside, a parameter whose relative standard error is above max_relative_se is held at nominal and the
  // rest re-solved, worst first, so no estimate is given a precision the log does not support.
  lo.max_relative_se = opt.max_relative_se;
  const LinearFitResult fr = solve_linear_robust(R.Y, R.y, lo);
  S.time_ceres_setup = fr.time_setup;
  S.time_ceres_solve = fr.time_solve;
  S.time_covariance = fr.time_covariance;
  for (int j = 0; j < kFitParams; ++j)
    if (!fr.held_reason[j].empty())
      hold_parameter(S, lo, j,
                     fmt::format("{}: the log does not excite it; held at the nominal {:.5g} {}", fr.held_reason[j],
                                 nominal_theta[j], kFitParamUnits[j]));
  S.solver = fr.termination;
  S.solver_message = fr.message;
  S.iterations = fr.iterations;
  S.residual_rms = fr.rms_residual;
  S.sigma = std::sqrt(fr.sigma2);
  S.loss_scale = fr.loss_scale;
  if (fr.termination == SolveTermination::failure &&
      std::none_of(fr.free.begin(), fr.free.end(), [](bool b) { return b; })) {
    S.notes.push_back("No parameter was excited enough to identify: the nominal model is kept.");
    return;
  }
  if (fr.termination == SolveTermination::failure) {
    S.termination = FitSummary::Termination::identification_failed;
    S.message = "identification failed: " + fr.message;
    return;
  }
  record_parameters(fr, lo, S);
  record_periodic(fr, freqs, shares, opt, S);
  S.identified_model = {S.parameters[0].value, S.parameters[1].value, S.parameters[2].value};
  S.torque_rms = std::sqrt(R.y.squaredNorm() / static_cast<double>(R.y.size()));
  note_large_residual(opt, S);
  distrust_on_residual(opt, S);
  if (opt.reference == ReferenceModel::identified) S.reference_model = S.identified_model;
}

// What the passes over the log before the identification gather for the checks.
struct LogScan {
  double vmax = 0;                           // max ||qdot|| [rad/s]
  std::size_t moving = 0;                    // samples with ||qdot|| above 5% of vmax
  double dq_s2 = 0, dq_num = 0, dq_den = 0;  // logged dq against the filtered qdot
  double tau_num = 0, tau_den = 0;           // filtered torque against the nominal model's inverse dynamics
  // The filtered signals of every check_stride-th sample, for the wiring checks (log_checks.hpp): all samples of a
  // log up to max_identification_samples, the same bound on the number kept for a longer one.
  std::size_t check_stride = 1;
  std::vector<Vec3> q, qd, qdd, tau;
};

// The first pass (qdot only): the largest speed, against which check_window counts the samples that move.
double max_speed(const LogData& log, const SignalFilter& sf, const FitOptions& opt) {
  double vmax = 0;
  for_each_block(log, sf, nullptr, true, "speeds", opt, [&](const SampleBlock& b) {
    for (std::size_t n = 0; n < b.size; ++n) vmax = std::max(vmax, b.qd[n].norm());
  });
  return vmax;
}

// The second pass: the geometry of every sample (InputError outside the workspace), the checks' sums, and the
// identification's rows when R is given.
void scan_log(const LogData& log, const SignalFilter& sf, const DeltaModel& model, const FitOptions& opt,
              const FitSummary& S, LogScan& c, Regression* R) {
  const LumpedParams nom = S.nominal_model;
  const double g = model.gravity();
  Mat3 M, C;
  Vec3 G;
  for_each_block(log, sf, &model, false, "filters", opt, [&](const SampleBlock& b) {
    for (std::size_t n = 0; n < b.size; ++n) {
      const std::size_t k = b.k0 + n;
      const Vec3& qd = b.qd[n];
      c.moving += qd.norm() > 0.05 * c.vmax ? 1 : 0;
      if (S.has_torque && k % c.check_stride == 0) {
        c.q.push_back(b.q[n]);
        c.qd.push_back(qd);
        c.qdd.push_back(b.qdd[n]);
        c.tau.push_back(b.tau[n]);
      }
      if (S.has_velocity) {
        const Vec3& logged = (*log.qdot)[k];
        c.dq_s2 += (logged - qd).squaredNorm();
        c.dq_num += logged.dot(qd);
        c.dq_den += qd.squaredNorm();
      }
      if (S.has_torque) {
        lumped_dynamics(nom, g, b.geo[n], b.q[n], M, C, G);
        const Vec3 tn = M * b.qdd[n] + C * qd + G;
        c.tau_num += b.tau[n].dot(tn);
        c.tau_den += tn.squaredNorm();
      }
    }
    if (R) add_regression_rows(log, b, g, opt, *R);
  });
}

// The window's share of the log's motion (FitOptions::max_window_share): warns when the filters span too much of it.
void check_window(const LogData& log, const LogScan& c, const FitOptions& opt, FitSummary& S) {
  if (!(c.vmax > 0)) return;  // no motion at all: the identification says what is not excited
  S.motion_time = static_cast<double>(c.moving) * log.period;
  const double window_s = opt.filter.window * log.period;
  S.window_share = window_s / S.motion_time;  // motion_time >= one period: the sample at vmax moves
  if (S.window_share <= opt.max_window_share) return;
  // The odd window that spans max_window_share of the motion.
  const int w =
      std::max(opt.filter.order + 2 + (opt.filter.order % 2 == 0 ? 1 : 0),
               2 * static_cast<int>(std::floor((opt.max_window_share * S.motion_time / log.period - 1) / 2)) + 1);
  S.warnings.push_back(fmt::format(
      "{}: the filter window of {} samples ({:.4g} ms at the log's {:.4g} ms period) spans {:.3g}% of the log's {:.4g} "
      "s of "
      "motion, more than {:.3g}%: the filters smooth the motion itself, so the parameters are biased beyond their "
      "standard errors; use a window of at most {} samples ({:.4g} ms, --window-s) or a log sampled faster",
      log.path, opt.filter.window, window_s * 1e3, log.period * 1e3, 100 * S.window_share, S.motion_time,
      100 * opt.max_window_share, w, w * log.period * 1e3));
}

// Units sanity (torques): the filtered torque against the nominal model's inverse dynamics M qddot + C qdot + G along
// the log. A factor near r_g or 1 / r_g is a motor/joint-side mix-up, a negative one a sign convention.
void check_torque_units(const LogData& log, const LogScan& c, const DeltaModel& model, FitSummary& S) {
  if (!(c.tau_den > 0)) return;
  const double s = c.tau_num / c.tau_den;
  S.torque_scale = s;
  if (s >= 0.5 && s <= 2.0) return;
  const double rg = model.params().gear_ratio;
  const std::string suspect = log.units.suspect_torque_unit(s, rg);
  S.warnings.push_back(fmt::format(
      "{}: the logged torques (read as {}) are {:.3g} times the nominal model's M qddot + C qdot + G along the log "
      "(expected about 1): {}",
      log.path, log.units.tau, s,
      s < 0 ? std::string("the torque sign convention is the opposite of the model's")
      : !suspect.empty() && suspect != log.units.tau
          ? fmt::format("they look like {} (state tau={} in the units line, or tau1 [{}] in the header)", suspect,
                        suspect, suspect)
          : std::string("check the torque unit and the problem file")));
}

// Units sanity (velocities): the logged dq against the filtered derivative of q. A factor of 1000 (per ms against
// per s), 57.3 (deg against rad) or r_g names the unit the column looks like.
void check_velocity_units(const LogData& log, const LogScan& c, const DeltaModel& model, FitSummary& S) {
  if (!(c.dq_den > 0)) return;
  const double s = c.dq_num / c.dq_den;
  S.velocity_scale = s;
  if (s >= 0.8 && s <= 1.25) return;
  const std::string suspect = log.units.suspect_speed_unit(s, model.params().gear_ratio);
  S.warnings.push_back(
      fmt::format("{}: the logged dq1..dq3 (read as {}{}) are {:.3g} times the derivative of q1..q3 (expected 1): {}",
                  log.path, log.units.dq, log.units.dq_default ? ", the log's angle unit per its time unit" : "", s,
                  !suspect.empty() && suspect != log.units.dq
                      ? fmt::format("they look like {} (state dq={} in the units line, or dq1 [{}] in the header)",
                                    suspect, suspect, suspect)
                      : std::string("check their unit and sign")));
}

// What the summary says about the log itself.
void describe_log(const LogData& log, const DeltaModel& model, FitSummary& S) {
  S.log_path = log.path;
  S.samples = log.size();
  S.t_start = log.t.front();
  S.t_end = log.t.back();
  S.period = log.period;
  S.jitter = log.jitter;
  S.units = log.units;
  S.has_torque = log.tau.has_value();
  S.has_velocity = log.qdot.has_value();
  S.nominal_model = {model.I_b(), model.m_nt(), model.arm_gravity_lever()};
  S.warnings = log.warnings;
}

}  // namespace

FitSummary fit_log(const LogData& log, const DeltaModel& model, const FitOptions& opt) {
  const auto t_total = Clock::now();
  std::string err;
  if (!opt.IsValid(&err)) throw std::invalid_argument("fit options: " + err);
  const std::size_t N = log.size();
  if (N < static_cast<std::size_t>(opt.filter.window))
    throw InputError(fmt::format("{}:{}:1: the log has {} samples, fewer than the filter window of {} (--window)",
                                 log.path, log.line.empty() ? log.header_line : log.line.back(), N, opt.filter.window));
  FitSummary S;
  S.options = opt;
  describe_log(log, model, S);

  // 1. Filters and geometry, in passes over the log: the checks, and the identification's rows.
  auto t0 = Clock::now();
  const SignalFilter sf(log, opt);
  LogScan c;
  c.vmax = max_speed(log, sf, opt);
  const std::size_t check_cap = opt.max_identification_samples > 0 ? opt.max_identification_samples : N;
  c.check_stride = N > check_cap ? (N + check_cap - 1) / check_cap : 1;
  const bool identifying = S.has_torque && !opt.identify.empty();
  Regression R;
  const std::size_t cap = opt.max_identification_samples;
  R.stride = cap > 0 && N > cap ? (N + cap - 1) / cap : 1;
  scan_log(log, sf, model, opt, S, c, identifying ? &R : nullptr);
  if (identifying) finish_regression(log, R);
  if (S.has_velocity) S.velocity_check_rms = std::sqrt(c.dq_s2 / (3.0 * static_cast<double>(N)));
  check_window(log, c, opt, S);
  if (S.has_velocity) check_velocity_units(log, c, model, S);
  if (S.has_torque) check_torque_units(log, c, model, S);
  if (S.has_torque) check_log_consistency(log, model, c.q, c.qd, c.qdd, c.tau);
  S.time_filter = seconds_since(t0);

  // 2. Identification.
  t0 = Clock::now();
  const double nominal_theta[kFitParams] = {model.I_b(), model.m_nt(), model.arm_gravity_lever(), 0, 0, 0, 0, 0, 0};
  init_parameters(S, nominal_theta);
  std::vector<bool> requested(kFitParams, false);
  for (const auto& grp : opt.identify)
    for (int j : group_indices(grp)) requested[j] = true;
  S.reference_model = S.nominal_model;
  S.identified_model = S.nominal_model;
  if (!S.has_torque) {
    for (int j = 0; j < kFitParams; ++j)
      if (requested[j]) {
        S.parameters[j].status = FitParameter::Status::no_torque;
        S.parameters[j].note = "the log has no tau1..tau3 columns";
      }
    if (!opt.identify.empty())
      S.notes.push_back("No identification: it needs the torque columns tau1, tau2, tau3; the nominal model is kept.");
  } else if (!opt.identify.empty()) {
    report_progress(opt, "identification", 0, 0);
    identify(log, R, requested, nominal_theta, opt, S);
  }
  R = Regression();  // its memory is the bounds' pass's
  S.time_identify = seconds_since(t0);

  // 3. Bounds along the log with the reference model.
  t0 = Clock::now();
  compute_bounds(log, sf, model, opt, S);
  S.time_bounds = seconds_since(t0);
  S.time_total = seconds_since(t_total);
  if (S.message.empty())
    S.message = fmt::format("fitted {} samples ({:.3f} s of log){}", N, S.t_end - S.t_start,
                            S.identification_run ? ", parameters identified" : "");
  return S;
}

std::string FitSummary::FullReport() const {
  std::string s;
  s += fmt::format(
      "Log {}: {} samples, t = {:.4f} .. {:.4f} s, period {:.4g} ms (jitter {:.2g}%), units t={}, q={}, tau={}{}\n",
      log_path, samples, t_start, t_end, period * 1e3, 100 * jitter, units.t, units.q, units.tau,
      units.line ? fmt::format(" (line {})", units.line) : std::string(" (no units line: SI joint side)"));
  s += fmt::format("  torques: {}; logged velocities: {}\n", has_torque ? "yes" : "no",
                   velocity_check_rms ? fmt::format("yes, RMS |dq - qdot_SG| = {:.4g} rad/s", *velocity_check_rms)
                                      : std::string("no"));
  s += fmt::format(
      "Filters: Savitzky-Golay, window {} samples ({:.1f} ms), order {}, cut-off about {:.0f} Hz (Schafer 2011); "
      "torque through the kernel matched to qddot ({})\n",
      options.filter.window, options.filter.window * period * 1e3, options.filter.order,
      savgol_cutoff_hz(options.filter, period), options.torque_hold == InputHold::zoh ? "zero-order hold" : "samples");
  if (identification_run) {
    s += fmt::format(
        "Identification (R1) with Ceres: {} residuals, {} loss{}, {} in {} iterations, condition number {:.3g}\n",
        identification_rows, to_string(options.loss),
        options.loss != RobustLoss::none ? fmt::format(" (scale {:.3g} N m)", loss_scale) : std::string(),
        to_string(solver), iterations, condition_number);
    if (identification_stride > 1)
      s += fmt::format(
          "  on every {}th sample of the log, {} of {} samples {:.4g} ms apart over the whole log: the log has more "
          "than {} samples (--max-id-samples), and Ceres needs about 0.7 KB per sample; periodic disturbances "
          "are searched below their Nyquist frequency {:.4g} Hz\n",
          identification_stride, identification_samples, samples, 1e3 * period * identification_stride,
          options.max_identification_samples, 0.5 / (period * identification_stride));
    s += fmt::format(
        "  Coulomb friction fitted as f_c tanh(qdot / {:.3g} rad/s); residual RMS {:.4g} N m, sigma {:.4g} N m\n",
        options.coulomb_velocity, residual_rms, sigma);
  } else {
    s += "Identification: not run (" +
         std::string(!has_torque ? "the log has no torques" : "--identify none") + "): nominal model kept\n";
  }
  s += fmt::format("  {:<10} {:<10} {:>12} {:>12} {:>11}  {}\n", "parameter", "unit", "nominal", "value", "std error",
                   "status");
  for (const auto& p : parameters) {
    const std::string se = p.std_error ? fmt::format("{:.3g}", *p.std_error) : std::string("-");
    std::string st = to_string(p.status);
    if (p.std_error && std::abs(p.value) > 0) st += fmt::format(" (+-{:.2g}%)", 100 * *p.std_error / std::abs(p.value));
    if (!p.note.empty()) st += ": " + p.note;
    s += fmt::format("  {:<10} {:<10} {:>12.5g} {:>12.5g} {:>11}  {}\n", p.name, p.unit, p.nominal, p.value, se, st);
  }
  for (const auto& pc : periodic) {
    s += fmt::format("  periodic disturbance {:.5g} Hz ({}{}): w_i = A_i sin(2 pi f t + phi_i)\n", pc.frequency,
                     pc.detected ? "found in the residual" : "given",
                     std::isfinite(pc.residual_share)
                         ? fmt::format(", explains {:.0f}% of the (R1) residual", 100 * pc.residual_share)
                         : std::string());
    for (int i = 0; i < 3; ++i)
      s += fmt::format("    joint {}: A = {:.4g} N m{}, phi = {:+.3f} rad\n", i + 1, pc.amplitude[i],
                       pc.amplitude_se[i] ? fmt::format(" (std error {:.2g})", *pc.amplitude_se[i]) : std::string(),
                       pc.phase[i]);
  }
  s += fmt::format("Bounds along the log (reference: {} model, I_b {:.5g} kg m^2, m_nt {:.5g} kg, k_b {:.5g} N m):\n",
                   to_string(options.reference), reference_model.I_b, reference_model.m_nt, reference_model.k_b);
  s += fmt::format("  mu     = {:<12.5g} N m s/rad   {}\n", mu.value, mu.note);
  s += fmt::format("  K_c    = {:<12.5g} kg m^2/rad  {}\n", K_c.value, K_c.note);
  s += fmt::format("  V_m    = {:<12.5g} rad/s       {}\n", V_m.value, V_m.note);
  if (l_d) s += fmt::format("  l_d    = {:<12.5g} N m         {}\n", l_d->value, l_d->note);
  else s += "  l_d    not estimated: it needs the torque columns tau1..tau3\n";
  if (beta_1) s += fmt::format("  beta_1 = {:<12.5g} kg m^2      {}\n", beta_1->value, beta_1->note);
  if (beta_2) s += fmt::format("  beta_2 = {:<12.5g} kg m^2      {}\n", beta_2->value, beta_2->note);
  if (K_G) s += fmt::format("  K_G    = {:<12.5g} N m         {}\n", K_G->value, K_G->note);
  for (const auto& n : notes) s += "Note: " + n + "\n";
  s += fmt::format(
      "Fit wall time {:.3f} s (filters and kinematics {:.3f} s, identification {:.3f} s, bounds {:.3f} s)\n",
      time_total, time_filter, time_identify, time_bounds);
  return s;
}

BoundsFile fit_bounds_file(const FitSummary& s, const std::string& problem) {
  BoundsFile b;
  b.values["mu"] = {s.mu.value, BoundSource::fitted, s.mu.note};
  b.values["K_c"] = {s.K_c.value, BoundSource::fitted, s.K_c.note};
  b.values["V_m"] = {s.V_m.value, BoundSource::fitted, s.V_m.note};
  if (s.l_d) b.values["l_d"] = {s.l_d->value, BoundSource::fitted, s.l_d->note};
  if (s.beta_1) b.values["beta_1"] = {s.beta_1->value, BoundSource::fitted, s.beta_1->note};
  if (s.beta_2) b.values["beta_2"] = {s.beta_2->value, BoundSource::fitted, s.beta_2->note};
  if (s.K_G) b.values["K_G"] = {s.K_G->value, BoundSource::fitted, s.K_G->note};

  const FitOptions& o = s.options;
  YAML::Emitter e;
  e << YAML::Precision(10) << YAML::BeginMap;
  e << YAML::Key << "tool" << YAML::Value << "deltatune fit";
  e << YAML::Key << "problem" << YAML::Value << problem;
  e << YAML::Key << "log" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "file" << YAML::Value << s.log_path;
  e << YAML::Key << "name" << YAML::Value << std::filesystem::path(s.log_path).filename().string();
  e << YAML::Key << "samples" << YAML::Value << s.samples;
  e << YAML::Key << "t_start_s" << YAML::Value << s.t_start;
  e << YAML::Key << "t_end_s" << YAML::Value << s.t_end;
  e << YAML::Key << "time_span_s" << YAML::Value << (s.t_end - s.t_start);
  e << YAML::Key << "period_s" << YAML::Value << s.period;
  e << YAML::Key << "jitter" << YAML::Value << s.jitter;
  e << YAML::Key << "units" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "t" << YAML::Value
    << s.units.t << YAML::Key << "q" << YAML::Value << s.units.q << YAML::Key << "tau" << YAML::Value << s.units.tau
    << YAML::EndMap;
  e << YAML::Key << "torques" << YAML::Value << s.has_torque;
  e << YAML::EndMap;
  e << YAML::Key << "options" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "window" << YAML::Value << o.filter.window;
  e << YAML::Key << "order" << YAML::Value << o.filter.order;
  e << YAML::Key << "torque_hold" << YAML::Value << (o.torque_hold == InputHold::zoh ? "zoh" : "sample");
  e << YAML::Key << "identify" << YAML::Value << YAML::Flow << o.identify;
  e << YAML::Key << "reference_model" << YAML::Value << to_string(o.reference);
  e << YAML::Key << "quantile" << YAML::Value << o.quantile;
  e << YAML::Key << "coulomb_model" << YAML::Value << "f_c tanh(qdot / coulomb_velocity)";
  e << YAML::Key << "coulomb_velocity_rad_s" << YAML::Value << o.coulomb_velocity;
  e << YAML::Key << "loss" << YAML::Value << to_string(o.loss);
  e << YAML::Key << "loss_scale_Nm" << YAML::Value << s.loss_scale;
  e << YAML::Key << "min_speed_rad_s" << YAML::Value << o.min_speed;
  e << YAML::Key << "hf_correction" << YAML::Value << s.hf_correction_applied;
  e << YAML::Key << "periodic" << YAML::Value
    << (o.periodic == FitOptions::Periodic::automatic ? "auto"
        : o.periodic == FitOptions::Periodic::none    ? "none"
                                                      : "given");
  if (o.periodic == FitOptions::Periodic::given)
    e << YAML::Key << "periodic_frequencies_Hz" << YAML::Value << YAML::Flow << o.periodic_frequencies;
  e << YAML::Key << "max_relative_se" << YAML::Value << o.max_relative_se;
  e << YAML::Key << "rank_tolerance" << YAML::Value << o.rank_tolerance;
  e << YAML::EndMap;
  e << YAML::Key << "reference_model" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "I_b_kg_m2"
    << YAML::Value << s.reference_model.I_b << YAML::Key << "m_nt_kg" << YAML::Value << s.reference_model.m_nt
    << YAML::Key << "k_b_Nm" << YAML::Value << s.reference_model.k_b << YAML::EndMap;
  e << YAML::Key << "identification" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "run" << YAML::Value << s.identification_run;
  if (s.identification_run) {
    e << YAML::Key << "solver" << YAML::Value << to_string(s.solver);
    e << YAML::Key << "iterations" << YAML::Value << s.iterations;
    e << YAML::Key << "residual_rms_Nm" << YAML::Value << s.residual_rms;
    e << YAML::Key << "sigma_Nm" << YAML::Value << s.sigma;
    e << YAML::Key << "condition_number" << YAML::Value << s.condition_number;
  }
  e << YAML::Key << "parameters" << YAML::Value << YAML::BeginMap;
  for (const auto& p : s.parameters) {
    e << YAML::Key << p.name << YAML::Value << YAML::Flow << YAML::BeginMap;
    e << YAML::Key << "value" << YAML::Value << p.value << YAML::Key << "unit" << YAML::Value << p.unit;
    if (p.std_error) e << YAML::Key << "std_error" << YAML::Value << *p.std_error;
    e << YAML::Key << "nominal" << YAML::Value << p.nominal << YAML::Key << "status" << YAML::Value
      << to_string(p.status);
    if (!p.note.empty()) e << YAML::Key << "note" << YAML::Value << p.note;
    e << YAML::EndMap;
  }
  e << YAML::EndMap;
  if (!s.periodic.empty()) {
    e << YAML::Key << "periodic_disturbance" << YAML::Value << YAML::BeginSeq;
    for (const auto& pc : s.periodic) {
      e << YAML::Flow << YAML::BeginMap << YAML::Key << "frequency_Hz" << YAML::Value << pc.frequency;
      e << YAML::Key << "detected" << YAML::Value << pc.detected;
      e << YAML::Key << "amplitude_Nm" << YAML::Value << YAML::Flow
        << std::vector<double>{pc.amplitude[0], pc.amplitude[1], pc.amplitude[2]};
      e << YAML::Key << "phase_rad" << YAML::Value << YAML::Flow
        << std::vector<double>{pc.phase[0], pc.phase[1], pc.phase[2]};
      e << YAML::EndMap;
    }
    e << YAML::EndSeq;
  }
  e << YAML::EndMap;
  if (s.l_d_quantile) {
    e << YAML::Key << "l_d_quantile" << YAML::Value << YAML::BeginMap;
    e << YAML::Key << "q" << YAML::Value << o.quantile << YAML::Key << "value_Nm" << YAML::Value << *s.l_d_quantile;
    if (s.l_d_quantile_upper) e << YAML::Key << "upper_95_Nm" << YAML::Value << *s.l_d_quantile_upper;
    e << YAML::Key << "meaning" << YAML::Value
      << "the level a fraction q of this log's samples of ||d(t)|| stay below; not a bound (l_d above is the max)";
    e << YAML::EndMap;
  }
  e << YAML::Key << "notes" << YAML::Value << s.notes;
  if (!s.warnings.empty()) e << YAML::Key << "warnings" << YAML::Value << s.warnings;
  e << YAML::EndMap;
  b.provenance_yaml = e.c_str();
  return b;
}

}  // namespace deltatune
