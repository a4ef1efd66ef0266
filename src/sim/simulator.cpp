#include <deltatune/sim/simulator.hpp>
#include <deltatune/sim/effective_law.hpp>
#include <deltatune/base/check.hpp>
#include <deltatune/base/name_table.hpp>

#include "disturbance_signal.hpp"
#include "run_record.hpp"

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr NameOf<Integrator> kIntegratorNames[] = {{Integrator::verlet, "verlet"},
                                                   {Integrator::rk2, "rk2"},
                                                   {Integrator::rk4, "rk4"},
                                                   {Integrator::semi_implicit_euler, "semi_implicit_euler"}};
}  // namespace

const char* to_string(Integrator i) { return name_in(kIntegratorNames, i); }

Integrator parse_integrator(const std::string& n) {
  if (const Integrator* i = value_in(kIntegratorNames, n)) return *i;
  throw std::invalid_argument(
      fmt::format("unknown integrator '{}': expected one of {}", n, names_in(kIntegratorNames, ", ", ", ")));
}

namespace {
constexpr NameOf<DisturbanceKind> kDisturbanceKindNames[] = {{DisturbanceKind::none, "none"},
                                                             {DisturbanceKind::step, "step"},
                                                             {DisturbanceKind::sine, "sine"},
                                                             {DisturbanceKind::noise, "noise"}};
}  // namespace

const char* to_string(DisturbanceKind k) { return name_in(kDisturbanceKindNames, k); }

DisturbanceKind parse_disturbance_kind(std::string_view n) {
  if (const DisturbanceKind* k = value_in(kDisturbanceKindNames, n)) return *k;
  throw std::invalid_argument(
      fmt::format("unknown kind '{}': expected {}", n, names_in(kDisturbanceKindNames, ", ", " or ")));
}

const char* to_string(SimStatus s) {
  switch (s) {
    case SimStatus::ok: return "ok";
    case SimStatus::diverged: return "diverged";
    case SimStatus::singular: return "singular";
    case SimStatus::left_workspace: return "left_workspace";
  }
  return "?";
}

void Trace::reserve(std::size_t n, bool feedforward) {
  t.reserve(n);
  for (auto* v : {&x_d, &x, &q_d, &qdot_d, &qddot_d, &q, &qdot, &tau, &d, &s}) v->reserve(n);
  if (feedforward) tau_ff.reserve(n);
}

double SimResult::rmse_or_penalty(double duration) const {
  if (status == SimStatus::ok && std::isfinite(metrics.rmse)) return metrics.rmse;
  const double done = duration > 0 ? std::clamp(end_time / duration, 0.0, 1.0) : 0.0;
  return 1.0 + (1.0 - done);
}

DeltaParams plant_params(const DeltaParams& n, const PlantSpec& p) {
  DeltaParams a = n;
  a.payload = n.payload + p.payload;
  a.plate_mass = n.plate_mass * p.plate_mass_scale;
  a.upper_arm_mass = n.upper_arm_mass * p.arm_mass_scale;
  a.elbow_mass = n.elbow_mass * p.arm_mass_scale;
  if (n.upper_arm_inertia) a.upper_arm_inertia = *n.upper_arm_inertia * p.arm_mass_scale;
  a.forearm_mass = n.forearm_mass * p.forearm_mass_scale;
  a.motor_inertia = n.motor_inertia * p.motor_inertia_scale;
  return a;
}

