// The batched closed loop behind simulate_batch (sim/batch.hpp): up to one vector register's width of runs, each
// with its own scenario and gains, advance together, one control step at a time, one run per SIMD lane (structure
// of arrays). It is simulate() (simulator.cpp) operation for operation: the same IEEE operations on each lane in
// the same order, no fused multiply-add (this file compiles with -ffp-contract=off), the same polynomial sin/cos
// (robot/sincos.hpp), the C library's pow and tanh called lane by lane where simulate() calls them (or, for tanh, a
// vectorised copy checked to be the library's, libm_tanh-inl.h), and the same disturbance signals
// (disturbance_signal.hpp). So every lane's result equals simulate() of its scenario and gains bit for bit
// (tests/test_batch.cpp), whichever instruction set runs it.
//
// Google Highway compiles this file once per x86 target (foreach_target.h re-includes it) and HWY_DYNAMIC_DISPATCH
// picks the best one the processor has at run time: AVX-512 (8 doubles), AVX2 (4), SSE4 (2), or an emulated
// 128-bit target everywhere else.
//
// Lanes whose run has ended (diverged, singular, left the workspace) are recorded at once, then ride along on the
// reference state so that they stay finite and cheap; unused lanes of a partial batch do the same from the start.
//
// Its parts, each compiled per target with this file (Highway's -inl.h convention: included only here):
//   batch_simd-inl.h      lane arrays, 3-vector arithmetic in Eigen's order, sin/cos, one lane in or out
//   batch_geometry-inl.h  the shared geometry and dynamics_terms on every lane
//   batch_plant-inl.h     each lane's plant: masses, friction, w(t), M^-1, h, qddot (PlantOde of simulator.cpp)
//   batch_law-inl.h       each lane's gains, the law (10) with (13)-(14), and saturate()
//   batch_sensor-inl.h    each lane's delay line, encoder and reference sample
// and here the run itself: BatchRun, its stages named as simulate()'s (measure, control, saturate, plant at the
// sample, accumulate, record, integrate).
#include "batch_kernel.hpp"
#include "disturbance_signal.hpp"
#include "run_record.hpp"

#include <deltatune/sim/feedforward.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "sim/batch_kernel.cpp"
// SSSE3 adds nothing over SSE4 for doubles; the scalable vector targets (their vectors are sizeless and cannot be
// held in arrays, as this file does) fall back to the 128-bit ones on ARM and RISC-V.
#ifndef HWY_DISABLED_TARGETS
#define HWY_DISABLED_TARGETS (HWY_SSSE3 | HWY_SVE | HWY_SVE2 | HWY_SVE_256 | HWY_SVE2_128 | HWY_RVV)
#endif
#include <hwy/foreach_target.h>  // must come before highway.h
#include <hwy/highway.h>

// Per target, like this file: its parts, in the order they build on each other.
#include "libm_tanh-inl.h"
#include "batch_simd-inl.h"
#include "batch_geometry-inl.h"
#include "batch_plant-inl.h"
#include "batch_law-inl.h"
#include "batch_sensor-inl.h"

HWY_BEFORE_NAMESPACE();
namespace deltatune::detail::HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

namespace {

// Per lane: the sums of run_record.hpp, one register each.
template <class D>
struct Sums {
  V<D> se_x, se_y, se_z, sum_tau2, sum_dtau, max_ex2, max_settled2, last_ex2, max_qd2, max_d2, peak, n_sat;
  explicit Sums(D d)
      : se_x(hn::Zero(d)), se_y(se_x), se_z(se_x), sum_tau2(se_x), sum_dtau(se_x), max_ex2(se_x), max_settled2(se_x),
        last_ex2(se_x), max_qd2(se_x), max_d2(se_x), peak(se_x), n_sat(se_x) {}
  RunSums lane(D d, size_t l, std::size_t n) const {
    auto at = [&](V<D> v) {
      alignas(64) Lanes a = {};
      hn::Store(v, d, a);
      return a[l];
    };
    RunSums r;
    r.se_x = at(se_x);
    r.se_y = at(se_y);
    r.se_z = at(se_z);
    r.sum_tau2 = at(sum_tau2);
    r.sum_dtau = at(sum_dtau);
    r.max_ex2 = at(max_ex2);
    r.max_settled2 = at(max_settled2);
    r.last_ex2 = at(last_ex2);
    r.max_qd2 = at(max_qd2);
    r.max_d2 = at(max_d2);
    r.peak_torque = at(peak);
    r.n_sat = static_cast<std::size_t>(at(n_sat));
    r.n = n;
    return r;
  }
};


// One batch from start to end: simulate()'s loop (simulator.cpp) on every lane, stage by stage.
template <class D>
class BatchRun {
 public:
  BatchRun(D d, const BatchJob& job)
      : d_(d), W_(hn::Lanes(d)), job_(job), nominal_(*job.nominal), traj_(*job.trajectory), g_(d, job),
        opt_(*job.options), geo_(d, nominal_), gravity_(hn::Set(d, nominal_.gravity())),
        N_(traj_.size()), T_(job.scenarios[0]->plant.loop.period), nsub_(std::max(1, opt_.substeps)), h_(T_ / nsub_),
        ld_(d, nominal_, lane_scenarios(job, lane_scenario_)), ff_(nominal_, traj_, opt_.feedforward), sums_(d) {
    start_lanes();
  }

