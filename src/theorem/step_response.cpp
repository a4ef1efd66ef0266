// Step responses of the linearised loop and of the simulator (see step_response.hpp for the recursion).
#include <deltatune/theorem/step_response.hpp>

#include <deltatune/base/check.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>

namespace deltatune {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

const char* to_string(StepInput s) { return s == StepInput::reference ? "reference" : "disturbance"; }

StepSummary step_summary(const std::vector<double>& y, double period) {
  DELTATUNE_DEMAND(!y.empty() && period > 0, "step_summary: a response and a period > 0");
  StepSummary s;
  const double f = y.back();
  s.final_value = f;
  const double side = f >= 0 ? 1.0 : -1.0;
  std::size_t ip = 0;
  for (std::size_t k = 1; k < y.size(); ++k)
    if (side * y[k] > side * y[ip]) ip = k;
  s.peak = y[ip];
  s.peak_time_s = period * static_cast<double>(ip);
  s.overshoot_pct = f != 0 && side * (s.peak - f) > 0 ? 100.0 * side * (s.peak - f) / std::abs(f) : 0.0;
  const double band = 0.02 * std::abs(f);
  bool finite = std::isfinite(f);
  std::size_t first_in = y.size();  // the first sample from which every later one is in the band
  for (std::size_t k = y.size(); k-- > 0;) {
    finite = finite && std::isfinite(y[k]);
    if (!(std::abs(y[k] - f) <= band)) break;
    first_in = k;
  }
  // Settled: the band holds over at least the last tenth of the horizon (a response still moving is not).
  s.settled = finite && f != 0 && first_in + y.size() / 10 < y.size();
  s.settling_time_s = s.settled ? period * static_cast<double>(first_in) : kNaN;
  return s;
}

StepResponse linear_step_response(const LoopOptions& loop, double J, double k_p, double k_d, StepInput input, int n) {
  DELTATUNE_DEMAND(n >= 1 && J > 0 && k_p >= 0 && k_d >= 0 && loop.period > 0 && loop.delay_steps >= 0,
                   "linear_step_response: n >= 1, J > 0, k_p, k_d >= 0, T > 0, d >= 0");
  const double T = loop.period, bq = T * T / (2.0 * J), bv = T / J;
  const double r = input == StepInput::reference ? 1.0 : 0.0, w = input == StepInput::disturbance ? 1.0 : 0.0;
  std::vector<double> qs(n), vs(n);  // the delay line: every sample
  double q = 0, qd = 0, qm_prev = 0;
  StepResponse out;
  out.input = input;
  out.period = T;
  out.y.resize(n);
  for (int k = 0; k < n; ++k) {
    qs[k] = q;
    vs[k] = qd;
    out.y[k] = q;
    const int kd = std::max(k - loop.delay_steps, 0);
    const double qm = qs[kd];
    const double vm = !loop.backward_difference() ? vs[kd] : (k == 0 ? 0.0 : (qm - qm_prev) / T);
    qm_prev = qm;
    const double u = k_p * (r - qm) - k_d * vm + w;
    q += T * qd + bq * u;
    qd += bv * u;
  }
  out.summary = step_summary(out.y, T);
  return out;
}

int step_horizon(const std::vector<double>& radii) {
  double slowest = -1;
  for (double r : radii)
    if (r < 1.0) slowest = std::max(slowest, r);
  if (slowest < 0) return 200;
  if (slowest <= 0) return 50;
  const double n = std::ceil(std::log(1e-6) / std::log(slowest));
  return static_cast<int>(std::clamp(n, 50.0, 20000.0));
}

double reference_step_size(double k_p, double torque_limit) {
  return k_p > 0 ? std::min(0.5, 0.1 * torque_limit / k_p) : 0.01;
}

double disturbance_step_size(double torque_limit) { return 0.1 * torque_limit; }

namespace {

// The problem's loop as the nonlinear runs need it: its period and the drives' limit (the one place they are read).
struct ProblemLoop {
  double period, torque_limit;
};
ProblemLoop problem_loop(const ProblemSetup& setup) {
  return {setup.problem.period(), setup.problem.plant.loop.torque_limit};
}

// One run at rest on the trajectory's first point (step_response.hpp): the recorded q of every sample it reached.
SimResult rest_run(const ProblemSetup& setup, const Trajectory& rest, const NonlinearStepOptions& o, bool perturbed) {
  Scenario sc;
  sc.name = perturbed ? "step" : "rest";
  sc.plant = setup.problem.plant;
  sc.plant.disturbance = Disturbance{};
  sc.plant.initial_error = Vec3::Zero();
  if (perturbed && o.input == StepInput::reference) sc.plant.initial_error[o.joint] = -o.size;
  if (perturbed && o.input == StepInput::disturbance) {
    sc.plant.disturbance.kind = DisturbanceKind::step;
    sc.plant.disturbance.amplitude[o.joint] = -o.size;  // (1): w opposes the drive's torque
  }
  SimOptions so = setup.problem.sim;
  so.record_trace = true;
  so.compute_disturbance = false;
  so.settle_time = 0;
  so.feedforward = Feedforward{};
  so.feedforward.kind = FeedforwardKind::gravity;
  return simulate(setup.model, rest, o.type, o.si, sc, so);
}

}  // namespace

NonlinearStep nonlinear_step_response(const ProblemSetup& setup, const NonlinearStepOptions& o) {
  DELTATUNE_DEMAND(o.size > 0 && o.joint >= 0 && o.joint <= 2 && o.n >= 2,
                   "nonlinear_step_response: size > 0, joint 0..2, n >= 2");
  const double T = problem_loop(setup).period;
  TrajectorySpec spec;
  spec.start = setup.trajectory[0].x;
  spec.hold_start = 0;
  spec.hold_end = T * (o.n - 1);
  spec.max_condition = setup.problem.trajectory.max_condition;
  const Trajectory rest(setup.model, spec, T);
  const SimResult base = rest_run(setup, rest, o, false);
  const SimResult run = rest_run(setup, rest, o, true);
  NonlinearStep out;
  out.size = o.size;
  out.joint = o.joint;
  out.status = run.status != SimStatus::ok ? run.status : base.status;
  out.message = run.status != SimStatus::ok ? run.message : base.message;
  out.response.input = o.input;
  out.response.period = T;
  const std::size_t n = std::min({static_cast<std::size_t>(o.n), base.trace->q.size(), run.trace->q.size()});
  const double offset = o.input == StepInput::reference ? 1.0 : 0.0;
  for (std::size_t k = 0; k < n; ++k)
    out.response.y.push_back(offset + (run.trace->q[k][o.joint] - base.trace->q[k][o.joint]) / o.size);
  if (!out.response.y.empty()) out.response.summary = step_summary(out.response.y, T);
  return out;
}

RestLinearisation rest_linearisation(const ProblemSetup& setup, const LoopOptions& loop, double k_p, double k_d,
                                     int joint, int n) {
  DELTATUNE_DEMAND(joint >= 0 && joint <= 2 && n >= 1, "rest_linearisation: joint 0..2, n >= 1");
  RestLinearisation r;
  const DeltaModel plant(plant_params(setup.model.params(), setup.problem.plant));
  DynamicsTerms terms;
  if (dynamics_terms(plant, setup.trajectory[0].q, Vec3::Zero(), terms) != KinStatus::ok) return r;
  Mat3 M;
  Vec3 h;
  terms.assemble(plant, M, h);
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(M);
  if (eig.info() != Eigen::Success || !(eig.eigenvalues().minCoeff() > 0)) return r;
  r.inertia = eig.eigenvalues();
  for (int i = 0; i < 3; ++i) r.weight[i] = eig.eigenvectors()(joint, i) * eig.eigenvectors()(joint, i);
  for (StepInput input : {StepInput::reference, StepInput::disturbance}) {
    StepResponse& out = input == StepInput::reference ? r.reference : r.disturbance;
    out.input = input;
    out.period = loop.period;
    out.y.assign(n, 0.0);
    for (int i = 0; i < 3; ++i) {
      const StepResponse y = linear_step_response(loop, r.inertia[i], k_p, k_d, input, n);
      for (int k = 0; k < n; ++k) out.y[k] += r.weight[i] * y.y[k];
    }
    out.summary = step_summary(out.y, loop.period);
  }
  r.ok = true;
  return r;
}

std::string shown_loop_role(const MarginAnalysis& a) {
  return loop_to_show(a).stable() ? "binding " + a.binding : "unstable";
}

StepResponses step_responses(const ProblemSetup& setup, ControllerType type, const Gains& si, const MarginAnalysis& a) {
  StepResponses s;
  s.period = a.loop.period;
  s.relay = a.relay;
  s.type = type;
  s.si = si;
  std::vector<std::pair<std::string, LoopMargins>> loops;
  for (std::size_t i = 0; i < a.operating_point.size(); ++i)
    loops.emplace_back(a.operating_point.size() > 1 ? (i == 0 ? "operating lo" : "operating hi") : "operating",
                       a.operating_point[i]);
  const LoopMargins& shown = loop_to_show(a);
  const bool listed = std::any_of(loops.begin(), loops.end(), [&](const auto& l) {
    return l.second.J == shown.J && l.second.k_p == shown.k_p && l.second.k_d == shown.k_d;
  });
  if (!listed) loops.emplace_back(shown_loop_role(a), shown);
  std::vector<double> radii;
  for (const auto& l : loops) radii.push_back(l.second.spectral_radius);
  s.n = step_horizon(radii);
  for (const auto& [role, l] : loops)
    s.loops.push_back({role, l, linear_step_response(a.loop, l.J, l.k_p, l.k_d, StepInput::reference, s.n),
                       linear_step_response(a.loop, l.J, l.k_p, l.k_d, StepInput::disturbance, s.n)});
  s.at_rest = rest_linearisation(setup, a.loop, a.kp_op, a.kd_op, 0, s.n);
  NonlinearStepOptions o;
  o.type = type;
  o.si = si;
  o.n = s.n;
  o.size = reference_step_size(a.kp_op, problem_loop(setup).torque_limit);
  s.reference = nonlinear_step_response(setup, o);
  o.input = StepInput::disturbance;
  o.size = disturbance_step_size(problem_loop(setup).torque_limit);
  s.disturbance = nonlinear_step_response(setup, o);
  return s;
}

}  // namespace deltatune