void validate_plant(const PlantSpec& p, const std::string& w) {
  auto need = [&](bool ok, const char* key, const char* expected, double v) {
    if (!ok) throw std::invalid_argument(fmt::format("{}.{} = {}: expected {}", w, key, v, expected));
  };
  need(std::isfinite(p.payload) && p.payload >= 0, "payload", "a mass >= 0 kg", p.payload);
  need(p.plate_mass_scale > 0, "plate_mass_scale", "a factor > 0", p.plate_mass_scale);
  need(p.arm_mass_scale > 0, "arm_mass_scale", "a factor > 0", p.arm_mass_scale);
  need(p.forearm_mass_scale > 0, "forearm_mass_scale", "a factor > 0", p.forearm_mass_scale);
  need(p.motor_inertia_scale > 0, "motor_inertia_scale", "a factor > 0", p.motor_inertia_scale);
  for (int i = 0; i < 3; ++i) {
    need(p.viscous[i] >= 0, "viscous", "values >= 0 N m s/rad", p.viscous[i]);
    need(p.coulomb[i] >= 0, "coulomb", "values >= 0 N m", p.coulomb[i]);
  }
  need(p.coulomb_velocity > 0, "coulomb_velocity", "a speed > 0 rad/s", p.coulomb_velocity);
  // The loop's keys sit in the plant block (control.period is checked where it is read).
  if (LoopOptions::Fault f; p.loop.first_fault(&f)) need(false, f.key, f.expected.c_str(), f.value);
  for (int i = 0; i < 3; ++i)
    need(std::isfinite(p.initial_error[i]) && std::abs(p.initial_error[i]) <= 0.5, "initial_error",
         "angles within +-0.5 rad", p.initial_error[i]);
  if (p.disturbance.kind == DisturbanceKind::sine) {
    need(p.disturbance.frequency > 0, "disturbance.frequency", "a frequency > 0 Hz", p.disturbance.frequency);
    need(std::isfinite(p.disturbance.phase), "disturbance.phase", "a finite angle [rad]", p.disturbance.phase);
  }
  if (p.disturbance.kind == DisturbanceKind::noise)
    need(p.disturbance.bandwidth > 0, "disturbance.bandwidth", "a frequency > 0 Hz", p.disturbance.bandwidth);
}

namespace {

// The actual robot's ODE (1): M_a qddot + C_a qdot + G_a + friction(qdot) + w(t) = tau.
struct PlantOde {
  const DeltaModel& model;
  const PlantSpec& spec;
  // Which terms of (1) the plant has: a plant without friction or w(t) skips them (they are exactly zero).
  const bool has_friction = spec.viscous != Vec3::Zero() || spec.coulomb != Vec3::Zero();
  const bool has_disturbance = spec.disturbance.kind != DisturbanceKind::none;
  const detail::SineSignal* sine = nullptr;  // the sine kind's sin(2 pi f (t - start) + phase), made once
  mutable std::size_t sine_cursor = 0;

  Vec3 disturbance(double t, const Vec3& noise) const {
    const Disturbance& d = spec.disturbance;
    if (t < d.start) return Vec3::Zero();
    switch (d.kind) {
      case DisturbanceKind::none: return Vec3::Zero();
      case DisturbanceKind::step: return d.amplitude;
      case DisturbanceKind::sine: return d.amplitude * sine->at(t, sine_cursor);
      case DisturbanceKind::noise: return noise;
    }
    return Vec3::Zero();
  }
  Vec3 friction(const Vec3& qd) const {
    Vec3 f;
    for (int i = 0; i < 3; ++i) {
      f[i] = spec.viscous[i] * qd[i];
      if (spec.coulomb[i] != 0.0) f[i] += spec.coulomb[i] * std::tanh(qd[i] / spec.coulomb_velocity);
    }
    return f;
  }
  // The plant's M, M^-1 and h = C qdot + G at the last evaluated state.
  struct Eval {
    DynamicsTerms terms;
    Mat3 M, Minv;
    Vec3 h;
  };
  // qddot from the evaluated terms, with friction at qd.
  Vec3 accel(const Eval& e, double t, const Vec3& qd, const Vec3& tau, const Vec3& noise) const {
    Vec3 rhs = tau;
    if (has_friction) rhs -= friction(qd);
    if (has_disturbance) rhs -= disturbance(t, noise);
    return e.Minv * (rhs - e.h);
  }
  // Evaluates the terms and qddot at (q, qd); false when the state left the model's domain.
  bool eval(double t, const Vec3& q, const Vec3& qd, const Vec3& tau, const Vec3& noise, Eval& e, Vec3& qdd) const {
    const KinStatus st = dynamics_terms(model, q, qd, e.terms);
    if (st == KinStatus::unreachable || st == KinStatus::parallel_singular) return false;
    e.terms.assemble(model, e.M, e.h);
    // M is symmetric positive definite and well conditioned away from singularities: closed-form 3x3 inverse.
    e.Minv = symmetric_inverse(e.M);
    qdd = accel(e, t, qd, tau, noise);
    return true;
  }
  // Inverse of a symmetric 3x3 matrix by cofactors (the six distinct ones), M^-1 = adj(M) / det M.
  static Mat3 symmetric_inverse(const Mat3& M) {
    const double c00 = M(1, 1) * M(2, 2) - M(1, 2) * M(1, 2);
    const double c01 = M(0, 2) * M(1, 2) - M(0, 1) * M(2, 2);
    const double c02 = M(0, 1) * M(1, 2) - M(0, 2) * M(1, 1);
    const double c11 = M(0, 0) * M(2, 2) - M(0, 2) * M(0, 2);
    const double c12 = M(0, 1) * M(0, 2) - M(0, 0) * M(1, 2);
    const double c22 = M(0, 0) * M(1, 1) - M(0, 1) * M(0, 1);
    const double inv_det = 1.0 / (M(0, 0) * c00 + M(0, 1) * c01 + M(0, 2) * c02);
    Mat3 Minv;
    Minv << c00, c01, c02, c01, c11, c12, c02, c12, c22;
    return Minv * inv_det;
  }
};

}  // namespace

