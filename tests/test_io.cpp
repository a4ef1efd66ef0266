// Problem and gains files: the shipped files load to what their comments say, and every kind
// of bad input gives one InputError line "FILE:LINE: KEY: what was expected" (or "FILE: KEY ..." where no line
// applies). Broken inputs are derived from problems/paper-case1.yaml and configs/paper-npdsmc.yaml by replacing
// one piece of text, so they track the shipped files.

#include <algorithm>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/io/tune_config_io.hpp>

#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <functional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <sys/stat.h>

#include "test_helpers.hpp"

using namespace deltatune;
using namespace deltatune::test;
using Catch::Matchers::Contains;
using Catch::Matchers::StartsWith;

namespace {

const std::string kProblem = "problems/paper-case1.yaml";
const std::string kGains = "configs/paper-npdsmc.yaml";

// The message of the InputError thrown by f, or "" when none was thrown (so a CHECK on it fails visibly).
template <class F>
std::string input_error(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// The message of the OutputError thrown by f (a write the system refused), or "" when none was thrown.
template <class F>
std::string output_error(F f) {
  try {
    f();
  } catch (const OutputError& e) {
    return e.what();
  }
  return "";
}

struct BrokenCase {
  const char* what;  // section name
  std::string from, to;
  std::string key;   // the dotted key the message must name
  bool has_line;     // whether the message must give the line of the replaced text (where `from` starts)
};

}  // namespace

TEST_CASE("The shipped problems and gains files load to the values their comments state", "[io]") {
  const Problem p1 = load_problem(data_path(kProblem));
  CHECK(p1.name == "paper-case1");
  // The default robot of docs/design.md §4 (test_robot relies on this: DeltaParams' defaults are paper-case1's robot).
  const DeltaParams d;
  CHECK(p1.robot.base_radius == d.base_radius);
  CHECK(p1.robot.plate_radius == d.plate_radius);
  CHECK(p1.robot.upper_arm_length == d.upper_arm_length);
  CHECK(p1.robot.forearm_length == d.forearm_length);
  CHECK(p1.robot.plate_mass == d.plate_mass);
  CHECK(p1.robot.upper_arm_mass == d.upper_arm_mass);
  CHECK(p1.robot.forearm_mass == d.forearm_mass);
  CHECK(p1.robot.elbow_mass == d.elbow_mass);
  CHECK(p1.robot.forearm_split == Approx(2.0 / 3.0).epsilon(1e-15));
  CHECK(p1.robot.motor_inertia == d.motor_inertia);
  CHECK(p1.robot.gear_ratio == d.gear_ratio);
  CHECK(p1.period() == 1e-3);
  CHECK(p1.trajectory.a_max == 15.0);
  CHECK(p1.trajectory.v_max == 7.5);
  CHECK(p1.trajectory.start == Vec3(0, 0, -0.37));
  REQUIRE(p1.trajectory.segments.size() == 3);
  CHECK(p1.trajectory.segments.back().to == Vec3(0, 0, -0.43));  // docs/design.md §6: ends at (0, 0, -0.43) m
  REQUIRE(p1.scenarios.size() >= 1);
  CHECK(p1.scenarios.front().name == "nominal");
  CHECK(p1.scenario("friction").plant.viscous == Vec3::Constant(0.01));

  const Problem p2 = load_problem(data_path("problems/paper-case2.yaml"));
  CHECK(p2.trajectory.a_max == 20.0);
  CHECK(p2.trajectory.v_max == 10.0);

  // Table 1 read literally (docs/design.md §4): only the arm lengths differ from the default robot.
  const Problem pl = load_problem(data_path("problems/paper-case1-literal.yaml"));
  CHECK(pl.robot.upper_arm_length == 0.380);
  CHECK(pl.robot.forearm_length == 0.205);
  CHECK(pl.robot.base_radius == d.base_radius);
  CHECK(pl.robot.plate_mass == d.plate_mass);
  CHECK(pl.trajectory.a_max == 15.0);

  // Gains: the proportional channel per joint degree, the derivative channel per joint rad/s (SI as printed),
  // joint N m (the files' stated reading), converted exactly to SI.
  const double deg = 180.0 / M_PI;
  const GainsFile g = load_gains(data_path(kGains), p1.robot.gear_ratio);
  REQUIRE(g.controller.has_value());
  CHECK(*g.controller == ControllerType::npdsmc);
  CHECK(g.units.position == "joint_deg");
  CHECK(g.units.velocity == "joint_rad_s");
  CHECK(g.units.torque == "joint_Nm");
  CHECK(g.user.K_pmin == 1.2);
  CHECK(g.si.K_pmin == Approx(1.2 * deg).epsilon(1e-14));  // 68.75 N m/rad
  CHECK(g.si.K_p0 == Approx(2.2 * std::pow(deg, 0.4)).epsilon(1e-14));
  CHECK(g.si.delta_1 == Approx(0.2 / deg).epsilon(1e-14));
  CHECK(g.si.K_d0 == 0.5);
  CHECK(g.si.K_dmin == 0.3);
  CHECK(g.si.K_dmax == 0.7);
  CHECK(g.si.delta_2 == 0.7);
  CHECK(g.si.lambda == 0.5);
  CHECK(g.si.H == 2.0);
  // The all-degrees reading, kept for checking: the derivative channel per deg/s too.
  const GainsFile gd = load_gains(data_path("configs/paper-npdsmc-degrees.yaml"), p1.robot.gear_ratio);
  CHECK(gd.units.velocity == "joint_deg_s");
  CHECK(gd.si.K_dmin == Approx(0.3 * deg).epsilon(1e-14));
  CHECK(gd.si.K_d0 == Approx(0.5 * std::pow(deg, 0.6)).epsilon(1e-14));
  CHECK(gd.si.delta_2 == Approx(0.7 / deg).epsilon(1e-14));
  CHECK(gd.si.K_pmin == g.si.K_pmin);
  // Every paper file holds the paper's numbers; the two readings differ only in the units block.
  for (const char* law : {"npd", "pdsmc", "npdsmc"}) {
    INFO(law);
    const GainsFile a = load_gains(data_path(std::string("configs/paper-") + law + ".yaml"), p1.robot.gear_ratio);
    const GainsFile b =
        load_gains(data_path(std::string("configs/paper-") + law + "-degrees.yaml"), p1.robot.gear_ratio);
    for (int i = 0; i < 12; ++i) CHECK(gain_value(a.user, i) == gain_value(b.user, i));
    CHECK(a.units.velocity == "joint_rad_s");
    CHECK(b.units.velocity == "joint_deg_s");
  }

  // paper_results: the paper's Tables 2 and 3 (RMSE per law, m).
  REQUIRE(p1.paper_results.has_value());
  CHECK_THAT(p1.paper_results->source, Contains("Table 2"));
  REQUIRE(p1.paper_results->find(ControllerType::npdsmc) != nullptr);
  CHECK(p1.paper_results->find(ControllerType::npd)->rmse == 6.0481e-4);
  CHECK(p1.paper_results->find(ControllerType::pdsmc)->rmse == 7.5214e-4);
  CHECK(p1.paper_results->find(ControllerType::npdsmc)->rmse == 5.0485e-4);
  CHECK(p1.paper_results->find(ControllerType::npdsmc)->rmse_x == 3.7585e-4);
  CHECK(p1.paper_results->find(ControllerType::pd) == nullptr);
  REQUIRE(p2.paper_results.has_value());
  CHECK_THAT(p2.paper_results->source, Contains("Table 3"));
  CHECK(p2.paper_results->find(ControllerType::npd)->rmse == 1.5643e-3);
  CHECK(p2.paper_results->find(ControllerType::pdsmc)->rmse == 2.4718e-3);
  CHECK(p2.paper_results->find(ControllerType::npdsmc)->rmse == 1.3903e-3);
  CHECK_FALSE(pl.paper_results.has_value());
}

TEST_CASE("A broken problem file gives one InputError line naming the file, the line and the key", "[io]") {
  const std::string text = read_text(data_path(kProblem));
  const std::vector<BrokenCase> cases = {
      {"missing key", "  forearm_length: 0.380", "  # forearm_length removed", "robot.forearm_length", false},
      {"missing top-level key", "name: paper-case1\n", "", "name", false},
      {"missing trajectory key", "  a_max: 15.0 ", "  # a_max removed ", "trajectory.a_max", false},
      {"unknown key", "  forearm_length: 0.380", "  forearm_lenght: 0.380", "robot.forearm_lenght", true},
      {"unknown top-level key", "control:\n", "controls:\n", "controls", true},
      {"unknown segment key", "height: 0.04,", "heigth: 0.04,", "trajectory.segments[1].heigth", true},
      {"unknown scenario plant key", "plant: {payload: 0.030}", "plant: {paylaod: 0.030}", "scenarios[1].plant.paylaod",
       true},
      {"wrongly typed number", "  plate_mass: 0.042", "  plate_mass: heavy", "robot.plate_mass", true},
      {"a list where a number is expected", "  gear_ratio: 12", "  gear_ratio: [12]", "robot.gear_ratio", true},
      {"a number where a list is expected", "start: [0.0, 0.0, -0.37]", "start: -0.37", "trajectory.start", true},
      {"a list of the wrong length", "start: [0.0, 0.0, -0.37]", "start: [0.0, -0.37]", "trajectory.start", true},
      {"a fraction where an integer is expected", "  substeps: ", "  substeps: 2.5 #", "control.substeps", true},
      {"negative length", "  upper_arm_length: 0.205", "  upper_arm_length: -0.205", "robot.upper_arm_length", true},
      {"zero length", "  forearm_length: 0.380", "  forearm_length: 0", "robot.forearm_length", true},
      {"zero base radius", "  base_radius: 0.165", "  base_radius: 0.0", "robot.base_radius", true},
      {"zero mass", "  plate_mass: 0.042", "  plate_mass: 0.0", "robot.plate_mass", true},
      {"negative mass", "  upper_arm_mass: 0.098", "  upper_arm_mass: -0.098", "robot.upper_arm_mass", true},
      {"negative forearm mass", "  forearm_mass: 0.028", "  forearm_mass: -0.028", "robot.forearm_mass", true},
      {"zero gear ratio", "  gear_ratio: 12", "  gear_ratio: 0", "robot.gear_ratio", true},
      {"zero a_max", "  a_max: 15.0 ", "  a_max: 0.0 ", "trajectory.a_max", true},
      {"unknown segment type", "{type: line, to: [0.0, 0.0, -0.43]}", "{type: spline, to: [0.0, 0.0, -0.43]}",
       "trajectory.segments[2].type", true},
      {"unknown disturbance kind", "kind: sine", "kind: square", "scenarios[3].plant.disturbance.kind", true},
      {"duplicate scenario", "  - name: friction", "  - name: nominal", "scenarios[2].name", true},
      {"unknown law in paper_results", "  npdsmc: {rmse_x", "  npd_smc: {rmse_x", "paper_results.npd_smc", true},
      {"negative paper RMSE", "rmse: 5.0485e-4}", "rmse: -5.0485e-4}", "paper_results.npdsmc.rmse", true},
      {"paper RMSE not a number", "rmse: 5.0485e-4}", "rmse: small}", "paper_results.npdsmc.rmse", true},
      {"unknown key in a paper result", "rmse: 5.0485e-4}", "rmse: 5.0485e-4, rmse_w: 1e-4}",
       "paper_results.npdsmc.rmse_w", true},
      {"paper_results without source", "  source: \"Boudjedir", "  # source: \"Boudjedir", "paper_results.source",
       false},
  };
  TempDir dir;
  for (const auto& c : cases) {
    SECTION(c.what) {
      const std::string broken = replace_once(text, c.from, c.to);
      const std::string path = dir.write("broken.yaml", broken);
      const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
      INFO("message: " << msg);
      REQUIRE_FALSE(msg.empty());
      CHECK(msg.find('\n') == std::string::npos);  // one line
      CHECK_THAT(msg, StartsWith(path + ":"));
      CHECK_THAT(msg, Contains(c.key + ":"));
      if (c.has_line) CHECK_THAT(msg, StartsWith(path + ":" + std::to_string(line_of(text, c.from)) + ": "));
    }
  }
}

TEST_CASE("An integer key out of its range is rejected naming the key and the value as written, never wrapped",
          "[io]") {
  const std::string text = read_text(data_path(kProblem));
  const std::string enc = "plant: {encoder_counts: 4096,";
  const std::string seed = "bandwidth: 20, seed: 7}";
  const std::vector<BrokenCase> cases = {
      // 2^32 + 1 would run as 1 after a cast to int.
      {"delay_steps past int", enc, "plant: {encoder_counts: 4096, delay_steps: 4294967297,",
       "scenarios[4].plant.delay_steps", true},
      {"encoder_counts past int", enc, "plant: {encoder_counts: 4294967296,", "scenarios[4].plant.encoder_counts",
       true},
      {"negative encoder_counts", enc, "plant: {encoder_counts: -4096,", "scenarios[4].plant.encoder_counts", true},
      // -1 would become 2^64 - 1 as a uint64 seed.
      {"negative seed", seed, "bandwidth: 20, seed: -1}", "scenarios[4].plant.disturbance.seed", true},
      {"seed past int64", seed, "bandwidth: 20, seed: 99999999999999999999}", "scenarios[4].plant.disturbance.seed",
       true},
      {"seed past int64 in exponent form", seed, "bandwidth: 20, seed: 1e19}", "scenarios[4].plant.disturbance.seed",
       true},
      {"substeps past its range", "  substeps: ", "  substeps: 4294967297 #", "control.substeps", true},
  };
  TempDir dir;
  for (const auto& c : cases) {
    SECTION(c.what) {
      const std::string path = dir.write("broken.yaml", replace_once(text, c.from, c.to));
      const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
      INFO("message: " << msg);
      REQUIRE_FALSE(msg.empty());
      CHECK(msg.find('\n') == std::string::npos);
      CHECK_THAT(msg, StartsWith(path + ":" + std::to_string(line_of(text, c.from)) + ": "));
      CHECK_THAT(msg, Contains(c.key + ": expected an integer in "));
      // The value as the file wrote it, not a converted or wrapped one.
      const std::string written = c.to.substr(c.to.rfind(": ") + 2);
      CHECK_THAT(msg, Contains("got " + written.substr(0, written.find_first_of(",} #"))));
    }
  }
  SECTION("in range, an exact large seed and the exponent form still load") {
    const std::string path = dir.write("ok.yaml", replace_once(text, seed, "bandwidth: 20, seed: 9007199254740993}"));
    CHECK(load_problem(path).scenario("noise_encoder").plant.disturbance.seed ==
          9007199254740993ull);  // 2^53 + 1: no double
    const std::string path2 = dir.write("ok2.yaml", replace_once(text, enc, "plant: {encoder_counts: 4.096e3,"));
    CHECK(load_problem(path2).scenario("noise_encoder").plant.loop.encoder_counts == 4096);
  }
}

TEST_CASE("A tune config integer out of range or a non-name in objective.scenarios names the key", "[io]") {
  const std::string base = replace_once(read_text(data_path("configs/tune-default.yaml")), "start: paper-npdsmc.yaml",
                                        "start: " + data_path(kGains));
  const std::vector<BrokenCase> cases = {
      {"budget past int", "budget: 4000 ", "budget: 3e9 ",
       "algorithm.budget: expected an integer in 1..1000000, got 3e9", true},
      {"budget wrapping to 1", "budget: 4000 ", "budget: 4294967297 ", "algorithm.budget: expected an integer in 1..",
       true},
      {"budget zero", "budget: 4000 ", "budget: 0 ", "algorithm.budget: expected an integer in 1..", true},
      {"batch past int", "batch: 32", "batch: 4294967328", "algorithm.batch: expected an integer in 1..", true},
      {"samples past int", "  safety: 1.0", "  safety: 1.0\n  samples: 4294967304",
       "bounds.samples: expected an integer in ", false},
      {"a fraction for an integer", "batch: 32", "batch: 3.5", "algorithm.batch: expected an integer, got 3.5", true},
      {"a mapping in objective.scenarios", "scenarios: []", "scenarios: [nominal, {a: 1}]",
       "objective.scenarios[1]: expected a scenario name", true},
      {"a list in objective.scenarios", "scenarios: []", "scenarios: [[nominal]]",
       "objective.scenarios[0]: expected a scenario name", true},
  };
  TempDir dir;
  for (const auto& c : cases) {
    SECTION(c.what) {
      const std::string path = dir.write("tune.yaml", replace_once(base, c.from, c.to));
      const std::string msg = input_error([&] { load_tune_config(path, 12.0); });
      INFO("message: " << msg);
      REQUIRE_FALSE(msg.empty());
      CHECK(msg.find('\n') == std::string::npos);
      CHECK_THAT(msg, StartsWith(path + ":"));
      CHECK_THAT(msg, Contains(c.key));
      if (c.has_line) CHECK_THAT(msg, StartsWith(path + ":" + std::to_string(line_of(base, c.from)) + ": "));
    }
  }
}

TEST_CASE("Malformed YAML names the file and the line where parsing failed", "[io]") {
  const std::string text = read_text(data_path(kProblem));
  TempDir dir;
  const std::string broken = replace_once(text, "start: [0.0, 0.0, -0.37]", "start: [0.0, 0.0, -0.37");
  const std::string path = dir.write("malformed.yaml", broken);
  const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
  INFO("message: " << msg);
  CHECK(msg.find('\n') == std::string::npos);
  CHECK_THAT(msg, Contains("malformed YAML"));
  // The parser notices the unclosed flow sequence on the broken line or the next one.
  const int line = line_of(broken, "start: [0.0, 0.0, -0.37");
  CHECK((Catch::Matchers::StartsWith(path + ":" + std::to_string(line) + ":").match(msg) ||
         Catch::Matchers::StartsWith(path + ":" + std::to_string(line + 1) + ":").match(msg)));
  // A file that is YAML but not a mapping, and a file that does not exist.
  const std::string seq = dir.write("list.yaml", "- 1\n- 2\n");
  CHECK_THAT(input_error([&] { load_problem(seq); }), StartsWith(seq + ":") && Contains("mapping"));
  const std::string none = dir.file("absent.yaml");
  CHECK_THAT(input_error([&] { load_problem(none); }), StartsWith(none + ":") && Contains("cannot open"));
}

TEST_CASE("An unreachable or ill-conditioned point on the path names the segment", "[io]") {
  const std::string text = read_text(data_path(kProblem));
  TempDir dir;
  SECTION("unreachable") {
    const std::string path =
        dir.write("p.yaml", replace_once(text, "to: [0.0, 0.0, -0.43]}", "to: [0.0, 0.0, -0.90]}"));
    const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
    INFO("message: " << msg);
    CHECK(msg.find('\n') == std::string::npos);
    CHECK_THAT(msg, StartsWith(path + ": trajectory.segments[2]") && Contains("unreachable"));
  }
  SECTION("cond J over trajectory.max_condition") {
    const std::string path = dir.write("p.yaml", replace_once(text, "  max_condition: 10", "  max_condition: 1.05"));
    const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
    INFO("message: " << msg);
    CHECK(msg.find('\n') == std::string::npos);
    CHECK_THAT(msg, StartsWith(path + ": trajectory.segments[") && Contains("trajectory.max_condition"));
  }
}

TEST_CASE("The set-up samples the trajectory once and checks it, the reader does not sample", "[io]") {
  const std::string text = read_text(data_path("problems/paper-case1.yaml"));
  TempDir dir;
  // An unreachable path reads (the reader checks keys and ranges) and is refused by the set-up that samples it.
  const std::string far = dir.write("far.yaml", replace_once(text, "to: [0.0, 0.0, -0.43]}", "to: [0.0, 0.0, -0.90]}"));
  const Problem pb = load_problem(far);
  const std::string msg = input_error([&] { ProblemSetup{pb}; });
  CHECK_THAT(msg, StartsWith(far + ": trajectory.segments[2]") && Contains("unreachable"));
  // The set-up's trajectory is sampled at the loop's period.
  const ProblemSetup ok(load_problem(data_path("problems/paper-case1.yaml")));
  CHECK(ok.trajectory.period() == ok.problem.period());
  // spec.settle_time at or after the trajectory's end is refused with both times.
  const std::string late = dir.write("late.yaml", replace_once(text, "settle_time: 0.1 ", "settle_time: 100.0 "));
  const std::string why = input_error([&] { ProblemSetup{load_problem(late)}; });
  CHECK_THAT(why, StartsWith(late + ": spec.settle_time: 100 s is not before the end of the trajectory ("));
}

TEST_CASE("A broken gains file gives one InputError line naming the file, the line and the key", "[io]") {
  const std::string text = read_text(data_path(kGains));
  const std::vector<BrokenCase> cases = {
      {"K_pmin > K_pmax", "  K_pmin: 1.2", "  K_pmin: 5.0", "gains.K_pmin", true},
      {"K_dmin > K_dmax", "  K_dmin: 0.3", "  K_dmin: 0.9", "gains.K_dmin", true},
      {"missing gain", "  H: 2.0\n", "", "gains.H", false},
      {"unknown gain", "  H: 2.0", "  Hh: 2.0", "gains.Hh", true},
      {"wrongly typed gain", "  K_p0: 2.2", "  K_p0: [2.2]", "gains.K_p0", true},
      {"negative gain", "  K_d0: 0.5", "  K_d0: -0.5", "gains.K_d0", true},
      {"unknown controller", "controller: npdsmc", "controller: smc", "controller", true},
      {"unknown switching", "switching: sgn", "switching: tanh", "switching", true},
      {"unknown position unit", "  position: joint_deg", "  position: joint_grad", "units.position", true},
      {"unknown velocity unit", "  velocity: joint_rad_s", "  velocity: joint_rad_per_s", "units.velocity", true},
      {"a position unit as the velocity unit", "  velocity: joint_rad_s", "  velocity: joint_rad", "units.velocity",
       true},
      {"unknown torque unit", "  torque: joint_Nm", "  torque: kgf_m", "units.torque", true},
      {"unknown units key", "  velocity: joint_rad_s", "  speed: joint_rad_s", "units.speed", true},
      {"unknown top-level key", "boundary_layer: 0.0", "boundary_layr: 0.0", "boundary_layr", true},
      {"sat without a boundary layer", "switching: sgn", "switching: sat", "boundary_layer", false},
  };
  TempDir dir;
  for (const auto& c : cases) {
    SECTION(c.what) {
      const std::string broken = replace_once(text, c.from, c.to);
      const std::string path = dir.write("gains.yaml", broken);
      const std::string msg = input_error([&] { load_gains(path, 12.0); });
      INFO("message: " << msg);
      REQUIRE_FALSE(msg.empty());
      CHECK(msg.find('\n') == std::string::npos);
      CHECK_THAT(msg, StartsWith(path + ":"));
      CHECK_THAT(msg, Contains(c.key + ":"));
      if (c.has_line) CHECK_THAT(msg, StartsWith(path + ":" + std::to_string(line_of(text, c.from)) + ": "));
    }
  }
}

TEST_CASE("An unknown scenario name is rejected listing the valid names", "[io]") {
  const Problem p = load_problem(data_path(kProblem));
  const std::string msg = input_error([&] { p.scenario("windy"); });
  CHECK(msg.find('\n') == std::string::npos);
  CHECK_THAT(msg, StartsWith(data_path(kProblem) + ":") && Contains("scenarios") && Contains("windy") &&
                      Contains("nominal") && Contains("friction"));
}

TEST_CASE("write_file_atomic leaves either the whole file or nothing", "[io]") {
  TempDir dir;
  const std::string target = dir.file("out.txt");
  write_file_atomic(target, "hello\n");
  CHECK(read_text(target) == "hello\n");
  write_file_atomic(target, "replaced\n");
  CHECK(read_text(target) == "replaced\n");
  CHECK(dir.entries() == std::vector<std::string>{"out.txt"});  // no temporary left behind
  // Into a folder that does not exist (its parent is a regular file): an InputError naming the path, no file.
  const std::string bad = dir.file("out.txt") + "/sub/file.csv";
  const std::string msg = input_error([&] { write_file_atomic(bad, "x"); });
  CHECK_THAT(msg, StartsWith(bad + ":"));
  CHECK(msg.find('\n') == std::string::npos);
  CHECK(dir.entries() == std::vector<std::string>{"out.txt"});
}

TEST_CASE("write_files_atomic writes all the files or none, and a full device is an error naming it", "[io]") {
  TempDir dir;
  const std::string a = dir.file("a.txt"), b = dir.file("b.txt");
  write_files_atomic({{a, "one\n"}, {b, "two\n"}});
  CHECK(read_text(a) == "one\n");
  CHECK(read_text(b) == "two\n");
  // The second file fails: the first keeps its old content and no temporary is left.
  const std::string bad = dir.file("a.txt") + "/sub.txt";
  std::string msg = input_error([&] { write_files_atomic({{b, "changed\n"}, {bad, "x"}}); });
  CHECK_THAT(msg, StartsWith(bad + ": cannot write: "));
  CHECK(read_text(b) == "two\n");
  auto names = dir.entries();
  std::sort(names.begin(), names.end());
  CHECK(names == std::vector<std::string>{"a.txt", "b.txt"});
  // A device is written in place (no temporary in /dev, no rename over it); /dev/full refuses the write (ENOSPC):
  // the system's refusal, not bad input.
  msg = output_error([&] { write_file_atomic("/dev/full", "x"); });
  CHECK(msg == "/dev/full: cannot write: No space left on device");
  write_file_atomic("/dev/null", "discarded\n");
  std::error_code ec;
  CHECK(std::filesystem::is_character_file("/dev/full", ec));
  CHECK(std::filesystem::is_character_file("/dev/null", ec));
}

TEST_CASE("gains_to_yaml writes a file that load_gains reads back unchanged", "[io]") {
  const GainsFile g = load_gains(data_path(kGains), 12.0);
  TempDir dir;
  const std::string path = dir.write("si.yaml", gains_to_yaml(g.si, g.controller, g.note));
  const GainsFile back = load_gains(path, 12.0);
  for (int i = 0; i < 12; ++i) {
    INFO(kGainNames[i]);
    CHECK(gain_value(back.si, i) == gain_value(g.si, i));  // %.17g round-trips doubles exactly
  }
  CHECK(back.controller == g.controller);
  CHECK(back.units.position == "joint_rad");
  CHECK(back.units.velocity == "joint_rad_s");
  CHECK(back.units.torque == "joint_Nm");
}

namespace {
// Every mapping key that occurs anywhere in a YAML tree.
void collect_keys(const YAML::Node& n, std::set<std::string>& keys) {
  if (n.IsMap()) {
    for (const auto& kv : n) {
      keys.insert(kv.first.as<std::string>());
      collect_keys(kv.second, keys);
    }
  } else if (n.IsSequence()) {
    for (const auto& c : n) collect_keys(c, keys);
  }
}
}  // namespace

TEST_CASE("problems/README.md documents every key the shipped files and the reader use", "[io]") {
  const std::string readme = read_text(data_path("problems/README.md"));
  std::set<std::string> keys = {
      // The reader's key lists (src/io/problem_io.cpp), including keys no shipped file uses.
      "name", "description", "robot", "control", "simulation", "plant", "trajectory", "scenarios", "region",
      "base_radius", "plate_radius", "upper_arm_length", "forearm_length", "plate_mass", "upper_arm_mass",
      "forearm_mass", "elbow_mass", "forearm_split", "upper_arm_inertia", "motor_inertia", "gear_ratio", "payload",
      "gravity", "period", "substeps", "integrator", "max_joint_speed", "max_tracking_error", "plate_mass_scale",
      "arm_mass_scale", "forearm_mass_scale", "motor_inertia_scale", "viscous", "coulomb", "coulomb_velocity",
      "disturbance", "torque_limit", "encoder_counts", "delay_steps", "kind", "amplitude", "start", "frequency",
      "bandwidth", "seed", "segments", "v_max", "a_max", "profile", "hold_start", "hold_end", "max_condition", "type",
      "to", "height", "bulge", "dwell", "box", "controller", "note", "units", "gains", "switching", "boundary_layer",
      "position", "velocity", "torque", "lo", "hi", "paper_results", "source", "npd", "pdsmc", "npdsmc", "pd", "rmse",
      "rmse_x", "rmse_y", "rmse_z", "uncertainty", "spec", "initial_error", "phase", "onset", "sine", "step", "noise",
      "max_error", "settle_time", "max_saturated_fraction", "assumption_2", "l_d", "bounds", "monte_carlo", "count",
      "uniform", "normal", "truncate", "choice", "weights"};
  for (const char* g : kGainNames) keys.insert(g);
  namespace fs = std::filesystem;
  int files = 0;
  for (const char* dir : {"problems", "configs"})
    for (const auto& e : fs::directory_iterator(data_path(dir))) {
      if (e.path().extension() != ".yaml") continue;
      const std::string name = e.path().filename().string();
      if (std::string(dir) == "configs" && name.rfind("paper-", 0) != 0) continue;  // other configs: configs/README.md
      collect_keys(YAML::LoadFile(e.path().string()), keys);
      ++files;
    }
  CHECK(files >= 6);  // three problems and three gains files at least
  for (const auto& k : keys) {
    INFO("key `" << k << "`");
    CHECK_THAT(readme, Contains("`" + k + "`") || Contains("`" + k + ":") || Contains("`box." + k + "`"));
  }
}

TEST_CASE("paper-case1-literal moves the path because paper-case1's path crosses a singularity of that robot", "[io]") {
  // The claims in the header of problems/paper-case1-literal.yaml, checked.
  const Problem lit = load_problem(data_path("problems/paper-case1-literal.yaml"));
  const DeltaModel model(lit.robot);
  const Trajectory traj(model, lit.trajectory, lit.period());
  CHECK(traj.max_condition_seen() == Approx(19.5).margin(0.5));  // "max cond J = 19.5"
  CHECK(traj.max_condition_seen() <= lit.trajectory.max_condition);
  // The shifted path is paper-case1's path 20 mm lower: same start offset, same shape.
  const Problem p1 = load_problem(data_path(kProblem));
  REQUIRE(lit.trajectory.segments.size() == p1.trajectory.segments.size());
  CHECK_MATRIX_NEAR(lit.trajectory.start, p1.trajectory.start + Vec3(0, 0, -0.02), 1e-15);
  for (std::size_t i = 0; i < p1.trajectory.segments.size(); ++i) {
    CHECK_MATRIX_NEAR(lit.trajectory.segments[i].to, p1.trajectory.segments[i].to + Vec3(0, 0, -0.02), 1e-15);
    CHECK(lit.trajectory.segments[i].height == p1.trajectory.segments[i].height);
  }
  // The literal robot on the unshifted path fails however large max_condition is.
  std::string text = read_text(data_path(kProblem));
  text = replace_once(text, "  upper_arm_length: 0.205", "  upper_arm_length: 0.380");
  text = replace_once(text, "  forearm_length: 0.380", "  forearm_length: 0.205");
  text = replace_once(text, "  max_condition: 10", "  max_condition: 1e9");
  TempDir dir;
  const std::string path = dir.write("literal-unshifted.yaml", text);
  const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
  INFO("message: " << msg);
  CHECK_THAT(msg, StartsWith(path + ": trajectory.segments[") && Contains("parallel singularity"));
}

// ---- Feedforward keys of gains files (sim/feedforward.hpp) and the model a bounds file from `fit --out` carries ----

#include <deltatune/fit/fit.hpp>
#include <deltatune/sim/experiment.hpp>

#include <nlohmann/json.hpp>

namespace {

const std::string kFfGains = "configs/robust-ff-example.yaml";

// A bounds file as `fit --out` writes it, with the given lumped parameters and friction (fit_bounds_file).
std::string fit_like_bounds(const FeedforwardModel& m, double coulomb_velocity) {
  FitSummary s;
  s.log_path = "run/trace.csv";
  s.options.coulomb_velocity = coulomb_velocity;
  const double values[kFitParams] = {m.I_b,          m.m_nt,         m.k_b,          m.viscous[0], m.viscous[1],
                                     m.viscous[2],   m.coulomb[0],   m.coulomb[1],   m.coulomb[2]};
  for (int i = 0; i < kFitParams; ++i) {
    FitParameter p;
    p.name = kFitParamNames[i];
    p.unit = kFitParamUnits[i];
    p.value = values[i];
    p.status = FitParameter::Status::identified;
    s.parameters.push_back(p);
  }
  s.mu = {0.01, "test"};
  s.K_c = {0.002, "test"};
  s.V_m = {8.0, "test"};
  return bounds_to_yaml(fit_bounds_file(s, "problems/paper-case1.yaml"));
}

}  // namespace

TEST_CASE("Gains files: feedforward and feedforward_model load, default to none and nominal, and resolve the model "
          "file relative to the gains file", "[io][feedforward]") {
  const GainsFile plain = load_gains(data_path(kGains), 12.0);
  CHECK(plain.feedforward.kind == FeedforwardKind::none);
  CHECK_FALSE(plain.feedforward.model);
  CHECK(plain.feedforward.source == "nominal");
  const GainsFile ex = load_gains(data_path(kFfGains), 12.0);
  CHECK(ex.feedforward.kind == FeedforwardKind::inverse_dynamics);
  CHECK_FALSE(ex.feedforward.model);
  CHECK(ex.feedforward.describe() == "inverse_dynamics from the nominal model");

  const DeltaModel nominal(load_problem(data_path(kProblem)).robot);
  FeedforwardModel fm = FeedforwardModel::of(nominal);
  fm.m_nt += 0.030;
  fm.viscous = Vec3(0.01, 0.02, 0.03);
  fm.coulomb = Vec3(0.05, 0.04, 0.03);
  fm.coulomb_velocity = 0.07;
  TempDir dir;
  std::filesystem::create_directories(dir.file("fit"));
  dir.write("fit/bounds.yaml", fit_like_bounds(fm, 0.07));
  const std::string text =
      replace_once(read_text(data_path(kFfGains)), "feedforward_model: nominal", "feedforward_model: fit/bounds.yaml");
  const std::string path = dir.write("gains.yaml", text);
  const GainsFile g = load_gains(path, 12.0);
  REQUIRE(g.feedforward.model);
  CHECK(g.feedforward.source == dir.file("fit/bounds.yaml"));
  // fit writes 10 significant digits.
  CHECK(g.feedforward.model->I_b == Approx(fm.I_b).epsilon(1e-9));
  CHECK(g.feedforward.model->m_nt == Approx(fm.m_nt).epsilon(1e-9));
  CHECK(g.feedforward.model->k_b == Approx(fm.k_b).epsilon(1e-9));
  for (int i = 0; i < 3; ++i) {
    CHECK(g.feedforward.model->viscous[i] == Approx(fm.viscous[i]).epsilon(1e-9));
    CHECK(g.feedforward.model->coulomb[i] == Approx(fm.coulomb[i]).epsilon(1e-9));
  }
  CHECK(g.feedforward.model->coulomb_velocity == Approx(0.07).epsilon(1e-9));
  CHECK_THAT(g.feedforward.describe(), StartsWith("inverse_dynamics from " + dir.file("fit/bounds.yaml") + " (I_b = "));

  // gains_to_yaml writes both keys, the model path relative to the file written, and load_gains reads it back.
  std::filesystem::create_directories(dir.file("out"));
  const std::string out = dir.file("out/tuned.yaml");
  write_file_atomic(out, gains_to_yaml(g.si, g.controller, g.note, g.feedforward, out));
  CHECK_THAT(read_text(out),
             Contains("feedforward: inverse_dynamics") && Contains("feedforward_model: \"../fit/bounds.yaml\""));
  const GainsFile back = load_gains(out, 12.0);
  CHECK(back.feedforward.kind == FeedforwardKind::inverse_dynamics);
  REQUIRE(back.feedforward.model);
  CHECK(back.feedforward.model->m_nt == g.feedforward.model->m_nt);
  CHECK(back.feedforward.source == dir.file("fit/bounds.yaml"));
  // Without feedforward the text is what it was (no feedforward keys).
  CHECK_THAT(gains_to_yaml(plain.si, plain.controller, plain.note), !Contains("feedforward"));
}

TEST_CASE("A bounds file built from the nominal parameters feeds forward the nominal torque to rounding",
          "[io][feedforward]") {
  const ProblemSetup s(load_problem(data_path(kProblem)));
  const FeedforwardModel nom = FeedforwardModel::of(s.model);
  TempDir dir;
  const std::string bpath = dir.write("nominal-bounds.yaml", fit_like_bounds(nom, 0.05));
  const FeedforwardModel loaded = load_feedforward_model(bpath);
  CHECK_FALSE(loaded.has_friction());
  int checked = 0;
  double worst = 0;
  for (std::size_t k = 0; k < s.trajectory.size(); k += 7) {
    const TrajectorySample& r = s.trajectory[k];
    DynamicsTerms t;
    REQUIRE(dynamics_terms(s.model, r.q, r.qdot, t) == KinStatus::ok);
    DeltaData dd;
    REQUIRE(compute_dynamics(s.model, dd, r.q, r.qdot) == KinStatus::ok);
    const Vec3 exact = inverse_dynamics(dd, r.qdot, r.qddot);  // M qddot + C qdot + G of the nominal model
    const Vec3 a = feedforward_torque(FeedforwardKind::inverse_dynamics, loaded, s.model.gravity(), t, r.qdot, r.qddot);
    const Vec3 b = feedforward_torque(FeedforwardKind::inverse_dynamics, nom, s.model.gravity(), t, r.qdot, r.qddot);
    CHECK((b - exact).norm() <= 1e-12 * (1.0 + exact.norm()));
    worst = std::max(worst, (a - exact).norm() / (1e-3 + exact.norm()));
    const Vec3 gr = feedforward_torque(FeedforwardKind::gravity, loaded, s.model.gravity(), t, r.qdot, r.qddot);
    CHECK((gr - dd.G).norm() <= 1e-9 * (1.0 + dd.G.norm()));
    ++checked;
  }
  INFO("worst relative difference " << worst);
  CHECK(worst < 1e-9);  // 10 significant digits in the file
  CHECK(checked > 50);
  // And the simulation with it equals the nominal feedforward to rounding.
  SimOptions a = s.problem.sim, b = s.problem.sim;
  a.feedforward.kind = b.feedforward.kind = FeedforwardKind::inverse_dynamics;
  b.feedforward.model = loaded;
  Gains g;
  g.K_p0 = g.K_pmin = g.K_pmax = 139;
  g.K_d0 = g.K_dmin = g.K_dmax = 1.5;
  const double ra = simulate(s.model, s.trajectory, ControllerType::pd, g, s.problem.scenarios.front(), a).metrics.rmse;
  const double rb = simulate(s.model, s.trajectory, ControllerType::pd, g, s.problem.scenarios.front(), b).metrics.rmse;
  CHECK(rb == Approx(ra).epsilon(1e-4));
}

TEST_CASE("Bad feedforward keys give one InputError line naming the file, the line and the key, and the CLI exits 2",
          "[io][feedforward]") {
  const std::string text = read_text(data_path(kFfGains));
  TempDir dir;
  // A bounds file without model parameters (as `bounds --out` writes), and ones with a wrong unit or value.
  dir.write("no-model.yaml",
            "kind: deltatune-bounds\nbounds:\n  mu: {value: 0.01, unit: \"N m s/rad\", source: given}\n");
  const DeltaModel nominal(load_problem(data_path(kProblem)).robot);
  const std::string good = fit_like_bounds(FeedforwardModel::of(nominal), 0.05);
  dir.write("bad-unit.yaml", replace_once(good, "unit: kg m^2, nominal", "unit: g cm^2, nominal"));
  FeedforwardModel neg = FeedforwardModel::of(nominal);
  neg.m_nt = -0.1;
  dir.write("negative.yaml", fit_like_bounds(neg, 0.05));
  struct Case {
    const char* what;
    std::string from, to;
    std::string key;           // the gains file's key the message names
    std::string also;          // and something from the bounds file, when it is about that file
  };
  const std::vector<Case> cases = {
      {"unknown kind", "feedforward: inverse_dynamics", "feedforward: inverse", "feedforward",
       "none, gravity or inverse_dynamics"},
      {"misspelt key", "feedforward: inverse_dynamics", "feed_forward: inverse_dynamics", "feed_forward",
       "unknown key"},
      {"missing model file", "feedforward_model: nominal", "feedforward_model: nowhere.yaml", "feedforward_model",
       "nowhere.yaml"},
      {"model without parameters", "feedforward_model: nominal", "feedforward_model: no-model.yaml",
       "feedforward_model", "provenance.identification.parameters"},
      {"model with a wrong unit", "feedforward_model: nominal", "feedforward_model: bad-unit.yaml", "feedforward_model",
       "provenance.identification.parameters.I_b.unit"},
      {"model with a negative mass", "feedforward_model: nominal", "feedforward_model: negative.yaml",
       "feedforward_model", "provenance.identification.parameters.m_nt.value"},
      {"model not a string", "feedforward_model: nominal", "feedforward_model: [a, b]", "feedforward_model", ""},
  };
  for (const auto& c : cases) {
    SECTION(c.what) {
      const std::string broken = replace_once(text, c.from, c.to);
      const std::string path = dir.write("gains.yaml", broken);
      const std::string msg = input_error([&] { load_gains(path, 12.0); });
      INFO("message: " << msg);
      REQUIRE_FALSE(msg.empty());
      CHECK(msg.find('\n') == std::string::npos);
      CHECK_THAT(msg, StartsWith(path + ":" + std::to_string(line_of(text, c.from)) + ": " + c.key + ":"));
      if (!c.also.empty()) CHECK_THAT(msg, Contains(c.also));
      // The CLI: exit 2, the same one line on stderr.
      const CliResult r = run_cli({"simulate", data_path(kProblem), "--gains", path, "--controller", "pd"});
      INFO(r.describe());
      CHECK(r.exit_code == 2);
      CHECK_THAT(r.err, Contains(c.key + ":"));
    }
  }
}

TEST_CASE("problems/README.md and configs/README.md document the feedforward keys", "[io][feedforward]") {
  const std::string readme = read_text(data_path("problems/README.md"));
  for (const char* k : {"`feedforward`", "`feedforward_model`", "`none`", "`gravity`", "`inverse_dynamics`"}) {
    INFO(k);
    CHECK_THAT(readme, Contains(k));
  }
  CHECK_THAT(read_text(data_path("configs/README.md")), Contains("`robust-ff-example.yaml`"));
}

TEST_CASE("simulate prints and stores which model fed forward", "[io][feedforward][cli]") {
  TempDir dir;
  const CliResult r = run_cli({"simulate", data_path(kProblem), "--gains", data_path(kFfGains), "--controller", "pd",
                               "--out", dir.file("run")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Contains("Feedforward: inverse_dynamics from the nominal model, midpoint timing"));
  const std::string summary = read_text(dir.file("run/summary.json"));
  CHECK_THAT(summary, Contains("\"feedforward\"") && Contains("\"inverse_dynamics\"") && Contains("\"nominal\""));
  CHECK_THAT(read_text(dir.file("run/trace.csv")), Contains(",tauff1,tauff2,tauff3\n"));
  const CliResult plain = run_cli({"simulate", data_path(kProblem), "--gains", data_path(kGains)});
  REQUIRE(plain.exit_code == 0);
  CHECK_THAT(plain.out, Contains("Feedforward: none (feedback (10) only)"));
}

TEST_CASE("certify states what the theorem covers with feedforward on (a note, the verdict and a JSON field)",
          "[io][feedforward][cli]") {
  const CliResult r =
      run_cli({"certify", data_path(kProblem), "--gains", data_path(kFfGains), "--controller", "pd", "--json"});
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));  // 1: not certified (a PD has no H for (15))
  const nlohmann::json j = nlohmann::json::parse(r.out);
  REQUIRE(j.contains("feedforward"));
  CHECK(j["feedforward"]["kind"] == "inverse_dynamics");
  CHECK(j["feedforward"]["model"] == "nominal");
  CHECK_THAT(j["feedforward"]["theorem_scope"].get<std::string>(), Contains("not covered"));
  const std::string statement = j["feedforward"]["statement"].get<std::string>();
  CHECK_THAT(statement, Contains("||d(t) - tau_ff(t)||") && Contains("margins"));
  bool in_notes = false;
  for (const auto& n : j["notes"]) in_notes = in_notes || n.get<std::string>() == statement;
  CHECK(in_notes);
  CHECK_THAT(j["verdict_text"].get<std::string>(), Contains("feedforward is on"));
  // Without feedforward: no statement, the verdict as before.
  const CliResult p = run_cli({"certify", data_path(kProblem), "--gains", data_path(kGains), "--json"});
  const nlohmann::json jp = nlohmann::json::parse(p.out);
  CHECK(jp["feedforward"]["kind"] == "none");
  CHECK(jp["feedforward"]["statement"].is_null());
  CHECK_THAT(jp["verdict_text"].get<std::string>(), !Contains("feedforward"));
}

