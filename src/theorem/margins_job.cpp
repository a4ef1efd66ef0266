// The margins job (see margins_job.hpp).
#include <deltatune/theorem/margins_job.hpp>

#include <deltatune/base/check.hpp>

namespace deltatune {

bool MarginsJobOptions::is_valid(std::string* error) const { return targets.is_valid(error, "margins"); }

MarginsJobResult run_margins_job(const ProblemSetup& setup, const MarginsJobOptions& o) {
  std::string why;
  DELTATUNE_DEMAND(o.is_valid(&why), "run_margins_job: options checked by the caller (MarginsJobOptions::is_valid)");
  TheoremBounds b = estimate_bounds(setup.model, setup.trajectory, o.bounds, setup.problem.joint_box);
  if (o.bounds_file) apply_bounds_file(b, *o.bounds_file);
  MarginsJobResult r;
  r.loop = setup.problem.plant.loop;
  r.beta_1 = b.beta_1.value;
  r.beta_2 = b.beta_2.value;
  r.analysis = analyse_margins(o.type, o.si, r.beta_1, r.beta_2, r.loop, o.targets, o.search);
  r.worst = worst_loops(r.analysis);
  if (o.step_responses) r.steps = step_responses(setup, o.type, o.si, r.analysis);
  return r;
}

}  // namespace deltatune
