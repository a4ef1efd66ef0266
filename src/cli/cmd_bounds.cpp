// `bounds`: the theorem's constants for a problem (docs/design.md §8). Parsing, the certify job's bounds, printing.
//
// Exit codes: 0 the bounds were estimated, 2 bad input, 4 --out not written.
#include <fmt/format.h>

#include <cmath>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certify.hpp>
#include <memory>

#include "cli_common.hpp"
#include <deltatune/report/certify_text.hpp>

#include "theorem_cli.hpp"

namespace deltatune {
namespace {

int run_bounds(const TheoremArgs& a) {
  check_out_file(a.out, "--out");
  ProblemSetup setup(load_problem(a.problem));
  const CertifyOptions o = certify_options(a);
  std::optional<double> lambda;
  if (!a.gains.empty()) lambda = load_gains(a.gains, setup.problem.robot.gear_ratio).si.lambda;
  if (a.lambda_opt && a.lambda_opt->count() > 0) {
    if (!(std::isfinite(a.lambda) && a.lambda > 0))
      throw InputError(fmt::format("--lambda: expected lambda > 0 1/s, got {}", a.lambda));
    lambda = a.lambda;
  }
  const TheoremBounds b = certify_bounds(setup, o);
  std::optional<double> alpha;
  double alpha_t = 0;
  if (lambda) alpha = alpha_traj(setup.trajectory, *lambda, &alpha_t);

  if (!a.out.empty()) write_file_atomic(a.out, estimated_bounds_yaml(b, a.problem, o.bounds.samples, a.safety));
  if (a.json) {
    fmt::print("{}", json_text(bounds_document_json(b, setup, a.problem, alpha, alpha_t, lambda)));
    return 0;
  }
  fmt::print("Theorem bounds for problem {} ({}), trajectory {:.3f} s, {} samples at {:.3g} ms\n", setup.problem.name,
             a.problem, setup.trajectory.duration(), setup.trajectory.size(), 1e3 * setup.trajectory.period());
  fmt::print("{}", report::bounds_text(b, alpha, alpha_t, lambda));
  if (!a.out.empty()) fmt::print("Wrote {} (raw values, before the safety factor)\n", a.out);
  return 0;
}

const bool registered = register_command(30, [](CLI::App& app, Commands& cmds) {
  auto ab = std::make_shared<TheoremArgs>();
  auto* bnd =
      app.add_subcommand("bounds", "Estimate the theorem's constants beta_1, beta_2, K_c, K_G, V_m, mu, alpha_traj");
  add_theorem_options(bnd, *ab);
  bnd->add_option("--gains", ab->gains, "Gains file: its lambda gives alpha_traj");
  ab->lambda_opt = bnd->add_option("--lambda", ab->lambda, "lambda for alpha_traj [1/s] (instead of --gains)");
  bnd->add_option("--out", ab->out, "Write the bounds as a bounds file (raw values, YAML)");
  cmds.push_back({bnd, [ab] { return run_bounds(*ab); }});
});

}  // namespace
}  // namespace deltatune
