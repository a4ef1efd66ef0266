// `deltatune export`: the three formats carry the gains file's SI gains to the last digit (read back with
// nlohmann/json, yaml-cpp and strtod), the loop and the verdicts with --problem, and bad options exit 2 in one line.
#include <deltatune/io/problem_io.hpp>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "test_helpers.hpp"

#include <cstdlib>
#include <regex>

using namespace deltatune;
using namespace deltatune::test;

namespace {
const char* const kTuned = "configs/tuned-paper-case1.yaml";

Gains tuned_si() { return load_gains(data_path(kTuned), 12.0).si; }

std::string export_to(const TempDir& dir, const std::string& format, std::vector<std::string> extra = {}) {
  const std::string out = dir.file("gains." + format);
  std::vector<std::string> args{"export", data_path(kTuned), "--format", format, "--out", out};
  args.insert(args.end(), extra.begin(), extra.end());
  const CliResult r = run_cli(args);
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  return read_text(out);
}
}  // namespace

TEST_CASE("export --format json reads back to the same SI gains, to the last digit", "[cli]") {
  TempDir dir;
  const nlohmann::json j = nlohmann::json::parse(export_to(dir, "json"));
  const Gains g = tuned_si();
  for (int i = 0; i < 12; ++i) CHECK(j["gains"][kGainNames[i]].get<double>() == gain_value(g, i));
  CHECK(j["boundary_layer"].get<double>() == g.phi);
  CHECK(j["controller"] == "npdsmc");
  CHECK(j["switching"] == "sat");
  CHECK(j["provenance"]["seed"] == "1");  // from the gains file's note
}

TEST_CASE("export --format ros2 is ros2_control parameters with the same SI gains", "[cli]") {
  TempDir dir;
  const YAML::Node y = YAML::Load(export_to(dir, "ros2", {"--controller-name", "delta_npdsmc"}));
  const YAML::Node p = y["delta_npdsmc"]["ros__parameters"];
  REQUIRE(p.IsMap());
  const Gains g = tuned_si();
  for (int i = 0; i < 12; ++i) CHECK(p["gains"][kGainNames[i]].as<double>() == gain_value(g, i));
  CHECK(p["boundary_layer"].as<double>() == g.phi);
  CHECK(p["controller"].as<std::string>() == "npdsmc");
}

TEST_CASE("export --format header gives constexpr SI values that parse back exactly", "[cli]") {
  TempDir dir;
  const std::string h = export_to(dir, "header", {"--controller-name", "delta_gains"});
  CHECK(h.find("namespace delta_gains {") != std::string::npos);
  const Gains g = tuned_si();
  for (int i = 0; i < 12; ++i) {
    std::smatch m;
    const std::string name = kGainNames[i];
    REQUIRE(std::regex_search(h, m, std::regex("inline constexpr double " + name + " = ([-+0-9.eE]+);")));
    CHECK(std::strtod(m[1].str().c_str(), nullptr) == gain_value(g, i));
  }
}

TEST_CASE("export --problem adds the loop, the certificate's verdict and the margins", "[cli]") {
  TempDir dir;
  const nlohmann::json j = nlohmann::json::parse(export_to(dir, "json", {"--problem", data_path("problems/paper-case1.yaml")}));
  CHECK(j["loop"]["period_s"].get<double>() == 0.001);
  CHECK(j["loop"]["delay_steps"].get<int>() == 1);
  CHECK(j["loop"]["torque_limit_Nm"].get<double>() == 3.4);
  // The shipped tuned gains are certified on their problem (certify exits 0 on them): so is their export.
  CHECK(j["provenance"]["certificate"]["holds"].get<bool>());
  CHECK(j["provenance"]["margins"]["holds"].get<bool>());
  CHECK(j["provenance"]["margins"]["worst_pm_deg"].get<double>() >= 45.0 - 0.05);
  CHECK(j["provenance"]["problem"] == "paper-case1");
}

TEST_CASE("export refuses a bad format, name or l_d in one line with exit code 2", "[cli]") {
  const std::string g = data_path(kTuned);
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"export", g, "--format", "xml"},
           {"export", g, "--format", "ros2", "--controller-name", "9lives"},
           {"export", g, "--format", "json", "--ld", "0.3"},
           {"export", data_path("configs/no-such-file.yaml"), "--format", "json"}}) {
    const CliResult r = run_cli(args);
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK(r.out.empty());
  }
}