  void run(SimResult* out) {
    if (opt_.feedforward.enabled() && N_ > 0 && !ff_.at(0, ff_next_))
      end_all(SimStatus::singular, 0.0, feedforward_singular_message(0.0));
    live_ = live_mask();
    for (std::size_t k = 0; k < N_ && !hn::AllFalse(d_, live_); ++k)
      if (!step(k)) break;
    for (size_t l = 0; l < W_; ++l)
      if (alive_[l]) {
        sums_.lane(d_, l, n_done_).finish(res_[l]);
        res_[l].end_time = last_t_;
      }
    for (int l = 0; l < job_.lanes; ++l) out[l] = std::move(res_[l]);
  }

 private:
  // The job's scenarios, the unused lanes on the first scenario's plant (never reported).
  static const Scenario* const* lane_scenarios(const BatchJob& job, const Scenario** lanes) {
    for (int l = 0; l < L; ++l) lanes[l] = job.scenarios[l < job.lanes ? l : 0];
    return lanes;
  }

  // Per-lane sensors, noise streams, traces and the initial state.
  void start_lanes() {
    int delay[L] = {};
    bool computation[L] = {};
    double enc_res[L] = {};
    Vec3 e0[L];
    for (size_t l = 0; l < W_; ++l) {
      const bool used = static_cast<int>(l) < job_.lanes;
      const PlantSpec& ps = lane_scenario_[l]->plant;
      alive_[l] = used;
      enc_res[l] = ps.loop.encoder_resolution(nominal_.params().gear_ratio);
      delay[l] = ps.loop.delay_steps;
      computation[l] = ps.loop.delay_kind == DelayKind::computation;
      any_measurement_ = any_measurement_ || enc_res[l] > 0.0 || delay[l] > 0;
      // The disturbance's time-only parts, made once for every run of this scenario (disturbance_signal.hpp).
      if (ps.disturbance.kind == DisturbanceKind::sine) {
        sine_of_[l] = sine_signal(ps.disturbance, T_, nsub_, opt_.integrator, N_);
        ld_.sine_of[l] = sine_of_[l].get();
      }
      if (ps.disturbance.kind == DisturbanceKind::noise && N_ > 0) {
        noise_of_[l] = noise_realisation(ps.disturbance, T_, N_);
        any_noise_ = true;
        for (int i = 0; i < 3; ++i) ld_.noise_w[i] = ld_.lanes.put(d_, ld_.noise_w[i], l, (*noise_of_[l])[0][i]);
      }
      if (used && opt_.record_trace) {
        res_[l].trace.emplace();
        res_[l].trace->reserve(N_, opt_.feedforward.enabled());
      }
      e0[l] = ps.initial_error;
    }
    mc_.emplace(d_, delay, computation, enc_res);
    for (int j = 0; j < 3; ++j) {
      q_[j] = hn::Set(d_, traj_[0].q[j]) + Lane3(d_, e0, j);
      qd_[j] = hn::Zero(d_);
      tau_prev_[j] = hn::Zero(d_);
    }
  }

