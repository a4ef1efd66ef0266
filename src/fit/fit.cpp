#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/log_checks.hpp>
#include <deltatune/sim/problem.hpp>

#include <yaml-cpp/yaml.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <unsupported/Eigen/FFT>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <complex>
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
      return fail(fmt::format("identify: unknown parameter '{}': expected a subset of I_b, m_nt, k_b, viscous, coulomb", g));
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
  if (!(min_speed >= 0) || !std::isfinite(min_speed)) return fail(fmt::format("min_speed = {} rad/s: expected >= 0", min_speed));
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
          "unknown parameter '{}' in '{}': expected all, none, or a comma list of I_b, m_nt, k_b, viscous, coulomb", item,
          list));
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

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Per-sample geometry of (R1): everything that does not depend on the lumped parameters.
struct SampleGeometry {
  Mat3 JtJ, JtJdot;
  Vec3 Jtez;
};

// M, C, G of docs/design.md §4 from the geometry and lumped parameters.
void lumped_dynamics(const LumpedParams& p, double g, const SampleGeometry& s, const Vec3& q, Mat3& M, Mat3& C, Vec3& G) {
  M = p.m_nt * s.JtJ;
  M.diagonal().array() += p.I_b;
  C = p.m_nt * s.JtJdot;
  for (int i = 0; i < 3; ++i) G[i] = -p.k_b * std::cos(q[i]);
  G += p.m_nt * g * s.Jtez;
}

// Which of the nine parameters a group selects.
std::vector<int> group_indices(const std::string& g) {
  if (g == "I_b") return {0};
  if (g == "m_nt") return {1};
  if (g == "k_b") return {2};
  if (g == "viscous") return {3, 4, 5};
  return {6, 7, 8};
}

// Q-quantile by nearest rank of sorted values.
double nearest_rank(const std::vector<double>& sorted, double Q) {
  const double n = static_cast<double>(sorted.size());
  std::size_t idx = static_cast<std::size_t>(std::max(1.0, std::ceil(Q * n))) - 1;
  return sorted[std::min(idx, sorted.size() - 1)];
}

// Schafer (2011), "What is a Savitzky-Golay filter?", IEEE Signal Processing Magazine 28(4), eq. (10): the
// smoothing filter's -3 dB frequency is about (p + 1) / (3.2 m - 4.6) of the Nyquist frequency (m = half width).
double savgol_cutoff_hz(const SavGolSpec& s, double period) {
  const double m = s.window / 2;
  const double frac = (s.order + 1) / std::max(3.2 * m - 4.6, 1.0);
  return std::min(1.0, frac) * 0.5 / period;
}

// ---- Periodic disturbance components (FitOptions::periodic) ----------------------------------------------------

// Sample k and joint i of each identification row.
struct RowRef {
  std::size_t k;
  int i;
};

// The six columns of one periodic component at f [Hz]: sin and cos of 2 pi f t on joint i's rows (columns 2 i and
// 2 i + 1), zero on the other joints' rows.
void periodic_columns(double f, const std::vector<RowRef>& rows, const std::vector<double>& t, Regressor& Y, Eigen::Index col) {
  const double w = 2.0 * M_PI * f;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const Eigen::Index row = static_cast<Eigen::Index>(r);
    for (int c = 0; c < 6; ++c) Y(row, col + c) = 0.0;
    Y(row, col + 2 * rows[r].i) = std::sin(w * t[rows[r].k]);
    Y(row, col + 2 * rows[r].i + 1) = std::cos(w * t[rows[r].k]);
  }
}

// Least-squares residual of y on the columns of X (column-pivoting QR: robust to poorly scaled columns).
Eigen::VectorXd ls_residual(const Eigen::MatrixXd& X, const Eigen::VectorXd& y) {
  return y - X * X.colPivHouseholderQr().solve(y);
}