namespace {

// The delay line of the sensors: the current sample and the kMaxDelaySteps before it.
constexpr std::size_t kDelayLine = kMaxDelaySteps + 1;

// One run of the closed loop: simulate()'s state and its stages, named and ordered as the batch kernel's
// (BatchRun in batch_kernel.cpp), so that this reference and the SIMD copy read side by side. Everything is made by
// the constructor; a step allocates nothing.
class SimRun {
 public:
  SimRun(const DeltaModel& nominal, const Trajectory& traj, ControllerType type, const Gains& g,
         const Scenario& scenario, const SimOptions& opt, LawCounts* law = nullptr)
      : nominal_(nominal), traj_(traj), type_(type), g_(g), ps_(scenario.plant), opt_(opt),
        plant_(plant_params(nominal.params(), ps_)), schedule_(g), law_(law), N_(traj.size()), T_(ps_.loop.period),
        nsub_(std::max(1, opt.substeps)), h_(T_ / nsub_), ode_{plant_, ps_},
        enc_res_(ps_.loop.encoder_resolution(nominal.params().gear_ratio)),
        q_(traj[0].q + ps_.initial_error), max_qd2_allowed_(opt.max_joint_speed * opt.max_joint_speed),
        ff_eval_(nominal, traj, opt.feedforward) {
    // The disturbance's time-only parts (disturbance_signal.hpp): the noise realisation, the sine's values.
    if (ps_.disturbance.kind == DisturbanceKind::sine)
      sine_ = detail::sine_signal(ps_.disturbance, T_, nsub_, opt.integrator, N_);
    if (ps_.disturbance.kind == DisturbanceKind::noise) noise_of_ = detail::noise_realisation(ps_.disturbance, T_, N_);
    ode_.sine = sine_.get();
    if (opt.record_trace) {
      res_.trace.emplace();
      res_.trace->reserve(N_, opt.feedforward.enabled());
    }
  }

  SimResult run() {
    // Feedforward (sim/feedforward.hpp): evaluated on the reference at the nominal geometry (the plant's too), for
    // the period [kT, (k+1)T] the torque of step k is held over, whatever the feedback's delay. Midpoint timing
    // averages the samples k and k+1; the k+1 evaluation is kept for the next step, so either timing costs one
    // evaluation per step and nothing is allocated.
    if (opt_.feedforward.enabled() && N_ > 0 && !ff_eval_.at(0, ff_next_)) {
      fail(SimStatus::singular, 0.0, detail::feedforward_singular_message(0.0));
      return std::move(res_);
    }
    for (std::size_t k = 0; k < N_; ++k)
      if (!step(k)) break;
    sums_.finish(res_);
    return std::move(res_);
  }

 private:
  void fail(SimStatus st, double t, std::string msg) { detail::fail_run(res_, st, t, std::move(msg)); }

