#pragma once
// The command line's side of the tune job (tune/tune_job.hpp), shared by `tune`, `compare --tuned` and
// `bench --tune`: the config read from its file, the process's stop flag and MPI ranks.
#include <deltatune/sim/experiment.hpp>
#include <deltatune/tune/tune_job.hpp>

#include <string>

namespace deltatune {

/// The job's options with the config read from `config_path` (load_tune_config), the stop flag SIGINT/SIGTERM
/// set (stop_requested()) and the MPI ranks (spread_cluster()).
TuneJobOptions read_tune_job_options(const ProblemSetup& setup, const std::string& config_path);

/// Runs the job with SIGINT and SIGTERM routed to the stop flag (Ctrl-C stops the search and keeps the best so
/// far); `progress`: a progress line on stderr.
TuneJobResult run_tune_job_cli(const ProblemSetup& setup, TuneJobOptions options, bool progress = false);

}  // namespace deltatune
