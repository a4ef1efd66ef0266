#pragma once
// `fit`: model parameters and the theorem's bounds (15)-(17) from an experiment log (docs/design.md §10).
//
// 1. Derivatives (Savitzky-Golay, savgol.hpp): q, qdot, qddot from the logged q; the torque through the kernel
//    matched to the acceleration filter, so both sides of (1) see the same smoothing.
// 2. Identification (Ceres, identify.hpp). Codourey's model (docs/design.md §4) plus joint friction is linear in
//      theta = (I_b, m_nt, k_b, f_v1, f_v2, f_v3, f_c1, f_c2, f_c3):
//      tau = I_b qddot + m_nt (J^T J qddot + J^T Jdot qdot + g J^T e_z) - k_b cos q
//            + diag(f_v) qdot + diag(f_c) tanh(qdot / v_c)                                     (R1)
//    (M = I_b I + m_nt J^T J, C = m_nt J^T Jdot, G = -k_b cos q + m_nt g J^T e_z; J and Jdot depend on the
//    geometry only). Coulomb friction is fitted in the simulator's tanh form with v_c = coulomb_velocity.
//    Robust loss, physical bounds, standard errors from the covariance; parameters the log does not excite
//    (zero regressor column, near-collinear columns, relative standard error above max_relative_se) are held at
//    their nominal value and reported as not excited. A periodic external disturbance is modelled alongside
//    (FitOptions::periodic): sine and cosine nuisance columns per joint at each frequency found in the residual's
//    periodogram (or given), so that it does not bias theta; it remains part of d(t) below.
// 3. Bounds along the log, with the reference model (the problem's nominal model by default):
//      d(t) = tau - M(q) qddot - C(q, qdot) qdot - G(q)                                       (3)
//      l_d = max ||d(t)||, and its Q-quantile;  mu = max ||C(q, qdot)||;  K_c = max ||C(q, qdot)|| / ||qdot||;
//      V_m = max ||qdot||.  (||.|| of a matrix is the induced 2-norm, docs/design.md §8.)
//    The filters remove torque content above their cut-off (chattering, quantisation-driven switching). Within a
//    window the slow terms (C qdot, G, friction, w) barely change, so that content accelerates the actual robot as
//    qddot_hf = M_hat^-1 tau_hf, with M_hat the identified inertia and tau_hf = tau - tau_filtered; its share of (3)
//    is (I - M_ref M_hat^-1) tau_hf, which is added to d(t) (torque_hf_correction) provided I_b and m_nt were
//    identified to hf_max_relative_se (the term inherits the inertia's relative error).
//    With reference = identified, beta_1, beta_2 (eigenvalues of M) and K_G = max ||G|| are written too, so that
//    every model constant of (15)-(17) refers to the same model as d(t).

#include <deltatune/fit/identify.hpp>
#include <deltatune/fit/log.hpp>
#include <deltatune/fit/savgol.hpp>
#include <deltatune/theorem/bound_values.hpp>
#include <deltatune/robot/delta_model.hpp>

#include <array>
#include <cstddef>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace deltatune {

/// The nine parameters of (R1), in this order.
inline constexpr int kFitParams = 9;
inline constexpr const char* kFitParamNames[kFitParams] = {"I_b",      "m_nt",     "k_b",      "viscous1", "viscous2",
                                                           "viscous3", "coulomb1", "coulomb2", "coulomb3"};
inline constexpr const char* kFitParamUnits[kFitParams] = {"kg m^2",    "kg",  "N m", "N m s/rad", "N m s/rad",
                                                           "N m s/rad", "N m", "N m", "N m"};
/// Groups a user selects with --identify (viscous and coulomb cover the three joints).
inline constexpr const char* kFitGroups[5] = {"I_b", "m_nt", "k_b", "viscous", "coulomb"};

/// Which model the bounds refer to (the "nominal model" M_n, C_n, G_n of (2)).
enum class ReferenceModel {
  nominal,    ///< the problem's model: consistent with certify's beta_1, beta_2, K_c, K_G from the problem
  identified  ///< the identified masses: the file then also carries beta_1, beta_2, K_G observed along the log
};
const char* to_string(ReferenceModel r);

/// Where a long fit is (FitOptions::progress).
struct FitProgress {
  std::string stage;                ///< "speeds", "filters", "identification" or "bounds", in this order
  std::size_t done = 0, total = 0;  ///< samples of this stage's pass over the log done, of total (0 of 0: no count)
};

