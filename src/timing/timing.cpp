// The timed runs of `deltatune bench` (timing/timing.hpp), under Google Benchmark.
#include <benchmark/benchmark.h>
#include <fmt/format.h>
#include <unistd.h>

#include <deltatune/base/atomic_file.hpp>
#include <deltatune/base/process.hpp>
#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/log.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/theorem/margins.hpp>
#include <deltatune/timing/timing.hpp>
#include <deltatune/tune/tune_job.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace deltatune {

bool BenchOptions::IsValid(std::string* why) const {
  if (tune_budget >= 0) return true;
  if (why) *why = fmt::format("tune_budget {}: expected at least 1 evaluation (or 0: the default)", tune_budget);
  return false;
}

namespace {

namespace fs = std::filesystem;

void demand_valid(const BenchOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) throw std::invalid_argument("bench options: " + why);
}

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

// A fresh folder under $TMPDIR (or /tmp), removed with everything in it at the end of the scope.
class TempFolder {
 public:
  explicit TempFolder(const std::string& stem) {
    const char* base = std::getenv("TMPDIR");
    std::string templ =
        std::string(base && *base ? base : "/tmp") + "/" + stem + "-" + std::string(6, 'X');  // mkdtemp's template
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

// One child run's exit code and standard output (stderr to /dev/null).
std::pair<int, std::string> run_child(const std::vector<std::string>& args, const std::string& out_path) {
  const int code = exit_code_of(wait_status(start_process(args, out_path, "")));
  std::ifstream in(out_path);
  std::stringstream ss;
  ss << in.rdbuf();
  return {code, ss.str()};
}

// One --scale run: its command line, under mpirun with more than one rank.
std::vector<std::string> scale_command(const ScaleBenchRun& r, long budget, const BenchOptions& o,
                                       const std::string& out_file) {
  std::vector<std::string> cmd;
  if (r.ranks > 1) {
    cmd = {o.mpiexec, "--oversubscribe", "-np", std::to_string(r.ranks)};
    if (::geteuid() == 0) cmd.insert(cmd.begin() + 1, "--allow-run-as-root");
  }
  cmd.insert(cmd.end(),
             {o.self, "tune", o.scale_problem, "--config", o.scale_config, "--budget", std::to_string(budget), "--seed",
              "1", "--threads", std::to_string(r.threads), "--json", "--out", out_file});
  return cmd;
}

}  // namespace

// The Monte Carlo tune (problems/paper-case1-monte-carlo.yaml, 1001 scenarios per evaluation,
// configs/tune-monte-carlo.yaml) with a fixed budget as separate processes: 1 rank with 1 and 2 threads, and under
// mpirun 2 ranks of 1 thread. Evaluations per second from each run's own wall clock (JSON wall_s: the search,
// not the start-up), the speed-up against 1 rank x 1 thread, and whether every run returned the same gains.
ScaleBenchResult time_scale_bench(const Problem& scale_problem, const BenchOptions& o) {
  demand_valid(o);
  if (o.mpiexec.empty()) throw std::invalid_argument("bench --scale: no mpirun given");
  const long budget = o.tune_budget > 0 ? o.tune_budget : 150;
  const TempFolder tmp("deltatune-scale");
  ScaleBenchResult res;
  res.problem = scale_problem.name;
  res.scenarios = scale_problem.scenarios.size();
  res.budget = budget;
  res.runs.resize(3);
  res.runs[0].ranks = 1, res.runs[0].threads = 1;
  res.runs[1].ranks = 1, res.runs[1].threads = 2;
  res.runs[2].ranks = 2, res.runs[2].threads = 1;
  std::vector<nlohmann::json> gains;  // of each run, as its JSON states them
  for (ScaleBenchRun& r : res.runs) {
    const std::string tag = fmt::format("r{}t{}", r.ranks, r.threads);
    if (o.progress)
      o.progress(
          fmt::format("  bench --scale: {} rank(s) x {} thread(s), {} evaluations ...", r.ranks, r.threads, budget));
    const auto [code, out] = run_child(scale_command(r, budget, o, tmp.file(tag + ".yaml")), tmp.file(tag + ".json"));
    const auto brace = out.find('{');
    if (code > 1 || brace == std::string::npos)
      throw std::runtime_error(fmt::format("bench --scale: the {} run exited with {} and no result", tag, code));
    const nlohmann::json j = nlohmann::json::parse(out.substr(brace));
    r.wall_s = j["wall_s"].get<double>();
    r.evaluations = j["evaluations"].get<long>();
    r.evals_per_s = r.evaluations / std::max(r.wall_s, 1e-9);
    gains.push_back(j["gains_si"]);
  }
  bool same = true;
  for (std::size_t i = 0; i < res.runs.size(); ++i)
    same = same && gains[i] == gains.front() && res.runs[i].evaluations == res.runs.front().evaluations;
  res.same_gains = same;
  return res;
}

// A 2000-evaluation falsify of the tuned gains over the problem's uncertainty set, on 1 and 2 threads, mean of 3
// runs each (speed target: <= 30 s on a 2-core machine).
FalsifyBenchResult time_falsify_bench(const BenchInputs& in, const BenchOptions& o) {
  demand_valid(o);
  const ProblemSetup setup(in.problem);
  const GainsFile& gf = in.tuned;
  const FalsifyTarget t = falsify_target(setup, gf.controller.value_or(ControllerType::npdsmc), gf.si, gf.feedforward);
  std::map<int, FalsifyResult> last;
  for (int threads : {1, 2}) {
    benchmark::RegisterBenchmark(fmt::format("falsify/2000 evaluations/{} thread(s)", threads).c_str(),
                                 [&, threads](benchmark::State& st) {
                                   for (auto _ : st) {
                                     FalsifyOptions fo;
                                     fo.budget = 2000;
                                     fo.threads = threads;
                                     last[threads] = falsify(t, fo);
                                   }
                                 })
        ->Unit(benchmark::kMillisecond)
        ->Iterations(3)
        ->UseRealTime();
  }
  const Collector rep = run_registered(o.echo);
  auto mean_s = [&](int threads) {
    return rep.ns_.at(fmt::format("falsify/2000 evaluations/{} thread(s)", threads)) * 1e-3;
  };
  return FalsifyBenchResult{setup.problem.name,   2000, t.set.dims.size(), mean_s(1), mean_s(2), last[1].worst.rho,
                            last[1].worst.binding};
}

// Reads and fits a 60 s, 1 kHz log made by simulating the problem's path back and forth with the tuned gains on
// the fit's test plant: payload, friction and a 0.2 N m, 2 Hz sine (speed target: <= 5 s).
FitBenchResult time_fit_bench(const BenchInputs& in, const BenchOptions& o) {
  demand_valid(o);
  Problem pb = in.problem;
  double duration = 0;
  pb.trajectory.segments = fit_bench_loops(pb, 60.0, &duration);
  const ProblemSetup setup(pb);
  const Scenario sc = fit_bench_plant(2.0, pb.period());
  SimOptions so = pb.sim;
  so.record_trace = true;
  const SimResult r = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, in.tuned.si, sc, so);
  if (r.status != SimStatus::ok)
    throw std::runtime_error("bench --fit: the log simulation did not finish: " + r.message);
  const TempFolder tmp("deltatune-bench-fit");
  const std::string path = tmp.file("log.csv");
  write_file_atomic(path, trace_to_csv(*r.trace));
  FitSummary last;
  benchmark::RegisterBenchmark("fit/read+fit 60s log",
                               [&](benchmark::State& st) {
                                 for (auto _ : st) {
                                   LogReadOptions lo;
                                   lo.gear_ratio = pb.robot.gear_ratio;
                                   const LogData log = read_log(path, lo);
                                   last = fit_log(log, setup.model, FitOptions{});
                                 }
                               })
      ->Unit(benchmark::kMillisecond)
      ->Iterations(3)
      ->UseRealTime();
  const Collector rep = run_registered(o.echo);
  FitBenchResult res{r.trace->t.back(), r.trace->t.size(), rep.ns_.at("fit/read+fit 60s log") * 1e-3, {}};
  for (const auto& c : last.periodic) res.periodic_frequencies.push_back(c.frequency);
  return res;
}

