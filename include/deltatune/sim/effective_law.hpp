#pragma once
// What a gain set acts as along a problem's runs: the effective law. The tally of control/law_tally.hpp over the
// problem's named scenarios (simulate(), the reference simulator: the batched one does not count), read as
//   linear_pd  both gain functions constant along the runs (one region each: a clamp, or the floor) and the
//              switching term linear or absent (H = 0, or sat with |s| < phi at every sample). Then
//                tau = k_p q~ + k_d q~',  k_p = K_p + H lambda / phi,  k_d = K_d + H / phi
//              (H / phi terms only with sat), K_p, K_d the constant values of (13)-(14);
//   pd_smc     both gain functions constant and the switching term acting (sgn, or |s| >= phi somewhere):
//                tau = K_p q~ + K_d q~' + H sgn/sat(s);
//   npd        a gain function varies (samples in the power region, or in two regions) and H = 0;
//   npd_smc    a gain function varies and the switching term acts.
// PD and PD-SMC use K_p0 and K_d0 as constant gains (the law has no gain functions). A parameter is inert along the
// runs when its value enters no torque computed there (e.g. K_p0, alpha_1, delta_1 while k_p sits on K_pmax); the
// torque limit (Metrics::saturated_fraction) is reported beside, as it makes every law nonlinear where it binds.

#include <deltatune/control/law_tally.hpp>
#include <deltatune/sim/experiment.hpp>

#include <optional>
#include <string>
#include <vector>

namespace deltatune {

enum class LawKind { linear_pd, pd_smc, npd, npd_smc };
const char* to_string(LawKind k);  ///< "linear_pd", "pd_smc", "npd", "npd_smc"

/// One gain function along the runs.
struct GainFunctionUse {
  std::array<double, 4> share{};   ///< of the joint samples, by GainRegion [-]
  double clamped = 0;              ///< share at_min + at_max [-]
  std::optional<double> constant;  ///< the one value it took along the runs, when constant [SI]
  double lo = 0, hi = 0;           ///< the range of values it took [SI]
};

struct EffectiveLaw {
  ControllerType controller = ControllerType::npdsmc;
  std::vector<std::string> scenarios;  ///< the runs tallied (the problem's named scenarios)
  LawCounts counts;
  GainFunctionUse kp, kd;              ///< (13) and (14); for PD and PD-SMC K_p0, K_d0 at every sample
  bool switching = false;              ///< the law has the term H sgn/sat(s) with H > 0
  bool boundary_layer = false;         ///< switching sat
  double phi = 0;                      ///< the boundary layer [rad/s] (with sat)
  double s_inside = 0;                 ///< share of joint samples with |s| < phi (sat) [-]
  double saturated = 0;                ///< share of control steps with a joint at the torque limit [-]
  LawKind kind = LawKind::npd_smc;
  std::optional<double> k_p, k_d;      ///< the effective linear gains (linear_pd; pd_smc: K_p and K_d) [SI]
  std::vector<std::string> inert;      ///< parameters whose value enters no torque along the runs
  std::string k_p_formula, k_d_formula;  ///< how k_p, k_d are made ("K_pmax + H lambda/phi")
};

/// simulate() that also adds the law's tally (control/law_tally.hpp) of its run to `law`, over the steps its metrics
/// count (the errors as the law saw them: after the delay and the encoder). The batched simulator does not tally.
SimResult simulate_tallied(const DeltaModel& nominal, const Trajectory& traj, ControllerType type,
                           const Gains& gains_si, const Scenario& scenario, const SimOptions& options, LawCounts& law);

/// The effective law from a tally (the classification above). `scenarios` names the runs the tally is of.
EffectiveLaw effective_law(ControllerType type, const Gains& gains_si, const LawCounts& counts,
                           std::vector<std::string> scenarios);

/// The tally over the named scenarios of setup (or those listed in `scenarios`, when not empty), each simulated
/// with setup.problem.sim and the feedforward ff, then effective_law() of it. Runs that end early count up to
/// their end.
EffectiveLaw effective_law(const ProblemSetup& setup, ControllerType type, const Gains& gains_si,
                           const Feedforward& ff, const std::vector<std::string>& scenarios = {});

/// The console's three lines: the runs; the shares; what the gains act as, the effective gains and the inert
/// parameters.
std::vector<std::string> effective_law_lines(const EffectiveLaw& law);

}  // namespace deltatune
