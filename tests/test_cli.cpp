// The built `deltatune` executable: bad input gives exit code 2, exactly one line on stderr
// naming the file and key (or option), nothing on stdout and no output files; the happy paths write and print
// what the README documents.

#include <deltatune/io/problem_io.hpp>
#include <deltatune/robot/delta_model.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "test_helpers.hpp"

using namespace deltatune;
using namespace deltatune::test;
using Catch::Matchers::Contains;
using json = nlohmann::json;

namespace {

const std::string kProblem = "problems/paper-case1.yaml";
const std::string kGains = "configs/paper-npdsmc.yaml";

/// Sets an environment variable for the scope (the children run_cli starts inherit it), then puts it back.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_) ::setenv(name_, old_->c_str(), 1);
    else ::unsetenv(name_);
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};


// Checks the bad-input contract on one failed run: exit code 2, one line on stderr containing every needle,
// nothing on stdout.
void check_bad_input(const CliResult& r, const std::vector<std::string>& needles) {
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK(r.out.empty());
  for (const auto& n : needles) CHECK_THAT(r.err, Contains(n));
  CHECK_THAT(r.err, !Contains("internal error"));
}

std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, sep)) out.push_back(item);
  return out;
}

}  // namespace

TEST_CASE("simulate rejects each bad problem file with exit code 2, one stderr line and no output", "[cli]") {
  const std::string text = read_text(data_path(kProblem));
  struct Case {
    const char* what;
    std::string from, to, key;
  };
  const std::vector<Case> cases = {
      {"malformed YAML", "start: [0.0, 0.0, -0.37]", "start: [0.0, 0.0, -0.37", "malformed YAML"},
      {"missing key", "  forearm_length: 0.380", "  # forearm_length removed", "robot.forearm_length"},
      {"unknown key", "  forearm_length: 0.380", "  forearm_lenght: 0.380", "robot.forearm_lenght"},
      {"wrongly typed key", "  plate_mass: 0.042", "  plate_mass: heavy", "robot.plate_mass"},
      {"negative length", "  upper_arm_length: 0.205", "  upper_arm_length: -0.205", "robot.upper_arm_length"},
      {"zero length", "  forearm_length: 0.380", "  forearm_length: 0.0", "robot.forearm_length"},
      {"zero mass", "  plate_mass: 0.042", "  plate_mass: 0", "robot.plate_mass"},
      {"negative mass", "  elbow_mass: 0.015", "  elbow_mass: -0.015", "robot.elbow_mass"},
      {"unreachable point on the path", "to: [0.0, 0.0, -0.43]}", "to: [0.0, 0.0, -0.90]}", "trajectory.segments[2]"},
      {"ill-conditioned path", "  max_condition: 10", "  max_condition: 1.05", "trajectory.max_condition"},
  };
  TempDir dir;
  for (const auto& c : cases) {
    SECTION(c.what) {
      const std::string problem = dir.write("broken.yaml", replace_once(text, c.from, c.to));
      const std::string out = dir.file("out");
      const CliResult r = run_cli({"simulate", problem, "--gains", data_path(kGains), "--out", out});
      check_bad_input(r, {problem, c.key});
      CHECK(dir.entries("out").empty());  // no partial output: the folder was not even filled
    }
  }
}

TEST_CASE("compare and model reject a bad problem file the same way", "[cli]") {
  const std::string text = read_text(data_path(kProblem));
  TempDir dir;
  const std::string problem = dir.write("broken.yaml", replace_once(text, "  gear_ratio: 12", "  gear_ratio: twelve"));
  check_bad_input(run_cli({"compare", problem}), {problem, "robot.gear_ratio"});
  check_bad_input(run_cli({"compare", problem, "--json"}), {problem, "robot.gear_ratio"});
  check_bad_input(run_cli({"model", problem, "--q", "0.5,0.5,0.5"}), {problem, "robot.gear_ratio"});
  // A file that is not there at all.
  const std::string absent = dir.file("absent.yaml");
  check_bad_input(run_cli({"simulate", absent}), {absent});
}

TEST_CASE("simulate rejects K_pmin > K_pmax in the gains file naming the file and key", "[cli]") {
  TempDir dir;
  const std::string gains =
      dir.write("gains.yaml", replace_once(read_text(data_path(kGains)), "  K_pmin: 1.2", "  K_pmin: 5.0"));
  const CliResult r = run_cli({"simulate", data_path(kProblem), "--gains", gains, "--out", dir.file("out")});
  check_bad_input(r, {gains, "gains.K_pmin", "K_pmax"});
  CHECK(dir.entries("out").empty());
  // compare reads three gains files: the broken one is named.
  check_bad_input(run_cli({"compare", data_path(kProblem), "--npdsmc", gains}), {gains, "gains.K_pmin"});
}

TEST_CASE("simulate rejects an unknown controller or scenario listing the valid names", "[cli]") {
  TempDir dir;
  const std::string out = dir.file("out");
  SECTION("unknown controller") {
    const CliResult r = run_cli({"simulate", data_path(kProblem), "--controller", "smc", "--out", out});
    check_bad_input(r, {"--controller", "smc", "npdsmc", "pdsmc"});
    CHECK(dir.entries("out").empty());
  }
  SECTION("unknown scenario") {
    const CliResult r =
        run_cli({"simulate", data_path(kProblem), "--gains", data_path(kGains), "--scenario", "windy", "--out", out});
    check_bad_input(r, {data_path(kProblem), "scenario", "windy", "nominal"});
    CHECK(dir.entries("out").empty());
  }
  SECTION("unknown scenario in compare") {
    check_bad_input(run_cli({"compare", data_path(kProblem), "--scenario", "windy"}), {data_path(kProblem), "windy"});
  }
}

