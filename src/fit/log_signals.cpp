// The filtered signals of a log, block by block (log_signals.hpp).
#include "log_signals.hpp"

#include <deltatune/base/errors.hpp>

#include <fmt/format.h>

namespace deltatune::fit_detail {

// M, C, G of docs/design.md §4 from the geometry and lumped parameters.
void lumped_dynamics(const LumpedParams& p, double g, const SampleGeometry& s, const Vec3& q, Mat3& M, Mat3& C,
                     Vec3& G) {
  M = p.m_nt * s.JtJ;
  M.diagonal().array() += p.I_b;
  C = p.m_nt * s.JtJdot;
  for (int i = 0; i < 3; ++i) G[i] = -p.k_b * std::cos(q[i]);
  G += p.m_nt * g * s.Jtez;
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

}  // namespace deltatune::fit_detail
