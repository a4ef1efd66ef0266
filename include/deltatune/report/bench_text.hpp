#pragma once
// The console text of `deltatune bench`, one function per bench, from bench/bench.hpp's result structs (the
// --json documents of the same structs are io/json_io's).

#include <deltatune/bench/bench.hpp>
#include <string>

namespace deltatune::report {

std::string bench_default_text(const DefaultBenchResult& f);
std::string bench_tune_text(const TuneBenchResult& res);
std::string bench_fit_text(const FitBenchResult& res);
std::string bench_fit_log_text(const FitBenchLog& w, const std::string& path);
std::string bench_integrators_text(const IntegratorBenchResult& res);
std::string bench_falsify_text(const FalsifyBenchResult& res);
std::string bench_scale_text(const ScaleBenchResult& res);

}  // namespace deltatune::report