  // One control step; false when the run ends here.
  bool step(std::size_t k) {
    const double t = static_cast<double>(k) * T_;
    const TrajectorySample& des = traj_[k];
    if (noise_of_) noise_ = (*noise_of_)[k];
    Vec3 e, ed, tau, tau_ff = Vec3::Zero(), qdd = Vec3::Zero();
    bool sat = false;
    if (!control(k, t, des, e, ed, tau, sat, tau_ff)) return false;
    if (!plant_at_sample(k, t, tau, qdd)) return false;
    const double qd2 = qd_.squaredNorm();
    if (end_diverged(t, des, qd2, qdd)) return false;
    Vec3 d;
    accumulate(k, t, des, e, ed, tau, sat, qd2, qdd, d);
    if (res_.trace) record(t, des, e, ed, tau, tau_ff, d);
    res_.end_time = t;
    if (k + 1 == N_) return false;
    return integrate(t, tau, qdd);
  }

  // Measurement: delay, then quantisation; velocity by backward difference of quantised positions. The errors
  // against the reference: with a computation delay the law works on sample kd as a whole (its reference too).
  void measure(std::size_t k, const TrajectorySample& des, Vec3& e, Vec3& ed) {
    q_hist_[k % kDelayLine] = q_;
    qd_hist_[k % kDelayLine] = qd_;
    const std::size_t kd = k >= static_cast<std::size_t>(ps_.loop.delay_steps) ? k - ps_.loop.delay_steps : 0;
    Vec3 q_meas = q_hist_[kd % kDelayLine];
    Vec3 qd_meas = qd_hist_[kd % kDelayLine];
    if (enc_res_ > 0.0) {
      q_meas = (q_meas.array() / enc_res_).round() * enc_res_;
      qd_meas = k == 0 ? Vec3::Zero() : Vec3((q_meas - q_meas_prev_) / T_);
    }
    q_meas_prev_ = q_meas;
    const TrajectorySample& ref = ps_.loop.delay_kind == DelayKind::computation ? traj_[kd] : des;
    e = ref.q - q_meas;
    ed = ref.qdot - qd_meas;
  }

  // Sensors, the law, the feedforward and the saturation (of their sum); false when the feedforward's reference is
  // singular.
  bool control(std::size_t k, double t, const TrajectorySample& des, Vec3& e, Vec3& ed, Vec3& tau, bool& sat,
               Vec3& tau_ff) {
    measure(k, des, e, ed);
    tau = control_torque(type_, g_, schedule_, e, ed);
    const Feedforward& ff = opt_.feedforward;
    if (ff.enabled()) {
      tau_ff = ff_next_;  // sample k
      if (!ff_eval_.at(k + 1, ff_next_)) {  // sample k + 1 (the last sample again at the end)
        fail(SimStatus::singular, t, detail::feedforward_singular_message(t + T_));
        return false;
      }
      if (ff.timing == FeedforwardTiming::midpoint) tau_ff = 0.5 * (tau_ff + ff_next_);
      tau += tau_ff;
    }
    sat = saturate(tau, ps_.loop.torque_limit);
    return true;
  }

  // The plant at the sample instant: position for the metrics and the first integration stage. The verlet
  // integrator reuses the terms it evaluated at the end of the previous period (q exact, qdot predicted). False
  // (the run ended) when the kinematics failed there or the robot is at a serial singularity.
  bool plant_at_sample(std::size_t k, double t, const Vec3& tau, Vec3& qdd) {
    const bool reuse = opt_.integrator == Integrator::verlet && k > 0;
    if (reuse) {
      qdd = ode_.accel(cur_, t, qd_, tau, noise_);
    } else if (!ode_.eval(t, q_, qd_, tau, noise_, cur_, qdd)) {
      fail(detail::plant_failure(cur_.terms.status), t, detail::plant_at_message(cur_.terms.status, t));
      return false;
    }
    if (cur_.terms.status == KinStatus::serial_singular) {
      fail(SimStatus::singular, t, detail::serial_message(t));
      return false;
    }
    return true;
  }

  // True (the run ended) when the state is not finite, too fast or too far from the reference.
  bool end_diverged(double t, const TrajectorySample& des, double qd2, const Vec3& qdd) {
    const double q_err = (des.q - q_).cwiseAbs().maxCoeff();
    if (!qdd.allFinite() || !q_.allFinite() || !(qd2 <= max_qd2_allowed_) || !(q_err <= opt_.max_tracking_error)) {
      fail(SimStatus::diverged, t, detail::diverged_message(t, qd2, q_err));
      return true;
    }
    return false;
  }