namespace {
// 1-based number of the line a text would give to one more line appended after it.
int next_line(const std::string& text) {
  return static_cast<int>(std::count(text.begin(), text.end(), '\n')) + (text.empty() || text.back() == '\n' ? 1 : 2);
}
// The four YAML inputs, each read by its own loader (gains at the paper robot's gear ratio).
struct YamlInput {
  const char* name;
  std::string text;
  std::function<void(const std::string&)> load;
};
std::vector<YamlInput> yaml_inputs() {
  const std::string bounds = "kind: deltatune-bounds\nbounds:\n  l_d: {value: 1.5, unit: N m}\n";
  return {{"problem", read_text(data_path(kProblem)), [](const std::string& p) { (void)load_problem(p); }},
          {"gains", read_text(data_path(kGains)), [](const std::string& p) { (void)load_gains(p, 12.0); }},
          {"config",
           replace_once(read_text(data_path("configs/tune-default.yaml")), "start: paper-npdsmc.yaml",
                        "start: " + data_path(kGains)),
           [](const std::string& p) { (void)load_tune_config(p, 12.0); }},
          {"bounds", bounds, [](const std::string& p) { (void)load_bounds(p); }}};
}
// The first top-level "key: value" line of a YAML text and its 1-based line number.
std::pair<std::string, int> first_top_level_line(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  for (int n = 1; std::getline(in, line); ++n)
    if (!line.empty() && std::isalpha(static_cast<unsigned char>(line[0])) && line.find(':') != std::string::npos)
      return {line, n};
  return {"", 0};
}
}  // namespace

