#pragma once
// The report of `margins`: the table of the operating point and of the worst loop of each margin (the console
// prints the same cells), and the frequency-domain figures (NAME.png with NAME.csv and NAME.gp beside it):
//   margins_bode         |L| [dB] and angle L [deg] of loop_to_show against omega, w_c, PM and GM marked
//   margins_sensitivity  |S| [dB] of loop_to_show and of the worst-M_s loop, with M_s and its target
//   margins_nyquist      loop_to_show (frequencies marked), the operating point and the worst loops, the unit
//                        circle, the M_s target circle and -1
//   margins_step         the reference step response of the operating point and of loop_to_show, linear, beside the
//                        nonlinear simulation's (step_response.hpp)
//   margins_disturbance  their responses to a step torque at the plant input, likewise

#include <deltatune/report/report.hpp>
#include <deltatune/theorem/margins_job.hpp>

#include <string>
#include <vector>

namespace deltatune::report {

/// One row per loop: the operating point at each inertia extreme, then worst_loops (the unstable loop first).
/// Columns: loop, J [kg m^2], k_p [N m/rad], k_d [N m s/rad], PM [deg], w_c [rad/s], GM [dB], w_GM [rad/s], M_s [-],
/// DM [ms], DM [periods], rho [-], rho with the extra delay [-].
TextTable margins_loops_table(const MarginsJobResult& r);

/// One row per linear loop of the step responses, one for the robot linearised at rest (when its pose has one) and
/// one for the nonlinear simulation. Columns: loop, the reference
/// step's final value [-], overshoot [%], 2 % settling time [ms], and the disturbance step's final value and peak
/// [mrad per N m], overshoot [%], settling time [ms].
TextTable step_responses_table(const StepResponses& s);

/// The console's lines on the step responses (each without '\n'): a heading, the reference step and the input
/// disturbance, each for every linear loop, the robot linearised at rest and the nonlinear simulation.
std::vector<std::string> step_response_lines(const StepResponses& s);

/// What of a law the linear loops leave out, for the figures' captions (the sliding term, the gain functions).
std::string linearisation_note(ControllerType type, const Gains& si);

struct MarginsReportInput {
  std::string command_line;
  std::string problem_name;
  std::string gains_path;
  ControllerType controller = ControllerType::npdsmc;
  const MarginsJobResult* result = nullptr;
};

/// Throws std::invalid_argument when there is no result.
Document margins_report(const MarginsReportInput& in);

}  // namespace deltatune::report
