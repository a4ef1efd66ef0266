// `deltatune bench`: throughput figures measured with Google Benchmark, one run, one thread. The figures' structs and
// the measuring code that needs no timing library are in bench/bench.hpp, the JSON writers in io/json_io.hpp.
#include <deltatune/bench/bench.hpp>
#include <deltatune/io/json_io.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/margins.hpp>

#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/log.hpp>

#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "cli_common.hpp"
#include "falsify_run.hpp"
#include "tune_run.hpp"

namespace deltatune {

namespace {

// Collects per-benchmark real time (ns per iteration) and passes output on to the console when wanted.
class Collector : public benchmark::ConsoleReporter {
 public:
  explicit Collector(bool echo) : echo_(echo) {}
  bool ReportContext(const Context& c) override { return echo_ ? ConsoleReporter::ReportContext(c) : true; }
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs) {  // a single run's time, or the median of a benchmark's repetitions
      if (r.run_type == Run::RT_Iteration || (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median"))
        ns_[r.run_name.function_name] = r.GetAdjustedRealTime();  // wall time, in the benchmark's time unit
    }
    if (echo_) ConsoleReporter::ReportRuns(runs);
  }
  std::map<std::string, double> ns_;

 private:
  bool echo_;
};

// Runs every registered benchmark through the library (no command-line flags of its own): once each; or
// `interleaved`: 9 repetitions of 0.1 s each, the repetitions of all benchmarks in random order, and the median of
// each benchmark's kept (a spell of load on a shared machine then touches every benchmark alike, and the ratios
// between them hold). Wall time either way.
Collector run_registered(bool echo, bool interleaved = false) {
  char name[] = "deltatune-bench";
  char f1[] = "--benchmark_enable_random_interleaving=true", f2[] = "--benchmark_repetitions=9",
       f3[] = "--benchmark_min_time=0.1", f4[] = "--benchmark_report_aggregates_only=true";
  char* bargv[] = {name, f1, f2, f3, f4, nullptr};
  int bargc = interleaved ? 5 : 1;
  benchmark::Initialize(&bargc, bargv);
  Collector rep(echo);
  benchmark::RunSpecifiedBenchmarks(&rep);
  benchmark::ClearRegisteredBenchmarks();
  return rep;
}

}  // namespace

struct BenchArgs {
  std::string problem = "problems/paper-case1.yaml";
  bool json = false;
  bool tune = false;
  long tune_budget = 0;
  bool fit = false;
  double fit_log_mib = 0;   // bench --fit --log-mib: write a log of this size instead of timing
  std::string fit_log_out;  // ... to this path
  bool integrators = false;
  bool falsify = false;
  bool scale = false;
};

// ---- bench --scale

namespace fs = std::filesystem;

// A fresh folder under $TMPDIR (or /tmp), removed with everything in it at the end of the scope.
class TempFolder {
 public:
  explicit TempFolder(const std::string& stem) {
    const char* base = std::getenv("TMPDIR");
    std::string templ = std::string(base && *base ? base : "/tmp") + "/" + stem + "-" + std::string(6, 'X');  // mkdtemp's template
    if (!::mkdtemp(templ.data())) throw std::runtime_error(fmt::format("cannot create a temporary folder {}", templ));
    path_ = templ;
  }
  ~TempFolder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;
  std::string file(const std::string& name) const { return (fs::path(path_) / name).string(); }

 private:
  std::string path_;
};

// One child command's exit code and standard output (stderr to /dev/null), run without a shell.
std::pair<int, std::string> run_child(const std::vector<std::string>& args, const std::string& out_path) {
  std::vector<std::string> a = args;
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("bench --scale: fork failed");
  if (pid == 0) {
    const int fo = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    const int fe = ::open("/dev/null", O_WRONLY);
    if (fo < 0 || fe < 0) ::_exit(126);
    ::dup2(fo, STDOUT_FILENO);
    ::dup2(fe, STDERR_FILENO);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
  }
  std::ifstream in(out_path);
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), ss.str()};
}