TEST_CASE("A duplicate key is an error at its second line naming the key and the line of the first", "[io]") {
  TempDir dir;
  for (const auto& in : yaml_inputs()) {
    INFO(in.name);
    REQUIRE(input_error([&] { in.load(dir.write(std::string(in.name) + "-ok.yaml", in.text)); }).empty());
    const auto [line, n] = first_top_level_line(in.text);
    REQUIRE(n > 0);
    const std::string key = line.substr(0, line.find(':'));
    const std::string path = dir.write(std::string(in.name) + "-dup.yaml", in.text + line + "\n");
    CHECK(input_error([&] { in.load(path); }) ==
          fmt::format("{}:{}: {}: duplicate key (first given at line {})", path, next_line(in.text), key, n));
  }
}

TEST_CASE("A duplicate nested key names its dotted path", "[io]") {
  TempDir dir;
  const std::string text = read_text(data_path(kGains));
  const std::size_t at = text.find("  H:");
  REQUIRE(at != std::string::npos);
  const std::string h_line = text.substr(at, text.find('\n', at) - at + 1);
  const int first = static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n')) + 1;
  // The H line once more right after itself: line first + 1.
  const std::string path = dir.write("dup.yaml", replace_once(text, h_line, h_line + h_line));
  CHECK(input_error([&] { (void)load_gains(path, 12.0); }) ==
        fmt::format("{}:{}: gains.H: duplicate key (first given at line {})", path, first + 1, first));
}