TEST_CASE("simulate rejects an unwritable --out with exit code 2 and one line", "[cli]") {
  TempDir dir;
  // A folder below a regular file can never be created, not even by root (the tests may run as root, which
  // ignores permission bits, so a read-only folder would not do).
  const std::string file = dir.write("plain-file", "x");
  const std::string out = file + "/out";
  const CliResult r = run_cli({"simulate", data_path(kProblem), "--gains", data_path(kGains), "--out", out});
  check_bad_input(r, {"--out", out});
  CHECK(dir.entries() == std::vector<std::string>{"plain-file"});
}

TEST_CASE("model rejects malformed --q and --qdot naming the option", "[cli]") {
  check_bad_input(run_cli({"model", data_path(kProblem), "--q", "0.5,0.5"}), {"--q"});
  check_bad_input(run_cli({"model", data_path(kProblem), "--q", "0.5,x,0.5"}), {"--q"});
  check_bad_input(run_cli({"model", data_path(kProblem), "--q", "0.5,0.5,0.5", "--qdot", "1,2,3,4"}), {"--qdot"});
  // Non-finite values parse as numbers but are not joint states: named as such, not "unreachable" or a null.
  check_bad_input(run_cli({"model", data_path(kProblem), "--q", "0.5,0.5,0.5", "--qdot", "inf,0,0"}),
                  {"--qdot", "finite"});
  check_bad_input(run_cli({"model", data_path(kProblem), "--q", "nan,0.5,0.5"}), {"--q", "finite"});
  check_bad_input(run_cli({"model", data_path(kProblem), "--q", "0.5,-inf,0.5"}), {"--q", "finite"});
  // An unknown option is a command-line error: exit code 2 as well.
  const CliResult r = run_cli({"simulate", data_path(kProblem), "--no-such-option"});
  INFO(r.describe());
  CHECK(r.exit_code == 2);
}

TEST_CASE("bench rejects a negative --tune-budget naming that option", "[cli]") {
  check_bad_input(run_cli({"bench", "--tune", "--tune-budget", "-1"}), {"--tune-budget -1"});
}

TEST_CASE("tune and compare --tuned reject a --budget past INT_MAX naming the option, before any work", "[cli]") {
  TempDir dir;
  const std::string out = dir.file("g.yaml");
  // 2^32 - 1 would have been narrowed to -1 and reported against algorithm.budget.
  check_bad_input(run_cli({"tune", data_path(kProblem), "--budget", "4294967295", "--out", out}),
                  {"--budget 4294967295"});
  check_bad_input(run_cli({"compare", data_path(kProblem), "--tuned", "--budget", "4294967295"}),
                  {"--budget 4294967295"});
  CHECK(dir.entries().empty());
}

TEST_CASE("A file output in a folder that does not exist is refused and no folder is created", "[cli]") {
  TempDir dir;
  const std::string missing = dir.file("no-such-folder");
  const std::string gains = data_path(kGains);
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"tune", data_path(kProblem), "--budget", "2", "--out", missing + "/g.yaml"},
        std::vector<std::string>{"tune", data_path(kProblem), "--budget", "2", "--out", dir.file("g.yaml"), "--history",
                                 missing + "/h.csv"},
        std::vector<std::string>{"certify", data_path(kProblem), "--gains", gains, "--out", missing + "/c.json"},
        std::vector<std::string>{"bounds", data_path(kProblem), "--gains", gains, "--out", missing + "/b.yaml"}}) {
    const CliResult r = run_cli(args);
    check_bad_input(r, {missing, "does not exist"});
    CHECK(dir.entries().empty());
  }
}