/// Thrown by fit_log when FitOptions::progress asked it to stop.
struct FitInterrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct FitOptions {
  SavGolSpec filter;                       ///< window [samples] and polynomial order of every filter
  InputHold torque_hold = InputHold::zoh;  ///< how logged torques relate to the samples (zoh for `simulate` logs)
  /// Groups to identify, a subset of kFitGroups; empty = keep the nominal model (`--identify none`).
  std::vector<std::string> identify = {"I_b", "m_nt", "k_b", "viscous", "coulomb"};
  ReferenceModel reference = ReferenceModel::nominal;
  double quantile = 0.999;                 ///< Q of the l_d quantile, in (0, 1)
  double coulomb_velocity = 0.05;          ///< v_c of tanh(qdot / v_c) [rad/s], > 0 (the problem's plant value)
  RobustLoss loss = RobustLoss::huber;
  double loss_scale = 0.0;                 ///< [N m], > 0, or 0 = automatic (1.345 x MAD of the LS residuals)
  int max_iterations = 100;                ///< LM iterations per solve, >= 1
  double rank_tolerance = 1e-7;            ///< singular value of the column-scaled regressor, relative to the
                                           ///< largest, below which a direction counts as not excited, in (0, 1)
  double max_relative_se = 0.3;            ///< SE / |value| above this: not excited (at 0.3 the 95% interval
                                           ///< spans +-60% of the value), > 0
  double mass_bound_factor = 10.0;         ///< I_b, m_nt, k_b bounded to [0, factor x nominal], > 1
  double torque_limit = 3.4;               ///< drive limit [N m], > 0: Coulomb <= limit, viscous <= limit / (1 rad/s)
  /// Rows (sample k, joint i) with |qdot_i| below this [rad/s] are left out of the identification (not of the
  /// bounds), >= 0. Near rest, tanh(qdot / v_c) turns the velocity estimate's noise into large regressor errors
  /// (errors in variables), and a stuck joint says nothing about the masses that the moving samples do not.
  /// The default 0.3 rad/s is 6 v_c at the default v_c = 0.05 rad/s, where tanh(6) = 1 - 1.2e-5: the kept rows see
  /// a saturated Coulomb term, so a tanh or a sign model of it give the same estimate.
  double min_speed = 0.3;
  /// Recover the part of d(t) above the filter's cut-off through the identified inertia (see fit_log). Needs
  /// identified masses; with --identify none there is no inertia estimate and the term is zero.
  bool torque_hf_correction = true;
  /// The term is used only when SE / value of the identified I_b and m_nt are both at most this [-], > 0: it carries
  /// their relative error onto the high-frequency torque, so at 5% (1 sigma) it is known to about 10%, the accuracy
  /// l_d aims at (tests/test_fit.cpp checks it).
  double hf_max_relative_se = 0.05;
  /// Parameters solved with a residual RMS above this share of the fitted torques' RMS are labelled unreliable, not
  /// identified [-], > 0: their standard errors treat the residual as noise, but a residual that large is torque
  /// the model misses (a flipped or swapped torque column, an unmodelled disturbance), which biases them beyond
  /// those errors. Measured on the test plant (tests/test_fit.cpp): 0.2-1.9% on right logs (noise-free, encoder
  /// 4096, the paper's sgn gains), 23% with the sine left unmodelled (parameters 100-360% off), over 100% with a
  /// flipped torque column.
  double max_residual_share = 0.1;

  /// A periodic external disturbance (the test plant of tests/test_fit.cpp has a sine) correlates with the motion over
  /// a finite log and biases (R1)'s parameters. Its components w_i(t) = a_i sin(2 pi f t) + b_i cos(2 pi f t), per
  /// joint, can be modelled in the identification as nuisance parameters (six per frequency; never held for their
  /// relative error). They stay part of d(t) and l_d: they are disturbance, not model.
  ///   automatic: found in the residual of (R1) (periodogram peak, refined by least squares over f), at most
  ///              max_periodic of them, each kept only if it explains at least periodic_min_share of the residual
  ///              sum of squares, can be told apart from the motion's own regressors, and has at least four periods
  ///              in the log below the filter's cut-off;
  ///   given:     the frequencies in periodic_frequencies [Hz];
  ///   none:      no such model (the report then warns when the residual is large).
  enum class Periodic { automatic, given, none };
  Periodic periodic = Periodic::automatic;
  /// [Hz] (given): distinct, each > 0, below the log's Nyquist frequency, with at least one period in the log, and
  /// at least 1/T apart (T the log's span); fit_log throws std::invalid_argument naming --periodic otherwise.
  std::vector<double> periodic_frequencies;
  int max_periodic = 2;                      ///< automatic: at most this many components, 1..4
  /// automatic: share of the residual sum of squares a component must explain, in (0, 1). A periodic disturbance
  /// the model lacks dominates the residual (the test plant's sine: 100%); a partial fit of a non-periodic residual
  /// explains less (spurious terms measured at 18-35% on short logs).
  double periodic_min_share = 0.5;