  M<D> live_mask() const {
    alignas(64) Lanes a = {};
    for (size_t l = 0; l < W_; ++l) a[l] = alive_[l] ? 1.0 : 0.0;
    return hn::Load(d_, a) != hn::Zero(d_);
  }
  void end_lane(size_t l, SimStatus st, double t, std::string msg) {
    sums_.lane(d_, l, n_done_).finish(res_[l]);
    fail_run(res_[l], st, t, std::move(msg));
    alive_[l] = false;
  }
  void end_all(SimStatus st, double t, const std::string& msg) {
    for (size_t l = 0; l < W_; ++l)
      if (alive_[l]) end_lane(l, st, t, msg);
  }
  // Ends the lanes of `which` with message(lane), then updates the live mask.
  template <class F>
  void end_lanes(M<D> which, F message_of) {
    if (hn::AllFalse(d_, which)) return;
    const std::uint64_t bits = Bits(d_, which);
    for (size_t l = 0; l < W_; ++l)
      if (bits >> l & 1) message_of(l);
    live_ = live_mask();
  }

  // One control step; false when the run ends here for every lane.
  bool step(std::size_t k) {
    const double t = static_cast<double>(k) * T_;
    const TrajectorySample& des = traj_[k];
    V<D> dq[3], dqd[3];
    const bool all_live = hn::AllTrue(d_, live_);
    for (int j = 0; j < 3; ++j) {  // ended lanes ride on the reference
      dq[j] = hn::Set(d_, des.q[j]);
      dqd[j] = hn::Set(d_, des.qdot[j]);
      if (all_live) continue;
      q_[j] = hn::IfThenElse(live_, q_[j], dq[j]);
      qd_[j] = hn::IfThenElse(live_, qd_[j], dqd[j]);
    }
    const PlantLoad<D> load = Load(d_, ld_, t, qd_);  // before the law: it needs qd only
    V<D> e[3], ed[3], tau[3], qdd[3];
    M<D> sat;
    Vec3 tau_ff = Vec3::Zero();
    if (!control(k, t, dq, dqd, e, ed, tau, sat, tau_ff)) return false;
    plant_at_sample(k, t, tau, load, qdd);
    const V<D> qd2 = Dot<D>(qd_, qd_);
    end_diverged(t, des, dq, qd2, qdd);
    if (hn::AllFalse(d_, live_)) return false;
    V<D> dist[3];
    accumulate(k, t, des, tau, sat, qd2, qdd, dist);
    if (opt_.record_trace) record(t, des, e, ed, tau, tau_ff, dist);
    last_t_ = t;
    if (k + 1 == N_) return false;
    integrate(t, tau, qdd);
    advance_noise(k + 1);
    return true;
  }

  // Sensors, the law, the feedforward and the saturation; false when the feedforward's reference is singular.
  bool control(std::size_t k, double t, const V<D>* dq, const V<D>* dqd, V<D>* e, V<D>* ed, V<D>* tau, M<D>& sat,
               Vec3& tau_ff) {
    if (!any_measurement_) {
      for (int j = 0; j < 3; ++j) {
        e[j] = dq[j] - q_[j];
        ed[j] = dqd[j] - qd_[j];
      }
    } else {
      Measure(d_, k, T_, traj_, q_, qd_, *mc_, e, ed);
    }
    Law(d_, ld_.lanes, job_.type, g_, e, ed, tau);
    const Feedforward& ff = opt_.feedforward;
    if (ff.enabled()) {
      tau_ff = ff_next_;
      if (!ff_.at(k + 1, ff_next_)) {
        end_all(SimStatus::singular, t, feedforward_singular_message(t + T_));
        return false;
      }
      if (ff.timing == FeedforwardTiming::midpoint) tau_ff = 0.5 * (tau_ff + ff_next_);
      for (int j = 0; j < 3; ++j) tau[j] = tau[j] + hn::Set(d_, tau_ff[j]);
    }
    sat = Saturate(d_, hn::Load(d_, ld_.torque_limit), tau);
    return true;
  }