// What adding a component at f to the design X (whose least-squares residual is r) explains, by Frisch-Waugh-Lovell:
// with S the component's six columns, K = S^T (I - P_X) S and c = S^T r, the residual sum of squares drops by
// c^T K^-1 c. separability = the smallest eigenvalue of K v = lambda S^T S v (1 - the largest squared canonical
// correlation between S and X): near 0 when the component lies in the span of the motion's regressors.
struct Candidate {
  double explained = 0, separability = 0;
};
Candidate evaluate_component(double f, const std::vector<RowRef>& rows, const std::vector<double>& t, const Eigen::MatrixXd& Xs,
                             const Eigen::LDLT<Eigen::MatrixXd>& XtX, const Eigen::VectorXd& r) {
  const double w = 2.0 * M_PI * f;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(6, Xs.cols());
  Eigen::Matrix<double, 6, 6> D = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> c = Eigen::Matrix<double, 6, 1>::Zero();
  for (std::size_t n = 0; n < rows.size(); ++n) {
    const double sn = std::sin(w * t[rows[n].k]), cs = std::cos(w * t[rows[n].k]);
    const int a = 2 * rows[n].i;
    const Eigen::Index row = static_cast<Eigen::Index>(n);
    B.row(a) += sn * Xs.row(row);
    B.row(a + 1) += cs * Xs.row(row);
    D(a, a) += sn * sn;
    D(a, a + 1) += sn * cs;
    D(a + 1, a + 1) += cs * cs;
    c[a] += sn * r[row];
    c[a + 1] += cs * r[row];
  }
  for (int a = 0; a < 6; a += 2) D(a + 1, a) = D(a, a + 1);
  const Eigen::Matrix<double, 6, 6> K = D - B * XtX.solve(B.transpose());
  Candidate out;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> ges(K, D, Eigen::EigenvaluesOnly);
  if (ges.info() != Eigen::Success) return out;
  out.separability = ges.eigenvalues()[0];
  if (!(out.separability > 0)) return out;
  out.explained = c.dot(K.ldlt().solve(c));
  return out;
}

struct PeriodicSearch {
  std::vector<double> frequencies, shares;  // accepted components, in the order found
  std::vector<std::string> notes;           // rejected peaks, for the report
};

// Automatic detection (FitOptions::periodic): the periodogram of the residual (per joint, zero-padded 8x, summed over
// the joints) gives a peak; its frequency is refined by maximising the explained sum of squares (golden section over
// one padded bin each side); the component is kept if it explains periodic_min_share of the residual and is
// separable from the motion. Repeats with the new residual, excluding the band around components already kept.
PeriodicSearch detect_periodic(const Regressor& Y, const Eigen::VectorXd& y, const std::vector<bool>& free,
                               const std::vector<RowRef>& rows, const std::vector<double>& t, std::size_t N, double h,
                               double f_max, const FitOptions& opt) {
  PeriodicSearch out;
  const double T = t.back() - t.front();
  // At least four periods in the log: over fewer, a sinusoid of almost any frequency fits part of a residual that is
  // not periodic at all (measured on the paper's 0.69 s path, where a 2 Hz sine gave spurious 2.8 and 6.3 Hz terms).
  const double f_min = 4.0 / T;
  if (!(f_max > f_min)) return out;
  std::vector<int> F;
  for (int j = 0; j < static_cast<int>(free.size()); ++j)
    if (free[j]) F.push_back(j);
  const Eigen::Index R = Y.rows();
  // Design X: free physical columns, then each kept component's six, all scaled to unit norm.
  Eigen::MatrixXd X(R, static_cast<Eigen::Index>(F.size()));
  for (std::size_t a = 0; a < F.size(); ++a) X.col(static_cast<Eigen::Index>(a)) = Y.col(F[a]);
  std::size_t npad = 1;
  while (npad < 8 * N) npad <<= 1;
  Eigen::FFT<double> fft;
  std::vector<double> series(npad);
  std::vector<std::complex<double>> spectrum;
  const double ss_start = ls_residual(X, y).squaredNorm();
  for (int m = 0; m < opt.max_periodic; ++m) {
    for (Eigen::Index c = 0; c < X.cols(); ++c) X.col(c) /= std::max(X.col(c).norm(), 1e-300);
    const Eigen::VectorXd r = ls_residual(X, y);
    const double ss = r.squaredNorm();
    if (!(ss > 0)) break;
    std::vector<double> power(npad / 2 + 1, 0.0);
    for (int i = 0; i < 3; ++i) {
      std::fill(series.begin(), series.end(), 0.0);
      for (std::size_t n = 0; n < rows.size(); ++n)
        if (rows[n].i == i) series[rows[n].k] = r[static_cast<Eigen::Index>(n)];
      fft.fwd(spectrum, series);
      for (std::size_t b = 0; b < power.size(); ++b) power[b] += std::norm(spectrum[b]);
    }
    const double df = 1.0 / (static_cast<double>(npad) * h);
    std::size_t best = 0;
    for (std::size_t b = 1; b < power.size(); ++b) {
      const double f = static_cast<double>(b) * df;
      if (f < f_min || f > f_max) continue;
      bool near_kept = false;
      for (double g : out.frequencies) near_kept = near_kept || std::abs(f - g) < 2.0 / T;
      if (!near_kept && (best == 0 || power[b] > power[best])) best = b;
    }
    if (best == 0) break;
    const Eigen::LDLT<Eigen::MatrixXd> XtX(X.transpose() * X);
    auto score = [&](double f) { return evaluate_component(f, rows, t, X, XtX, r).explained; };
    double lo = std::max(f_min, (static_cast<double>(best) - 1.0) * df), hi = std::min(f_max, (static_cast<double>(best) + 1.0) * df);
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo), s1 = score(x1), s2 = score(x2);
    for (int it = 0; it < 40 && hi - lo > 1e-6 * df; ++it) {
      if (s1 < s2) lo = x1, x1 = x2, s1 = s2, x2 = lo + g * (hi - lo), s2 = score(x2);
      else hi = x2, x2 = x1, s2 = s1, x1 = hi - g * (hi - lo), s1 = score(x1);
    }
    const double f = 0.5 * (lo + hi);
    const Candidate cand = evaluate_component(f, rows, t, X, XtX, r);
    const double share = cand.explained / ss;
    if (cand.separability < 1e-2) {
      out.notes.push_back(fmt::format(
          "A periodic residual component at {:.4g} Hz cannot be told apart from the motion's own regressors (largest "
          "canonical correlation {:.4f}): it is not modelled, and if it is an external disturbance it biases the "
          "parameters.",
          f, std::sqrt(std::max(0.0, 1.0 - cand.separability))));
      break;
    }
    if (share < opt.periodic_min_share) break;  // the largest peak left is not a dominant periodic component
    out.frequencies.push_back(f);
    out.shares.push_back(cand.explained / ss_start);
    Regressor S(R, 6);
    periodic_columns(f, rows, t, S, 0);
    X.conservativeResize(Eigen::NoChange, X.cols() + 6);
    X.rightCols(6) = S;
  }
  return out;
}