// `bench --scale`: the Monte Carlo tune (problems/paper-case1-monte-carlo.yaml, 1001 scenarios per evaluation,
// configs/tune-monte-carlo.yaml) with a fixed budget as separate processes: 1 rank with 1 and 2 threads, and under
// mpirun 2 ranks of 1 thread. Evaluations per second from each run's own wall clock (JSON wall_s: the search,
// not the start-up), the speed-up against 1 rank x 1 thread, and whether every run returned the same gains.
int run_scale_bench(const BenchArgs& args) {
#ifndef DELTATUNE_MPIEXEC
  throw InputError("bench --scale: this deltatune was built without the MPI back-end: install libopenmpi-dev and "
                   "rebuild (scripts/bootstrap)");
#else
  if (Cluster::launched_by_mpi())
    throw InputError("bench --scale: run it without mpirun (it starts mpirun itself, with 1 and 2 ranks)");
  if (args.tune_budget < 0) throw InputError(fmt::format("--tune-budget {}: expected at least 1 evaluation", args.tune_budget));
  const long budget = args.tune_budget > 0 ? args.tune_budget : 150;
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  const std::string problem = resolve_data_path("problems/paper-case1-monte-carlo.yaml");
  const std::string config = resolve_data_path("configs/tune-monte-carlo.yaml");
  const ProblemSetup setup(load_problem(problem));
  const TempFolder tmp("deltatune-scale");
  ScaleBenchResult res;
  res.problem = setup.problem.name;
  res.scenarios = setup.problem.scenarios.size();
  res.budget = budget;
  res.runs.resize(3);
  res.runs[0].ranks = 1, res.runs[0].threads = 1;
  res.runs[1].ranks = 1, res.runs[1].threads = 2;
  res.runs[2].ranks = 2, res.runs[2].threads = 1;
  std::vector<nlohmann::json> gains;  // of each run, as its JSON states them
  for (ScaleBenchRun& r : res.runs) {
    std::vector<std::string> cmd;
    if (r.ranks > 1) {
      cmd = {DELTATUNE_MPIEXEC, "--oversubscribe", "-np", std::to_string(r.ranks)};
      if (::geteuid() == 0) cmd.insert(cmd.begin() + 1, "--allow-run-as-root");
    }
    const std::string tag = fmt::format("r{}t{}", r.ranks, r.threads);
    cmd.insert(cmd.end(), {self, "tune", problem, "--config", config, "--budget", std::to_string(budget), "--seed", "1",
                           "--threads", std::to_string(r.threads), "--json", "--out", tmp.file(tag + ".yaml")});
    if (!args.json) fmt::print(stderr, "  bench --scale: {} rank(s) x {} thread(s), {} evaluations ...\n", r.ranks, r.threads, budget);
    const auto [code, out] = run_child(cmd, tmp.file(tag + ".json"));
    const auto brace = out.find('{');
    if (code > 1 || brace == std::string::npos)
      throw std::runtime_error(fmt::format("bench --scale: the {} run exited with {} and no result", tag, code));
    const nlohmann::json j = nlohmann::json::parse(out.substr(brace));
    r.wall_s = j["wall_s"].get<double>();
    r.evaluations = j["evaluations"].get<long>();
    r.evals_per_s = r.evaluations / std::max(r.wall_s, 1e-9);
    gains.push_back(j["gains_si"]);
  }
  const std::vector<ScaleBenchRun>& rows = res.runs;
  const double base = rows.front().evals_per_s;
  bool same = true;
  for (std::size_t i = 0; i < rows.size(); ++i)
    same = same && gains[i] == gains.front() && rows[i].evaluations == rows.front().evaluations;
  res.same_gains = same;
  if (args.json) {
    fmt::print("{}", json_text(bench_scale_json(res)));
  } else {
    fmt::print("Monte Carlo tune of {} ({} scenarios per evaluation, configs/tune-monte-carlo.yaml, seed 1), {} evaluations:\n",
               setup.problem.name, setup.problem.scenarios.size(), budget);
    for (const ScaleBenchRun& r : rows)
      fmt::print("  {} rank(s) x {} thread(s): {:.2f} s, {:.2f} evaluations/s, speed-up {:.2f}x (efficiency {:.0f} %)\n", r.ranks,
                 r.threads, r.wall_s, r.evals_per_s, r.evals_per_s / base, 100.0 * r.evals_per_s / base / (r.ranks * r.threads));
    fmt::print("  same gains from every run: {}\n", same ? "yes" : "NO");
  }
  return same ? 0 : 1;
#endif
}

