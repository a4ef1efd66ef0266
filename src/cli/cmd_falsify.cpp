// `falsify`: search the problem's uncertainty set for the plant on which a gain set breaks the specification.
#include <fmt/format.h>
#include <unistd.h>

#include <deltatune/base/escape.hpp>
#include <deltatune/falsify/falsify_job.hpp>
#include <deltatune/report/falsify_report.hpp>
#include <deltatune/report/falsify_text.hpp>
#include <memory>

#include "cli_common.hpp"
#include "report_option.hpp"

namespace deltatune {

namespace {

struct FalsifyArgs {
  std::string problem, gains, controller, method = "nlopt", out;
  long budget = 2000;
  int threads = 1;
  std::uint64_t seed = 1;
  bool json = false, quiet = false;
  ReportFlag report;
};

// The job's options; `tty`: a progress line on stderr for each search.
FalsifyJobOptions job_options(const FalsifyArgs& a, bool tty) {
  FalsifyJobOptions o;
  o.search.budget = a.budget;
  o.search.seed = a.seed;
  o.search.threads = a.threads;
  o.search.stop = &stop_requested();
  o.search.cluster = spread_cluster();
  std::string why;
  if (!o.IsValid(&why)) throw InputError("--" + why);
  if (!tty) return o;
  auto last = std::make_shared<double>(-1.0);
  o.progress = [last](FalsifyMethod method, long evals, long total, double worst, double wall) {
    if (wall - *last < 0.1 && evals < total) return;
    *last = wall;
    fmt::print(stderr, "\r  falsify ({}): {:>6}/{} evaluations, lowest rho {:+.4f}, {:.1f} s   ", to_string(method),
               evals, total, worst, wall);
  };
  o.done = [last] {
    *last = -1.0;
    fmt::print(stderr, "\n");
  };
  return o;
}

// --out: the worst case as a scenario under a header naming the run.
void write_worst_case(const FalsifyArgs& a, const FalsifyTarget& target, const FalsifyResult& r, FalsifyMethod method) {
  // The paths are input text inside YAML comments: one line each (a line break would add keys to the file).
  const std::string header = fmt::format(
      "# deltatune falsify {} --gains {} --budget {} --seed {} --method {}\n"
      "# The worst case of {} evaluations ({}): rho {:+.6f}, binding clause {}. Paste the entry below into the\n"
      "# problem's `scenarios:` list (its plant keys are written over the problem's `plant:`).\n",
      yaml_comment(a.problem), yaml_comment(a.gains), a.budget, a.seed, to_string(method), r.evaluations,
      to_string(r.termination), r.worst.rho, r.worst.binding);
  write_file_atomic(a.out, scenario_yaml(target, r, fmt::format("falsified_seed{}", a.seed), header));
}

void write_report(const FalsifyArgs& a, const std::string& dir, const FalsifyTarget& target,
                  const FalsifyJobResult& j) {
  report::FalsifyReportInput in;
  in.command_line =
      command_text({"deltatune falsify", a.problem, "--gains " + a.gains,
                    a.controller.empty() ? "" : "--controller " + a.controller, fmt::format("--budget {}", a.budget),
                    fmt::format("--seed {}", a.seed), a.threads != 1 ? fmt::format("--threads {}", a.threads) : "",
                    "--method " + a.method, a.out.empty() ? "" : "--out " + a.out, "--report " + dir});
  in.gains_path = a.gains;
  in.target = &target;
  in.result = &j.result;
  in.baseline = j.baseline ? &*j.baseline : nullptr;
  in.nominal = *j.nominal;
  in.nominal_name = target.setup->problem.scenarios.front().name;
  in.worst = *j.worst;
  in.worst_file = a.out;
  write_cli_report(report::falsify_report(in), dir, a.json);
}

int cmd_falsify(const FalsifyArgs& a) {
  // From the start: a Ctrl-C (or mpirun's SIGTERM) during the set-up stops the search at its first check.
  const StopOnSignals stop_on_signals;
  const bool tty = ::isatty(2) && !a.quiet && !a.json;
  FalsifyJobOptions o = job_options(a, tty);
  try {
    o.search.method = parse_falsify_method(a.method);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("--method: ") + e.what());
  }
  check_out_file(a.out, "--out");
  const ProblemSetup setup(load_problem(a.problem));
  const double rg = setup.problem.robot.gear_ratio;
  const ControllerType type = !a.controller.empty()
                                  ? parse_controller_option(a.controller)
                                  : load_gains(a.gains, rg).controller.value_or(ControllerType::npdsmc);
  const GainsFile gf = load_gains_for(a.gains, rg, type);
  const FalsifyTarget target = falsify_target(setup, type, gf.si, gf.feedforward);
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "falsify");
  const FalsifyMethod method = o.search.method;
  if (!a.json) {
    fmt::print("Falsifying {} ({}) on {} ({}): method {}, budget {}, seed {}, {} thread(s){}\n", a.gains,
               display_name(type), setup.problem.name, a.problem, to_string(method), a.budget, a.seed, a.threads,
               ranks_text());
    fmt::print("{}", report::falsify_set_text(target));
  }
  // The report compares with the random baseline at the same budget and seed (not when interrupted).
  o.with_baseline = !report_dir.empty();
  o.with_report_runs = !report_dir.empty() && cli_cluster().leader();
  const FalsifyJobResult j = run_falsify_job(target, o);
  if (!cli_cluster().leader()) return 0;  // an MPI worker: rank 0 prints and writes
  const FalsifyResult& r = j.result;
  if (!a.out.empty()) write_worst_case(a, target, r, method);
  if (a.json) {
    const FalsifyJsonCommand c{setup.problem.name, a.problem, a.gains, a.out, type, a.budget};
    const FalsifyResult* base = j.baseline ? &*j.baseline : nullptr;
    fmt::print("{}", json_text(falsify_json(c, target, r, base, j.samples ? &*j.samples : nullptr)));
  } else {
    fmt::print("{}", report::falsify_result_text(target, j, a.out, a.seed, setup.problem.monte_carlo.seed));
  }
  if (!report_dir.empty()) write_report(a, report_dir, target, j);
  if (r.counterexample()) return 1;
  return j.interrupted() ? 130 : 0;
}

const bool registered = register_command(35, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<FalsifyArgs>();
  auto* f = app.add_subcommand("falsify",
                               "Search the problem's uncertainty set for a plant on which the gains break its spec");
  f->add_option("problem", a->problem, "Problem file (YAML) with `uncertainty:` and `spec:` blocks")->required();
  f->add_option("--gains", a->gains, "Gains file (YAML)")->required();
  f->add_option("--controller", a->controller, "npdsmc | npd | pdsmc | pd (default: the gains file's controller)");
  f->add_option("--budget", a->budget, "Evaluations (one simulation each)")->capture_default_str();
  add_seed_option(f, a->seed, "Random seed of the search and of the noise family (printed and stored)");
  f->add_option("--threads", a->threads, "Worker threads (random batches and the discrete sweep)")
      ->capture_default_str();
  f->add_option("--method", a->method, "nlopt (global CRS2-LM, discrete sweep, local Nelder-Mead) | random")
      ->capture_default_str();
  f->add_option("--out", a->out, "Write the worst case as a `scenarios:` entry (YAML)");
  f->add_flag("--json", a->json, "Print a JSON summary");
  f->add_flag("--quiet", a->quiet, "No progress line");
  add_report_option(f, a->report);
  cmds.push_back({f, [a] { return cmd_falsify(*a); }});
});

}  // namespace
}  // namespace deltatune
