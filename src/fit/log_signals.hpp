#pragma once
// The filtered signals of a log as fit_log's passes read them (fit.hpp, step 1), a block of samples at a time, with
// the per-sample geometry of (R1) and the lumped model's M, C, G on it. Internal to fit.

#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/log.hpp>
#include <deltatune/fit/savgol.hpp>
#include <deltatune/robot/delta_model.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace deltatune::fit_detail {

// Per-sample geometry of (R1): everything that does not depend on the lumped parameters.
struct SampleGeometry {
  Mat3 JtJ, JtJdot;
  Vec3 Jtez;
};

// M, C, G of docs/design.md §4 from the geometry and lumped parameters.
void lumped_dynamics(const LumpedParams& p, double g, const SampleGeometry& s, const Vec3& q, Mat3& M, Mat3& C,
                     Vec3& G);

// Q-quantile by nearest rank of sorted values.
double nearest_rank(const std::vector<double>& sorted, double Q);

// Schafer (2011), "What is a Savitzky-Golay filter?", IEEE Signal Processing Magazine 28(4), eq. (10): the
// smoothing filter's -3 dB frequency is about (p + 1) / (3.2 m - 4.6) of the Nyquist frequency (m = half width).
double savgol_cutoff_hz(const SavGolSpec& s, double period);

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

inline constexpr std::size_t kBlockSamples = 8192;

// Reports progress; throws FitInterrupted when the callback asks to stop.
void report_progress(const FitOptions& opt, const char* stage, std::size_t done, std::size_t total);

// Geometry of sample k of the block (J and Jdot depend on the lengths only, not on the masses being identified).
// Throws InputError naming the log's line when the sample is outside the workspace or singular.
void sample_geometry(const LogData& log, const DeltaModel& model, SampleBlock& b, std::size_t n, DeltaData& data);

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

}  // namespace deltatune::fit_detail