TEST_CASE("A second YAML document is an error at its '---' line", "[io]") {
  TempDir dir;
  for (const auto& in : yaml_inputs()) {
    INFO(in.name);
    for (const std::string second : {"---\n", "---\nname: again\n", "--- {a: 1}\n"}) {
      INFO(second);
      const std::string path = dir.write(std::string(in.name) + "-two.yaml", in.text + second);
      CHECK(input_error([&] { in.load(path); }) ==
            fmt::format("{}:{}: a second YAML document ('---'): expected one document per file", path,
                        next_line(in.text)));
    }
  }
}

TEST_CASE("A folder given as an input file is named as a folder", "[io]") {
  TempDir dir;
  for (const auto& in : yaml_inputs()) {
    INFO(in.name);
    CHECK(input_error([&] { in.load(dir.path()); }) == dir.path() + ": is a folder, expected a YAML file");
  }
}

TEST_CASE("A bounds file value outside the physical range names the key and the range", "[io][bounds]") {
  TempDir dir;
  for (const std::string bad : {"beta_1: {value: 0", "V_m: {value: 2.0e6", "K_G: {value: 1.0e308"}) {
    const std::string name = bad.substr(0, bad.find(':'));
    const std::string unit = bound_unit(name);
    const std::string path =
        dir.write("b.yaml", "kind: deltatune-bounds\nbounds:\n  " + bad + ", unit: " + unit + "}\n");
    const std::string err = input_error([&] { (void)load_bounds(path); });
    INFO(err);
    CHECK_THAT(err, StartsWith(path + ":3: bounds." + name + ".value: expected a bound "));
    CHECK_THAT(err, Contains("<= 1e+06 " + unit + " (SI, joint side), got " + bad.substr(bad.find("value: ") + 7)));
  }
  // The edges are accepted.
  const std::string ok = dir.write("ok.yaml", "kind: deltatune-bounds\nbounds:\n  V_m: {value: 1.0e6, unit: rad/s}\n"
                                              "  K_c: {value: 0, unit: kg m^2/rad}\n");
  CHECK(input_error([&] { (void)load_bounds(ok); }).empty());
}

