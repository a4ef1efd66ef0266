// `deltatune bench`: throughput figures (timing/timing.hpp, under Google Benchmark), printed as text
// (report/bench_text.hpp) or JSON (io/json_io.hpp).
#include <fmt/format.h>

#include <deltatune/bench/bench.hpp>
#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/report/bench_text.hpp>
#include <deltatune/timing/timing.hpp>
#include <filesystem>
#include <memory>

#include "cli_common.hpp"

namespace deltatune {
namespace {

struct BenchArgs {
  std::string problem = "problems/paper-case1.yaml";
  bool json = false, tune = false, fit = false, integrators = false, falsify = false, scale = false;
  long tune_budget = 0;
  double fit_log_mib = 0;   // bench --fit --log-mib: write a log of this size instead of timing
  std::string fit_log_out;  // ... to this path
};

// `bench --fit --log-mib N --log-out PATH`: a log of at most N MiB for measuring `fit` on long logs.
int run_fit_log_bench(const BenchArgs& a, const BenchInputs& in) {
  if (!(a.fit_log_mib > 0) || a.fit_log_mib > 1024)
    throw InputError(
        fmt::format("--log-mib {}: expected a size in (0, 1024] MiB (fit reads logs up to 1 GiB)", a.fit_log_mib));
  if (a.fit_log_out.empty()) throw InputError("--log-mib needs --log-out PATH: where to write the log");
  check_out_file(a.fit_log_out, "--log-out");
  fmt::print("{}", report::bench_fit_log_text(
                       write_fit_bench_log(in.problem, in.tuned.si, a.fit_log_mib, a.fit_log_out), a.fit_log_out));
  return 0;
}

// `bench --scale`: the Monte Carlo tune as child processes of this executable.
int run_scale_bench(const BenchArgs& a, BenchOptions o) {
#ifndef DELTATUNE_MPIEXEC
  throw InputError(
      "bench --scale: this deltatune was built without the MPI back-end: install libopenmpi-dev and "
      "rebuild (scripts/bootstrap)");
#else
  if (Cluster::launched_by_mpi())
    throw InputError("bench --scale: run it without mpirun (it starts mpirun itself, with 1 and 2 ranks)");
  if (a.tune_budget < 0)
    throw InputError(fmt::format("--tune-budget {}: expected at least 1 evaluation", a.tune_budget));
  o.self = std::filesystem::read_symlink("/proc/self/exe").string();
  o.scale_problem = resolve_data_path("problems/paper-case1-monte-carlo.yaml");
  o.scale_config = resolve_data_path("configs/tune-monte-carlo.yaml");
  o.mpiexec = DELTATUNE_MPIEXEC;
  if (!a.json) o.progress = [](const std::string& line) { fmt::print(stderr, "{}\n", line); };
  const ScaleBenchResult r = time_scale_bench(load_problem(o.scale_problem), o);
  fmt::print("{}", a.json ? json_text(bench_scale_json(r)) : report::bench_scale_text(r));
  return r.same_gains ? 0 : 1;
#endif
}

int run_bench(const BenchArgs& a) {
  BenchOptions o;
  o.tune_budget = a.tune_budget;
  o.echo = !a.json;
  if (a.scale && !a.tune && !a.fit && !a.integrators && !a.falsify) return run_scale_bench(a, o);
  if (a.tune && a.tune_budget < 0)
    throw InputError(
        fmt::format("--tune-budget {}: expected at least 1 evaluation (or 0: the config's)", a.tune_budget));
  BenchInputs in;
  in.problem = load_problem(resolve_data_path(a.problem));
  const double rg = in.problem.robot.gear_ratio;
  in.tuned = load_gains(resolve_data_path("configs/tuned-paper-case1.yaml"), rg);
  if (a.fit && (a.fit_log_mib != 0 || !a.fit_log_out.empty())) return run_fit_log_bench(a, in);
  const bool json = a.json;
  if (a.tune) {
    in.tune_config = load_tune_config(resolve_data_path("configs/tune-default.yaml"), rg);
    const TuneBenchResult r = time_tune_bench(in, o);
    fmt::print("{}", json ? json_text(bench_tune_json(r)) : report::bench_tune_text(r));
  } else if (a.fit) {
    const FitBenchResult r = time_fit_bench(in, o);
    fmt::print("{}", json ? json_text(bench_fit_json(r)) : report::bench_fit_text(r));
  } else if (a.integrators) {
    const IntegratorBenchResult r = time_integrator_bench(in, o);
    fmt::print("{}", json ? json_text(bench_integrators_json(r)) : report::bench_integrators_text(r));
  } else if (a.falsify) {
    const FalsifyBenchResult r = time_falsify_bench(in, o);
    fmt::print("{}", json ? json_text(bench_falsify_json(r)) : report::bench_falsify_text(r));
  } else {
    in.paper = load_gains(resolve_data_path("configs/paper-npdsmc.yaml"), rg);
    const DefaultBenchResult r = time_default_bench(in, o);
    fmt::print("{}", json ? json_text(bench_default_json(r)) : report::bench_default_text(r));
  }
  return 0;
}

const bool registered = register_command(90, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<BenchArgs>();
  auto* b =
      app.add_subcommand("bench", "Throughput: dynamics evaluation, control step, real-time factor (Google Benchmark)");
  b->add_option("--problem", a->problem, "Problem file")->capture_default_str();
  b->add_flag("--json", a->json, "Print JSON {dynamics_ns, step_us, realtime_factor}");
  b->add_flag("--tune", a->tune, "Time the default tune on 1 and 2 threads, batched and scalar, instead");
  b->add_option("--tune-budget", a->tune_budget, "Budget for --tune (default: the config's)");
  b->add_flag("--fit", a->fit, "Time reading and fitting a 60 s, 1 kHz log instead");
  b->add_option("--log-mib", a->fit_log_mib,
                "With --fit: write a log of at most this many MiB (the 60 s experiment repeated) to --log-out instead");
  b->add_option("--log-out", a->fit_log_out, "With --fit --log-mib: the log file to write");
  b->add_flag("--falsify", a->falsify,
              "Time a 2000-evaluation falsify of the shipped tuned gains on 1 and 2 threads instead");
  b->add_flag("--scale", a->scale,
              "Evaluations per second of the Monte Carlo tune on 1 rank (1 and 2 threads) and 2 MPI ranks instead "
              "(--tune-budget sets the evaluations, default 150)");
  b->add_flag("--integrators", a->integrators,
              "Cost and accuracy (vs rk4 x 10, every scenario) of each integrator with one sub-step instead");
  cmds.push_back({b, [a] { return run_bench(*a); }});
});

}  // namespace
}  // namespace deltatune