// `bench --falsify`: a 2000-evaluation falsify of the shipped tuned gains over the problem's uncertainty set, on 1 and
// 2 threads, mean of 3 runs each (speed target: <= 30 s on a 2-core machine).
int run_falsify_bench(const BenchArgs& args) {
  const ProblemSetup setup(load_problem(resolve_data_path(args.problem)));
  const GainsFile gf = load_gains(resolve_data_path("configs/tuned-paper-case1.yaml"), setup.problem.robot.gear_ratio);
  const FalsifyTarget t = falsify_target(setup, gf.controller.value_or(ControllerType::npdsmc), gf.si, gf.feedforward);
  std::map<int, FalsifyResult> last;
  for (int threads : {1, 2}) {
    benchmark::RegisterBenchmark(fmt::format("falsify/2000 evaluations/{} thread(s)", threads).c_str(),
                                 [&, threads](benchmark::State& st) {
                                   for (auto _ : st) {
                                     FalsifyOptions o;
                                     o.budget = 2000;
                                     o.threads = threads;
                                     last[threads] = falsify(t, o);
                                   }
                                 })
        ->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
  }
  const Collector rep = run_registered(!args.json);
  auto mean_s = [&](int threads) { return rep.ns_.at(fmt::format("falsify/2000 evaluations/{} thread(s)", threads)) * 1e-3; };
  const FalsifyBenchResult res{setup.problem.name, 2000, t.set.dims.size(), mean_s(1), mean_s(2), last[1].worst.rho,
                               last[1].worst.binding};
  if (args.json) {
    fmt::print("{}", json_text(bench_falsify_json(res)));
  } else {
    fmt::print("\nfalsify of configs/tuned-paper-case1.yaml on {} ({} dimensions), {} evaluations, mean of 3: {:.3f} s on 1 "
               "thread, {:.3f} s on 2 (target <= 30 s); lowest rho {:+.4f} ({})\n",
               res.problem, res.dimensions, res.evaluations, res.wall_s_1_thread, res.wall_s_2_threads, res.worst_rho,
               res.binding);
  }
  return 0;
}

// `bench --fit --log-mib N --log-out PATH`: a log of at most N MiB for measuring `fit` on long logs
// (bench/bench.hpp's write_fit_bench_log).
int run_fit_log_bench(const BenchArgs& args) {
  if (!(args.fit_log_mib > 0) || args.fit_log_mib > 1024)
    throw InputError(fmt::format("--log-mib {}: expected a size in (0, 1024] MiB (fit reads logs up to 1 GiB)", args.fit_log_mib));
  if (args.fit_log_out.empty()) throw InputError("--log-mib needs --log-out PATH: where to write the log");
  check_out_file(args.fit_log_out, "--log-out");
  const Problem pb = load_problem(resolve_data_path(args.problem));
  const GainsFile gf = load_gains(resolve_data_path("configs/tuned-paper-case1.yaml"), pb.robot.gear_ratio);
  const FitBenchLog w = write_fit_bench_log(pb, gf.si, args.fit_log_mib, args.fit_log_out);
  fmt::print("Wrote {}: {} samples ({:.1f} s at {:g} kHz, {} bytes, {:.1f} MiB); the {:.3f} s stretch repeated, sine "
             "{:.6f} Hz\n",
             args.fit_log_out, w.samples, w.seconds, w.rate_khz, w.bytes, static_cast<double>(w.bytes) / 1048576.0,
             w.stretch_s, w.sine_hz);
  return 0;
}

// `bench --fit`: read and fit a 60 s, 1 kHz log made by simulating the problem's path back and forth with the shipped
// tuned gains on the fit's test plant: payload, friction and a 0.2 N m, 2 Hz sine (speed target: <= 5 s).
int run_fit_bench(const BenchArgs& args) {
  if (args.fit_log_mib != 0 || !args.fit_log_out.empty()) return run_fit_log_bench(args);
  Problem pb = load_problem(resolve_data_path(args.problem));
  double duration = 0;
  pb.trajectory.segments = fit_bench_loops(pb, 60.0, &duration);
  const ProblemSetup setup(pb);
  const GainsFile gf = load_gains(resolve_data_path("configs/tuned-paper-case1.yaml"), pb.robot.gear_ratio);
  const Scenario sc = fit_bench_plant(2.0);
  SimOptions so = pb.sim;
  so.record_trace = true;
  const SimResult r = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, gf.si, sc, so);
  if (r.status != SimStatus::ok) throw std::runtime_error("bench --fit: the log simulation did not finish: " + r.message);
  const std::string path = (std::filesystem::temp_directory_path() / fmt::format("deltatune-bench-fit-{}.csv", ::getpid())).string();
  write_file_atomic(path, trace_to_csv(*r.trace));
  FitSummary last;
  benchmark::RegisterBenchmark("fit/read+fit 60s log", [&](benchmark::State& st) {
    for (auto _ : st) {
      LogReadOptions lo;
      lo.gear_ratio = pb.robot.gear_ratio;
      const LogData log = read_log(path, lo);
      last = fit_log(log, setup.model, FitOptions{});
    }
  })->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();
  const Collector rep = run_registered(!args.json);
  std::filesystem::remove(path);
  FitBenchResult res{r.trace->t.back(), r.trace->t.size(), rep.ns_.at("fit/read+fit 60s log") * 1e-3, {}};
  for (const auto& c : last.periodic) res.periodic_frequencies.push_back(c.frequency);
  if (args.json) {
    fmt::print("{}", json_text(bench_fit_json(res)));
  } else {
    const auto& fq = res.periodic_frequencies;
    fmt::print("\nFit of a {:.1f} s log ({} samples at 1 kHz, payload + friction + 2 Hz sine plant): {:.3f} s wall per read + "
               "fit (mean of 3); {} periodic disturbance component(s) found{}\n",
               res.log_seconds, res.samples, res.fit_wall_s, fq.size(),
               fq.empty() ? std::string() : fmt::format(", the first at {:.4f} Hz", fq[0]));
  }
  return 0;
}