  // The plant at the sample instant (verlet reuses the end of the previous period); ends the lanes whose
  // kinematics failed there, and those at a serial singularity.
  void plant_at_sample(std::size_t k, double t, const V<D>* tau, const PlantLoad<D>& load, V<D>* qdd) {
    if (opt_.integrator == Integrator::verlet && k > 0) {
      Accel(ld_, cur_, load, tau, qdd);
    } else {
      Terms(d_, geo_, q_, qd_, cur_);
      cur_status_ = hn::IfThenElse(live_, cur_.status, cur_status_);
      Assemble(d_, ld_, gravity_, cur_);
      Accel(ld_, cur_, load, tau, qdd);
      alignas(64) Lanes st;
      hn::Store(cur_status_, d_, st);
      end_lanes(hn::And(live_, failed_status(cur_status_)), [&](size_t l) {
        end_lane(l, plant_failure(status_of(st[l])), t, plant_at_message(status_of(st[l]), t));
      });
    }
    end_lanes(hn::And(live_, cur_status_ == hn::Set(d_, kSerial)),
              [&](size_t l) { end_lane(l, SimStatus::singular, t, serial_message(t)); });
  }
  M<D> failed_status(V<D> status) const {
    return hn::Or(status == hn::Set(d_, kUnreachable), status == hn::Set(d_, kParallel));
  }

  void end_diverged(double t, const TrajectorySample& des, const V<D>* dq, V<D> qd2, const V<D>* qdd) {
    V<D> q_err = hn::Abs(dq[0] - q_[0]);
    q_err = StdMax<D>(q_err, hn::Abs(dq[1] - q_[1]));
    q_err = StdMax<D>(q_err, hn::Abs(dq[2] - q_[2]));
    const double max_qd2 = opt_.max_joint_speed * opt_.max_joint_speed;
    M<D> fine = hn::And(qd2 <= hn::Set(d_, max_qd2), q_err <= hn::Set(d_, opt_.max_tracking_error));
    for (int j = 0; j < 3; ++j) fine = hn::And(fine, hn::And(hn::IsFinite(qdd[j]), hn::IsFinite(q_[j])));
    end_lanes(hn::AndNot(fine, live_), [&](size_t l) {
      const Vec3 ql = LaneOf(d_, q_, l), qdl = LaneOf(d_, qd_, l);
      end_lane(l, SimStatus::diverged, t, diverged_message(t, qdl.squaredNorm(), (des.q - ql).cwiseAbs().maxCoeff()));
    });
  }

  // The metrics' sums (run_record.hpp) on every lane (an ended lane's were taken when it ended), and d(t) of (3).
  void accumulate(std::size_t k, double t, const TrajectorySample& des, const V<D>* tau, M<D> sat, V<D> qd2,
                  const V<D>* qdd, V<D>* dist) {
    Sums<D>& s = sums_;
    V<D> ex[3];
    for (int j = 0; j < 3; ++j) ex[j] = cur_.x[j] - hn::Set(d_, des.x[j]);
    s.se_x = s.se_x + ex[0] * ex[0];
    s.se_y = s.se_y + ex[1] * ex[1];
    s.se_z = s.se_z + ex[2] * ex[2];
    s.last_ex2 = Dot<D>(ex, ex);
    s.max_ex2 = StdMax<D>(s.max_ex2, s.last_ex2);
    if (t >= opt_.settle_time) s.max_settled2 = StdMax<D>(s.max_settled2, s.last_ex2);
    s.sum_tau2 = s.sum_tau2 + Dot<D>(tau, tau);
    s.peak = StdMax<D>(s.peak, hn::Max(hn::Max(hn::Abs(tau[0]), hn::Abs(tau[1])), hn::Abs(tau[2])));
    if (k > 0)
      s.sum_dtau = s.sum_dtau +
                   ((hn::Abs(tau[0] - tau_prev_[0]) + hn::Abs(tau[1] - tau_prev_[1])) + hn::Abs(tau[2] - tau_prev_[2]));
    s.n_sat = s.n_sat + hn::IfThenElseZero(sat, hn::Set(d_, 1.0));
    s.max_qd2 = StdMax<D>(s.max_qd2, qd2);
    for (int j = 0; j < 3; ++j) tau_prev_[j] = tau[j];
    ++n_done_;
    for (int j = 0; j < 3; ++j) dist[j] = hn::Zero(d_);
    if (!opt_.compute_disturbance) return;
    // (3) with the nominal masses: DynamicsTerms::torque.
    const V<D> Ib = hn::Set(d_, nominal_.I_b()), mnt = hn::Set(d_, nominal_.m_nt()),
               kb = hn::Set(d_, nominal_.arm_gravity_lever());
    for (int i = 0; i < 3; ++i) {
      const V<D> JtJq = MatRow<D>(i, cur_.JtJ[kSym[i][0]], cur_.JtJ[kSym[i][1]], cur_.JtJ[kSym[i][2]], qdd);
      const V<D> torque = (Ib * qdd[i] + mnt * ((JtJq + cur_.JJq[i]) + gravity_ * cur_.Jtez[i])) - kb * cur_.cq[i];
      dist[i] = tau[i] - torque;
    }
    s.max_d2 = StdMax<D>(s.max_d2, Dot<D>(dist, dist));
  }