TEST_CASE("A tune config budget above 10^6 evaluations is refused naming the key and the range", "[io][tune]") {
  TempDir dir;
  const std::string text = replace_once(read_text(data_path("configs/tune-default.yaml")), "start: paper-npdsmc.yaml",
                                        "start: " + data_path(kGains));
  REQUIRE(text.find("  budget:") != std::string::npos);
  const std::string line =
      text.substr(text.find("  budget:"), text.find('\n', text.find("  budget:")) - text.find("  budget:"));
  const int n =
      static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(text.find("  budget:")), '\n')) + 1;
  for (const std::string v : {"1000001", "100000000"}) {
    const std::string path = dir.write("c.yaml", replace_once(text, line, "  budget: " + v));
    CHECK(input_error([&] { (void)load_tune_config(path, 12.0); }) ==
          fmt::format("{}:{}: algorithm.budget: expected an integer in 1..1000000, got {}", path, n, v));
  }
  const std::string path = dir.write("c.yaml", replace_once(text, line, "  budget: 1000000"));
  CHECK(input_error([&] { (void)load_tune_config(path, 12.0); }).empty());
}

TEST_CASE("A text yaml-cpp cannot start a document on is malformed YAML, not a hang", "[io]") {
  // yaml-cpp 0.7's LoadAll never returns on these (found by fuzz_gains; fuzz/regressions/*/lone-comma.yaml).
  TempDir dir;
  for (const auto& in : yaml_inputs()) {
    INFO(in.name);
    for (const std::string text : {",", ", 7x the peak.", "# a comment\n, x\n"}) {
      const std::string path = dir.write("comma.yaml", text);
      const int line = text[0] == '#' ? 2 : 1;
      CHECK(input_error([&] { in.load(path); }) ==
            fmt::format("{}:{}: malformed YAML: unexpected text where a document should start", path, line));
    }
  }
}