// `bench --tune`: the default tune on one and on two threads, each with the batched simulator (the default) and
// with simulate() one scenario at a time (the reference), in one run of the benchmark library.
int run_tune_bench(const BenchArgs& args) {
  if (args.tune_budget < 0)
    throw InputError(fmt::format("--tune-budget {}: expected at least 1 evaluation (or 0: the config's)", args.tune_budget));
  const ProblemSetup setup(load_problem(resolve_data_path(args.problem)));
  const std::string config = resolve_data_path("configs/tune-default.yaml");
  std::map<std::pair<int, int>, TuneSummary> results;  // (threads, batch width)
  const int threads_list[] = {1, 2}, widths[] = {1, 0};
  auto name = [](int threads, int width) {
    return fmt::format("tune/threads:{}/{}", threads, width == 1 ? "scalar" : "batched");
  };
  for (int threads : threads_list)
    for (int width : widths)
      benchmark::RegisterBenchmark(name(threads, width).c_str(), [&, threads, width](benchmark::State& st) {
        for (auto _ : st) {
          TuneJobOptions job = read_tune_job_options(setup, config);
          job.budget = args.tune_budget;
          job.threads = threads;
          job.batch_width = width;
          TuneJobResult r = run_tune_job_cli(setup, job);
          results[{threads, width}] = r.summary;
        }
      })->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();
  run_registered(!args.json);
  TuneBenchResult res{setup.problem.name, setup.problem.scenarios.size(), batch_target(), batch_lanes(), {}};
  for (int threads : threads_list)
    for (int width : widths) {
      const TuneSummary& t = results[{threads, width}];
      res.runs.push_back({threads, width, t.evaluations, t.wall_s});
    }
  auto eps = [&](int threads, int width) { return res.run(threads, width).evals_per_s(); };
  // The same search: every evaluation count, best cost and best gain equal, whatever the threads and the lanes.
  const TuneSummary& ref = results[{1, 1}];
  bool same = true;
  for (const auto& [key, t] : results) {
    same = same && t.evaluations == ref.evaluations && t.best_result.cost == ref.best_result.cost;
    for (int i = 0; i <= kPhiIndex; ++i) same = same && gain_value(t.best, i) == gain_value(ref.best, i);
  }
  const TuneSummary& best = results[{2, 0}];
  res.same_result = same;
  res.feasible = best.feasible;
  res.best_cost_m = best.best_result.cost;
  if (args.json) {
    fmt::print("{}", json_text(bench_tune_json(res)));
  } else {
    fmt::print("\nDefault tune of {} (configs/tune-default.yaml, {} scenarios per evaluation), batched simulator on {} "
               "({} lanes) against simulate() one scenario at a time:\n",
               res.problem, res.scenarios, res.batch_target, res.batch_lanes);
    for (int threads : threads_list)
      for (int width : widths) {
        const TuneBenchRun& t = res.run(threads, width);
        fmt::print("  {} thread{}, {:<8} {} evaluations in {:.2f} s wall ({:.0f} evaluations/s)\n", threads,
                   threads == 1 ? " " : "s", width == 1 ? "scalar:" : "batched:", t.evaluations, t.wall_s, eps(threads, width));
      }
    fmt::print("  batched against scalar: {:.2f}x on 1 thread, {:.2f}x on 2 threads; 2 threads against 1: {:.2f}x scalar, "
               "{:.2f}x batched\n", eps(1, 0) / eps(1, 1), eps(2, 0) / eps(2, 1), eps(2, 1) / eps(1, 1), eps(2, 0) / eps(1, 0));
    fmt::print("  same result on all four: {}; best cost {:.4e} m ({})\n", same ? "yes" : "NO", res.best_cost_m,
               res.feasible ? "feasible" : "infeasible");
  }
  return 0;
}