// The default tune on one and on two threads, each with the batched simulator (the default) and with simulate()
// one scenario at a time (the reference), in one run of the benchmark library.
TuneBenchResult time_tune_bench(const BenchInputs& in, const BenchOptions& o) {
  demand_valid(o);
  const ProblemSetup setup(in.problem);
  std::map<std::pair<int, int>, TuneSummary> results;  // (threads, batch width)
  const int threads_list[] = {1, 2}, widths[] = {1, 0};
  auto name = [](int threads, int width) {
    return fmt::format("tune/threads:{}/{}", threads, width == 1 ? "scalar" : "batched");
  };
  for (int threads : threads_list)
    for (int width : widths)
      benchmark::RegisterBenchmark(name(threads, width).c_str(),
                                   [&, threads, width](benchmark::State& st) {
                                     for (auto _ : st) {
                                       TuneJobOptions job;
                                       job.config = in.tune_config;
                                       job.config_path = "configs/tune-default.yaml";
                                       job.budget = o.tune_budget;
                                       job.threads = threads;
                                       job.batch_width = width;
                                       results[{threads, width}] = run_tune_job(setup, job).summary;
                                     }
                                   })
          ->Unit(benchmark::kMillisecond)
          ->Iterations(1)
          ->UseRealTime();
  run_registered(o.echo);
  TuneBenchResult res{setup.problem.name, setup.problem.scenarios.size(), batch_target(), batch_lanes(), {}};
  for (int threads : threads_list)
    for (int width : widths) {
      const TuneSummary& t = results[{threads, width}];
      res.runs.push_back({threads, width, t.evaluations, t.wall_s});
    }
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
  return res;
}

