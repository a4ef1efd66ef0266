#pragma once
// Figures of the sampled-data margins (docs/design.md §11) for the certify, tune and margins reports: the Nyquist
// curve with the -1 point, the unit circle, the M_s target circle and frequency marks; the Bode plot of one loop
// with its crossover, PM and GM marked; |S| with M_s and its target; and the delay sweep, RMSE against delay per
// scenario beside the predicted first unstable delay. Every CSV starts with the column omega_rad_s (the delay
// sweep's with delay_periods) and holds numbers only.

#include <deltatune/report/plot.hpp>
#include <deltatune/theorem/margins.hpp>
#include <deltatune/theorem/step_response.hpp>

#include <string>
#include <vector>

namespace deltatune::report {

/// The frequencies the margin figures draw [rad/s]: n log-spaced from 1e-3 pi/T to pi/T (log_frequencies); with
/// the backward difference the last, where L = 0, is left out.
std::vector<double> figure_frequencies(const LoopOptions& loop, int n = 601);

/// The loops of `loops` with distinct (J, k_p, k_d), in order; the roles of a loop listed twice joined by '+'.
std::vector<WorstLoop> distinct_loops(const std::vector<WorstLoop>& loops);

/// L(exp(j w T)) of each loop (the first drawn boldest, with labelled frequencies: the decades in view and its
/// w_c), the unit circle, the circle |1 + L| = 1/M_s target around -1 the curve must stay outside, and -1. The view
/// holds the part of the curves with |L| <= 4; the CSV has every point: omega_rad_s, then ROLE_re_L and ROLE_im_L
/// of each loop, then the circles' points (parameterised by the row).
Figure nyquist_figure(const MarginAnalysis& m, const std::vector<WorstLoop>& loops, const std::string& name,
                      const std::string& title);
/// The Nyquist figure of the certify and tune reports: loop_to_show first (the least stable loop when one is
/// unstable), then the binding loop when it is another.
Figure nyquist_figure(const MarginAnalysis& m, const std::string& name, const std::string& title);

/// Bode plot of one loop of the analysis: |L| [dB] and the unwrapped angle of L [deg] against omega [rad/s] on a log
/// axis, in two panels, with w_c, the PM (a bar from the -180 deg line up to the phase at w_c) and the GM (a bar
/// from 0 dB to |L| at the phase crossover) marked and labelled. CSV: omega_rad_s, mag_db, phase_deg, re, im.
Figure bode_figure(const MarginAnalysis& m, const LoopMargins& l, const std::string& name, const std::string& title);

/// |S| = |1/(1 + L)| [dB] of each loop against omega [rad/s] (log axis), the M_s target as a line and the first
/// loop's peak M_s marked. CSV: omega_rad_s, then ROLE_S_db of each loop.
Figure sensitivity_figure(const MarginAnalysis& m, const std::vector<WorstLoop>& loops, const std::string& name,
                          const std::string& title);

/// The step response (input reference) or input-disturbance response (disturbance) of each linear loop of `s`
/// (the first drawn boldest, its 2 % settling time marked) with the nonlinear simulation's overlaid (black), against
/// t [ms], with the final value of the first loop as a line. Reference: q / q_step [-]; disturbance: q [mrad] per
/// N m. `law_note` (what of the law is not linear) ends the caption. CSV: t_s, t_ms, then ROLE_q_per_step (or
/// ROLE_q_mrad_per_Nm) of each loop, then nonlinear_jointJ_... (empty cells where a run ended early).
Figure step_response_figure(const StepResponses& s, StepInput input, const std::string& name,
                            const std::string& title, const std::string& law_note);

/// RMSE [mm] against delay [periods] per scenario of a sweep (lines with a point per simulated delay, integer tics),
/// with the required and the predicted-unstable delays as vertical lines inside the x range and each scenario's first
/// event marked with a dot. The events at one delay share one label ("scenario: event" a line, the highest RMSE
/// first; the event alone when it is the only one) standing on the highest dot, ending left of it in the right half
/// of the frame, so labels never overlap at one delay. colors[i] draws scenario i (the report's scenario colours);
/// empty = a fixed palette.
Figure delay_sweep_figure(const DelaySweep& sw, const std::string& name, const std::string& title,
                          const std::vector<std::string>& colors = {});

}  // namespace deltatune::report