// `bench --integrators`: the evidence behind the default integrator. For each candidate with one sub-step, the time
// per control step (nominal scenario) and the worst relative RMSE difference against rk4 with 10 sub-steps on every
// scenario of the problem, for the shipped tuned NPD-SMC gains (boundary layer).
int run_integrator_bench(const BenchArgs& args) {
  const ProblemSetup setup(load_problem(resolve_data_path(args.problem)));
  const GainsFile tuned = load_gains(resolve_data_path("configs/tuned-paper-case1.yaml"), setup.problem.robot.gear_ratio);
  SimOptions base = setup.problem.sim;
  base.record_trace = false;
  const Integrator candidates[] = {Integrator::verlet, Integrator::semi_implicit_euler, Integrator::rk2, Integrator::rk4};
  auto options = [&](Integrator i, int substeps) {
    SimOptions o = base;
    o.integrator = i;
    o.substeps = substeps;
    return o;
  };
  for (Integrator i : candidates) {
    const SimOptions o = options(i, 1);
    benchmark::RegisterBenchmark(to_string(i), [&setup, &tuned, o](benchmark::State& st) {
      for (auto _ : st) {
        SimResult r = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, tuned.si, setup.problem.scenarios.front(), o);
        benchmark::DoNotOptimize(r.metrics.rmse);
      }
    })->Unit(benchmark::kNanosecond);
  }
  const Collector rep = run_registered(!args.json);
  const double steps = static_cast<double>(setup.trajectory.size());
  const SimOptions reference = options(Integrator::rk4, 10);
  IntegratorBenchResult res{setup.problem.name, base.period, {}, {}};
  for (const Scenario& sc : setup.problem.scenarios) res.scenarios.push_back(sc.name);
  for (Integrator i : candidates)
    res.rows.push_back({i, rep.ns_.at(to_string(i)) / steps * 1e-3,
                        accuracy_per_scenario(setup, tuned.si, options(i, 1), reference)});
  const std::vector<IntegratorBenchRow>& rows = res.rows;
  if (args.json) {
    fmt::print("{}", json_text(bench_integrators_json(res)));
  } else {
    fmt::print("\nIntegrators on {} (configs/tuned-paper-case1.yaml, NPD-SMC, boundary layer), one sub-step per {} ms.\n"
               "Worst relative difference of RMSE_x, RMSE_y, RMSE_z, RMSE against rk4 x 10, per scenario:\n",
               res.problem, res.period * 1e3);
    std::string head = fmt::format("  {:<20} {:>9} {:>7}", "integrator", "step [us]", "cost");
    for (const auto& name : res.scenarios) head += fmt::format(" {:>16}", name);
    fmt::print("{}\n", head);
    for (const auto& r : rows) {
      std::string line = fmt::format("  {:<20} {:>9.3f} {:>6.2f}x", to_string(r.integrator), r.step_us, r.step_us / rows.front().step_us);
      for (double d : r.diff) line += fmt::format(" {:>16.2e}", d);
      fmt::print("{}\n", line);
    }
  }
  return 0;
}

// The default bench's inputs: every benchmark it registers runs later, all together (interleaved), on these.
struct DefaultBench {
  explicit DefaultBench(const BenchArgs& args)
      : setup(load_problem(resolve_data_path(args.problem))),
        paper(load_gains(resolve_data_path("configs/paper-npdsmc.yaml"), setup.problem.robot.gear_ratio)),
        tuned(load_gains(resolve_data_path("configs/tuned-paper-case1.yaml"), setup.problem.robot.gear_ratio)),
        sc(setup.problem.scenarios.front()), opt(setup.problem.sim) {
    opt.record_trace = false;
    for (const Scenario& s : setup.problem.scenarios) all_scenarios.push_back(&s);
  }
  const ProblemSetup setup;
  const GainsFile paper;  // configs/paper-npdsmc.yaml
  const GainsFile tuned;  // configs/tuned-paper-case1.yaml
  const Scenario& sc;     // the problem's first scenario
  SimOptions opt;         // the problem's, without a trace
  std::vector<const Scenario*> all_scenarios;
  static constexpr int kWidths[] = {1, 4, 8};
  std::vector<Gains> candidates;
  std::vector<const Scenario*> candidate_scenarios;
  std::vector<const Gains*> candidate_gains;
  std::vector<std::vector<const Scenario*>> full_of;
  TheoremBounds bounds;
  SampledLoop loop;
};