TEST_CASE("fit --json reports the solver's own stopping message under identification", "[cli]") {
  TempDir dir;
  const std::string run = dir.file("run");
  const CliResult sim = run_cli({"simulate", data_path(kProblem), "--scenario", "payload_30g", "--gains",
                                 data_path("configs/tuned-paper-case1.yaml"), "--out", run});
  INFO(sim.describe());
  REQUIRE(sim.exit_code == 0);
  const CliResult r = run_cli({"fit", run + "/trace.csv", "--problem", data_path(kProblem), "--json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const json id = json::parse(r.out).at("identification");
  REQUIRE(id.at("run").get<bool>());
  CHECK_FALSE(id.at("solver_message").get<std::string>().empty());
}

TEST_CASE("simulate --out writes trace.csv with the documented columns and summary.json", "[cli]") {
  TempDir dir;
  const std::string out = dir.file("run");
  const CliResult r = run_cli({"simulate", data_path(kProblem), "--gains", data_path(kGains), "--out", out});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.empty());
  // Exactly the two outputs: no temporary files left behind by the write-and-rename.
  std::vector<std::string> entries = dir.entries("run");
  std::sort(entries.begin(), entries.end());
  CHECK(entries == std::vector<std::string>{"summary.json", "trace.csv"});

  // trace.csv: the columns the README documents are all there, every row is complete and finite.
  const std::string csv = read_text(out + "/trace.csv");
  std::stringstream ss(csv);
  std::string header_line;
  std::getline(ss, header_line);
  const std::vector<std::string> header = split(header_line, ',');
  const std::set<std::string> have(header.begin(), header.end());
  for (const char* col : {"t",   "xd",  "yd",  "zd",  "x",   "y",    "z",    "q1",   "q2", "q3", "qd1",
                          "qd2", "qd3", "dq1", "dq2", "dq3", "tau1", "tau2", "tau3", "d1", "d2", "d3"}) {
    INFO("column " << col << " in header: " << header_line);
    CHECK(have.count(col) == 1);
  }
  CHECK(header.front() == "t");
  auto col = [&](const std::string& name) {
    return static_cast<std::size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  std::string line;
  std::size_t rows = 0;
  double prev_t = -1, se[3] = {0, 0, 0};
  bool complete = true, finite = true, increasing = true;
  while (std::getline(ss, line)) {
    const auto f = split(line, ',');
    complete = complete && f.size() == header.size();
    if (f.size() != header.size()) break;
    std::vector<double> v;
    for (const auto& s : f) v.push_back(std::stod(s));
    for (double x : v) finite = finite && std::isfinite(x);
    increasing = increasing && v[col("t")] > prev_t;
    prev_t = v[col("t")];
    se[0] += std::pow(v[col("x")] - v[col("xd")], 2);
    se[1] += std::pow(v[col("y")] - v[col("yd")], 2);
    se[2] += std::pow(v[col("z")] - v[col("zd")], 2);
    ++rows;
  }
  CHECK(complete);
  CHECK(finite);
  CHECK(increasing);

  // summary.json: parseable, and its metrics agree with the trace it came with.
  const json s = json::parse(read_text(out + "/summary.json"));
  for (const char* k : {"problem", "controller", "scenario", "status", "metrics", "gains_si", "disturbance_seed"}) {
    INFO("key " << k);
    CHECK(s.contains(k));
  }
  CHECK(s["problem"] == "paper-case1");
  CHECK(s["controller"] == "npdsmc");
  CHECK(s["status"] == "ok");
  const double duration = s["duration_s"].get<double>(), period = s["period_s"].get<double>();
  CHECK(rows == static_cast<std::size_t>(std::lround(duration / period)) + 1);  // one row per control step
  CHECK(prev_t == Approx(duration).margin(1e-6));
  // RMSE per axis (34) recomputed from the trace columns: 2e-4 relative covers the 9 significant digits of the
  // CSV on positions of ~0.4 m (5e-10 m) against errors of ~1e-3 m.
  const json& m = s["metrics"];
  const char* axes[3] = {"rmse_x", "rmse_y", "rmse_z"};
  double sum = 0;
  for (int i = 0; i < 3; ++i) {
    INFO(axes[i]);
    const double rmse_trace = std::sqrt(se[i] / rows);
    CHECK(m[axes[i]].get<double>() == Approx(rmse_trace).epsilon(2e-4));
    sum += std::pow(m[axes[i]].get<double>(), 2);
  }
  CHECK(m["rmse"].get<double>() == Approx(std::sqrt(sum)).epsilon(1e-12));  // (35)
  CHECK(m["peak_torque"].get<double>() <= 3.4 + 1e-12);  // plant.torque_limit of paper-case1.yaml
}

TEST_CASE("model --q prints JSON with x, J, Jdot, M, C and G equal to the library's", "[cli]") {
  const CliResult r = run_cli({"model", data_path(kProblem), "--q", "0.5,0.6,0.7", "--qdot", "1,-2,0.5"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const json j = json::parse(r.out);
  for (const char* k : {"x", "J", "Jdot", "M", "C", "G"}) {
    INFO("key " << k);
    CHECK(j.contains(k));
  }
  const DeltaModel model(load_problem(data_path(kProblem)).robot);
  DeltaData d;
  REQUIRE(compute_dynamics(model, d, Vec3(0.5, 0.6, 0.7), Vec3(1, -2, 0.5)) == KinStatus::ok);
  auto vec = [](const json& a) {
    REQUIRE(a.is_array());
    REQUIRE(a.size() == 3);
    return Vec3(a[0].get<double>(), a[1].get<double>(), a[2].get<double>());
  };
  auto mat = [&](const json& a) {  // nested row-major arrays
    REQUIRE(a.is_array());
    REQUIRE(a.size() == 3);
    Mat3 M;
    for (int i = 0; i < 3; ++i) M.row(i) = vec(a[i]).transpose();
    return M;
  };
  // Exact: the JSON writer prints doubles round-trip exactly and both sides run the same code.
  CHECK_MATRIX_NEAR(vec(j["x"]), d.x, 0.0);
  CHECK_MATRIX_NEAR(mat(j["J"]), d.J, 0.0);
  CHECK_MATRIX_NEAR(mat(j["Jdot"]), d.Jdot, 0.0);
  CHECK_MATRIX_NEAR(mat(j["M"]), d.M, 0.0);
  CHECK_MATRIX_NEAR(mat(j["C"]), d.C, 0.0);
  CHECK_MATRIX_NEAR(vec(j["G"]), d.G, 0.0);
  // Row-major, not transposed: J is not symmetric at this asymmetric q, so a transposed print would fail.
  REQUIRE((d.J - d.J.transpose()).cwiseAbs().maxCoeff() > 1e-3);
  // Default --qdot is zero: C = 0 and Jdot = 0.
  const CliResult r0 = run_cli({"model", data_path(kProblem), "--q", "0.5,0.6,0.7"});
  REQUIRE(r0.exit_code == 0);
  const json j0 = json::parse(r0.out);
  CHECK_MATRIX_NEAR(mat(j0["C"]), Mat3::Zero(), 0.0);
  CHECK_MATRIX_NEAR(mat(j0["M"]), d.M, 0.0);
}

TEST_CASE("compare --json has problem and controllers with name and RMSE and peak torque", "[cli]") {
  const CliResult r = run_cli({"compare", data_path(kProblem), "--json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const json j = json::parse(r.out);
  REQUIRE(j.contains("problem"));
  CHECK(j["problem"] == "paper-case1");
  REQUIRE(j.contains("controllers"));
  REQUIRE(j["controllers"].is_array());
  std::set<std::string> names;
  for (const auto& c : j["controllers"]) {
    for (const char* k : {"name", "rmse_x", "rmse_y", "rmse_z", "rmse", "peak_torque"}) {
      INFO("key " << k << " in " << c.dump());
      REQUIRE(c.contains(k));
    }
    names.insert(c["name"].get<std::string>());
    const double rx = c["rmse_x"], ry = c["rmse_y"], rz = c["rmse_z"], rmse = c["rmse"], peak = c["peak_torque"];
    CHECK(rmse == Approx(std::sqrt(rx * rx + ry * ry + rz * rz)).epsilon(1e-12));  // (35)
    CHECK(rmse > 0);
    CHECK(rmse < 0.1);  // a finished run on a 0.3 m path, not a penalty value
    CHECK(peak > 0);
    CHECK(peak <= 3.4 + 1e-12);  // torque limit of paper-case1.yaml
  }
  CHECK(names == std::set<std::string>{"npd", "pdsmc", "npdsmc"});
}

namespace {
// compare --json's RMSE per law name.
std::map<std::string, double> compare_rmse(const std::vector<std::string>& args) {
  const CliResult r = run_cli(args);
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const json j = json::parse(r.out);
  std::map<std::string, double> m;
  for (const auto& c : j["controllers"]) m[c["name"].get<std::string>()] = c["rmse"].get<double>();
  REQUIRE(m.size() == 3);
  return m;
}

// "NPD-SMC < NPD < PD-SMC" from RMSE per law name, computed here.
std::string ranking_of(const std::map<std::string, double>& rmse) {
  const std::map<std::string, std::string> display{{"npd", "NPD"}, {"pdsmc", "PD-SMC"}, {"npdsmc", "NPD-SMC"}};
  std::vector<std::pair<double, std::string>> v;
  for (const auto& [k, x] : rmse) v.emplace_back(x, display.at(k));
  std::sort(v.begin(), v.end());
  return v[0].second + " < " + v[1].second + " < " + v[2].second;
}

std::map<std::string, double> reading_rmse(const json& reading) {
  std::map<std::string, double> m;
  for (const auto& c : reading["controllers"]) m[c["name"].get<std::string>()] = c["rmse"].get<double>();
  return m;
}
}  // namespace

TEST_CASE("compare --readings runs each reading of the paper's gains, equal to compare on the same gains", "[cli]") {
  const std::string pb = data_path(kProblem);
  const CliResult r = run_cli({"compare", pb, "--readings", "--json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const json j = json::parse(r.out);
  CHECK(j["problem"] == "paper-case1");
  REQUIRE(j["readings"].size() == 3);
  CHECK(j["readings"][0]["name"] == "all joint degrees");
  CHECK(j["readings"][1]["name"] == "proportional per degree, derivative per rad/s");
  CHECK(j["readings"][2]["name"] == "all SI");

  // Each reading against `compare` on gains files written independently of --readings (runs are deterministic).
  std::map<std::string, double> expected[3];
  expected[0] = compare_rmse({"compare", pb, "--json", "--npd", data_path("configs/paper-npd-degrees.yaml"), "--pdsmc",
                              data_path("configs/paper-pdsmc-degrees.yaml"), "--npdsmc",
                              data_path("configs/paper-npdsmc-degrees.yaml")});
  expected[1] = compare_rmse({"compare", pb, "--json"});  // the shipped defaults: configs/paper-*.yaml
  TempDir dir;
  std::vector<std::string> si_args{"compare", pb, "--json"};
  for (const char* law : {"npd", "pdsmc", "npdsmc"}) {
    // The same numbers with the units block replaced by SI joint side.
    std::string text = read_text(data_path(std::string("configs/paper-") + law + ".yaml"));
    text = replace_once(text, "  position: joint_deg ", "  position: joint_rad ");
    const std::string path = dir.write(std::string(law) + "-si.yaml", text);
    si_args.push_back(std::string("--") + law);
    si_args.push_back(path);
  }
  expected[2] = compare_rmse(si_args);
  for (int k = 0; k < 3; ++k) {
    INFO("reading " << j["readings"][k]["name"]);
    const auto got = reading_rmse(j["readings"][k]);
    REQUIRE(got.size() == 3);
    for (const auto& [law, x] : expected[k]) CHECK(got.at(law) == x);
    CHECK(j["readings"][k]["ranking"] == ranking_of(got));
    for (const auto& c : j["readings"][k]["controllers"]) {
      CHECK(c["status"] == "ok");
      CHECK(c["chattering"].get<double>() >= 0);
    }
  }
  // The three readings are different gain sets: their RMSEs differ.
  CHECK(expected[0].at("npdsmc") != expected[1].at("npdsmc"));
  CHECK(expected[1].at("npdsmc") != expected[2].at("npdsmc"));

  // The paper's figures come from the problem file's paper_results (Table 2).
  const json& p = j["paper_results"];
  REQUIRE(p.is_object());
  CHECK_THAT(p["source"].get<std::string>(), Contains("Table 2"));
  std::map<std::string, double> paper;
  for (const auto& c : p["controllers"]) paper[c["name"].get<std::string>()] = c["rmse"].get<double>();
  CHECK(paper == std::map<std::string, double>{{"npd", 6.0481e-4}, {"pdsmc", 7.5214e-4}, {"npdsmc", 5.0485e-4}});
  CHECK(p["ranking"] == "NPD-SMC < NPD < PD-SMC");

  // The text table: the paper row in mm and each reading's RMSE in mm.
  const CliResult t = run_cli({"compare", pb, "--readings"});
  INFO(t.describe());
  REQUIRE(t.exit_code == 0);
  CHECK_THAT(t.out, Contains("RMSE [mm]") && Contains("chattering [N m]") && Contains("Table 2"));
  CHECK_THAT(t.out, Contains("0.605") && Contains("0.752") && Contains("0.505") && Contains("NPD-SMC < NPD < PD-SMC"));
  CHECK_THAT(t.out, Contains(fmt::format("{:.3f}", expected[1].at("npdsmc") * 1e3)));
  CHECK_THAT(t.out, Contains(fmt::format("{:.3f}", expected[0].at("npd") * 1e3)));
}

TEST_CASE("compare --readings prints '-' for the paper when the problem has no paper_results", "[cli]") {
  // paper-case1-literal.yaml has no paper_results block.
  const std::string pb = data_path("problems/paper-case1-literal.yaml");
  const CliResult r = run_cli({"compare", pb, "--readings", "--json"});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(json::parse(r.out)["paper_results"].is_null());
  const CliResult t = run_cli({"compare", pb, "--readings"});
  REQUIRE(t.exit_code == 0);
  std::string paper_row;
  std::istringstream lines(t.out);
  for (std::string line; std::getline(lines, line);)
    if (line.rfind("paper, measured", 0) == 0) paper_row = line;
  INFO(t.out);
  REQUIRE_FALSE(paper_row.empty());
  const auto cells = [&] {
    std::vector<std::string> v;
    std::istringstream ss(paper_row.substr(std::string("paper, measured").size()));
    for (std::string c; ss >> c;) v.push_back(c);
    return v;
  }();
  CHECK(cells == std::vector<std::string>(7, "-"));  // three RMSE, three chattering, the ranking
}

TEST_CASE("compare --readings refuses options it does not use, with exit code 2 and one line", "[cli]") {
  const std::string pb = data_path(kProblem);
  check_bad_input(run_cli({"compare", pb, "--readings", "--tuned"}), {"--readings", "--tuned"});
  check_bad_input(run_cli({"compare", pb, "--readings", "--npd", data_path("configs/paper-npd.yaml")}),
                  {"--readings", "--npd"});
}

TEST_CASE("The shipped paper reading puts NPD-SMC first and near Table 2, with Table 2's ranking at one period of "
          "computation delay, and the all-degrees reading is far off", "[cli]") {
  // Two scenarios added to a copy of paper-case1.yaml that set the delay explicitly, so the test does not depend
  // on the shipped plant's delay.
  TempDir dir;
  const std::string text = read_text(data_path(kProblem));
  const std::string pb =
      dir.write("p.yaml", replace_once(text, "\n  - name: nominal\n",
                                       "\n  - name: delay0\n    plant: {delay_steps: 0}\n"
                                       "  - name: delay1\n    plant: {delay_steps: 1, delay_kind: computation}\n"
                                       "  - name: nominal\n"));
  const double table2_npdsmc = 5.0485e-4;  // m, Table 2
  for (const char* sc : {"delay0", "delay1"}) {
    INFO("scenario " << sc);
    const bool no_delay = std::string(sc) == "delay0";
    const CliResult r = run_cli({"compare", pb, "--readings", "--scenario", sc, "--json"});
    INFO(r.describe());
    REQUIRE(r.exit_code == 0);
    const json j = json::parse(r.out);
    CHECK(j["delay_steps"] == (no_delay ? 0 : 1));
    CHECK(j["delay_kind"] == "computation");
    REQUIRE(j["readings"][1]["name"] == "proportional per degree, derivative per rad/s");
    const auto paper_reading = reading_rmse(j["readings"][1]);
    CHECK(ranking_of(paper_reading).rfind("NPD-SMC < ", 0) == 0);  // NPD-SMC has the lowest RMSE, as in Table 2
    // With one period of computation delay the whole of Table 2's ranking; without delay PD-SMC edges NPD (0.619
    // against 0.648 mm), which the README states.
    if (!no_delay) CHECK(ranking_of(paper_reading) == "NPD-SMC < NPD < PD-SMC");
    if (no_delay) {
      CHECK(std::abs(paper_reading.at("npdsmc") - table2_npdsmc) < 0.15 * table2_npdsmc);
      // The all-degrees reading chatters at the torque limit: its NPD-SMC error is several times Table 2's.
      REQUIRE(j["readings"][0]["name"] == "all joint degrees");
      CHECK(reading_rmse(j["readings"][0]).at("npdsmc") > 5 * table2_npdsmc);
    }
  }
}

TEST_CASE("A file output on a full device exits 4 with one line naming the path and writes nothing", "[cli]") {
  // /dev/full refuses every write (ENOSPC): the write must be checked, not reported as "Wrote /dev/full", and it
  // is not bad input (exit 2) but an output the system refused (exit 4).
  TempDir dir, tmp;
  const ScopedEnv tmpdir("TMPDIR", tmp.path());  // tune's copy of its gains goes there, not into dir
  const std::string gains = data_path(kGains);
  const CliResult sim = run_cli({"simulate", data_path(kProblem), "--out", dir.file("sim")});
  REQUIRE(sim.exit_code == 0);
  const std::string log = dir.file("sim/trace.csv");
  const std::vector<std::vector<std::string>> cases = {
      {"certify", data_path(kProblem), "--gains", gains, "--out", "/dev/full"},
      {"bounds", data_path(kProblem), "--gains", gains, "--out", "/dev/full"},
      {"fit", log, "--problem", data_path(kProblem), "--out", "/dev/full"},
      {"tune", data_path(kProblem), "--budget", "2", "--quiet", "--out", dir.file("g.yaml"), "--history", "/dev/full"},
  };
  for (const auto& args : cases) {
    const CliResult r = run_cli(args, dir.path());
    INFO(args[0] << "\n" << r.describe());
    CHECK(r.exit_code == 4);
    CHECK(r.err_lines() == 1);
    CHECK_THAT(r.err, Contains("/dev/full: cannot write: No space left on device") && !Contains("internal error"));
    CHECK_THAT(r.out, !Contains("Wrote"));
    // Nothing beside the simulation's folder: no gains file (tune writes it with the history or not at all), no
    // temporary, no out/ folder.
    CHECK(dir.entries() == std::vector<std::string>{"sim"});
  }
  std::error_code ec;
  CHECK(std::filesystem::is_character_file("/dev/full", ec));  // the device itself is never replaced by a rename
}

TEST_CASE("A problem name with path parts cannot move the default outputs out of the working folder", "[cli]") {
  namespace fs = std::filesystem;
  TempDir dir;
  const std::string text = deltatune::test::read_text(data_path(kProblem));
  const std::string problem = dir.write(
      "escape.yaml", deltatune::test::replace_once(text, "name: paper-case1", "name: \"../../../../ESCAPED\""));
  const fs::path work = fs::path(dir.path()) / "w1" / "w2" / "work";
  fs::create_directories(work);
  // The default gains file out/tune-NAME-npdsmc.yaml and the default report folder reports/NAME-tune/.
  const CliResult r = run_cli({"tune", problem, "--budget", "2", "--quiet", "--report"}, work.string());
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));  // 1: no feasible set in two evaluations, still a report
  CHECK(dir.entries("w1") == std::vector<std::string>{"w2"});
  CHECK(dir.entries("w1/w2") == std::vector<std::string>{"work"});
  auto top = dir.entries();
  std::sort(top.begin(), top.end());
  CHECK(top == std::vector<std::string>{"escape.yaml", "w1"});
  const auto reports = dir.entries("w1/w2/work/reports");
  REQUIRE(reports.size() == 1);
  CHECK(reports[0].find("..") == std::string::npos);
  CHECK(reports[0].find('/') == std::string::npos);
  CHECK_THAT(reports[0], Contains("ESCAPED-tune"));
  CHECK(fs::exists(work / "reports" / reports[0] / "index.html"));
  if (r.exit_code == 0) {
    const auto outs = dir.entries("w1/w2/work/out");
    REQUIRE(outs.size() == 1);
    CHECK_THAT(outs[0], Contains("ESCAPED-npdsmc.yaml") && !Contains(".."));
  } else {
    CHECK_FALSE(fs::exists(work / "out"));  // no gains file: the out/ folder tune made is removed again
  }
}

TEST_CASE("A failed tune removes the empty default out folder it created", "[cli]") {
  TempDir dir;
  const CliResult r =
      run_cli({"tune", data_path(kProblem), "--budget", "2", "--history", dir.file("no-such/h.csv")}, dir.path());
  check_bad_input(r, {"--history", "does not exist"});
  CHECK(dir.entries().empty());
}

TEST_CASE("simulate exits 1 when the run does not finish and warns when it sits at the torque limit", "[cli]") {
  TempDir dir;
  const std::string pb = data_path("problems/paper-case1.yaml");
  // The previous release's zero-delay gains: at delay 2 the loop diverges, at delay 1 it saturates on most steps.
  const std::string fragile = data_path("tests/data/tuned-paper-case1-zero-delay.yaml");
  const CliResult div =
      run_cli({"simulate", pb, "--gains", fragile, "--scenario", "one_more_delay", "--out", dir.file("d")});
  INFO(div.describe());
  CHECK(div.exit_code == 1);
  CHECK_THAT(div.err, Contains("did not finish: diverged"));
  CHECK(nlohmann::json::parse(read_text(dir.file("d/summary.json")))["status"] == "diverged");
  const CliResult sat = run_cli({"simulate", pb, "--gains", fragile});
  CHECK(sat.exit_code == 0);
  CHECK_THAT(sat.err, Contains("at the torque limit"));
  const CliResult ok = run_cli({"simulate", pb, "--gains", data_path("configs/tuned-paper-case1.yaml")});
  CHECK(ok.exit_code == 0);
  CHECK(ok.err.empty());
}

TEST_CASE("A mistyped subcommand is named, with the nearest subcommand suggested", "[cli]") {
  check_bad_input(run_cli({"simulat", data_path(kProblem)}),
                  {"unknown subcommand 'simulat': expected one of simulate, compare", "(did you mean 'simulate'?)"});
  const CliResult far = run_cli({"frobnicate"});
  check_bad_input(far, {"unknown subcommand 'frobnicate': expected one of "});
  CHECK_THAT(far.err, !Contains("did you mean"));
  CHECK(run_cli({"--help"}).exit_code == 0);  // options before a subcommand still reach the parser
}

TEST_CASE("A folder given as the problem or gains file is named as a folder", "[cli]") {
  TempDir dir;
  check_bad_input(run_cli({"simulate", dir.path()}), {dir.path() + ": is a folder, expected a YAML file"});
  check_bad_input(run_cli({"certify", data_path(kProblem), "--gains", dir.path(), "--ld", "1"}),
                  {dir.path() + ": is a folder, expected a YAML file"});
}

TEST_CASE("Control bytes of a key or value are escaped in the one-line error", "[cli]") {
  TempDir dir;
  const std::string text = read_text(data_path(kGains));
  // An unknown key with a bell and a newline in it (YAML double-quoted escapes), and a value with ESC.
  const std::string bad_key = dir.write("k.yaml", text + "\"be\\x07l\\nl\": 1\n");
  const CliResult rk = run_cli({"simulate", data_path(kProblem), "--gains", bad_key});
  check_bad_input(rk, {"be\\x07l\\x0al: unknown key"});
  CHECK(rk.err.find('\x07') == std::string::npos);
  const std::string bad_value = dir.write("v.yaml", replace_once(text, "switching: sgn", "switching: \"s\\e[2Jgn\""));
  const CliResult rv = run_cli({"simulate", data_path(kProblem), "--gains", bad_value});
  check_bad_input(rv, {"unknown switching 's\\x1b[2Jgn'"});
  CHECK(rv.err.find('\x1b') == std::string::npos);
}

TEST_CASE("A given --budget of 0 or above 10^6 is refused before any work", "[cli][tune]") {
  TempDir dir;
  for (const std::string v : {"0", "-5", "1000001", "100000000"}) {
    INFO(v);
    check_bad_input(run_cli({"tune", data_path(kProblem), "--budget", v, "--quiet"}, dir.path()),
                    {"--budget " + v + ": expected 1 to 1000000 evaluations"});
    check_bad_input(run_cli({"compare", data_path(kProblem), "--tuned", "--budget", v}, dir.path()),
                    {"--budget " + v + ": expected 1 to 1000000 evaluations"});
    CHECK(dir.entries().empty());
  }
}

/// A tune config whose start point is feasible at once (constraints and margins off): tune has gains to write
/// after a budget of 1.
std::string feasible_start_config(const TempDir& dir) {
  std::string config = read_text(data_path("configs/tune-default.yaml"));
  config = replace_once(config, "start: paper-npdsmc.yaml", "start: " + data_path(kGains));
  config = replace_once(config, "  mode: theorem", "  mode: off");
  config = replace_once(config, "  max_saturated_fraction: 0.0", "  max_saturated_fraction: 1.0");
  // The margins block ends with its extra_delay line.
  const std::size_t m = config.find("  margins:");
  REQUIRE(m != std::string::npos);
  const std::size_t stop = config.find('\n', config.find("extra_delay:", m));
  config = config.substr(0, m) + "  margins: off" + config.substr(stop);
  return dir.write("c.yaml", config);
}

/// The tuned gains as tune prints them ("K_p0 60, K_d0 3, ..." after "Tuned gains"), by name.
std::map<std::string, double> printed_gains(const std::string& out) {
  std::map<std::string, double> g;
  const std::size_t a = out.find("Tuned gains (SI, joint side):");
  if (a == std::string::npos) return g;
  const std::size_t b = out.find("\n\n", a);
  std::istringstream in(out.substr(a, b - a));
  std::string line;
  std::getline(in, line);
  for (std::string l; std::getline(in, l);) {
    std::istringstream items(l);
    for (std::string item; std::getline(items, item, ',');) {
      std::istringstream kv(item);
      std::string name;
      double v = 0;
      if (kv >> name >> v) g[name] = v;
    }
  }
  return g;
}

TEST_CASE("tune --out on a full device prints the gains first, saves them in $TMPDIR and exits 4", "[cli][tune]") {
  TempDir dir, tmp;
  const ScopedEnv tmpdir("TMPDIR", tmp.path());
  const std::string cfg = feasible_start_config(dir);
  const CliResult ok = run_cli({"tune", data_path(kProblem), "--config", cfg, "--budget", "1", "--quiet", "--out",
                                dir.file("g.yaml")}, dir.path());
  INFO(ok.describe());
  // The same run writes its gains file to a real path (exit 1: its certificate may fail, the file is written).
  REQUIRE((ok.exit_code == 0 || ok.exit_code == 1));
  REQUIRE(std::filesystem::is_regular_file(dir.file("g.yaml")));
  std::filesystem::remove(dir.file("g.yaml"));
  const CliResult r = run_cli(
      {"tune", data_path(kProblem), "--config", cfg, "--budget", "1", "--quiet", "--out", "/dev/full"}, dir.path());
  INFO(r.describe());
  CHECK(r.exit_code == 4);
  CHECK(r.err_lines() == 1);
  CHECK_THAT(r.err,
             Contains("/dev/full: cannot write: No space left on device; the tuned gains are printed above on standard "
                      "output and saved to " +
                      tmp.path() + "/deltatune-tune-paper-case1-npdsmc-") &&
                 !Contains("internal error"));
  CHECK_THAT(r.out, !Contains("Wrote"));
  CHECK(dir.entries() == std::vector<std::string>{"c.yaml"});
  // The copy is a gains file holding the printed gains (the console prints 5 significant digits).
  const std::size_t at = r.err.find("saved to ");
  REQUIRE(at != std::string::npos);
  const std::string copy = r.err.substr(at + 9, r.err.find('\n') - at - 9);
  const GainsFile gf = load_gains(copy, 12.0);
  const std::map<std::string, double> printed = printed_gains(r.out);
  REQUIRE(printed.size() == 13);
  for (int i = 0; i < 12; ++i) {
    INFO(kGainNames[i]);
    REQUIRE(printed.count(kGainNames[i]) == 1);
    CHECK(std::stod(fmt::format("{:.5g}", gain_value(gf.si, i))) == printed.at(kGainNames[i]));
  }
  // The same gains the run with a writable --out wrote.
  CHECK(printed == printed_gains(ok.out));
}

TEST_CASE("tune --out in a folder that refuses the file: exit 4 after the gains, or 2 up front without the right",
          "[cli][tune]") {
  TempDir dir, tmp;
  const ScopedEnv tmpdir("TMPDIR", tmp.path());
  const std::string cfg = feasible_start_config(dir);
  // sysfs refuses new files even to root (EACCES), though access() grants root the folder: the write itself fails.
  const std::string out = "/sys/deltatune-test-gains.yaml";
  const CliResult r =
      run_cli({"tune", data_path(kProblem), "--config", cfg, "--budget", "1", "--quiet", "--out", out}, dir.path());
  INFO(r.describe());
  CHECK(r.err_lines() == 1);
  if (::geteuid() == 0) {
    CHECK(r.exit_code == 4);
    CHECK_THAT(r.err, Contains(out + ": cannot write: Permission denied; the tuned gains are printed above") &&
                          Contains("saved to " + tmp.path()));
    CHECK(printed_gains(r.out).size() == 13);
    CHECK(tmp.entries().size() == 1);
  } else {
    CHECK(r.exit_code == 2);  // check_out_file sees the folder is not writable before the search
    CHECK_THAT(r.err, Contains("--out " + out + ": the folder /sys does not exist or is not writable"));
  }
  std::error_code ec;
  CHECK(!std::filesystem::exists(out, ec));
}

TEST_CASE("tune --json --out on a full device states the write error and the saved copy in its JSON, exit 4",
          "[cli][tune]") {
  TempDir dir, tmp;
  const ScopedEnv tmpdir("TMPDIR", tmp.path());
  const std::string cfg = feasible_start_config(dir);
  const CliResult r = run_cli(
      {"tune", data_path(kProblem), "--config", cfg, "--budget", "1", "--json", "--out", "/dev/full"}, dir.path());
  INFO(r.describe());
  CHECK(r.exit_code == 4);
  CHECK(r.err_lines() == 1);
  const json j = json::parse(r.out);
  CHECK(j["gains_file"] == "");
  CHECK(j["write_error"] == "/dev/full: cannot write: No space left on device");
  const std::string copy = j["gains_fallback_file"];
  CHECK_THAT(r.err, Contains("in the JSON on standard output (gains_si) and saved to " + copy));
  const GainsFile gf = load_gains(copy, 12.0);
  for (int i = 0; i < 12; ++i) CHECK(gain_value(gf.si, i) == j["gains_si"][kGainNames[i]].get<double>());
}

TEST_CASE("A seed (--seed) takes a whole number 0 to 2^64-1 as written: -1 is refused, not wrapped", "[cli]") {
  const std::string problem = data_path(kProblem);
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"tune", problem, "--seed", "-1"},
        std::vector<std::string>{"falsify", problem, "--seed", "-1"},
        std::vector<std::string>{"compare", problem, "--tuned", "--seed", "-1"},
        std::vector<std::string>{"tune", problem, "--seed", "18446744073709551616"},
        std::vector<std::string>{"tune", problem, "--seed", "1e3"}}) {
    INFO(args[0]);
    check_bad_input(run_cli(args),
                    {"--seed " + args.back() + ": expected a whole number from 0 to 18446744073709551615"});
  }
  // The largest seed is taken and printed as written.
  TempDir dir;
  const CliResult r = run_cli(
      {"tune", problem, "--budget", "1", "--quiet", "--seed", "18446744073709551615", "--out", dir.file("g.yaml")});
  INFO(r.describe());
  CHECK((r.exit_code == 0 || r.exit_code == 1));
  CHECK_THAT(r.out, Contains("seed 18446744073709551615,"));
}

TEST_CASE(
    "An output file named - (--out -) is refused where the summary is on standard output, export --out - is standard "
    "output",
    "[cli]") {
  TempDir dir;
  const std::string problem = data_path(kProblem), gains = data_path(kGains);
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"tune", problem, "--out", "-"},
        std::vector<std::string>{"tune", problem, "--history", "-"},
        std::vector<std::string>{"certify", problem, "--gains", gains, "--out", "-"},
        std::vector<std::string>{"bounds", problem, "--gains", gains, "--out", "-"},
        std::vector<std::string>{"falsify", problem, "--gains", gains, "--out", "-"},
        std::vector<std::string>{"simulate", problem, "--out", "-"}}) {
    INFO(args[0] << " " << args[args.size() - 2]);
    const CliResult r = run_cli(args, dir.path());
    check_bad_input(r, {args[args.size() - 2] + " -: "});
    CHECK(dir.entries().empty());  // no file named "-"
  }
  const CliResult to_stdout = run_cli({"export", gains, "--format", "json", "--out", "-"}, dir.path());
  const CliResult plain = run_cli({"export", gains, "--format", "json"}, dir.path());
  INFO(to_stdout.describe());
  CHECK(to_stdout.exit_code == 0);
  CHECK(!to_stdout.out.empty());
  CHECK(to_stdout.out == plain.out);
  CHECK(dir.entries().empty());
}