  void record(double t, const TrajectorySample& des, const V<D>* e, const V<D>* ed, const V<D>* tau, const Vec3& tau_ff,
              const V<D>* dist) {
    for (size_t l = 0; l < W_; ++l) {
      if (!alive_[l]) continue;
      Trace& tr = *res_[l].trace;
      const Vec3 el = LaneOf(d_, e, l), edl = LaneOf(d_, ed, l);
      tr.t.push_back(t);
      tr.x_d.push_back(des.x);
      tr.x.push_back(LaneOf(d_, cur_.x, l));
      tr.q_d.push_back(des.q);
      tr.qdot_d.push_back(des.qdot);
      tr.qddot_d.push_back(des.qddot);
      tr.q.push_back(LaneOf(d_, q_, l));
      tr.qdot.push_back(LaneOf(d_, qd_, l));
      tr.tau.push_back(LaneOf(d_, tau, l));
      if (opt_.feedforward.enabled()) tr.tau_ff.push_back(tau_ff);
      tr.d.push_back(LaneOf(d_, dist, l));
      tr.s.push_back(edl + g_.lambda[l] * el);
    }
  }

  // Integrates over [t, t + T] with tau held; `ok` per lane as simulator.cpp's, statuses only where it evaluates.
  // Ends the lanes whose kinematics failed on the way.
  void integrate(double t, const V<D>* tau, V<D>* qdd) {
    M<D> ok = live_;
    const double h = h_;
    const V<D> vh = hn::Set(d_, h), half_h = hn::Set(d_, 0.5 * h);
    V<D>* q = q_;
    V<D>* qd = qd_;
    auto eval = [&](double te, const V<D>* qe, const V<D>* qde, Eval<D>& ev, V<D>& status, V<D>* acc) {
      PlantLoad<D> load;
      Terms(d_, geo_, qe, qde, ev, [&] { load = Load(d_, ld_, te, qde, true); });
      status = hn::IfThenElse(ok, ev.status, status);
      ok = hn::AndNot(failed_status(ev.status), ok);
      Assemble(d_, ld_, gravity_, ev);
      Accel(ld_, ev, load, tau, acc);
    };
    for (int jsub = 0; jsub < nsub_ && !hn::AllFalse(d_, ok); ++jsub) {
      const double ts = t + jsub * h;
      V<D> a1[3] = {qdd[0], qdd[1], qdd[2]};
      if (jsub > 0) Accel(ld_, cur_, Load(d_, ld_, ts, qd), tau, a1);
      switch (opt_.integrator) {
        case Integrator::semi_implicit_euler:
          for (int j = 0; j < 3; ++j) {
            qd[j] = qd[j] + vh * a1[j];
            q[j] = q[j] + vh * qd[j];
          }
          if (jsub + 1 < nsub_) eval(ts + h, q, qd, cur_, cur_status_, qdd);
          break;
        case Integrator::verlet: {
          const V<D> hh = hn::Set(d_, 0.5 * h * h);
          V<D> v_pred[3], a2[3];
          for (int j = 0; j < 3; ++j) {
            q[j] = q[j] + (vh * qd[j] + hh * a1[j]);
            v_pred[j] = qd[j] + vh * a1[j];
          }
          eval(ts + h, q, v_pred, cur_, cur_status_, a2);
          for (int j = 0; j < 3; ++j) qd[j] = qd[j] + half_h * (a1[j] + a2[j]);
          break;
        }
        case Integrator::rk2: {
          V<D> qm[3], vm[3], a2[3];
          for (int j = 0; j < 3; ++j) {
            qm[j] = q[j] + half_h * qd[j];
            vm[j] = qd[j] + half_h * a1[j];
          }
          eval(ts + 0.5 * h, qm, vm, tmp_, tmp_status_, a2);
          for (int j = 0; j < 3; ++j) {
            q[j] = q[j] + vh * (qd[j] + half_h * a1[j]);
            qd[j] = qd[j] + vh * a2[j];
          }
          if (jsub + 1 < nsub_) eval(ts + h, q, qd, cur_, cur_status_, qdd);
          break;
        }
        case Integrator::rk4: {
          V<D> v2[3], v3[3], v4[3], qs[3], a2[3], a3[3], a4[3];
          for (int j = 0; j < 3; ++j) {
            v2[j] = qd[j] + half_h * a1[j];
            qs[j] = q[j] + half_h * qd[j];
          }
          eval(ts + 0.5 * h, qs, v2, tmp_, tmp_status_, a2);
          for (int j = 0; j < 3; ++j) {
            v3[j] = qd[j] + half_h * a2[j];
            qs[j] = q[j] + half_h * v2[j];
          }
          eval(ts + 0.5 * h, qs, v3, tmp_, tmp_status_, a3);
          for (int j = 0; j < 3; ++j) {
            v4[j] = qd[j] + vh * a3[j];
            qs[j] = q[j] + vh * v3[j];
          }
          eval(ts + h, qs, v4, tmp_, tmp_status_, a4);
          const V<D> h6 = hn::Set(d_, h / 6.0), two = hn::Set(d_, 2.0);
          for (int j = 0; j < 3; ++j) {
            q[j] = q[j] + h6 * (((qd[j] + two * v2[j]) + two * v3[j]) + v4[j]);
            qd[j] = qd[j] + h6 * (((a1[j] + two * a2[j]) + two * a3[j]) + a4[j]);
          }
          if (jsub + 1 < nsub_) eval(ts + h, q, qd, cur_, cur_status_, qdd);
          break;
        }
      }
    }
    alignas(64) Lanes cs, ts;
    hn::Store(cur_status_, d_, cs);
    hn::Store(tmp_status_, d_, ts);
    end_lanes(hn::AndNot(ok, live_), [&](size_t l) {
      const KinStatus st = cs[l] != kOk ? status_of(cs[l]) : status_of(ts[l]);
      end_lane(l, plant_failure(st), t, plant_between_message(st, t, T_));
    });
  }