  /// A filter window longer than this share of the time the robot moves (samples with ||qdot|| above 5% of its
  /// maximum) smooths the motion itself, so the estimates can be biased beyond their standard errors: fit_log warns.
  /// Measured: the README's 1 kHz logs of the paper's path are at 5.5% (window 25 = 25 ms; parameters exact to
  /// 0.003%), the fit-excitation log decimated to 100 Hz at 12.5% (window 25 = 250 ms; viscous friction 4 times off
  /// while reported identified to +-4%). In (0, 1).
  double max_window_share = 0.08;

  /// Long logs. The filters, the geometry and the bounds are evaluated a block of samples at a time in passes over
  /// the log (nothing per sample is kept but the log itself and ||d(t)||). The identification holds its regressor
  /// and a Ceres problem, about 0.7 KB per sample: on a log of more samples than this it uses every s-th sample,
  /// s = ceil(samples / max_identification_samples), spread over the whole log (FitSummary::identification_stride).
  /// The default 200000 (200 s at 1 kHz) keeps every log of the tests and of `bench --fit` (60 s) on all its samples
  /// and the identification's memory near 150 MB. 0 = every sample, whatever the length.
  std::size_t max_identification_samples = 200000;
  /// FitSummary::series keeps every s-th sample, s = ceil(samples / max_series_samples) (80 B per kept sample;
  /// the report plots at most a few hundred points). 0 = every sample.
  std::size_t max_series_samples = 200000;
  /// Called after every block of samples of each pass over the log and at the identification (on the calling
  /// thread); returning false stops the fit: fit_log throws FitInterrupted. Empty = no reports.
  std::function<bool(const FitProgress&)> progress;

  /// Returns false and names the field in *error when an option is out of range.
  bool IsValid(std::string* error) const;
};

/// One identified parameter.
struct FitParameter {
  std::string name, unit;
  double nominal = 0;                 ///< the problem's value (friction: 0, the model has none)
  double value = 0;                   ///< estimate, or nominal when not identified
  std::optional<double> std_error;    ///< sigma-scaled standard error; nullopt when not estimated
  /// unreliable: solved, but the identification's residual is too large for its standard error to mean anything
  /// (FitOptions::max_residual_share): the model misses torque, so the estimate may be off by far more.
  enum class Status {
    identified,
    at_bound,
    not_excited,
    not_requested,
    no_torque,
    unreliable
  } status = Status::not_requested;
  std::string note;                   ///< why it is not excited, which bound ...
};
const char* to_string(FitParameter::Status s);

/// A periodic disturbance component modelled in the identification (FitOptions::periodic).
struct PeriodicComponent {
  double frequency = 0;                       ///< [Hz]
  bool detected = false;                      ///< found in the residual (automatic), not given
  double residual_share = 0;  ///< share of the (R1)-only residual sum of squares it explains [-]; NaN when given
  Vec3 sin_coef = Vec3::Zero(), cos_coef = Vec3::Zero();  ///< a_i, b_i of a_i sin(2 pi f t) + b_i cos(2 pi f t) [N m]
  Vec3 amplitude = Vec3::Zero();              ///< sqrt(a_i^2 + b_i^2) [N m]
  Vec3 phase = Vec3::Zero();                  ///< atan2(b_i, a_i): w_i = amplitude_i sin(2 pi f t + phase_i) [rad]
  std::array<std::optional<double>, 3> amplitude_se;  ///< [N m], from the a_i, b_i standard errors
};

/// The lumped parameters that define M, C, G given the geometry (docs/design.md §4).
struct LumpedParams {
  double I_b = 0, m_nt = 0, k_b = 0;
};

struct FitBound {
  double value = 0;
  std::string note;  ///< method and source
};

/// Series along the log as fit_log evaluated them (the fit report plots these).
struct FitSeries {
  std::size_t stride = 1;          ///< entry i is the log's sample i x stride (FitOptions::max_series_samples)
  std::vector<double> t;           ///< [s]
  std::vector<Vec3> tau_measured;  ///< logged torque through the matched kernel [N m]; empty without torques
  std::vector<Vec3> tau_model;     ///< identified (R1) with friction and the modelled periodic terms [N m]; same
  std::vector<double> d_norm;      ///< ||d(t)|| of (3), reference model (+ high-frequency term if applied) [N m]; same
  std::vector<double> c_norm;      ///< ||C(q, qdot)||, reference model [N m s/rad]
  std::vector<double> qdot_norm;   ///< ||qdot|| [rad/s]
};

struct FitSummary {
  enum class Termination { success, identification_failed };
  Termination termination = Termination::success;
  std::string message;  ///< one line: what happened