  // The metrics' sums (run_record.hpp), the law's tally (control/law_tally.hpp) and d(t) of (3) into d (zero
  // unless SimOptions::compute_disturbance).
  void accumulate(std::size_t k, double t, const TrajectorySample& des, const Vec3& e, const Vec3& ed,
                  const Vec3& tau, bool sat, double qd2, const Vec3& qdd, Vec3& d) {
    if (law_) law_counter_.add(*law_, e, ed, sat);
    detail::RunSums& s = sums_;
    const Vec3 ex = cur_.terms.x - des.x;
    s.se_x += ex.x() * ex.x();
    s.se_y += ex.y() * ex.y();
    s.se_z += ex.z() * ex.z();
    s.last_ex2 = ex.squaredNorm();
    s.max_ex2 = std::max(s.max_ex2, s.last_ex2);
    if (t >= opt_.settle_time) s.max_settled2 = std::max(s.max_settled2, s.last_ex2);
    s.sum_tau2 += tau.squaredNorm();
    s.peak_torque = std::max(s.peak_torque, tau.cwiseAbs().maxCoeff());
    if (k > 0) s.sum_dtau += (tau - tau_prev_).cwiseAbs().sum();
    s.n_sat += sat ? 1 : 0;
    s.max_qd2 = std::max(s.max_qd2, qd2);
    tau_prev_ = tau;
    ++s.n;
    d = Vec3::Zero();
    if (!opt_.compute_disturbance) return;
    // (3): d = tau - (M_n qddot + C_n qdot + G_n), exact because qddot is the plant's true acceleration.
    // Plant and nominal model share the geometry, so the plant's terms give M_n and h_n too.
    d = tau - cur_.terms.torque(nominal_, qdd);
    s.max_d2 = std::max(s.max_d2, d.squaredNorm());
  }

  void record(double t, const TrajectorySample& des, const Vec3& e, const Vec3& ed, const Vec3& tau,
              const Vec3& tau_ff, const Vec3& d) {
    Trace& tr = *res_.trace;
    tr.t.push_back(t);
    tr.x_d.push_back(des.x);
    tr.x.push_back(cur_.terms.x);
    tr.q_d.push_back(des.q);
    tr.qdot_d.push_back(des.qdot);
    tr.qddot_d.push_back(des.qddot);
    tr.q.push_back(q_);
    tr.qdot.push_back(qd_);
    tr.tau.push_back(tau);
    if (opt_.feedforward.enabled()) tr.tau_ff.push_back(tau_ff);
    tr.d.push_back(d);
    tr.s.push_back(ed + g_.lambda * e);
  }

