// `deltatune export`: the three formats carry the gains file's SI gains to the last digit (read back with
// nlohmann/json, yaml-cpp and strtod), the loop and the verdicts with --problem, and bad options exit 2 in one line.
#include <deltatune/io/problem_io.hpp>

#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>

#include "test_helpers.hpp"

#include <cstdlib>
#include <regex>
#include <sstream>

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
  const nlohmann::json j =
      nlohmann::json::parse(export_to(dir, "json", {"--problem", data_path("problems/paper-case1.yaml")}));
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

TEST_CASE("export --problem writes certify's verdict: not certified without an l_d, said on stderr", "[cli]") {
  const std::string pb = data_path("problems/paper-case1.yaml");
  // The paper's set records no l_d: (15) is not checked, so neither command certifies it.
  const CliResult e = run_cli({"export", data_path("configs/paper-npdsmc.yaml"), "--format", "ros2", "--problem", pb});
  const CliResult c = run_cli({"certify", pb, "--gains", data_path("configs/paper-npdsmc.yaml")});
  INFO(e.describe() << "\n" << c.describe());
  REQUIRE(e.exit_code == 0);
  CHECK(c.exit_code == 1);
  CHECK(e.out.find("    certified: false\n") != std::string::npos);
  CHECK(e.out.find("NOT CHECKED: l_d unknown") != std::string::npos);
  // The verdict on stderr: a header, one line per part and the overall line, as certify prints them, then the
  // advice certify prints for a set that is not certified (the paper's set misses the margins), line for line.
  REQUIRE(e.err_lines() > 6);
  std::istringstream err_lines(e.err);
  int n = 0;
  for (std::string line; std::getline(err_lines, line); ++n)
    if (n >= 6) {
      INFO(line);
      CHECK(c.out.find(line + "\n") != std::string::npos);
    }
  CHECK(e.err.find("advice: scale (13) by") != std::string::npos);
  CHECK(e.err.find("(not certified)") != std::string::npos);
  CHECK(e.err.find("theorem     not checked  l_d is unknown") != std::string::npos);
  CHECK(e.err.find("(15) not checkable without l_d") != std::string::npos);
  CHECK(e.err.find("simulation  not checked") != std::string::npos);
  CHECK(e.err.find("(checked by --simulate)") != std::string::npos);
  CHECK(c.out.find("l_d source: unknown") != std::string::npos);
  for (const char* part : {"theorem     not checked", "simulation  not checked", "VERDICT: NOT CERTIFIED"}) {
    INFO(part);
    CHECK(c.out.find(part) != std::string::npos);   // certify's console has the same lines
    CHECK(e.out.find(std::string("# verdict: ") + part) != std::string::npos);  // and export's comments
  }
  // --require-certified: the same file, exit 1.
  const CliResult rq = run_cli({"export", data_path("configs/paper-npdsmc.yaml"), "--format", "ros2", "--problem", pb,
                                "--require-certified"});
  CHECK(rq.exit_code == 1);
  CHECK(rq.out == e.out);
  // The tuned set records its l_d: both certify it, and export says so on stderr.
  const CliResult t = run_cli({"export", data_path(kTuned), "--format", "ros2", "--problem", pb,
                               "--require-certified"});
  INFO(t.describe());
  REQUIRE(t.exit_code == 0);
  CHECK(t.out.find("    certified: true\n") != std::string::npos);
  CHECK(t.out.find("with l_d 0.4157 N m (recorded)") != std::string::npos);
  CHECK(t.err.find("(certified)") != std::string::npos);
  CHECK(t.err.find("theorem     holds") != std::string::npos);
  CHECK(t.err.find("by construction") != std::string::npos);  // the recorded l_d was simulated by tune
  // Without --problem there is no verdict to require.
  const CliResult np = run_cli({"export", data_path(kTuned), "--format", "ros2", "--require-certified"});
  CHECK(np.exit_code == 2);
  CHECK(np.err_lines() == 1);
}