TEST_CASE("Absurd robot constants are bad input on every command: model never says ok on an infinite inertia",
          "[cli]") {
  TempDir dir;
  const std::string text = read_text(data_path(kProblem));
  for (const auto& [from, to, key] : {std::tuple<std::string, std::string, std::string>{
                                          "  gear_ratio: 12 ", "  gear_ratio: 1e308 ", "robot.gear_ratio"},
                                      std::tuple<std::string, std::string, std::string>{
                                          "  plate_mass: 0.042 ", "  plate_mass: 1e300 ", "robot.plate_mass"}}) {
    const std::string path = dir.write("big.yaml", replace_once(text, from, to));
    for (const std::vector<std::string>& args :
         {std::vector<std::string>{"model", path, "--q", "0.1,0.1,0.1"}, std::vector<std::string>{"simulate", path},
          std::vector<std::string>{"certify", path, "--gains", data_path(kGains)}}) {
      INFO(args[0] << " " << key);
      const CliResult r = run_cli(args);
      check_bad_input(r, {path + ":", key + ": ", "above the limit of"});
      CHECK_THAT(r.err, !Contains("diverged") && !Contains("a_max"));
    }
  }
}

TEST_CASE("A tab in a problem file's indentation is named on the command line", "[cli]") {
  TempDir dir;
  const std::string text = read_text(data_path(kProblem));
  const std::string broken = replace_once(text, "\n  gear_ratio: 12", "\n\tgear_ratio: 12");
  const int line = 1 + static_cast<int>(std::count(
                           broken.begin(), broken.begin() + static_cast<long>(broken.find("\tgear_ratio")), '\n'));
  const std::string path = dir.write("tab.yaml", broken);
  check_bad_input(run_cli({"simulate", path}),
                  {fmt::format("{}:{}: a tab in the indentation; YAML indents with spaces", path, line)});
}