  void advance_noise(std::size_t k) {  // the noise lanes' w of sample k
    if (!any_noise_) return;
    for (size_t l = 0; l < W_; ++l)
      if (noise_of_[l])
        for (int i = 0; i < 3; ++i) ld_.noise_w[i] = ld_.lanes.put(d_, ld_.noise_w[i], l, (*noise_of_[l])[k][i]);
  }

  D d_;
  const size_t W_;
  const BatchJob& job_;
  const DeltaModel& nominal_;
  const Trajectory& traj_;
  const LaneGains<D> g_;
  const SimOptions& opt_;
  const Geometry<D> geo_;
  const V<D> gravity_;
  const std::size_t N_;
  const double T_;
  const int nsub_;
  const double h_;
  const Scenario* lane_scenario_[L] = {};
  LaneData<D> ld_;
  std::shared_ptr<const SineSignal> sine_of_[L];
  std::shared_ptr<const std::vector<Vec3>> noise_of_[L];
  ReferenceFeedforward ff_;
  Vec3 ff_next_ = Vec3::Zero();  // tau_ff at the next sample
  std::optional<Measurement<D>> mc_;
  bool any_measurement_ = false;  // a lane with a delay or an encoder
  SimResult res_[L];
  bool alive_[L] = {}, any_noise_ = false;
  V<D> q_[3], qd_[3], tau_prev_[3];
  // The lanes' own statuses of the last evaluation into `cur` and into `tmp` (simulator.cpp reports them).
  Eval<D> cur_, tmp_;
  V<D> cur_status_ = hn::Set(d_, kOk), tmp_status_ = hn::Set(d_, kOk);
  Sums<D> sums_;
  std::size_t n_done_ = 0;  // control samples every live lane has accumulated
  M<D> live_;
  double last_t_ = 0.0;     // the last control sample every live lane reached
};

template <class D>
void Run(D d, const BatchJob& job, SimResult* out) {
  BatchRun<D>(d, job).run(out);
}

}  // namespace