void register_dynamics_bench(const DefaultBench& b) {
  const auto& samples = b.setup.trajectory.samples();
  benchmark::RegisterBenchmark("dynamics", [&](benchmark::State& st) {
    DeltaData d;
    std::size_t k = 0;
    const Vec3 tau(0.1, -0.2, 0.3);
    for (auto _ : st) {
      const TrajectorySample& s = samples[k];
      compute_dynamics(b.setup.model, d, s.q, s.qdot);
      Vec3 qdd = forward_dynamics(d, s.qdot, tau);
      benchmark::DoNotOptimize(qdd);
      k = (k + 1) % samples.size();
    }
  })->Unit(benchmark::kNanosecond);
}

void register_simulate_bench(const DefaultBench& b) {
  benchmark::RegisterBenchmark("simulate", [&](benchmark::State& st) {
    for (auto _ : st) {
      SimResult r = simulate(b.setup.model, b.setup.trajectory, ControllerType::npdsmc, b.paper.si, b.sc, b.opt);
      benchmark::DoNotOptimize(r.metrics.rmse);
    }
  })->Unit(benchmark::kNanosecond);
}

// The problem's scenarios through the batched simulator: W = 1 is simulate() one scenario at a time, 4 and 8 the
// SIMD kernels (sim/batch.hpp), on the shipped tuned gains (the gains a tune evaluates look like these).
void register_batch_benches(const DefaultBench& b) {
  for (int w : DefaultBench::kWidths) {
    benchmark::RegisterBenchmark(fmt::format("batch/W={}", w).c_str(), [&b, w](benchmark::State& st) {
      for (auto _ : st) {
        std::vector<SimResult> r = simulate_batch(b.setup.model, b.setup.trajectory, ControllerType::npdsmc, b.tuned.si,
                                                  b.all_scenarios, b.opt, w);
        benchmark::DoNotOptimize(r.front().metrics.rmse);
      }
    })->Unit(benchmark::kNanosecond);
  }
}

// The problem's scenarios for four candidates at once, 24 runs, as a tune's sampling phase hands them to the
// batches (each lane its own gains, every lane in use): the shipped tuned gains with lambda 0, 3, 6 and 9 % higher.
void register_candidate_benches(DefaultBench& b) {
  b.candidates.assign(4, b.tuned.si);
  for (std::size_t c = 0; c < b.candidates.size(); ++c) b.candidates[c].lambda *= 1.0 + 0.03 * static_cast<double>(c);
  for (const Gains& g : b.candidates)
    for (const Scenario* s : b.all_scenarios) {
      b.candidate_scenarios.push_back(s);
      b.candidate_gains.push_back(&g);
    }
  for (int w : DefaultBench::kWidths) {
    benchmark::RegisterBenchmark(fmt::format("batch/candidates/W={}", w).c_str(), [&b, w](benchmark::State& st) {
      for (auto _ : st) {
        std::vector<SimResult> r = simulate_batch(b.setup.model, b.setup.trajectory, ControllerType::npdsmc,
                                                  b.candidate_gains, b.candidate_scenarios, b.opt, w);
        benchmark::DoNotOptimize(r.front().metrics.rmse);
      }
    })->Unit(benchmark::kNanosecond);
  }
}

// Each scenario alone in a full 8-lane batch (its own plant in every lane): which plant terms cost lanes.
void register_full_batch_benches(DefaultBench& b) {
  for (const Scenario& sc : b.setup.problem.scenarios)
    b.full_of.emplace_back(static_cast<std::size_t>(batch_lanes(8)), &sc);
  for (std::size_t i = 0; i < b.full_of.size(); ++i)
    benchmark::RegisterBenchmark(fmt::format("batch/full/{}", i).c_str(), [&b, i](benchmark::State& st) {
      for (auto _ : st) {
        std::vector<SimResult> r = simulate_batch(b.setup.model, b.setup.trajectory, ControllerType::npdsmc, b.tuned.si,
                                                  b.full_of[i], b.opt, 8);
        benchmark::DoNotOptimize(r.front().metrics.rmse);
      }
    })->Unit(benchmark::kNanosecond);
}