TEST_CASE("An alias chain that would expand past 2^20 nodes is refused, not walked", "[io]") {
  // Seven levels of ten aliases each: 10^7 nodes once expanded, from a file of a few hundred bytes.
  std::string text = "l0: &l0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n";
  for (int k = 1; k <= 7; ++k) {
    std::string list;
    for (int i = 0; i < 10; ++i) list += fmt::format("{}*l{}", i ? ", " : "", k - 1);
    text += fmt::format("l{}: &l{} [{}]\n", k, k, list);
  }
  TempDir dir;
  const std::string path = dir.write("bomb.yaml", text);
  CHECK(input_error([&] { (void)load_problem(path); }) ==
        path + ": more than 1048576 YAML nodes (aliases counted at each use): expected a deltatune file");
}

TEST_CASE("A write the system refuses is an OutputError with its reason, a path that leads nowhere stays an InputError",
          "[io]") {
  TempDir dir;
  // sysfs takes no new files, even from root (EACCES): a folder that looks writable but refuses the file.
  const std::string refused = "/sys/deltatune-test-output.yaml";
  std::string msg = output_error([&] { write_files_atomic({{dir.file("a.txt"), "one\n"}, {refused, "x"}}); });
  CHECK(msg == refused + ": cannot write: Permission denied");
  CHECK(dir.entries().empty());  // the first file of the output is not left behind either
  std::error_code ec;
  CHECK(!std::filesystem::exists(refused, ec));
  msg = output_error([&] { write_file_atomic("/dev/full", std::string(1 << 20, 'x')); });
  CHECK(msg == "/dev/full: cannot write: No space left on device");
  // A missing folder is the path's fault: InputError, as before.
  CHECK_THAT(input_error([&] { write_file_atomic(dir.file("no/such/folder/x.txt"), "x"); }),
             StartsWith(dir.file("no/such/folder/x.txt") + ": cannot write: No such file or directory"));
}