// The evidence behind the default integrator. For each candidate with one sub-step, the time per control step
// (nominal scenario) and the worst relative RMSE difference against rk4 with 10 sub-steps on every scenario of the
// problem, for the tuned NPD-SMC gains (boundary layer).
IntegratorBenchResult time_integrator_bench(const BenchInputs& in, const BenchOptions& o) {
  demand_valid(o);
  const ProblemSetup setup(in.problem);
  const GainsFile& tuned = in.tuned;
  SimOptions base = setup.problem.sim;
  base.record_trace = false;
  const Integrator candidates[] = {Integrator::verlet, Integrator::semi_implicit_euler, Integrator::rk2,
                                   Integrator::rk4};
  auto options = [&](Integrator i, int substeps) {
    SimOptions so = base;
    so.integrator = i;
    so.substeps = substeps;
    return so;
  };
  for (Integrator i : candidates) {
    const SimOptions so = options(i, 1);
    benchmark::RegisterBenchmark(to_string(i), [&setup, &tuned, so](benchmark::State& st) {
      for (auto _ : st) {
        SimResult r = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, tuned.si,
                               setup.problem.scenarios.front(), so);
        benchmark::DoNotOptimize(r.metrics.rmse);
      }
    })->Unit(benchmark::kNanosecond);
  }
  const Collector rep = run_registered(o.echo);
  const double steps = static_cast<double>(setup.trajectory.size());
  const SimOptions reference = options(Integrator::rk4, 10);
  IntegratorBenchResult res{setup.problem.name, setup.problem.period(), {}, {}};
  for (const Scenario& sc : setup.problem.scenarios) res.scenarios.push_back(sc.name);
  for (Integrator i : candidates)
    res.rows.push_back(
        {i, rep.ns_.at(to_string(i)) / steps * 1e-3, accuracy_per_scenario(setup, tuned.si, options(i, 1), reference)});
  return res;
}

namespace {

// The default bench's inputs: every benchmark it registers runs later, all together (interleaved), on these.
struct DefaultBench {
  explicit DefaultBench(const BenchInputs& in)
      : setup(in.problem),
        paper(in.paper),
        tuned(in.tuned),
        sc(setup.problem.scenarios.front()),
        opt(setup.problem.sim) {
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
  for (const auto& [name, grid] : {std::pair{"margins/tuner (corners)", 2}, std::pair{"margins/certify (grid 5)", 5}}) {
    const int n = grid;
    benchmark::RegisterBenchmark(name, [&b, n](benchmark::State& st) {
      for (auto _ : st) {
        MarginAnalysis m = analyse_margins(ControllerType::npdsmc, b.tuned.si, b.bounds.beta_1.value,
                                           b.bounds.beta_2.value, b.sc.plant.loop, MarginTargets{}, MarginSearch{n});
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
  f.period = b.setup.problem.period();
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

}  // namespace

// The dynamics, the control step, the batch kernels and the margin analysis, timed together (interleaved), then the
// default integration's accuracy.
DefaultBenchResult time_default_bench(const BenchInputs& in, const BenchOptions& o) {
  demand_valid(o);
  DefaultBench b(in);
  register_dynamics_bench(b);
  register_simulate_bench(b);
  register_batch_benches(b);
  register_candidate_benches(b);
  register_full_batch_benches(b);
  register_margin_benches(b);
  const Collector rep = run_registered(o.echo, true);
  return default_figures(b, rep);
}

}  // namespace deltatune
