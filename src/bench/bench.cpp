// The benches' figures and the measuring code that needs no timing library (bench/bench.hpp).
#include <deltatune/bench/bench.hpp>
#include <deltatune/base/check.hpp>
#include <deltatune/robot/delta_model.hpp>
#include <deltatune/trajectory/trajectory.hpp>

#include <cmath>

namespace deltatune {

const TuneBenchRun& TuneBenchResult::run(int threads, int width) const {
  for (const TuneBenchRun& r : runs)
    if (r.threads == threads && r.width == width) return r;
  DELTATUNE_DEMAND(false, "TuneBenchResult::run: no such run");
  return runs.front();
}

double worst_rmse_difference(const SimResult& a, const SimResult& ref) {
  const double p[4][2] = {{a.metrics.rmse_x, ref.metrics.rmse_x}, {a.metrics.rmse_y, ref.metrics.rmse_y},
                          {a.metrics.rmse_z, ref.metrics.rmse_z}, {a.metrics.rmse, ref.metrics.rmse}};
  double w = 0;
  for (const auto& q : p) w = std::max(w, std::abs(q[0] - q[1]) / q[1]);
  return w;
}

std::vector<double> accuracy_per_scenario(const ProblemSetup& setup, const Gains& g, const SimOptions& options,
                                          const SimOptions& reference) {
  std::vector<double> diff;
  const ControllerType npdsmc = ControllerType::npdsmc;
  for (const Scenario& sc : setup.problem.scenarios)
    diff.push_back(worst_rmse_difference(simulate(setup.model, setup.trajectory, npdsmc, g, sc, options),
                                         simulate(setup.model, setup.trajectory, npdsmc, g, sc, reference)));
  return diff;
}

std::vector<DefaultBenchResult::Accuracy> default_accuracy(const ProblemSetup& setup, const Gains& g,
                                                           const Scenario& sc, const SimOptions& opt) {
  std::vector<DefaultBenchResult::Accuracy> acc;
  for (Switching sw : {Switching::sat, Switching::sgn}) {
    Gains gs = g;
    gs.switching = sw;
    SimOptions fine = opt;
    fine.integrator = Integrator::rk4;
    fine.substeps = 10 * opt.substeps;
    DefaultBenchResult::Accuracy a{sw == Switching::sat ? "sat (boundary layer)" : "sgn"};
    a.worst_rel = worst_rmse_difference(simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gs, sc, opt),
                                        simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gs, sc, fine));
    acc.push_back(a);
  }
  return acc;
}

std::vector<SegmentSpec> fit_bench_loops(const Problem& problem, double seconds, double* duration) {
  Problem pb = problem;
  const std::vector<SegmentSpec> there = pb.trajectory.segments;
  std::vector<SegmentSpec> loop = there;
  for (std::size_t i = there.size(); i-- > 0;) {  // the same segments in reverse, back to the start
    SegmentSpec back = there[i];
    back.to = i == 0 ? pb.trajectory.start : there[i - 1].to;
    loop.push_back(back);
  }
  pb.trajectory.segments.clear();
  *duration = 0;
  while (*duration < seconds) {
    pb.trajectory.segments.insert(pb.trajectory.segments.end(), loop.begin(), loop.end());
    *duration = Trajectory(DeltaModel(pb.robot), pb.trajectory, pb.period()).duration();
  }
  return pb.trajectory.segments;
}

Scenario fit_bench_plant(double frequency, double period) {
  Scenario sc;
  sc.plant.loop.period = period;
  sc.plant.payload = 0.03;
  sc.plant.viscous = Vec3::Constant(0.01);
  sc.plant.coulomb = Vec3::Constant(0.05);
  sc.plant.disturbance.kind = DisturbanceKind::sine;  // as in the fit's test plant: the fit also detects and models it
  sc.plant.disturbance.amplitude = Vec3::Constant(0.2);
  sc.plant.disturbance.frequency = frequency;
  return sc;
}

}  // namespace deltatune
