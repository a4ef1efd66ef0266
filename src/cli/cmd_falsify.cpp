// `falsify`: search the problem's uncertainty set for the plant on which a gain set breaks the specification.
#include <deltatune/base/escape.hpp>
#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/sim/sample_statistics.hpp>
#include <deltatune/report/falsify_report.hpp>

#include <atomic>
#include <csignal>
#include <fmt/format.h>
#include <memory>
#include <unistd.h>

#include "cli_common.hpp"
#include "falsify_run.hpp"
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

FalsifyOptions options_of(const FalsifyArgs& a, FalsifyMethod m, bool progress) {
  FalsifyOptions o;
  o.budget = a.budget;
  o.seed = a.seed;
  o.threads = a.threads;
  o.method = m;
  o.stop = &stop_requested();
  o.cluster = spread_cluster();
  if (progress) {
    auto last = std::make_shared<double>(-1.0);
    const char* label = to_string(m);
    o.progress = [last, label](long evals, long total, double worst, double wall) {
      if (wall - *last < 0.1 && evals < total) return;
      *last = wall;
      fmt::print(stderr, "\r  falsify ({}): {:>6}/{} evaluations, lowest rho {:+.4f}, {:.1f} s   ", label, evals, total, worst, wall);
    };
  }
  return o;
}

void print_set(const FalsifyTarget& t) {
  fmt::print("Uncertainty set ({} dimensions, over the problem's plant):\n", t.set.dims.size());
  for (const UncertainDimension& d : t.set.dims) {
    if (d.param == UncertainParam::disturbance_family) {
      std::string kinds;
      for (double c : d.choices) kinds += (kinds.empty() ? "" : ", ") + dimension_value(d, c).substr(d.name.size() + 1);
      fmt::print("  {:<34} one of {{{}}}\n", d.name, kinds);
    } else if (!d.choices.empty()) {
      std::string vals;
      for (double c : d.choices) vals += fmt::format("{}{:.0f}", vals.empty() ? "" : ", ", c);
      fmt::print("  {:<34} one of {{{}}} {}\n", d.name, vals, d.unit);
    } else if (d.is_integer()) {
      fmt::print("  {:<34} {:.0f} .. {:.0f} {}\n", d.name, d.lo, d.hi, d.unit);
    } else {
      fmt::print("  {:<34} [{:.6g}, {:.6g}] {}\n", d.name, d.lo, d.hi, d.unit);
    }
  }
  const Spec& s = t.spec;
  std::string clauses;
  auto add = [&](const std::string& c) { clauses += (clauses.empty() ? "" : "; ") + c; };
  if (s.max_error) add(fmt::format("max_error {:.4g} m after {:.4g} s", *s.max_error, s.settle_time));
  if (s.rmse) add(fmt::format("rmse {:.4g} m", *s.rmse));
  if (s.max_saturated_fraction) add(fmt::format("max_saturated_fraction {:.4g}", *s.max_saturated_fraction));
  if (s.l_d) add(fmt::format("assumption_2 ||d|| <= {:.4g} N m ({})", *s.l_d, s.l_d_source));
  fmt::print("Spec: {}; every run must complete\n", clauses);
}

