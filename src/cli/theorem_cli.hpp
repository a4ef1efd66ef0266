#pragma once
// What `bounds` and `certify` share on the command line: their options, the certify job's options built from them
// (option-named errors); their text is report/certify_text's.

#include <CLI/CLI.hpp>
#include <deltatune/theorem/certify.hpp>
#include <optional>
#include <string>

#include "report_option.hpp"

namespace deltatune {

struct TheoremArgs {
  std::string problem, gains, bounds, region = "tube", out, controller;
  double tube_margin = 0.05, velocity_margin = 1.2, safety = 1.0, ld = 0, vm = 0, lambda = 0;
  int samples = BoundsOptions{}.samples;
  long falsify_budget = 0;  // certify --falsify-budget: the spec part's search of the uncertainty set
  bool simulate = false, json = false;
  std::string margins = "on";  // certify --margins on|off
  MarginTargets targets;       // --pm, --gm, --ms, --extra-delay
  CLI::Option *ld_opt = nullptr, *vm_opt = nullptr, *lambda_opt = nullptr;
  ReportFlag report;  // certify --report [DIR]
};

/// The options both commands take: the problem, the region and its margins, samples, safety, --bounds, --ld,
/// --vm and --json.
void add_theorem_options(CLI::App* c, TheoremArgs& a);

/// The certify job's options from the command line: each bad value names its option (InputError); --bounds is
/// loaded here.
CertifyOptions certify_options(const TheoremArgs& a);





}  // namespace deltatune
