#include <fmt/format.h>

#include <deltatune/report/bench_text.hpp>
#include <deltatune/sim/batch.hpp>

namespace deltatune::report {

namespace {

// One batch-width line of the default bench: "W = 4 (8 lanes per run): ... 1234 (3.21x W = 1)".
std::string batch_width_line(int w, const char* single, int pad, const std::map<int, double>& rtf) {
  return fmt::format("    W = {} ({}):{:>{}}{:.0f} ({:.2f}x W = 1)\n", w,
                     w == 1 ? std::string(single) : fmt::format("{} lanes per run", batch_lanes(w)), "",
                     w == 1 ? pad : 34, rtf.at(w), rtf.at(w) / rtf.at(1));
}

}  // namespace

std::string bench_default_text(const DefaultBenchResult& f) {
  const SimOptions& opt = f.opt;
  std::string s;
  s += fmt::format("\nProblem {} under NPD-SMC (paper gains), {} x {} sub-steps per {} ms, one thread:\n", f.problem,
                   to_string(opt.integrator), opt.substeps, f.period * 1e3);
  s += "  (each time: the median of 9 repetitions, all benchmarks' repetitions interleaved at random)\n";
  s += fmt::format("  full dynamics evaluation (FK, J, Jdot, M, C, G, solve for qddot): {:.1f} ns\n", f.dyn_ns);
  s += fmt::format("  control step (controller, sensors, integration, metrics, d(t)):    {:.3f} us\n", f.step_us);
  s += fmt::format("  real-time factor (simulated s per wall s):                          {:.0f}\n", f.rtf);
  s += fmt::format(
      "  the problem's {} scenarios at once (configs/tuned-paper-case1.yaml), aggregate real-time factor "
      "per core\n  (scenario-seconds per wall second), batch kernels on {}:\n",
      f.scenarios.size(), batch_target());
  for (const auto& [w, rtf] : f.batch_rtf)
    s += batch_width_line(w, "simulate(), one scenario at a time", 15, f.batch_rtf);
  s += fmt::format(
      "  the same for {} candidates at once ({} runs; each lane its own gains, as a tune's sampling phase "
      "packs\n  them):\n",
      f.candidates, f.candidate_runs);
  for (const auto& [w, rtf] : f.candidates_rtf)
    s += batch_width_line(w, "simulate(), one run at a time", 20, f.candidates_rtf);
  s += fmt::format("  each scenario in all {} lanes (W = 8), aggregate real-time factor:\n   ", batch_lanes(8));
  for (std::size_t i = 0; i < f.full_rtf.size(); ++i) s += fmt::format(" {} {:.0f}", f.scenarios[i], f.full_rtf[i]);
  s += fmt::format("\n  Coulomb friction's tanh in the batch: {}\n",
                   batch_vectorised_tanh() ? "the kernel's vectorised copy of the C library's (checked at start-up)"
                                           : "the C library's, lane by lane (the kernel's copy is not this library's)");
  s += fmt::format("  margin analysis of one candidate, tuner (6 corners, fast):          {:.1f} us\n",
                   f.margins_tuner_us);
  s += fmt::format("  margin analysis, certify (corners, 5x5x5 grid, operating point):    {:.0f} us\n",
                   f.margins_certify_us);
  s += fmt::format("Accuracy of the default integration vs rk4 x {} (configs/tuned-paper-case1.yaml, scenario {}):\n",
                   10 * opt.substeps, f.first_scenario);
  for (const auto& a : f.acc)
    s += fmt::format("  worst relative RMSE difference, {}: {:.2e}\n", a.switching, a.worst_rel);
  return s;
}

std::string bench_tune_text(const TuneBenchResult& res) {
  auto eps = [&](int threads, int width) { return res.run(threads, width).evals_per_s(); };
  std::string s = fmt::format(
      "\nDefault tune of {} (configs/tune-default.yaml, {} scenarios per evaluation), batched "
      "simulator on {} ({} lanes) against simulate() one scenario at a time:\n",
      res.problem, res.scenarios, res.batch_target, res.batch_lanes);
  for (const TuneBenchRun& t : res.runs)
    s += fmt::format("  {} thread{}, {:<8} {} evaluations in {:.2f} s wall ({:.0f} evaluations/s)\n", t.threads,
                     t.threads == 1 ? " " : "s", t.width == 1 ? "scalar:" : "batched:", t.evaluations, t.wall_s,
                     eps(t.threads, t.width));
  s += fmt::format(
      "  batched against scalar: {:.2f}x on 1 thread, {:.2f}x on 2 threads; 2 threads against 1: {:.2f}x "
      "scalar, {:.2f}x batched\n",
      eps(1, 0) / eps(1, 1), eps(2, 0) / eps(2, 1), eps(2, 1) / eps(1, 1), eps(2, 0) / eps(1, 0));
  s += fmt::format("  same result on all four: {}; best cost {:.4e} m ({})\n", res.same_result ? "yes" : "NO",
                   res.best_cost_m, res.feasible ? "feasible" : "infeasible");
  return s;
}

std::string bench_fit_text(const FitBenchResult& res) {
  const auto& fq = res.periodic_frequencies;
  return fmt::format(
      "\nFit of a {:.1f} s log ({} samples at 1 kHz, payload + friction + 2 Hz sine plant): {:.3f} s wall "
      "per read + fit (mean of 3); {} periodic disturbance component(s) found{}\n",
      res.log_seconds, res.samples, res.fit_wall_s, fq.size(),
      fq.empty() ? std::string() : fmt::format(", the first at {:.4f} Hz", fq[0]));
}

std::string bench_fit_log_text(const FitBenchLog& w, const std::string& path) {
  return fmt::format(
      "Wrote {}: {} samples ({:.1f} s at {:g} kHz, {} bytes, {:.1f} MiB); the {:.3f} s stretch repeated, "
      "sine {:.6f} Hz\n",
      path, w.samples, w.seconds, w.rate_khz, w.bytes, static_cast<double>(w.bytes) / 1048576.0, w.stretch_s,
      w.sine_hz);
}

std::string bench_integrators_text(const IntegratorBenchResult& res) {
  std::string s = fmt::format(
      "\nIntegrators on {} (configs/tuned-paper-case1.yaml, NPD-SMC, boundary layer), one "
      "sub-step per {} ms.\nWorst relative difference of RMSE_x, RMSE_y, RMSE_z, RMSE against "
      "rk4 x 10, per scenario:\n",
      res.problem, res.period * 1e3);
  s += fmt::format("  {:<20} {:>9} {:>7}", "integrator", "step [us]", "cost");
  for (const auto& name : res.scenarios) s += fmt::format(" {:>16}", name);
  s += "\n";
  for (const auto& r : res.rows) {
    s += fmt::format("  {:<20} {:>9.3f} {:>6.2f}x", to_string(r.integrator), r.step_us,
                     r.step_us / res.rows.front().step_us);
    for (double d : r.diff) s += fmt::format(" {:>16.2e}", d);
    s += "\n";
  }
  return s;
}

std::string bench_falsify_text(const FalsifyBenchResult& res) {
  return fmt::format(
      "\nfalsify of configs/tuned-paper-case1.yaml on {} ({} dimensions), {} evaluations, mean of 3: "
      "{:.3f} s on 1 thread, {:.3f} s on 2 (target <= 30 s); lowest rho {:+.4f} ({})\n",
      res.problem, res.dimensions, res.evaluations, res.wall_s_1_thread, res.wall_s_2_threads, res.worst_rho,
      res.binding);
}

std::string bench_scale_text(const ScaleBenchResult& res) {
  std::string s = fmt::format(
      "Monte Carlo tune of {} ({} scenarios per evaluation, configs/tune-monte-carlo.yaml, seed "
      "1), {} evaluations:\n",
      res.problem, res.scenarios, res.budget);
  const double base = res.runs.front().evals_per_s;
  for (const ScaleBenchRun& r : res.runs)
    s += fmt::format(
        "  {} rank(s) x {} thread(s): {:.2f} s, {:.2f} evaluations/s, speed-up {:.2f}x (efficiency "
        "{:.0f} %)\n",
        r.ranks, r.threads, r.wall_s, r.evals_per_s, r.evals_per_s / base,
        100.0 * r.evals_per_s / base / (r.ranks * r.threads));
  s += fmt::format("  same gains from every run: {}\n", res.same_gains ? "yes" : "NO");
  return s;
}

}  // namespace deltatune::report