// ---- fit_log's stages ------------------------------------------------------------------------------------------

// Step 1 of fit.hpp: the Savitzky-Golay estimates of q, qdot, qddot and the torque through the matched kernel, for any
// sample, from the log. The weights and the sums are savgol_filter's and savgol_matched_input's, term for term, so the
// numbers are theirs; evaluated a block at a time, so that no filtered signal of the whole log is kept (a 1 GiB log
// would need some 260 B per sample more for the four signals and the geometry).
class SignalFilter {
 public:
  SignalFilter(const LogData& log, const FitOptions& opt)
      : log_(log), n_(opt.filter.window), m_(opt.filter.window / 2), hold_(opt.torque_hold) {
    for (int d = 0; d < 3; ++d) {
      scale_[d] = 1.0 / std::pow(log.period, d);
      for (int x0 = -m_; x0 <= m_; ++x0) w_[d].push_back(savgol_weights(opt.filter, d, x0));
    }
    if (log.tau)
      for (int x0 = -m_; x0 <= m_; ++x0) K_.push_back(savgol_accel_kernel(opt.filter, x0));
  }

  // The d-th derivative of joint j's angle at sample k [rad/s^d].
  double q(int d, std::size_t k, int j) const {
    std::size_t first, x;
    window(k, first, x);
    const std::vector<double>& w = w_[d][x];
    double s = 0;
    for (int i = 0; i < n_; ++i) s += w[i] * log_.q[first + i][j];
    return s * scale_[d];
  }

  // Joint j's torque at sample k through the kernel matched to the acceleration filter [N m].
  double tau(std::size_t k, int j) const {
    std::size_t first, x;
    window(k, first, x);
    const std::vector<double>& K = K_[x];
    const std::vector<Vec3>& u = *log_.tau;
    double s = 0;
    for (int i = 0; i < n_ - 2; ++i) {
      const double ub = hold_ == InputHold::zoh ? 0.5 * (u[first + i][j] + u[first + i + 1][j]) : u[first + i + 1][j];
      s += K[i] * ub;
    }
    return s;
  }

