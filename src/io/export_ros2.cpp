#include <deltatune/io/export_ros2.hpp>

#include <deltatune/base/errors.hpp>
#include <deltatune/base/escape.hpp>

#include <cmath>
#include <fmt/format.h>

namespace deltatune {

std::string default_ros2_type(ControllerType type) {
  switch (type) {
    case ControllerType::npdsmc: return "deltatune_controllers/NpdSmcController";
    case ControllerType::npd: return "deltatune_controllers/NpdController";
    case ControllerType::pdsmc: return "deltatune_controllers/PdSmcController";
    case ControllerType::pd: return "deltatune_controllers/PdController";
  }
  return "deltatune_controllers/NpdSmcController";
}

std::vector<std::string> parse_joint_names(const std::string& option) {
  std::vector<std::string> names;
  std::size_t from = 0;
  while (true) {
    const std::size_t comma = option.find(',', from);
    names.push_back(option.substr(from, comma == std::string::npos ? std::string::npos : comma - from));
    if (comma == std::string::npos) break;
    from = comma + 1;
  }
  bool empty = false;
  for (const std::string& n : names) empty = empty || n.empty();
  if (names.size() != 3 || empty)
    throw InputError(fmt::format("--joints '{}': expected 3 non-empty names separated by commas, joint 1 first",
                                 printable_label(option)));
  return names;
}

Ros2Names ros2_names(const std::string& node, const std::string& type, const std::string& joints_option,
                     const Problem* problem) {
  Ros2Names n;
  n.node = node;
  n.type = type;
  if (!joints_option.empty()) {
    n.joints = parse_joint_names(joints_option);
    n.joints_source = "--joints";
  } else if (problem) {
    n.joints = problem->joint_names;
    if (!n.joints.empty()) n.joints_source = "robot.joint_names of " + problem->path;
  }
  return n;
}

std::string export_number(double v) {
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".ni") != std::string::npos) return s;  // has a '.', or is inf / nan
  const auto e = s.find('e');
  return e == std::string::npos ? s + ".0" : s.insert(e, ".0");
}

namespace {

// The controller manager's entry: the controller's type and, with a problem, the loop's rate.
std::string controller_manager_block(const Ros2Names& names, ControllerType type, const ExportProvenance& p) {
  std::string s = "controller_manager:\n  ros__parameters:\n";
  if (p.problem)
    s += fmt::format("    update_rate: {}   # Hz, 1 / control.period of the problem\n",
                     static_cast<long long>(std::llround(1.0 / p.loop.period)));
  const std::string plugin = names.type.empty() ? default_ros2_type(type) : names.type;
  s += fmt::format("    {}:\n      type: {}\n", names.node, yaml_quoted(plugin));
  return s;
}

std::string joints_block(const Ros2Names& names) {
  const bool given = !names.joints.empty();
  std::string s = fmt::format("    joints:   # {}\n",
                              given ? yaml_comment("from " + names.joints_source)
                                    : "default names: give --joints or robot.joint_names in the problem");
  for (int i = 0; i < 3; ++i)
    s += fmt::format("      - {}\n",
                     yaml_quoted(given ? names.joints[static_cast<std::size_t>(i)] : fmt::format("joint{}", i + 1)));
  return s;
}

}  // namespace

std::string ros2_parameters_yaml(const Ros2Names& names, const GainsFile& gf, ControllerType type,
                                 const ExportProvenance& p) {
  std::string s = "# deltatune export: ros2_control parameters\n";
  for (const auto& l : p.lines) s += "# " + yaml_comment(l) + "\n";
  s += controller_manager_block(names, type, p);
  s += fmt::format("{}:\n  ros__parameters:\n", names.node);
  s += joints_block(names);
  s += fmt::format("    controller: {}\n    switching: {}\n", to_string(type), to_string(gf.si.switching));
  s += "    gains:\n";
  for (int i = 0; i < 12; ++i)
    s += fmt::format("      {}: {}   # {}\n", kGainNames[i], export_number(gain_value(gf.si, i)), kGainUnits[i]);
  s += fmt::format("    boundary_layer: {}   # phi [rad/s]\n", export_number(gf.si.phi));
  s += fmt::format("    feedforward: {}\n", to_string(gf.feedforward.kind));
  if (p.problem) {
    s += fmt::format("    period: {}   # s\n    delay_steps: {}   # ticks\n    torque_limit: {}   # N m, joint side\n",
                     export_number(p.loop.period), p.loop.delay_steps, export_number(p.loop.torque_limit));
    s += fmt::format("    certified: {}\n", p.verdict->verdict.holds ? "true" : "false");
  }
  s += "    provenance:\n";
  s += fmt::format("      source: {}\n      seed: {}\n      note: {}\n", yaml_quoted(p.source), yaml_quoted(p.seed),
                   yaml_quoted(p.note));
  return s;
}

}  // namespace deltatune