// The tuner's per-candidate margin check (corners of the J x k_p x k_d box, fast precision) and certify's
// (corners, a 5 x 5 x 5 grid and the operating point, full precision), on the shipped tuned gains.
void register_margin_benches(DefaultBench& b) {
  b.bounds = estimate_bounds(b.setup.model, b.setup.trajectory, BoundsOptions{}, b.setup.problem.joint_box);
  b.loop = sampled_loop_of(b.sc.plant, b.setup.problem.sim.period);
  for (const auto& [name, grid] : {std::pair{"margins/tuner (corners)", 2}, std::pair{"margins/certify (grid 5)", 5}}) {
    const int n = grid;
    benchmark::RegisterBenchmark(name, [&b, n](benchmark::State& st) {
      for (auto _ : st) {
        MarginAnalysis m = analyse_margins(ControllerType::npdsmc, b.tuned.si, b.bounds.beta_1.value,
                                           b.bounds.beta_2.value, b.loop, MarginTargets{}, MarginSearch{n});
        benchmark::DoNotOptimize(m.worst_pm_deg);
      }
    })->Unit(benchmark::kMicrosecond);
  }
}

// What the default bench reports, from the benchmarks' times.
DefaultBenchResult default_figures(const DefaultBench& b, const Collector& rep) {
  DefaultBenchResult f;
  f.problem = b.setup.problem.name;
  f.first_scenario = b.sc.name;
  f.opt = b.opt;
  for (const Scenario& s : b.setup.problem.scenarios) f.scenarios.push_back(s.name);
  f.candidates = b.candidates.size();
  f.candidate_runs = b.candidate_scenarios.size();
  const Trajectory& traj = b.setup.trajectory;
  f.dyn_ns = rep.ns_.at("dynamics");
  f.margins_tuner_us = rep.ns_.at("margins/tuner (corners)");  // registered in microseconds
  f.margins_certify_us = rep.ns_.at("margins/certify (grid 5)");
  const double sim_ns = rep.ns_.at("simulate");
  const double steps = static_cast<double>(traj.size());
  f.step_us = sim_ns / steps * 1e-3;
  f.rtf = traj.duration() / (sim_ns * 1e-9);
  // Aggregate real-time factor of a batch: scenario-seconds simulated per wall second, on one core.
  const double scenario_seconds = traj.duration() * static_cast<double>(b.all_scenarios.size());
  for (int w : DefaultBench::kWidths) {
    f.batch_rtf[w] = scenario_seconds / (rep.ns_.at(fmt::format("batch/W={}", w)) * 1e-9);
    f.candidates_rtf[w] = static_cast<double>(b.candidates.size()) * scenario_seconds /
                          (rep.ns_.at(fmt::format("batch/candidates/W={}", w)) * 1e-9);
  }
  for (std::size_t i = 0; i < b.full_of.size(); ++i)
    f.full_rtf.push_back(traj.duration() * static_cast<double>(b.full_of[i].size()) /
                         (rep.ns_.at(fmt::format("batch/full/{}", i)) * 1e-9));
  f.acc = default_accuracy(b.setup, b.tuned.si, b.sc, b.opt);  // for the shipped tuned NPD-SMC gains
  return f;
}