 private:
  // The window of sample k (its first sample) and the evaluation point's index x0 + m: centred inside, the first or
  // last full window, off-centre, near the ends.
  void window(std::size_t k, std::size_t& first, std::size_t& x) const {
    const std::size_t N = log_.size(), m = static_cast<std::size_t>(m_);
    if (k < m) first = 0, x = k;
    else if (k + m >= N) first = N - static_cast<std::size_t>(n_), x = 2 * m - (N - 1 - k);
    else first = k - m, x = m;
  }

  const LogData& log_;
  int n_, m_;
  InputHold hold_;
  double scale_[3] = {1, 1, 1};
  std::vector<std::vector<double>> w_[3];  // per derivative, per evaluation point x0 + m
  std::vector<std::vector<double>> K_;     // per evaluation point x0 + m
};

// A block of consecutive samples k0, k0 + 1, ... with their filtered signals and geometry.
struct SampleBlock {
  std::size_t k0 = 0, size = 0;
  std::vector<Vec3> q, qd, qdd, tau;  // [rad], [rad/s], [rad/s^2], [N m] (tau empty without torques)
  std::vector<SampleGeometry> geo;    // empty unless asked for
};

constexpr std::size_t kBlockSamples = 8192;

// Reports progress; throws FitInterrupted when the callback asks to stop.
void report_progress(const FitOptions& opt, const char* stage, std::size_t done, std::size_t total) {
  if (opt.progress && !opt.progress(FitProgress{stage, done, total}))
    throw FitInterrupted(fmt::format("the fit was interrupted during the {} ({} of {} samples)", stage, done, total));
}

// Geometry of sample k of the block (J and Jdot depend on the lengths only, not on the masses being identified).
// Throws InputError naming the log's line when the sample is outside the workspace or singular.
void sample_geometry(const LogData& log, const DeltaModel& model, SampleBlock& b, std::size_t n, DeltaData& data) {
  const std::size_t k = b.k0 + n;
  const KinStatus st = compute_kinematics(model, data, b.q[n], b.qd[n]);
  if (st == KinStatus::unreachable || st == KinStatus::parallel_singular) {
    const Vec3& r = log.q[k];
    throw InputError(fmt::format("{}:{}: q = ({:.6g}, {:.6g}, {:.6g}) rad (joint side) is {} for the problem's "
                                 "robot: check the units line and the problem file",
                                 log.path, log.line[k], r[0], r[1], r[2],
                                 st == KinStatus::unreachable ? "outside the workspace" : "at a parallel singularity"));
  }
  const Mat3 Jt = data.J.transpose();
  b.geo[n].JtJ = Jt * data.J;
  b.geo[n].JtJdot = Jt * data.Jdot;
  b.geo[n].Jtez = Jt.col(2);
}

