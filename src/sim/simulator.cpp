#include <deltatune/sim/simulator.hpp>
#include <deltatune/base/check.hpp>

#include "disturbance_signal.hpp"
#include "run_record.hpp"

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

const char* to_string(Integrator i) {
  switch (i) {
    case Integrator::rk4: return "rk4";
    case Integrator::rk2: return "rk2";
    case Integrator::semi_implicit_euler: return "semi_implicit_euler";
    case Integrator::verlet: return "verlet";
  }
  return "?";
}

Integrator parse_integrator(const std::string& n) {
  if (n == "rk4") return Integrator::rk4;
  if (n == "rk2") return Integrator::rk2;
  if (n == "semi_implicit_euler") return Integrator::semi_implicit_euler;
  if (n == "verlet") return Integrator::verlet;
  throw std::invalid_argument(fmt::format("unknown integrator '{}': expected one of verlet, rk2, rk4, semi_implicit_euler", n));
}

const char* to_string(DelayKind k) { return k == DelayKind::computation ? "computation" : "measurement"; }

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
  need(p.torque_limit > 0, "torque_limit", "a torque > 0 N m", p.torque_limit);
  need(p.encoder_counts >= 0, "encoder_counts", "a count >= 0 (0 = ideal)", p.encoder_counts);
  need(p.delay_steps >= 0 && p.delay_steps <= 15, "delay_steps", "an integer in 0..15", p.delay_steps);
  for (int i = 0; i < 3; ++i)
    need(std::isfinite(p.initial_error[i]) && std::abs(p.initial_error[i]) <= 0.5, "initial_error", "angles within +-0.5 rad",
         p.initial_error[i]);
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