  // The log.
  std::string log_path;
  std::size_t samples = 0;
  double t_start = 0, t_end = 0, period = 0, jitter = 0;  ///< [s], [s], [s], [-]
  bool has_torque = false, has_velocity = false;
  LogUnits units;
  std::optional<double> velocity_check_rms;  ///< RMS of (logged dq - filtered qdot) [rad/s], when dq is logged
  /// Least-squares factor of the logged dq on the filtered qdot [-] (1 when the dq unit is right), when dq is logged.
  std::optional<double> velocity_scale;
  /// Least-squares factor of the filtered torque on the nominal model's M qddot + C qdot + G [-] (about 1 when the
  /// torque unit and sign are right; friction and payload move it by tens of percent), with torques.
  std::optional<double> torque_scale;
  double motion_time = 0;     ///< time with ||qdot|| above 5% of its maximum [s]
  double window_share = 0;    ///< filter window duration / motion_time [-]

  // Identification.
  std::vector<FitParameter> parameters;  ///< kFitParams entries, in kFitParamNames order
  bool identification_run = false;
  SolveTermination solver = SolveTermination::failure;
  std::string
      solver_message;  ///< the solver's reason for stopping (Ceres' message; JSON identification.solver_message)
  int iterations = 0;
  double residual_rms = 0;        ///< RMS of the torque residual of (R1) [N m]
  double torque_rms = 0;          ///< RMS of the filtered torques the identification fits [N m]
  double sigma = 0;               ///< sqrt(2 cost / (N - p)) [N m]
  double loss_scale = 0;          ///< [N m]
  double condition_number = 0;    ///< of the column-scaled regressor of the identified parameters [-]
  std::size_t identification_rows = 0;  ///< residuals used (rows with |qdot_i| >= min_speed)
  /// The identification used every identification_stride-th sample of the log, identification_samples of them
  /// (FitOptions::max_identification_samples); stride 1 = all.
  std::size_t identification_stride = 1, identification_samples = 0;
  std::vector<PeriodicComponent> periodic;  ///< modelled periodic disturbance components (nuisance parameters)
  LumpedParams nominal_model;    ///< the problem's
  LumpedParams identified_model; ///< identified values, nominal where not identified
  LumpedParams reference_model;  ///< the one the bounds refer to
  bool hf_correction_applied = false;  ///< d(t) includes the high-frequency torque term (fit_log step 3)
  /// Largest SE / value of the identified I_b and m_nt, when the high-frequency term was considered [-].
  std::optional<double> hf_inertia_relative_se;

  // Bounds (SI joint side). l_d only when the log has torques.
  FitBound mu, K_c, V_m;
  std::optional<FitBound> l_d, beta_1, beta_2, K_G;
  std::optional<double> l_d_quantile;        ///< Q-quantile of ||d|| [N m]
  std::optional<double> l_d_quantile_upper;  ///< approximate 95% upper confidence value of that quantile [N m]
  std::vector<std::string> notes;            ///< what a reader must know (quantile meaning, missing torques ...)
  /// What may make the result wrong, one line each: the log reader's (LogData::warnings) and the fit's (a window
  /// too long for the motion, torques or velocities in a unit that looks mislabelled). `fit` prints them on stderr.
  std::vector<std::string> warnings;
  FitSeries series;                          ///< the signals behind the bounds, per sample

  // Timing [s] (wall clock).
  double time_filter = 0, time_identify = 0, time_bounds = 0, time_total = 0;
  double time_ceres_setup = 0, time_ceres_solve = 0, time_covariance = 0;  ///< parts of time_identify

  FitOptions options;
  std::string FullReport() const;   ///< the text report `fit` prints
};
const char* to_string(FitSummary::Termination t);

/// Runs the whole fit on a validated log with the problem's nominal model. Throws InputError (naming the log's
/// file and line) when a sample is outside the robot's workspace; throws std::invalid_argument for invalid options.
FitSummary fit_log(const LogData& log, const DeltaModel& nominal, const FitOptions& options);

/// The bounds file of a fit: the values (source: fitted) and a provenance block with the log, options and
/// identified parameters. `problem` names the problem file in the provenance.
BoundsFile fit_bounds_file(const FitSummary& s, const std::string& problem);

/// --periodic: "auto", "none", or a comma list of frequencies [Hz] (> 0). Sets o.periodic and
/// o.periodic_frequencies; throws std::invalid_argument naming the bad item.
void parse_periodic(const std::string& text, FitOptions& o);

/// Selection parsing for --identify: "all", "none", or a comma list of kFitGroups. Throws std::invalid_argument.
std::vector<std::string> parse_identify_list(const std::string& list);

}  // namespace deltatune