  // Integrates over [t, t + T] with tau held (zero-order hold); false (the run ended) when the kinematics failed
  // on the way.
  bool integrate(double t, const Vec3& tau, const Vec3& qdd) {
    const double h = h_;
    Vec3& q = q_;
    Vec3& qd = qd_;
    bool ok = true;
    for (int jsub = 0; jsub < nsub_ && ok; ++jsub) {
      const double ts = t + jsub * h;
      Vec3 a1 = qdd;
      if (jsub > 0) a1 = ode_.accel(cur_, ts, qd, tau, noise_);  // cur was evaluated at this sub-step's start
      Vec3 a2 = Vec3::Zero(), a3 = Vec3::Zero(), a4 = Vec3::Zero();
      switch (opt_.integrator) {
        case Integrator::semi_implicit_euler:
          qd += h * a1;
          q += h * qd;
          if (jsub + 1 < nsub_) ok = ode_.eval(ts + h, q, qd, tau, noise_, cur_, a2);
          break;
        case Integrator::verlet: {
          // Velocity Verlet with a predicted velocity: q+ = q + h v + h^2/2 a, v* = v + h a,
          // v+ = v + h/2 (a + a(q+, v*)). One evaluation per step, second order; its terms start the next step.
          q += h * qd + 0.5 * h * h * a1;
          const Vec3 v_pred = qd + h * a1;
          ok = ode_.eval(ts + h, q, v_pred, tau, noise_, cur_, a2);
          qd += 0.5 * h * (a1 + a2);
          break;
        }
        case Integrator::rk2:  // explicit midpoint
          ok = ode_.eval(ts + 0.5 * h, q + 0.5 * h * qd, qd + 0.5 * h * a1, tau, noise_, tmp_, a2);
          q += h * (qd + 0.5 * h * a1);
          qd += h * a2;
          if (ok && jsub + 1 < nsub_) ok = ode_.eval(ts + h, q, qd, tau, noise_, cur_, a1);
          break;
        case Integrator::rk4: {
          const Vec3 v1 = qd;
          const Vec3 v2 = qd + 0.5 * h * a1;
          ok = ode_.eval(ts + 0.5 * h, q + 0.5 * h * v1, v2, tau, noise_, tmp_, a2);
          const Vec3 v3 = qd + 0.5 * h * a2;
          ok = ok && ode_.eval(ts + 0.5 * h, q + 0.5 * h * v2, v3, tau, noise_, tmp_, a3);
          const Vec3 v4 = qd + h * a3;
          ok = ok && ode_.eval(ts + h, q + h * v3, v4, tau, noise_, tmp_, a4);
          q += h / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4);
          qd += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
          if (ok && jsub + 1 < nsub_) ok = ode_.eval(ts + h, q, qd, tau, noise_, cur_, a1);
          break;
        }
      }
    }
    if (!ok) {
      const KinStatus st = (cur_.terms.status != KinStatus::ok) ? cur_.terms.status : tmp_.terms.status;
      fail(detail::plant_failure(st), t, detail::plant_between_message(st, t, T_));
    }
    return ok;
  }

  const DeltaModel& nominal_;
  const Trajectory& traj_;
  const ControllerType type_;
  const Gains& g_;
  const PlantSpec& ps_;
  const SimOptions& opt_;
  SimResult res_;
  const DeltaModel plant_;
  const GainSchedule schedule_;  // clamp thresholds of (13)-(14), once per run
  const LawCounter law_counter_{g_, schedule_};
  LawCounts* const law_;  // the law's tally, when asked for (simulate_tallied)
  const std::size_t N_;
  const double T_;
  const int nsub_;
  const double h_;
  std::shared_ptr<const detail::SineSignal> sine_;
  std::shared_ptr<const std::vector<Vec3>> noise_of_;
  PlantOde ode_;
  PlantOde::Eval cur_, tmp_;  // cur: plant terms at the current sample
  const double enc_res_;      // encoder resolution [rad], 0 for an ideal sensor
  std::array<Vec3, kDelayLine> q_hist_, qd_hist_;  // ring buffer for the measurement delay
  Vec3 noise_ = Vec3::Zero();  // the noise kind's w, held per period
  Vec3 q_, qd_ = Vec3::Zero(), tau_prev_ = Vec3::Zero(), q_meas_prev_ = Vec3::Zero();
  detail::RunSums sums_;
  const double max_qd2_allowed_;
  detail::ReferenceFeedforward ff_eval_;
  Vec3 ff_next_ = Vec3::Zero();  // tau_ff at sample k (for step k); midpoint: evaluated by the previous step
};

}  // namespace

SimResult simulate(const DeltaModel& nominal, const Trajectory& traj, ControllerType type, const Gains& g,
                   const Scenario& scenario, const SimOptions& opt) {
  const double T = scenario.plant.loop.period;
  DELTATUNE_DEMAND(std::abs(traj.period() - T) <= 1e-12 * T,
                   "the trajectory was sampled at another period than the loop's (PlantSpec::loop.period)");
  return SimRun(nominal, traj, type, g, scenario, opt).run();
}

SimResult simulate_tallied(const DeltaModel& nominal, const Trajectory& traj, ControllerType type, const Gains& g,
                           const Scenario& scenario, const SimOptions& opt, LawCounts& law) {
  const double T = scenario.plant.loop.period;
  DELTATUNE_DEMAND(std::abs(traj.period() - T) <= 1e-12 * T,
                   "the trajectory was sampled at another period than the loop's (PlantSpec::loop.period)");
  return SimRun(nominal, traj, type, g, scenario, opt, &law).run();
}

}  // namespace deltatune