TEST_CASE("Robot constants above their physical limits are refused at their line, naming the limit", "[io]") {
  TempDir dir;
  const std::string text = read_text(data_path(kProblem));
  struct Case {
    std::string from, to, key, limit;  // the key's line is where `key`'s last part is written in the broken text
  };
  const std::vector<Case> cases = {
      {"  gear_ratio: 12 ", "  gear_ratio: 1e308 ", "robot.gear_ratio", "above the limit of 10000"},
      {"  plate_mass: 0.042 ", "  plate_mass: 1e300 ", "robot.plate_mass", "above the limit of 10000 kg"},
      {"  forearm_length: 0.380 ", "  forearm_length: 1e200 ", "robot.forearm_length", "above the limit of 100 m"},
      {"  motor_inertia: 1.7e-6 ", "  motor_inertia: 1e30 ", "robot.motor_inertia", "above the limit of 10000 kg m^2"},
      {"  gravity: 9.81 ", "  gravity: 1e9 ", "robot.gravity", "above the limit of 1000 m/s^2"},
      {"  torque_limit: 3.4 ", "  torque_limit: 3.4\n  plate_mass_scale: 1e300\n  #", "plant.plate_mass_scale",
       "above the limit of 1000"},
  };
  for (const Case& c : cases) {
    const std::string broken = replace_once(text, c.from, c.to);
    const std::size_t at = broken.find("  " + c.key.substr(c.key.find('.') + 1) + ": 1e");
    REQUIRE(at != std::string::npos);
    const int line = 1 + static_cast<int>(std::count(broken.begin(), broken.begin() + static_cast<long>(at), '\n'));
    const std::string path = dir.write("big.yaml", broken);
    const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
    INFO(c.to);
    CHECK_THAT(msg, StartsWith(fmt::format("{}:{}: {}: ", path, line, c.key)) && Contains(c.limit));
  }
  // Every shipped problem is far inside the limits.
  for (const char* f :
       {"problems/paper-case1.yaml", "problems/paper-case2.yaml", "problems/pick-place-cycle.yaml",
        "problems/pick-place-csv.yaml", "problems/fit-excitation.yaml", "problems/paper-case1-monte-carlo.yaml"})
    CHECK_NOTHROW(load_problem(data_path(f)));
}