SimResult simulate(const DeltaModel& nominal, const Trajectory& traj, ControllerType type, const Gains& g,
                   const Scenario& scenario, const SimOptions& opt) {
  DELTATUNE_DEMAND(std::abs(traj.period() - opt.period) <= 1e-12 * opt.period,
                   "the trajectory was sampled at another period than the loop's (SimOptions::period)");
  SimResult res;
  const PlantSpec& ps = scenario.plant;
  const DeltaModel plant(plant_params(nominal.params(), ps));
  PlantOde::Eval cur, tmp;  // cur: plant terms at the current sample
  const GainSchedule schedule(g);  // clamp thresholds of (13)-(14), once per run

  const std::size_t N = traj.size();
  const double T = opt.period;
  const int nsub = std::max(1, opt.substeps);
  const double h = T / nsub;
  // The disturbance's time-only parts (disturbance_signal.hpp): the noise realisation, the sine's values.
  std::shared_ptr<const detail::SineSignal> sine;
  std::shared_ptr<const std::vector<Vec3>> noise_of;
  if (ps.disturbance.kind == DisturbanceKind::sine) sine = detail::sine_signal(ps.disturbance, T, nsub, opt.integrator, N);
  if (ps.disturbance.kind == DisturbanceKind::noise) noise_of = detail::noise_realisation(ps.disturbance, T, N);
  PlantOde ode{plant, ps};
  ode.sine = sine.get();
  if (opt.record_trace) {
    res.trace.emplace();
    res.trace->reserve(N, opt.feedforward.enabled());
  }


  // Sensors.
  const double enc_res = ps.encoder_counts > 0 ? 2.0 * M_PI / (ps.encoder_counts * nominal.params().gear_ratio) : 0.0;
  std::array<Vec3, 16> q_hist, qd_hist;  // ring buffer for the measurement delay
  Vec3 noise = Vec3::Zero();  // the noise kind's w, held per period

  Vec3 q = traj[0].q + ps.initial_error, qd = Vec3::Zero();
  Vec3 tau_prev = Vec3::Zero(), q_meas_prev = Vec3::Zero();
  detail::RunSums sums;
  const double max_qd2_allowed = opt.max_joint_speed * opt.max_joint_speed;
  auto fail = [&](SimStatus st, double t, std::string msg) { detail::fail_run(res, st, t, std::move(msg)); };

  // Feedforward (sim/feedforward.hpp): evaluated on the reference at the nominal geometry (the plant's too), for the
  // period [kT, (k+1)T] the torque of step k is held over, whatever the feedback's delay. Midpoint timing averages
  // the samples k and k+1; the k+1 evaluation is kept for the next step, so either timing costs one evaluation
  // per step and nothing is allocated.
  const Feedforward& ff = opt.feedforward;
  detail::ReferenceFeedforward ff_eval(nominal, traj, ff);
  auto ff_at = [&](std::size_t j, Vec3& out) { return ff_eval.at(j, out); };
  Vec3 ff_next = Vec3::Zero();  // tau_ff at sample k (for step k); midpoint: evaluated by the previous step
  if (ff.enabled() && N > 0 && !ff_at(0, ff_next)) {
    fail(SimStatus::singular, 0.0, detail::feedforward_singular_message(0.0));
    return res;
  }

  for (std::size_t k = 0; k < N; ++k) {
    const double t = static_cast<double>(k) * T;
    const TrajectorySample& des = traj[k];
    if (noise_of) noise = (*noise_of)[k];

    // Measurement: delay, then quantisation; velocity by backward difference of quantised positions. With a
    // computation delay the law works on sample kd as a whole (its reference too) and its torque acts now.
    q_hist[k % 16] = q;
    qd_hist[k % 16] = qd;
    const std::size_t kd = k >= static_cast<std::size_t>(ps.delay_steps) ? k - ps.delay_steps : 0;
    Vec3 q_meas = q_hist[kd % 16];
    Vec3 qd_meas = qd_hist[kd % 16];
    if (enc_res > 0.0) {
      q_meas = (q_meas.array() / enc_res).round() * enc_res;
      qd_meas = k == 0 ? Vec3::Zero() : Vec3((q_meas - q_meas_prev) / T);
    }
    q_meas_prev = q_meas;

    const TrajectorySample& ref = ps.delay_kind == DelayKind::computation ? traj[kd] : des;
    const Vec3 e = ref.q - q_meas, ed = ref.qdot - qd_meas;
    Vec3 tau = control_torque(type, g, schedule, e, ed);
    Vec3 tau_ff = Vec3::Zero();
    if (ff.enabled()) {
      tau_ff = ff_next;  // sample k
      if (!ff_at(k + 1, ff_next)) {  // sample k + 1 (the last sample again at the end)
        fail(SimStatus::singular, t, detail::feedforward_singular_message(t + T));
        break;
      }
      if (ff.timing == FeedforwardTiming::midpoint) tau_ff = 0.5 * (tau_ff + ff_next);
      tau += tau_ff;  // saturation below applies to the sum
    }
    bool sat = false;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(tau[i]) >= ps.torque_limit) {
        tau[i] = std::copysign(ps.torque_limit, tau[i]);
        sat = true;
      }
    }

    // Plant at the sample instant: position for the metrics and the first integration stage. The verlet
    // integrator reuses the terms it evaluated at the end of the previous period (q exact, qdot predicted).
    Vec3 qdd = Vec3::Zero();
    const bool reuse = opt.integrator == Integrator::verlet && k > 0;
    if (reuse) {
      qdd = ode.accel(cur, t, qd, tau, noise);
    } else if (!ode.eval(t, q, qd, tau, noise, cur, qdd)) {
      fail(detail::plant_failure(cur.terms.status), t, detail::plant_at_message(cur.terms.status, t));
      break;
    }
    if (cur.terms.status == KinStatus::serial_singular) {
      fail(SimStatus::singular, t, detail::serial_message(t));
      break;
    }
    const double qd2 = qd.squaredNorm(), q_err = (des.q - q).cwiseAbs().maxCoeff();
    if (!qdd.allFinite() || !q.allFinite() || !(qd2 <= max_qd2_allowed) || !(q_err <= opt.max_tracking_error)) {
      fail(SimStatus::diverged, t, detail::diverged_message(t, qd2, q_err));
      break;
    }

    const Vec3 ex = cur.terms.x - des.x;
    sums.se_x += ex.x() * ex.x();
    sums.se_y += ex.y() * ex.y();
    sums.se_z += ex.z() * ex.z();
    sums.last_ex2 = ex.squaredNorm();
    sums.max_ex2 = std::max(sums.max_ex2, sums.last_ex2);
    if (t >= opt.settle_time) sums.max_settled2 = std::max(sums.max_settled2, sums.last_ex2);
    sums.sum_tau2 += tau.squaredNorm();
    sums.peak_torque = std::max(sums.peak_torque, tau.cwiseAbs().maxCoeff());
    if (k > 0) sums.sum_dtau += (tau - tau_prev).cwiseAbs().sum();
    sums.n_sat += sat ? 1 : 0;
    sums.max_qd2 = std::max(sums.max_qd2, qd2);
    tau_prev = tau;
    ++sums.n;

    Vec3 d = Vec3::Zero();
    if (opt.compute_disturbance) {
      // (3): d = tau - (M_n qddot + C_n qdot + G_n), exact because qddot is the plant's true acceleration.
      // Plant and nominal model share the geometry, so the plant's terms give M_n and h_n too.
      d = tau - cur.terms.torque(nominal, qdd);
      sums.max_d2 = std::max(sums.max_d2, d.squaredNorm());
    }
    if (res.trace) {
      Trace& tr = *res.trace;
      tr.t.push_back(t);
      tr.x_d.push_back(des.x);
      tr.x.push_back(cur.terms.x);
      tr.q_d.push_back(des.q);
      tr.qdot_d.push_back(des.qdot);
      tr.qddot_d.push_back(des.qddot);
      tr.q.push_back(q);
      tr.qdot.push_back(qd);
      tr.tau.push_back(tau);
      if (ff.enabled()) tr.tau_ff.push_back(tau_ff);
      tr.d.push_back(d);
      tr.s.push_back(ed + g.lambda * e);
    }
    res.end_time = t;
    if (k + 1 == N) break;

    // Integrate over [t, t + T] with tau held (zero-order hold).
    bool ok = true;
    for (int jsub = 0; jsub < nsub && ok; ++jsub) {
      const double ts = t + jsub * h;
      Vec3 a1 = qdd;
      if (jsub > 0) a1 = ode.accel(cur, ts, qd, tau, noise);  // cur was evaluated at this sub-step's start
      Vec3 a2 = Vec3::Zero(), a3 = Vec3::Zero(), a4 = Vec3::Zero();
      switch (opt.integrator) {
        case Integrator::semi_implicit_euler:
          qd += h * a1;
          q += h * qd;
          if (jsub + 1 < nsub) ok = ode.eval(ts + h, q, qd, tau, noise, cur, a2);
          break;
        case Integrator::verlet: {
          // Velocity Verlet with a predicted velocity: q+ = q + h v + h^2/2 a, v* = v + h a,
          // v+ = v + h/2 (a + a(q+, v*)). One evaluation per step, second order; its terms start the next step.
          q += h * qd + 0.5 * h * h * a1;
          const Vec3 v_pred = qd + h * a1;
          ok = ode.eval(ts + h, q, v_pred, tau, noise, cur, a2);
          qd += 0.5 * h * (a1 + a2);
          break;
        }
        case Integrator::rk2:  // explicit midpoint
          ok = ode.eval(ts + 0.5 * h, q + 0.5 * h * qd, qd + 0.5 * h * a1, tau, noise, tmp, a2);
          q += h * (qd + 0.5 * h * a1);
          qd += h * a2;
          if (ok && jsub + 1 < nsub) ok = ode.eval(ts + h, q, qd, tau, noise, cur, a1);
          break;
        case Integrator::rk4: {
          const Vec3 v1 = qd;
          const Vec3 v2 = qd + 0.5 * h * a1;
          ok = ode.eval(ts + 0.5 * h, q + 0.5 * h * v1, v2, tau, noise, tmp, a2);
          const Vec3 v3 = qd + 0.5 * h * a2;
          ok = ok && ode.eval(ts + 0.5 * h, q + 0.5 * h * v2, v3, tau, noise, tmp, a3);
          const Vec3 v4 = qd + h * a3;
          ok = ok && ode.eval(ts + h, q + h * v3, v4, tau, noise, tmp, a4);
          q += h / 6.0 * (v1 + 2.0 * v2 + 2.0 * v3 + v4);
          qd += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
          if (ok && jsub + 1 < nsub) ok = ode.eval(ts + h, q, qd, tau, noise, cur, a1);
          break;
        }
      }
    }
    if (!ok) {
      const KinStatus st = (cur.terms.status != KinStatus::ok) ? cur.terms.status : tmp.terms.status;
      fail(detail::plant_failure(st), t, detail::plant_between_message(st, t, T));
      break;
    }
  }

  sums.finish(res);
  return res;
}

}  // namespace deltatune
