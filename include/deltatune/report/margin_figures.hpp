#pragma once
// Figures of the sampled-data margins (docs/design.md §11) for the certify and tune reports: the Nyquist curve of
// the binding loop with the -1 point, the unit circle and the M_s target circle; and the delay sweep, RMSE
// against delay per scenario beside the predicted first unstable delay.

#include <deltatune/report/plot.hpp>
#include <deltatune/theorem/margins.hpp>

#include <string>

namespace deltatune::report {

/// L(exp(j w T)) of the analysis' binding loop, from the gain crossover region out to the Nyquist frequency (|L| <= 4),
/// with the unit circle, the circle |1 + L| = 1/M_s target around -1 the curve must stay outside, and the -1 point.
Figure nyquist_figure(const MarginAnalysis& m, const std::string& name, const std::string& title);

/// RMSE [mm] against delay [periods] per scenario of a sweep, with the required and the predicted delays marked.
Figure delay_sweep_figure(const DelaySweep& sw, const std::string& name, const std::string& title);

}  // namespace deltatune::report
