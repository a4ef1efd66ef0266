#pragma once
// Step 3 of fit.hpp: the theorem's bounds observed along a log (mu, K_c, V_m, l_d and, with the identified model as
// reference, beta_1, beta_2, K_G), with the notes that say what they cover. Internal to fit.

#include "log_signals.hpp"

#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/log.hpp>
#include <deltatune/robot/delta_model.hpp>

namespace deltatune::fit_detail {

// Step 3 of fit.hpp: the bounds along the log with the reference model, into S (bounds, series, notes).
void compute_bounds(const LogData& log, const SignalFilter& sf, const DeltaModel& model, const FitOptions& opt,
                    FitSummary& S);

}  // namespace deltatune::fit_detail
