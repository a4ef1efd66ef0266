#pragma once
// `export --format ros2`: the gains as a ros2_control parameter file. Two top-level keys, as ros2_control reads a
// controller's set-up: the controller manager's entry for the controller (its pluginlib `type:`, and with a
// problem the `update_rate` of the certified loop, 1 / control.period) and the controller's own parameters
// (`joints:`, the law, the SI joint-side gains, the loop and the provenance):
//
//   controller_manager:
//     ros__parameters:
//       update_rate: 1000            # Hz (with --problem)
//       NAME:
//         type: "deltatune_controllers/NpdSmcController"
//   NAME:
//     ros__parameters:
//       joints: ["joint1", "joint2", "joint3"]
//       controller: npdsmc
//       ...
//
// Every name from the input (the type, the joints, the note and the paths) is a YAML double-quoted scalar
// (yaml_quoted) or comment text (yaml_comment): none can add a key or end the file's structure.

#include <deltatune/io/json_io.hpp>

#include <string>
#include <vector>

namespace deltatune {

/// What names the controller on the robot.
struct Ros2Names {
  std::string node;                  ///< the controller's name (--controller-name): a plain YAML key
  std::string type;                  ///< its pluginlib class (--controller-type); empty: default_ros2_type(law)
  std::vector<std::string> joints;   ///< the 3 joints, joint 1 first; empty: joint1, joint2, joint3
  std::string joints_source;         ///< "--joints", "robot.joint_names of FILE" or "" (the defaults)
};

/// The pluginlib class named when --controller-type is not given: deltatune_controllers/<Law>Controller
/// (NpdSmcController, NpdController, PdSmcController, PdController).
std::string default_ros2_type(ControllerType type);

/// `--joints a,b,c`: three non-empty names separated by commas (a name cannot hold a comma); else InputError.
std::vector<std::string> parse_joint_names(const std::string& option);

/// The joints from --joints (`option`, may be empty), else from the problem's robot.joint_names (when a problem
/// is given and has them), else none (the defaults).
Ros2Names ros2_names(const std::string& node, const std::string& type, const std::string& joints_option,
                     const Problem* problem);

/// The parameter file (see above). `p.lines` are its leading comments.
std::string ros2_parameters_yaml(const Ros2Names& names, const GainsFile& gf, ControllerType type,
                                 const ExportProvenance& p);

/// The shortest text that reads back to v exactly, always with a '.' before any exponent ("3.4", "1.0e-05",
/// "2.0"): YAML 1.1 parsers (ROS 2's among them) read "1e-05" as a string, and a C++ literal reads both ways.
std::string export_number(double v);

}  // namespace deltatune