void RunWidth4(const BatchJob& job, SimResult* out) { Run(hn::CappedTag<double, 4>(), job, out); }
void RunWidth8(const BatchJob& job, SimResult* out) { Run(hn::CappedTag<double, 8>(), job, out); }
int LanesWidth4() { return static_cast<int>(hn::Lanes(hn::CappedTag<double, 4>())); }
int LanesWidth8() { return static_cast<int>(hn::Lanes(hn::CappedTag<double, 8>())); }
const char* TargetHere() { return hwy::TargetName(HWY_TARGET); }
bool VectorTanhHere() { return libm_tanh::tanh_matches_library(); }
void TanhForTest(const double* x, double* out, std::size_t n) {
  const hn::ScalableTag<double> d;
  const size_t W = hn::Lanes(d);
  alignas(64) Lanes in = {}, res = {};
  for (std::size_t i = 0; i < n; i += W) {
    const std::size_t m = std::min<std::size_t>(W, n - i);
    for (size_t l = 0; l < W; ++l) in[l] = l < m ? x[i + l] : 1.0;
    const V<decltype(d)> v = hn::Load(d, in);
    hn::Store(hn::IfThenElse(libm_tanh::InDomain(d, v), libm_tanh::Tanh(d, v), hn::Set(d, std::nan(""))), d, res);
    for (size_t l = 0; l < m; ++l) out[i + l] = res[l];
  }
}

void SaturateForTest(const double* tau, const double* limit, double* out, bool* clamped, std::size_t n) {
  const hn::ScalableTag<double> d;
  const size_t W = hn::Lanes(d);
  for (std::size_t i = 0; i < n; i += W) {
    const std::size_t m = std::min<std::size_t>(W, n - i);
    alignas(64) Lanes t[3] = {}, lim = {}, res[3] = {};
    for (size_t l = 0; l < m; ++l) {
      for (int j = 0; j < 3; ++j) t[j][l] = tau[3 * (i + l) + j];
      lim[l] = limit[i + l];
    }
    V<decltype(d)> v[3] = {hn::Load(d, t[0]), hn::Load(d, t[1]), hn::Load(d, t[2])};
    const std::uint64_t bits = Bits(d, Saturate(d, hn::Load(d, lim), v));
    for (int j = 0; j < 3; ++j) hn::Store(v[j], d, res[j]);
    for (size_t l = 0; l < m; ++l) {
      for (int j = 0; j < 3; ++j) out[3 * (i + l) + j] = res[j][l];
      clamped[i + l] = (bits >> l & 1) != 0;
    }
  }
}

}  // namespace deltatune::detail::HWY_NAMESPACE
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace deltatune::detail {

HWY_EXPORT(RunWidth4);
HWY_EXPORT(RunWidth8);
HWY_EXPORT(LanesWidth4);
HWY_EXPORT(LanesWidth8);
HWY_EXPORT(TargetHere);
HWY_EXPORT(VectorTanhHere);
HWY_EXPORT(TanhForTest);
HWY_EXPORT(SaturateForTest);

int batch_kernel_lanes(int width) {
  return width <= 4 ? HWY_DYNAMIC_DISPATCH(LanesWidth4)() : HWY_DYNAMIC_DISPATCH(LanesWidth8)();
}

const char* batch_kernel_target() {
  return HWY_DYNAMIC_DISPATCH(TargetHere)();
}

bool batch_kernel_vector_tanh() { return HWY_DYNAMIC_DISPATCH(VectorTanhHere)(); }

void batch_kernel_tanh_for_test(const double* x, double* out, std::size_t n) {
  HWY_DYNAMIC_DISPATCH(TanhForTest)(x, out, n);
}

void batch_kernel_saturate_for_test(const double* tau, const double* limit, double* out, bool* clamped, std::size_t n) {
  HWY_DYNAMIC_DISPATCH(SaturateForTest)(tau, limit, out, clamped, n);
}

std::vector<std::string> batch_kernel_targets() {
  std::vector<std::string> names;
  for (const std::int64_t t : hwy::SupportedAndGeneratedTargets()) names.emplace_back(hwy::TargetName(t));
  return names;
}

void restrict_batch_kernel_target_for_test(int index) {
  hwy::SetSupportedTargetsForTest(0);  // the list of every target, not of the current restriction
  const std::vector<std::int64_t> targets = hwy::SupportedAndGeneratedTargets();
  hwy::SetSupportedTargetsForTest(index < 0 ? 0 : targets.at(static_cast<std::size_t>(index)));
}

void run_batch_kernel(const BatchJob& job, int width, SimResult* out) {
  if (width <= 4) HWY_DYNAMIC_DISPATCH(RunWidth4)(job, out);
  else HWY_DYNAMIC_DISPATCH(RunWidth8)(job, out);
}

}  // namespace deltatune::detail
#endif