int cmd_falsify(const FalsifyArgs& a) {
  // From the start: a Ctrl-C (or mpirun's SIGTERM) during the set-up stops the search at its first check.
  const StopOnSignals stop_on_signals;
  check_falsify_options(a.budget, a.threads);
  const FalsifyMethod method = [&] {
    try {
      return parse_falsify_method(a.method);
    } catch (const std::invalid_argument& e) {
      throw InputError(std::string("--method: ") + e.what());
    }
  }();
  check_out_file(a.out, "--out");
  const ProblemSetup setup(load_problem(a.problem));
  const double rg = setup.problem.robot.gear_ratio;
  GainsFile gf = load_gains(a.gains, rg);
  const ControllerType type = !a.controller.empty() ? parse_controller_option(a.controller)
                                                    : gf.controller.value_or(ControllerType::npdsmc);
  gf = load_gains_for(a.gains, rg, type);
  const FalsifyTarget target = falsify_target(setup, type, gf.si, gf.feedforward);
  const std::string report_dir = prepare_report_dir(a.report, setup.problem.name, "falsify");

  const bool tty = ::isatty(2) && !a.quiet && !a.json;
  if (!a.json) {
    fmt::print("Falsifying {} ({}) on {} ({}): method {}, budget {}, seed {}, {} thread(s){}\n", a.gains, display_name(type),
               setup.problem.name, a.problem, to_string(method), a.budget, a.seed, a.threads, ranks_text());
    print_set(target);
  }
  const FalsifyResult r = falsify(target, options_of(a, method, tty));
  if (tty) fmt::print(stderr, "\n");
  // The report compares with the random baseline at the same budget and seed (not when interrupted).
  std::optional<FalsifyResult> baseline;
  if (!report_dir.empty() && method == FalsifyMethod::optimiser && r.termination != FalsifyTermination::interrupted) {
    baseline = falsify(target, options_of(a, FalsifyMethod::random, tty));
    if (tty) fmt::print(stderr, "\n");
  }
  const bool interrupted = r.termination == FalsifyTermination::interrupted;
  // The problem's sampled (Monte Carlo) plants, beside the search: the share of them the spec holds on.
  std::optional<SampleStatistics> samples;
  if (setup.problem.monte_carlo.count > 0 && !interrupted) samples = sample_statistics(setup, type, gf.si, gf.feedforward, target.spec, spread_cluster());
  if (!cli_cluster().leader()) return 0;  // an MPI worker: rank 0 prints and writes

  if (!a.out.empty()) {
    // The paths are input text inside YAML comments: one line each (a line break would add keys to the file).
    const std::string header = fmt::format(
        "# deltatune falsify {} --gains {} --budget {} --seed {} --method {}\n"
        "# The worst case of {} evaluations ({}): rho {:+.6f}, binding clause {}. Paste the entry below into the\n"
        "# problem's `scenarios:` list (its plant keys are written over the problem's `plant:`).\n",
        yaml_comment(a.problem), yaml_comment(a.gains), a.budget, a.seed, to_string(method), r.evaluations, to_string(r.termination), r.worst.rho,
        r.worst.binding);
    write_file_atomic(a.out, scenario_yaml(target, r, fmt::format("falsified_seed{}", a.seed), header));
  }

  if (a.json) {
    const FalsifyJsonCommand c{setup.problem.name, a.problem, a.gains, a.out, type, a.budget};
    const FalsifyResult* base = baseline ? &*baseline : nullptr;
    fmt::print("{}", json_text(falsify_json(c, target, r, base, samples ? &*samples : nullptr)));
  } else {
    fmt::print("\n{} evaluations in {:.2f} s ({:.0f} per s), termination {}: {}\n", r.evaluations, r.wall_s,
               r.wall_s > 0 ? r.evaluations / r.wall_s : 0.0, to_string(r.termination), r.message);
    fmt::print("Worst case:\n  {}\n", point_text(target.set, r.worst.values, "\n  "));
    fmt::print("  run {}{}\n", to_string(r.worst.run.status), r.worst.run.message.empty() ? "" : ": " + r.worst.run.message);
    fmt::print("{}", report::falsify_clause_table(r.worst.clauses).to_text());
    if (baseline)
      fmt::print("Random baseline (same budget and seed): lowest rho {:+.4f} ({}); optimiser {:+.4f}\n", baseline->worst.rho,
                 baseline->worst.binding, r.worst.rho);
    if (samples)
      fmt::print("Sampled plants (monte_carlo: {} of them, seed {}): {} meet the spec: {:.2f} %, 95 % Wilson interval [{:.2f}, "
                 "{:.2f}] %\n", samples->runs.size(), setup.problem.monte_carlo.seed, samples->meeting, 100.0 * samples->fraction,
                 100.0 * samples->ci_lo, 100.0 * samples->ci_hi);
    if (r.counterexample())
      fmt::print("\nCOUNTEREXAMPLE: rho {:+.4f} < 0, clause {} violated{}\n", r.worst.rho, r.worst.binding,
                 a.out.empty() ? " (--out FILE writes it as a scenario)" : "");
    else
      fmt::print("\nNo counterexample in {} evaluations: lowest rho {:+.4f} ({}). A finite search, not a proof.\n",
                 r.evaluations, r.worst.rho, r.worst.binding);
    if (!a.out.empty()) fmt::print("Wrote {} (the worst case as a scenario, seed {})\n", a.out, a.seed);
  }

  if (!report_dir.empty()) {
    report::FalsifyReportInput in;
    in.command_line = command_text({"deltatune falsify", a.problem, "--gains " + a.gains,
                                    a.controller.empty() ? "" : "--controller " + a.controller, fmt::format("--budget {}", a.budget),
                                    fmt::format("--seed {}", a.seed), a.threads != 1 ? fmt::format("--threads {}", a.threads) : "",
                                    "--method " + a.method, a.out.empty() ? "" : "--out " + a.out, "--report " + report_dir});
    in.gains_path = a.gains;
    in.target = &target;
    in.result = &r;
    in.baseline = baseline ? &*baseline : nullptr;
    SimOptions so = setup.problem.sim;
    so.feedforward = gf.feedforward;
    so.record_trace = true;
    in.nominal = simulate(setup.model, setup.trajectory, type, gf.si, setup.problem.scenarios.front(), so);
    in.nominal_name = setup.problem.scenarios.front().name;
    in.worst = evaluate_point(target, r.worst.values, a.seed, true).run;
    in.worst_file = a.out;
    write_cli_report(report::falsify_report(in), report_dir, a.json);
  }
  if (r.counterexample()) return 1;
  return interrupted ? 130 : 0;
}

const bool registered = register_command(35, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<FalsifyArgs>();
  auto* f = app.add_subcommand("falsify", "Search the problem's uncertainty set for a plant on which the gains break its spec");
  f->add_option("problem", a->problem, "Problem file (YAML) with `uncertainty:` and `spec:` blocks")->required();
  f->add_option("--gains", a->gains, "Gains file (YAML)")->required();
  f->add_option("--controller", a->controller, "npdsmc | npd | pdsmc | pd (default: the gains file's controller)");
  f->add_option("--budget", a->budget, "Evaluations (one simulation each)")->capture_default_str();
  add_seed_option(f, a->seed, "Random seed of the search and of the noise family (printed and stored)");
  f->add_option("--threads", a->threads, "Worker threads (random batches and the discrete sweep)")->capture_default_str();
  f->add_option("--method", a->method, "nlopt (global CRS2-LM, discrete sweep, local Nelder-Mead) | random")->capture_default_str();
  f->add_option("--out", a->out, "Write the worst case as a `scenarios:` entry (YAML)");
  f->add_flag("--json", a->json, "Print a JSON summary");
  f->add_flag("--quiet", a->quiet, "No progress line");
  add_report_option(f, a->report);
  cmds.push_back({f, [a] { return cmd_falsify(*a); }});
});

}  // namespace
}  // namespace deltatune
