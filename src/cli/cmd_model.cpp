// `model`: x, J, Jdot, M, C, G of the nominal model at one state (JSON, SI).
#include <fmt/format.h>

#include <cmath>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/sim/model_job.hpp>
#include <memory>
#include <sstream>

#include "cli_common.hpp"

using namespace deltatune;

namespace {

std::vector<double> parse_list3(const std::string& s, const char* opt) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t pos = 0;
      v.push_back(std::stod(item, &pos));
      if (pos != item.size()) throw std::invalid_argument("");
    } catch (const std::exception&) {
      throw InputError(fmt::format("{}: expected three comma-separated numbers, got '{}'", opt, s));
    }
  }
  if (v.size() != 3) throw InputError(fmt::format("{}: expected three comma-separated numbers, got '{}'", opt, s));
  for (double x : v)
    if (!std::isfinite(x)) throw InputError(fmt::format("{}: expected three finite numbers, got '{}'", opt, s));
  return v;
}

// --q is in rad: an angle outside the problem's joint box (region.box), or outside +-pi without one, is not a joint
// angle of the robot (degrees, or a motor-side angle?) and is refused rather than evaluated periodically.
int cmd_model(const std::string& problem_path, const std::string& q_s, const std::string& qd_s) {
  const Problem pb = load_problem(problem_path);
  const auto qv = parse_list3(q_s, "--q");
  const auto qdv = qd_s.empty() ? std::vector<double>{0, 0, 0} : parse_list3(qd_s, "--qdot");
  const Vec3 q(qv[0], qv[1], qv[2]), qd(qdv[0], qdv[1], qdv[2]);
  const ModelAt m = model_at(pb, q, qd);
  const json j = model_json(q, qd, m.status, m.data);
  fmt::print("{}\n", j.dump(2));
  return 0;
}

struct ModelArgs {
  std::string problem, q, qdot;
};

const bool registered = register_command(12, [](CLI::App& app, Commands& cmds) {
  auto a = std::make_shared<ModelArgs>();
  auto* mdl = app.add_subcommand("model", "Evaluate x, J, Jdot, M, C, G of the nominal model at a state (JSON, SI)");
  mdl->add_option("problem", a->problem, "Problem file (YAML)")->required();
  mdl->add_option("--q", a->q, "Joint angles a,b,c [rad]")->required();
  mdl->add_option("--qdot", a->qdot, "Joint speeds a,b,c [rad/s] (default 0)");
  cmds.push_back({mdl, [a] { return cmd_model(a->problem, a->q, a->qdot); }});
});

}  // namespace