void print_default_text(const DefaultBenchResult& f) {
  const SimOptions& opt = f.opt;
  fmt::print("\nProblem {} under NPD-SMC (paper gains), {} x {} sub-steps per {} ms, one thread:\n", f.problem,
             to_string(opt.integrator), opt.substeps, opt.period * 1e3);
  fmt::print("  (each time: the median of 9 repetitions, all benchmarks' repetitions interleaved at random)\n");
  fmt::print("  full dynamics evaluation (FK, J, Jdot, M, C, G, solve for qddot): {:.1f} ns\n", f.dyn_ns);
  fmt::print("  control step (controller, sensors, integration, metrics, d(t)):    {:.3f} us\n", f.step_us);
  fmt::print("  real-time factor (simulated s per wall s):                          {:.0f}\n", f.rtf);
  fmt::print("  the problem's {} scenarios at once (configs/tuned-paper-case1.yaml), aggregate real-time factor per core\n"
             "  (scenario-seconds per wall second), batch kernels on {}:\n", f.scenarios.size(), batch_target());
  for (int w : DefaultBench::kWidths)
    fmt::print("    W = {} ({}):{:>{}}{:.0f} ({:.2f}x W = 1)\n", w,
               w == 1 ? std::string("simulate(), one scenario at a time") : fmt::format("{} lanes per run", batch_lanes(w)),
               "", w == 1 ? 15 : 34, f.batch_rtf.at(w), f.batch_rtf.at(w) / f.batch_rtf.at(1));
  fmt::print("  the same for {} candidates at once ({} runs; each lane its own gains, as a tune's sampling phase packs\n"
             "  them):\n", f.candidates, f.candidate_runs);
  for (int w : DefaultBench::kWidths)
    fmt::print("    W = {} ({}):{:>{}}{:.0f} ({:.2f}x W = 1)\n", w,
               w == 1 ? std::string("simulate(), one run at a time") : fmt::format("{} lanes per run", batch_lanes(w)),
               "", w == 1 ? 20 : 34, f.candidates_rtf.at(w), f.candidates_rtf.at(w) / f.candidates_rtf.at(1));
  fmt::print("  each scenario in all {} lanes (W = 8), aggregate real-time factor:\n   ", batch_lanes(8));
  for (std::size_t i = 0; i < f.full_rtf.size(); ++i)
    fmt::print(" {} {:.0f}", f.scenarios[i], f.full_rtf[i]);
  fmt::print("\n  Coulomb friction's tanh in the batch: {}\n",
             batch_vectorised_tanh() ? "the kernel's vectorised copy of the C library's (checked at start-up)"
                                     : "the C library's, lane by lane (the kernel's copy is not this library's)");
  fmt::print("  margin analysis of one candidate, tuner (6 corners, fast):          {:.1f} us\n", f.margins_tuner_us);
  fmt::print("  margin analysis, certify (corners, 5x5x5 grid, operating point):    {:.0f} us\n", f.margins_certify_us);
  fmt::print("Accuracy of the default integration vs rk4 x {} (configs/tuned-paper-case1.yaml, scenario {}):\n",
             10 * opt.substeps, f.first_scenario);
  for (const auto& a : f.acc) fmt::print("  worst relative RMSE difference, {}: {:.2e}\n", a.switching, a.worst_rel);
}

// `bench` without a selector: the dynamics, the control step, the batch kernels and the margin analysis, timed
// together (interleaved), then the default integration's accuracy.
int run_default_bench(const BenchArgs& args) {
  DefaultBench b(args);
  register_dynamics_bench(b);
  register_simulate_bench(b);
  register_batch_benches(b);
  register_candidate_benches(b);
  register_full_batch_benches(b);
  register_margin_benches(b);
  const Collector rep = run_registered(!args.json, true);
  const DefaultBenchResult f = default_figures(b, rep);
  if (args.json) fmt::print("{}", json_text(bench_default_json(f)));
  else print_default_text(f);
  return 0;
}

int run_bench(const BenchArgs& args) {
  if (args.tune) return run_tune_bench(args);
  if (args.fit) return run_fit_bench(args);
  if (args.integrators) return run_integrator_bench(args);
  if (args.falsify) return run_falsify_bench(args);
  if (args.scale) return run_scale_bench(args);
  return run_default_bench(args);
}

namespace {
const bool registered = register_command(90, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<BenchArgs>();
  auto* b = app.add_subcommand("bench", "Throughput: dynamics evaluation, control step, real-time factor (Google Benchmark)");
  b->add_option("--problem", a->problem, "Problem file")->capture_default_str();
  b->add_flag("--json", a->json, "Print JSON {dynamics_ns, step_us, realtime_factor}");
  b->add_flag("--tune", a->tune, "Time the default tune on 1 and 2 threads, batched and scalar, instead");
  b->add_option("--tune-budget", a->tune_budget, "Budget for --tune (default: the config's)");
  b->add_flag("--fit", a->fit, "Time reading and fitting a 60 s, 1 kHz log instead");
  b->add_option("--log-mib", a->fit_log_mib,
                "With --fit: write a log of at most this many MiB (the 60 s experiment repeated) to --log-out instead");
  b->add_option("--log-out", a->fit_log_out, "With --fit --log-mib: the log file to write");
  b->add_flag("--falsify", a->falsify, "Time a 2000-evaluation falsify of the shipped tuned gains on 1 and 2 threads instead");
  b->add_flag("--scale", a->scale,
              "Evaluations per second of the Monte Carlo tune on 1 rank (1 and 2 threads) and 2 MPI ranks instead "
              "(--tune-budget sets the evaluations, default 150)");
  b->add_flag("--integrators", a->integrators,
              "Cost and accuracy (vs rk4 x 10, every scenario) of each integrator with one sub-step instead");
  cmds.push_back({b, [a] { return run_bench(*a); }});
});
}  // namespace

}  // namespace deltatune
