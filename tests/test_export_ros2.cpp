// `deltatune export --format ros2` as a ros2_control parameter file: the controller manager's entry with the
// controller's `type:` (and, with a problem, the loop's update rate), the controller's `joints:` from --joints or the
// problem's robot.joint_names, every name read back byte-equal by yaml-cpp however it is spelled.
#include <deltatune/base/escape.hpp>
#include <deltatune/io/export_ros2.hpp>
#include <deltatune/io/problem_io.hpp>

#include <yaml-cpp/yaml.h>

#include <set>

#include "test_helpers.hpp"

using namespace deltatune;
using namespace deltatune::test;
using Catch::Matchers::Contains;

namespace {

std::set<std::string> keys_of(const YAML::Node& n) {
  std::set<std::string> k;
  for (const auto& e : n) k.insert(e.first.as<std::string>());
  return k;
}

std::vector<std::string> joints_of(const YAML::Node& y, const std::string& node) {
  std::vector<std::string> j;
  for (const auto& e : y[node]["ros__parameters"]["joints"]) j.push_back(e.as<std::string>());
  return j;
}

// Names YAML would read as something else, or that would end a plain scalar, a flow or a line: each must come back
// as the same string.
const std::vector<std::string> kHardNames = {"on",  "1e3",    "a: b # c", "j\"1\\", "- x",
                                             "[j]", "{k: v}", "l1\nl2",   "*ref"};

}  // namespace

TEST_CASE("export --format ros2 names the controller's type and its joints, as ros2_control reads them",
          "[export][cli]") {
  TempDir dir;
  const std::string tuned = data_path("configs/tuned-paper-case1.yaml");
  SECTION("defaults: the law's type, joint1..3, no update rate without a problem") {
    const CliResult r = run_cli({"export", tuned, "--format", "ros2", "--controller-name", "delta_npdsmc"});
    INFO(r.describe());
    REQUIRE(r.exit_code == 0);
    const YAML::Node y = YAML::Load(r.out);
    CHECK(keys_of(y) == std::set<std::string>{"controller_manager", "delta_npdsmc"});
    const YAML::Node cm = y["controller_manager"]["ros__parameters"];
    CHECK(keys_of(cm) == std::set<std::string>{"delta_npdsmc"});
    CHECK(cm["delta_npdsmc"]["type"].as<std::string>() == "deltatune_controllers/NpdSmcController");
    CHECK(joints_of(y, "delta_npdsmc") == std::vector<std::string>{"joint1", "joint2", "joint3"});
    CHECK_THAT(r.out, Contains("default names: give --joints or robot.joint_names"));
  }
  SECTION("--joints and --controller-type, with a problem: its rate 1 / control.period") {
    const CliResult r =
        run_cli({"export", tuned, "--format", "ros2", "--problem", data_path("problems/paper-case1.yaml"), "--joints",
                 "j\"1\\,a: b # c,- x", "--controller-type", "my_pkg/My \"Law\"", "--ld", "0.4157"});
    INFO(r.describe());
    REQUIRE(r.exit_code == 0);
    const YAML::Node y = YAML::Load(r.out);
    const YAML::Node cm = y["controller_manager"]["ros__parameters"];
    CHECK(cm["update_rate"].as<int>() == 1000);  // control.period 0.001 s
    CHECK(cm["npdsmc_controller"]["type"].as<std::string>() == "my_pkg/My \"Law\"");
    CHECK(joints_of(y, "npdsmc_controller") == std::vector<std::string>{"j\"1\\", "a: b # c", "- x"});
    CHECK(y["npdsmc_controller"]["ros__parameters"]["gains"]["H"].as<double>() ==
          load_gains(tuned, 12.0).si.H);  // the rest of the file is as before
  }
  SECTION("the problem's robot.joint_names, however they are spelled") {
    for (std::size_t start = 0; start < kHardNames.size(); start += 3) {
      std::string names;
      for (std::size_t i = start; i < start + 3; ++i) names += (i > start ? ", " : "") + yaml_quoted(kHardNames[i]);
      const std::string text = read_text(data_path("problems/paper-case1.yaml"));
      const std::size_t at = text.find("\nrobot:\n");
      REQUIRE(at != std::string::npos);
      const std::string pb =
          dir.write("p" + std::to_string(start) + ".yaml",
                    text.substr(0, at + 8) + "  joint_names: [" + names + "]\n" + text.substr(at + 8));
      CHECK(load_problem(pb).joint_names ==
            std::vector<std::string>(kHardNames.begin() + static_cast<long>(start),
                                     kHardNames.begin() + static_cast<long>(start) + 3));
      const CliResult r = run_cli({"export", tuned, "--format", "ros2", "--problem", pb, "--ld", "0.4157"});
      INFO(r.describe());
      REQUIRE(r.exit_code == 0);
      const YAML::Node y = YAML::Load(r.out);
      CHECK(keys_of(y) == std::set<std::string>{"controller_manager", "npdsmc_controller"});
      CHECK(joints_of(y, "npdsmc_controller") ==
            std::vector<std::string>(kHardNames.begin() + static_cast<long>(start),
                                     kHardNames.begin() + static_cast<long>(start) + 3));
    }
  }
}

TEST_CASE(
    "Bad joint names are refused in one line: --joints needs 3 and the ros2 format, robot.joint_names a list of 3",
    "[export][cli]") {
  TempDir dir;
  const std::string tuned = data_path("configs/tuned-paper-case1.yaml");
  for (const char* bad : {"a,b", "a,,c", "a,b,c,d"}) {
    const CliResult r = run_cli({"export", tuned, "--format", "ros2", "--joints", bad});
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Contains("--joints") && Contains("3 non-empty names"));
  }
  for (const char* format : {"json", "header"}) {  // the options of the ros2 file are not silently dropped
    const CliResult r = run_cli({"export", tuned, "--format", format, "--joints", "a,b,c"});
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Contains("for --format ros2 only"));
  }
  const std::string text = read_text(data_path("problems/paper-case1.yaml"));
  const std::size_t at = text.find("\nrobot:\n");
  REQUIRE(at != std::string::npos);
  for (const std::string bad : {"[a, b]", "a", "[a, '', c]", "[a, [b], c]"}) {
    const std::string pb =
        dir.write("bad.yaml", text.substr(0, at + 8) + "  joint_names: " + bad + "\n" + text.substr(at + 8));
    const CliResult r = run_cli({"export", tuned, "--format", "ros2", "--problem", pb});
    INFO(bad << "\n" << r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Contains("bad.yaml:") && Contains("robot.joint_names"));
  }
}