// One pass over the log: body(block) for consecutive blocks. velocity_only: only qd is evaluated; model non-null: the
// geometry too.
template <class Body>
void for_each_block(const LogData& log, const SignalFilter& sf, const DeltaModel* model, bool velocity_only,
                    const char* stage, const FitOptions& opt, Body&& body) {
  const std::size_t N = log.size();
  SampleBlock b;
  DeltaData data;
  for (b.k0 = 0; b.k0 < N; b.k0 += kBlockSamples) {
    b.size = std::min(kBlockSamples, N - b.k0);
    b.qd.resize(b.size);
    if (!velocity_only) {
      b.q.resize(b.size);
      b.qdd.resize(b.size);
      if (log.tau) b.tau.resize(b.size);
    }
    for (std::size_t n = 0; n < b.size; ++n) {
      const std::size_t k = b.k0 + n;
      for (int j = 0; j < 3; ++j) {
        b.qd[n][j] = sf.q(1, k, j);
        if (velocity_only) continue;
        b.q[n][j] = sf.q(0, k, j);
        b.qdd[n][j] = sf.q(2, k, j);
        if (log.tau) b.tau[n][j] = sf.tau(k, j);
      }
    }
    if (model) {
      b.geo.resize(b.size);
      for (std::size_t n = 0; n < b.size; ++n) sample_geometry(log, *model, b, n, data);
    }
    body(static_cast<const SampleBlock&>(b));
    report_progress(opt, stage, b.k0 + b.size, N);
  }
}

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
      throw std::invalid_argument(fmt::format(
          "periodic (--periodic): {} Hz has {:.3g} periods in the {:.4g} s log: expected at least one ({:.4g} Hz or more)",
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
void add_periodic_columns(const std::vector<double>& freqs, const std::vector<RowRef>& rows, const std::vector<double>& t,
                          double torque_limit, Regressor& Y, LinearFitOptions& lo) {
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
    P.note += fmt::format("{}the residual RMS {:.3g} N m is {:.0f}% of the torque RMS (above {:.0f}%): the standard error "
                          "does not bound this estimate's error",
                          P.note.empty() ? "" : "; ", S.residual_rms, 100 * S.residual_rms / S.torque_rms,
                          100 * opt.max_residual_share);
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
  if (fr.termination == SolveTermination::failure && std::none_of(fr.free.begin(), fr.free.end(), [](bool b) { return b; })) {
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

// Whether d(t) gets the high-frequency torque term (fit.hpp, step 3); sets S.hf_inertia_relative_se when considered.
// The correction is zero when the reference is the identified model itself, or when no inertia was identified.
bool decide_hf_correction(const FitOptions& opt, FitSummary& S) {
  const LumpedParams& ref = S.reference_model;
  if (!(opt.torque_hf_correction && S.has_torque &&
        (S.identified_model.I_b != ref.I_b || S.identified_model.m_nt != ref.m_nt)))
    return false;
  // The term carries the identified inertia's relative error onto the high-frequency torque: with I_b and m_nt
  // known to hf_max_relative_se (1 sigma) it is known to about twice that; with a worse inertia (a short or poorly
  // exciting log, or one biased by an external disturbance) it could add more error than it removes.
  double worst = 0;
  for (int j : {0, 1}) {
    const FitParameter& P = S.parameters[j];
    const double rel = P.std_error && P.value > 0 ? *P.std_error / P.value : std::numeric_limits<double>::infinity();
    worst = std::max(worst, rel);
  }
  S.hf_inertia_relative_se = worst;
  return worst <= opt.hf_max_relative_se;
}

// The maxima along the log of step 3 and the samples where they occur.
struct BoundsScan {
  double mu = 0, kc = 0, vm = 0, b1 = std::numeric_limits<double>::infinity(), b2 = 0, kg = 0;
  std::size_t k_mu = 0, k_kc = 0, k_vm = 0, k_d = 0;
  std::vector<double> dn;  // ||d(t)|| per sample, with torques
};

// Evaluates (3), ||C||, ||C|| / ||qdot||, ||qdot|| (and with the identified reference the eigenvalues of M and
// ||G||) per sample with the reference model, in one pass over the log; fills S.series (every stride-th sample).
BoundsScan scan_bounds(const LogData& log, const SignalFilter& sf, const DeltaModel& model, bool hf, const FitOptions& opt,
                       FitSummary& S) {
  const std::size_t N = log.size();
  const double g = model.gravity();
  const LumpedParams& ref = S.reference_model;
  BoundsScan b;
  if (S.has_torque) b.dn.reserve(N);
  FitSeries& ser = S.series;
  ser.stride = opt.max_series_samples > 0 && N > opt.max_series_samples
                   ? (N + opt.max_series_samples - 1) / opt.max_series_samples
                   : 1;
  const std::size_t kept = (N + ser.stride - 1) / ser.stride;
  ser.t.reserve(kept);
  ser.c_norm.reserve(kept);
  ser.qdot_norm.reserve(kept);
  if (S.has_torque) {
    ser.tau_measured.reserve(kept);
    ser.tau_model.reserve(kept);
    if (ser.stride > 1) ser.d_norm.reserve(kept);
  }
  Vec3 fv = Vec3::Zero(), fc = Vec3::Zero();
  for (int i = 0; i < 3; ++i) fv[i] = S.parameters[3 + i].value, fc[i] = S.parameters[6 + i].value;
  Mat3 M, C, Mi, Ci;
  Vec3 G, Gi;
  for_each_block(log, sf, &model, false, "bounds", opt, [&](const SampleBlock& blk) {
    for (std::size_t n = 0; n < blk.size; ++n) {
      const std::size_t k = blk.k0 + n;
      const bool keep = k % ser.stride == 0;
      const SampleGeometry& geo = blk.geo[n];
      const Vec3 &q = blk.q[n], &qd = blk.qd[n], &qdd = blk.qdd[n];
      lumped_dynamics(ref, g, geo, q, M, C, G);
      const double cn = spectral_norm(C), vn = qd.norm();
      if (keep) {
        ser.t.push_back(log.t[k]);
        ser.c_norm.push_back(cn);
        ser.qdot_norm.push_back(vn);
      }
      if (cn > b.mu) b.mu = cn, b.k_mu = k;
      // C is linear in qdot, so ||C(q, qdot)|| / ||qdot|| = ||C(q, qdot / ||qdot||)|| (P2): defined for any qdot != 0.
      if (vn > 0 && cn / vn > b.kc) b.kc = cn / vn, b.k_kc = k;
      if (vn > b.vm) b.vm = vn, b.k_vm = k;
      if (opt.reference == ReferenceModel::identified) {
        Eigen::SelfAdjointEigenSolver<Mat3> es(M, Eigen::EigenvaluesOnly);
        b.b1 = std::min(b.b1, es.eigenvalues()[0]);
        b.b2 = std::max(b.b2, es.eigenvalues()[2]);
        b.kg = std::max(b.kg, G.norm());
      }
      if (!S.has_torque) continue;
      const Vec3& tau = blk.tau[n];
      lumped_dynamics(S.identified_model, g, geo, q, Mi, Ci, Gi);
      Vec3 d = tau - M * qdd - C * qd - G;  // (3) with the filtered signals
      if (hf) {
        // Torque content above the filter's cut-off, through the identified inertia (fit.hpp, step 3).
        const Vec3 tau_hf = (*log.tau)[k] - tau;
        d += tau_hf - M * Mi.llt().solve(tau_hf);
      }
      b.dn.push_back(d.norm());
      if (b.dn.back() >= b.dn[b.k_d]) b.k_d = k;
      if (!keep) continue;
      // What the identification fits: (R1) with the identified model, friction and periodic terms.
      Vec3 model_tau = Mi * qdd + Ci * qd + Gi;
      for (int i = 0; i < 3; ++i) model_tau[i] += fv[i] * qd[i] + fc[i] * std::tanh(qd[i] / opt.coulomb_velocity);
      for (const auto& pc : S.periodic) {
        const double w = 2.0 * M_PI * pc.frequency * log.t[k];
        model_tau += pc.sin_coef * std::sin(w) + pc.cos_coef * std::cos(w);
      }
      ser.tau_measured.push_back(tau);
      ser.tau_model.push_back(model_tau);
      if (ser.stride > 1) ser.d_norm.push_back(b.dn.back());
    }
  });
  return b;
}

// l_d (max of ||d(t)||), its Q-quantile and an approximate upper confidence value of that quantile, and the note.
void set_disturbance_bound(const LogData& log, BoundsScan& b, const std::string& along, const FitOptions& opt,
                           FitSummary& S) {
  const std::size_t N = log.size();
  if (S.series.stride == 1) S.series.d_norm = b.dn;
  std::vector<double> sorted = std::move(b.dn);
  std::sort(sorted.begin(), sorted.end());
  const double Q = opt.quantile;
  S.l_d_quantile = nearest_rank(sorted, Q);
  // Order-statistic upper confidence value under a normal approximation of the binomial rank, with the filter's
  // correlation counted as one independent sample per window (an approximation, said so in the note).
  const double n_eff = std::max(1.0, static_cast<double>(N) / opt.filter.window);
  const double Q_hi = Q + 1.645 * std::sqrt(Q * (1 - Q) / n_eff);
  std::string upper_txt;
  if (Q_hi < 1.0 && std::ceil(Q_hi * static_cast<double>(N)) <= static_cast<double>(N)) {
    S.l_d_quantile_upper = nearest_rank(sorted, Q_hi);
    upper_txt = fmt::format(", 95% upper confidence value {:.4g} N m", *S.l_d_quantile_upper);
  } else {
    // Q_hi < 1 needs n_eff > 1.645^2 Q / (1 - Q) independent samples.
    const double n_needed = 1.645 * 1.645 * Q / (1 - Q) * opt.filter.window;
    upper_txt = fmt::format(", the log is too short for a 95% upper confidence value of this quantile (that needs "
                            "more than about {:.0f} samples at window {})",
                            n_needed, opt.filter.window);
  }
  S.l_d = FitBound{sorted.back(), fmt::format("max ||d(t)|| along the log (at t = {:.4f} s; {}); q{} = {:.4g} N m{}",
                                              log.t[b.k_d], along, Q, *S.l_d_quantile, upper_txt)};
  S.notes.push_back(fmt::format(
      "l_d is the max of ||d(t)|| over the log. The {} quantile ({:.4g} N m) is the level that {:.4g}% of this log's "
      "samples stay below: a statistic of this log, not a bound; the theorem's (8) asks ||d(t)|| <= l_d at all times.",
      Q, *S.l_d_quantile, 100 * Q));
}

// The notes that explain the bounds: what they cover, the high-frequency term, the filters, the standard errors.
void note_bounds(bool hf, double h, const FitOptions& opt, FitSummary& S) {
  S.notes.push_back(
      "mu, K_c and V_m are observed along this log only, not over a region: certify's own estimates cover the "
      "trajectory's tube.");
  if (S.hf_inertia_relative_se)
    S.notes.push_back(
        hf ? fmt::format("The high-frequency term of d(t) uses the identified inertia (largest relative standard error of "
                         "I_b, m_nt: {:.2g}%, limit {:.2g}%).",
                         100 * *S.hf_inertia_relative_se, 100 * opt.hf_max_relative_se)
           : std::isfinite(*S.hf_inertia_relative_se)
                 ? fmt::format("The high-frequency term of d(t) is not applied: the identified inertia is not known well "
                               "enough (largest relative standard error of I_b, m_nt: {:.2g}%, limit {:.2g}%).",
                               100 * *S.hf_inertia_relative_se, 100 * opt.hf_max_relative_se)
                 : std::string("The high-frequency term of d(t) is not applied: I_b or m_nt was not identified."));
  if (S.has_torque)
    S.notes.push_back(
        hf ? fmt::format("d(t) is computed from filtered signals (cut-off about {:.0f} Hz); the torque content above "
                         "the cut-off (chattering) is added back through the identified inertia, "
                         "(I - M_ref M_hat^-1)(tau - tau_filtered).",
                         savgol_cutoff_hz(opt.filter, h))
           : fmt::format("d(t) is computed from filtered signals (cut-off about {:.0f} Hz): torque content above the "
                         "cut-off (chattering) is not in it{}.",
                         savgol_cutoff_hz(opt.filter, h),
                         opt.reference == ReferenceModel::identified
                             ? std::string(" (with the identified model as reference it cancels exactly)")
                             : std::string(": it needs an identified inertia known to the limit above")));
  if (S.identification_run)
    S.notes.push_back("Standard errors are sigma-scaled from ceres::Covariance and assume independent residuals; the "
                      "filters correlate neighbouring samples, so read them as lower bounds on the uncertainty.");
}

// Step 3 of fit.hpp: the bounds along the log with the reference model.
void compute_bounds(const LogData& log, const SignalFilter& sf, const DeltaModel& model, const FitOptions& opt,
                    FitSummary& S) {
  const bool hf = decide_hf_correction(opt, S);
  S.hf_correction_applied = hf;
  BoundsScan b = scan_bounds(log, sf, model, hf, opt, S);
  const std::string model_name =
      opt.reference == ReferenceModel::nominal ? std::string("the problem's nominal model") : std::string("the identified model");
  const std::string along =
      fmt::format("{} samples of {}, {}", log.size(), std::filesystem::path(log.path).filename().string(), model_name);
  S.mu = {b.mu, fmt::format("max ||C(q, qdot)|| along the log (at t = {:.4f} s; {})", log.t[b.k_mu], along)};
  S.K_c = {b.kc, fmt::format("max ||C(q, qdot)|| / ||qdot|| along the log (at t = {:.4f} s; {})", log.t[b.k_kc], along)};
  S.V_m = {b.vm, fmt::format("max ||qdot|| along the log (at t = {:.4f} s), Savitzky-Golay window {}, order {}",
                             log.t[b.k_vm], opt.filter.window, opt.filter.order)};
  if (opt.reference == ReferenceModel::identified) {
    S.beta_1 = FitBound{b.b1, "min eigenvalue of M(q) along the log, identified model"};
    S.beta_2 = FitBound{b.b2, "max eigenvalue of M(q) along the log, identified model"};
    S.K_G = FitBound{b.kg, "max ||G(q)|| along the log, identified model"};
  }
  if (S.has_torque) set_disturbance_bound(log, b, along, opt, S);
  else S.notes.push_back("l_d needs torques: the log has no tau1..tau3 columns, so only mu, K_c and V_m are given.");
  note_bounds(hf, log.period, opt, S);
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
  const int w = std::max(opt.filter.order + 2 + (opt.filter.order % 2 == 0 ? 1 : 0),
                         2 * static_cast<int>(std::floor((opt.max_window_share * S.motion_time / log.period - 1) / 2)) + 1);
  S.warnings.push_back(fmt::format(
      "{}: the filter window of {} samples ({:.4g} ms at the log's {:.4g} ms period) spans {:.3g}% of the log's {:.4g} s of "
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
          ? fmt::format("they look like {} (state tau={} in the units line, or tau1 [{}] in the header)", suspect, suspect, suspect)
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
  S.warnings.push_back(fmt::format(
      "{}: the logged dq1..dq3 (read as {}{}) are {:.3g} times the derivative of q1..q3 (expected 1): {}", log.path,
      log.units.dq, log.units.dq_default ? ", the log's angle unit per its time unit" : "", s,
      !suspect.empty() && suspect != log.units.dq
          ? fmt::format("they look like {} (state dq={} in the units line, or dq1 [{}] in the header)", suspect, suspect, suspect)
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
  s += fmt::format("Log {}: {} samples, t = {:.4f} .. {:.4f} s, period {:.4g} ms (jitter {:.2g}%), units t={}, q={}, tau={}{}\n",
                   log_path, samples, t_start, t_end, period * 1e3, 100 * jitter, units.t, units.q, units.tau,
                   units.line ? fmt::format(" (line {})", units.line) : std::string(" (no units line: SI joint side)"));
  s += fmt::format("  torques: {}; logged velocities: {}\n", has_torque ? "yes" : "no",
                   velocity_check_rms ? fmt::format("yes, RMS |dq - qdot_SG| = {:.4g} rad/s", *velocity_check_rms) : std::string("no"));
  s += fmt::format("Filters: Savitzky-Golay, window {} samples ({:.1f} ms), order {}, cut-off about {:.0f} Hz (Schafer 2011); "
                   "torque through the kernel matched to qddot ({})\n",
                   options.filter.window, options.filter.window * period * 1e3, options.filter.order,
                   savgol_cutoff_hz(options.filter, period), options.torque_hold == InputHold::zoh ? "zero-order hold" : "samples");
  if (identification_run) {
    s += fmt::format("Identification (R1) with Ceres: {} residuals, {} loss{}, {} in {} iterations, condition number {:.3g}\n",
                     identification_rows, to_string(options.loss),
                     options.loss != RobustLoss::none ? fmt::format(" (scale {:.3g} N m)", loss_scale) : std::string(),
                     to_string(solver), iterations, condition_number);
    if (identification_stride > 1)
      s += fmt::format("  on every {}th sample of the log, {} of {} samples {:.4g} ms apart over the whole log: the log has more "
                       "than {} samples (--max-id-samples), and Ceres needs about 0.7 KB per sample; periodic disturbances "
                       "are searched below their Nyquist frequency {:.4g} Hz\n",
                       identification_stride, identification_samples, samples, 1e3 * period * identification_stride,
                       options.max_identification_samples, 0.5 / (period * identification_stride));
    s += fmt::format("  Coulomb friction fitted as f_c tanh(qdot / {:.3g} rad/s); residual RMS {:.4g} N m, sigma {:.4g} N m\n",
                     options.coulomb_velocity, residual_rms, sigma);
  } else {
    s += "Identification: not run (" +
         std::string(!has_torque ? "the log has no torques" : "--identify none") + "): nominal model kept\n";
  }
  s += fmt::format("  {:<10} {:<10} {:>12} {:>12} {:>11}  {}\n", "parameter", "unit", "nominal", "value", "std error", "status");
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
                     std::isfinite(pc.residual_share) ? fmt::format(", explains {:.0f}% of the (R1) residual", 100 * pc.residual_share)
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
  s += fmt::format("Fit wall time {:.3f} s (filters and kinematics {:.3f} s, identification {:.3f} s, bounds {:.3f} s)\n",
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
  e << YAML::Key << "units" << YAML::Value << YAML::Flow << YAML::BeginMap << YAML::Key << "t" << YAML::Value << s.units.t
    << YAML::Key << "q" << YAML::Value << s.units.q << YAML::Key << "tau" << YAML::Value << s.units.tau << YAML::EndMap;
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
    << (o.periodic == FitOptions::Periodic::automatic ? "auto" : o.periodic == FitOptions::Periodic::none ? "none" : "given");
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
    e << YAML::Key << "nominal" << YAML::Value << p.nominal << YAML::Key << "status" << YAML::Value << to_string(p.status);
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
      e << YAML::Key << "phase_rad" << YAML::Value << YAML::Flow << std::vector<double>{pc.phase[0], pc.phase[1], pc.phase[2]};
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