TEST_CASE("A tab in a YAML file's indentation is named at its line", "[io]") {
  TempDir dir;
  const std::string text = read_text(data_path(kProblem));
  const std::string broken = replace_once(text, "\n  plate_mass: 0.042", "\n\tplate_mass: 0.042");
  const std::size_t at = broken.find("\tplate_mass");
  const int line = 1 + static_cast<int>(std::count(broken.begin(), broken.begin() + static_cast<long>(at), '\n'));
  const std::string path = dir.write("tab.yaml", broken);
  CHECK(input_error([&] { load_problem(path); }) ==
        fmt::format("{}:{}: a tab in the indentation; YAML indents with spaces", path, line));
  // After spaces too; a tab inside a value or a comment is not indentation.
  const std::string after = replace_once(text, "\n  plate_mass: 0.042", "\n  \tplate_mass: 0.042");
  CHECK_THAT(input_error([&] { load_problem(dir.write("tab2.yaml", after)); }),
             Contains(fmt::format(":{}: a tab in the indentation", line)));
  const std::string inside = replace_once(text, "plate_mass: 0.042 ", "plate_mass:\t0.042\t");
  CHECK_NOTHROW(load_problem(dir.write("ok.yaml", inside)));
}

TEST_CASE("robot.from naming a device or pipe says what it is, not that there is no file", "[io]") {
  TempDir dir;
  const std::string text = read_text(data_path(kProblem));
  const std::size_t a = text.find("\nrobot:\n"), b = text.find("\ncontrol:\n");
  REQUIRE((a != std::string::npos && b != std::string::npos));
  // A pipe as `/dev/stdin` is when the problem comes through `|`, and a character device as /dev/null (or a terminal).
  const std::string fifo = dir.file("pipe");
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  for (const auto& [dev, kind] :
       {std::pair<std::string, std::string>{"/dev/null", "a character device"}, {fifo, "a pipe (FIFO)"}}) {
    const std::string path =
        dir.write("dev.yaml", text.substr(0, a) + fmt::format("\nrobot: {{from: {}}}\n", dev) + text.substr(b));
    const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
    INFO(dev);
    CHECK_THAT(msg,
               Contains(fmt::format("robot.from: {} is {}, not a regular file: expected a problem file", dev, kind)) &&
                   !Contains("no file"));
  }
}

TEST_CASE("A jump in a file trajectory's samples is named at its file line, with no advice about a_max or v_max",
          "[io]") {
  TempDir dir;
  std::string problem = read_text(data_path("problems/pick-place-csv.yaml"));
  problem = replace_once(problem, "robot: {from: paper-case1.yaml}",
                         "robot: {from: " + data_path("problems/paper-case1.yaml") + "}");
  const std::string csv = read_text(data_path("problems/pick-place-cycle-planner.csv"));
  // Line 100 of the file (a sample in mid-motion) moved by 5 mm in x: the spline through it needs a torque spike there.
  std::vector<std::string> lines;
  std::istringstream in(csv);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  REQUIRE(lines.size() > 120);
  const int jump_line = 100;
  std::string& row = lines[jump_line - 1];
  const std::size_t c1 = row.find(','), c2 = row.find(',', c1 + 1);
  row =
      row.substr(0, c1 + 1) + fmt::format("{:.3f}", std::stod(row.substr(c1 + 1, c2 - c1 - 1)) + 5.0) + row.substr(c2);
  std::string jumped;
  for (const auto& l : lines) jumped += l + "\n";
  dir.write("pick-place-cycle-planner.csv", jumped);
  const std::string path = dir.write("p.yaml", problem);
  const std::string msg = input_error([&] { ProblemSetup{load_problem(path)}; });
  INFO(msg);
  const std::string tag = "pick-place-cycle-planner.csv line ";
  const std::size_t at = msg.find(tag);
  REQUIRE(at != std::string::npos);
  const int named = std::stoi(msg.substr(at + tag.size()));
  CHECK(std::abs(named - jump_line) <= 1);  // the sample needing the most torque is at the jump
  CHECK_THAT(msg, Contains("above plant.torque_limit 3.4 N m") && Contains("smooth or slow them there") &&
                      !Contains("a_max") && !Contains("v_max"));
  // The unmodified file loads: the spike is the jump's.
  dir.write("pick-place-cycle-planner.csv", csv);
  CHECK_NOTHROW(ProblemSetup{load_problem(path)});
}
