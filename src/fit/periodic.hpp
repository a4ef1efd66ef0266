#pragma once
// Periodic disturbance components of a fit (FitOptions::periodic): their regressor columns and their automatic
// detection in the residual of the physical regression. Internal to fit (fit.cpp's regression stage).

#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/identify.hpp>

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

namespace deltatune::fit_detail {

// Sample k and joint i of each identification row.
struct RowRef {
  std::size_t k;
  int i;
};

// The six columns of one periodic component at f [Hz]: sin and cos of 2 pi f t on joint i's rows (columns 2 i and
// 2 i + 1), zero on the other joints' rows.
void periodic_columns(double f, const std::vector<RowRef>& rows, const std::vector<double>& t, Regressor& Y,
                      Eigen::Index col);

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
                               double f_max, const FitOptions& opt);

}  // namespace deltatune::fit_detail
