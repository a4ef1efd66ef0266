// The `bounds` and `certify` commands end to end (docs/design.md §8, §11): report contents, exit codes 0/1/2, the JSON
// schema, --simulate catching a violated assumption, unit-independence of the verdict, and bad inputs (one-line
// error naming the file and key, exit 2, nothing written). The certify job called from C++ as a second front end
// would (theorem/certify.hpp), and the verdict `certify` and `export --problem` agree on for every shipped gains file.

#include <deltatune/io/problem_io.hpp>
#include <deltatune/theorem/certify.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "test_helpers.hpp"
#include "test_loaded.hpp"

using deltatune::test::CliResult;
using deltatune::test::data_path;
using deltatune::test::read_text;
using deltatune::test::replace_once;
using deltatune::test::run_cli;
using deltatune::test::TempDir;
using Catch::Matchers::Contains;
using json = nlohmann::json;

namespace {

// The robot block of the shipped case-1 problem, reused so that the test problems are the default robot.
std::string robot_block() {
  const std::string text = read_text(data_path("problems/paper-case1.yaml"));
  const auto a = text.find("\nrobot:");
  const auto b = text.find("\ncontrol:");
  REQUIRE(a != std::string::npos);
  REQUIRE(b != std::string::npos);
  return text.substr(a + 1, b - a);
}

// A slow 2.2 cm move (a_max 0.5 m/s^2), motors that do not saturate (20 N m), and a 0.3 N m step disturbance per
// joint from t = 0.1 s in the second scenario: ||d|| = 0.3 sqrt(3) = 0.520 N m there, exactly (the plant is the
// nominal model plus w, so d = w, (3)).
std::string slow_problem() {
  return "name: slow-step\n" + robot_block() +
         "control: {period: 0.001, substeps: 1, integrator: rk4}\n"
         "plant: {torque_limit: 20}\n"
         "trajectory:\n  start: [0.0, 0.0, -0.37]\n  v_max: 1.0\n  a_max: 0.5\n  hold_end: 0.3\n"
         "  segments:\n    - {type: line, to: [0.02, 0.0, -0.38]}\n"
         "scenarios:\n  - name: nominal\n  - name: step\n    plant: {disturbance: {kind: step, amplitude: 0.3, start: "
         "0.1}}\n";
}

// SI gains that meet (15)-(17) on the slow problem with l_d up to ~1 N m and V_m = 5 rad/s (margins ~1 N m, ~98,
// ~2: see the hand arithmetic in the test), and keep the 1 ms loop well damped (K_dmax T / beta_1 ~ 0.8 < 2).
std::string good_gains(double H = 1.5) {
  return "controller: npdsmc\nunits: {position: joint_rad, torque: joint_Nm}\n"
         "gains: {K_p0: 200, K_d0: 3, K_pmin: 100, K_pmax: 300, K_dmin: 2, K_dmax: 4, lambda: 0.5, alpha_1: 1, "
         "alpha_2: 1, delta_1: 0.01, delta_2: 0.01, H: " +
         std::to_string(H) + "}\n";
}

json parse(const CliResult& r) {
  INFO(r.describe());
  json j;
  REQUIRE_NOTHROW(j = json::parse(r.out));
  return j;
}

// A bad input: exit 2, one line on stderr that names every needle, no stdout report, and `out` (if any) not created.
void expect_input_error(const std::vector<std::string>& args, const std::vector<std::string>& needles,
                        const std::string& out = "") {
  const CliResult r = run_cli(args);
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  for (const auto& n : needles) CHECK_THAT(r.err, Contains(n));
  CHECK(r.out.empty());
  if (!out.empty()) CHECK_FALSE(std::filesystem::exists(out));
}

}  // namespace

TEST_CASE("certify reports every term, bound source and a verdict, and exits 1 without l_d", "[certify]") {
  const CliResult r =
      run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains", data_path("configs/paper-npdsmc.yaml")});
  INFO(r.describe());
  CHECK(r.exit_code == 1);
  for (const char* s : {"(15)",
                        "(16)",
                        "(17)",
                        "alpha_traj beta_2",
                        "K_c V_m^2",
                        "lambda beta_2 V_m",
                        "K_G",
                        "2 lambda mu",
                        "2 lambda^2 mu",
                        "lambda K_dmax",
                        "2 mu",
                        "margin",
                        "HOLDS",
                        "NOT CHECKABLE",
                        "VERDICT: NOT CERTIFIED",
                        "estimated",
                        "kg m^2/rad",
                        "N m s/rad",
                        "rad/s^2",
                        "K_pmin",
                        "68.7549 N m/rad",
                        "continuous time",
                        "||qdot|| <= V_m"})
    CHECK_THAT(r.out, Contains(s));
  CHECK(r.out.find("nan") == std::string::npos);
  CHECK(r.out.find("inf ") == std::string::npos);
  CHECK(r.err.empty());
}

TEST_CASE("certify --json has the documented top-level keys and consistent inequality entries", "[certify]") {
  TempDir dir;
  const std::string out = dir.file("cert.json");
  const CliResult r =
      run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains", data_path("configs/paper-npdsmc.yaml"),
               "--ld", "0.4", "--simulate", "--json", "--out", out});
  const json j = parse(r);
  CHECK(r.exit_code == (j["holds"].get<bool>() ? 0 : 1));
  for (const char* k : {"inequalities", "bounds", "gains_si", "assumptions", "holds", "verdict", "notes", "region"})
    CHECK(j.contains(k));
  REQUIRE(j["inequalities"].size() == 3);
  // These are the paper's gains, whose answer is known (README, "Certifying the paper's gains"): NOT CERTIFIED,
  // exit 1, because (15) fails (H = 2 N m against a right side of about 2.38 N m with l_d = 0.4 N m) while (16)
  // and (17) hold; the simulation also finds Assumption 2 violated (max ||d|| ~ 1.15 N m on payload_30g > 0.4 N m).
  CHECK(r.exit_code == 1);
  CHECK_FALSE(j["holds"].get<bool>());
  CHECK_FALSE(j["algebra_holds"].get<bool>());
  CHECK_THAT(j["verdict_text"].get<std::string>(), Contains("NOT CERTIFIED"));
  CHECK(j["verdict"]["parts"]["theorem"]["status"] == "fails");
  CHECK_FALSE(j["inequalities"][0]["holds"].get<bool>());
  CHECK(j["inequalities"][0]["checkable"].get<bool>());
  CHECK(j["inequalities"][0]["margin"].get<double>() < 0);
  CHECK(j["inequalities"][1]["holds"].get<bool>());
  CHECK(j["inequalities"][2]["holds"].get<bool>());
  CHECK(j["assumptions"]["assumption_1_holds"].get<bool>());
  CHECK_FALSE(j["assumptions"]["assumption_2_holds"].get<bool>());
  {
    // (15) recomputed from the reported bounds and gains: H < alpha_traj beta_2 + K_c V_m^2 + lambda beta_2 V_m + K_G +
    // l_d.
    const json& bd = j["bounds"];
    auto v = [&](const char* k) { return bd[k]["value"].get<double>(); };
    const double H = j["gains_si"]["H"].get<double>(), lam = j["gains_si"]["lambda"].get<double>();
    const double rhs = v("alpha_traj") * v("beta_2") + v("K_c") * v("V_m") * v("V_m") + lam * v("beta_2") * v("V_m") +
                       v("K_G") + v("l_d");
    CHECK(H == 2.0);
    CHECK(j["inequalities"][0]["lhs"].get<double>() == H);
    CHECK(j["inequalities"][0]["rhs"].get<double>() == Approx(rhs).epsilon(1e-12));
    CHECK(H < rhs);
  }
  const char* ids[3] = {"15", "16", "17"};
  for (int i = 0; i < 3; ++i) {
    const json& q = j["inequalities"][i];
    CHECK(q["id"] == ids[i]);
    double sum = 0;
    for (const auto& t : q["terms"]) sum += t["value"].get<double>();
    // rhs is the sum of its terms (same order of summation: exact up to 1 ulp-level rounding).
    CHECK(q["rhs"].get<double>() == Approx(sum).epsilon(1e-14));
    CHECK(q["margin"].get<double>() == Approx(q["lhs"].get<double>() - q["rhs"].get<double>()).margin(1e-14));
    CHECK(q["holds"].get<bool>() == (q["margin"].get<double>() > 0));
  }
  CHECK(j["bounds"]["l_d"]["source"] == "given");
  CHECK(j["bounds"]["l_d"]["value"].get<double>() == 0.4);
  CHECK(j["bounds"]["K_c"]["source"] == "estimated");
  CHECK(j["bounds"]["K_c"]["samples"].get<long>() > 1000);
  CHECK(j["gains_si"]["K_pmin"].get<double>() == Approx(1.2 * 180 / M_PI).epsilon(1e-15));
  CHECK(j["assumptions"]["scenarios"].size() == 6);  // paper-case1.yaml's scenarios
  // --out holds the same document.
  CHECK(json::parse(read_text(out)) == j);
}

TEST_CASE("certify exits 0 for gains that meet (15)-(17), 1 below the suggested H, and 0 again at it", "[certify]") {
  TempDir dir;
  const std::string pb = dir.write("slow.yaml", slow_problem());
  const std::string good = dir.write("good.yaml", good_gains(1.5));
  const CliResult ok = run_cli({"certify", pb, "--gains", good, "--ld", "0.6", "--vm", "5"});
  {
    INFO(ok.describe());
    CHECK(ok.exit_code == 0);
    CHECK_THAT(ok.out, Contains("VERDICT: CERTIFIED"));
  }
  // l_d = 1.5 N m pushes the right side of (15) above H = 1.5 N m: it fails, and the fix names H.
  const CliResult bad = run_cli({"certify", pb, "--gains", good, "--ld", "1.5", "--vm", "5", "--json"});
  const json j = parse(bad);
  CHECK(bad.exit_code == 1);
  const json& c15 = j["inequalities"][0];
  CHECK_FALSE(c15["holds"].get<bool>());
  REQUIRE(c15["changes"].size() >= 1);
  CHECK(c15["changes"][0]["gain"] == "H");
  CHECK(c15["changes"][0]["unit"] == "N m");
  const double H = c15["changes"][0]["threshold"].get<double>();
  CHECK(H == Approx(c15["rhs"].get<double>()).epsilon(1e-15));
  CHECK_THAT(c15["suggestion"].get<std::string>(), Contains("H > "));
  // Apply the suggestion (rounded up in the 7th digit, as a user would type it): it holds again.
  const std::string fixed = dir.write("fixed.yaml", good_gains(H * (1 + 1e-6)));
  const CliResult again = run_cli({"certify", pb, "--gains", fixed, "--ld", "1.5", "--vm", "5"});
  INFO(again.describe());
  CHECK(again.exit_code == 0);
}

TEST_CASE("certify --simulate catches a gain set that passes the algebra with an l_d below the true disturbance",
          "[certify]") {
  TempDir dir;
  const std::string pb = dir.write("slow.yaml", slow_problem());
  const std::string good = dir.write("good.yaml", good_gains(1.5));
  // Algebra alone: l_d = 0.05 N m passes (15) easily.
  const CliResult alg = run_cli({"certify", pb, "--gains", good, "--ld", "0.05", "--vm", "5"});
  CHECK(alg.exit_code == 0);
  // The step scenario has ||d|| = 0.520 N m > 0.05 N m: Assumption 2 fails, reported as exactly that.
  const CliResult sim = run_cli({"certify", pb, "--gains", good, "--ld", "0.05", "--vm", "5", "--simulate"});
  INFO(sim.describe());
  CHECK(sim.exit_code == 1);
  CHECK_THAT(sim.out, Contains("the algebra (15)-(17) holds, but the simulation violates Assumption 2"));
  CHECK_THAT(sim.out, Contains("on step"));
  const CliResult js = run_cli({"certify", pb, "--gains", good, "--ld", "0.05", "--vm", "5", "--simulate", "--json"});
  const json j = parse(js);
  CHECK(j["algebra_holds"].get<bool>());
  CHECK_FALSE(j["holds"].get<bool>());
  CHECK_FALSE(j["assumptions"]["assumption_2_holds"].get<bool>());
  CHECK(j["assumptions"]["assumption_1_holds"].get<bool>());
  // d = w exactly on this plant: 0.3 sqrt(3) N m, to the rounding of tau - (M qddot + C qdot + G).
  CHECK(j["assumptions"]["max_d_norm"].get<double>() == Approx(0.3 * std::sqrt(3.0)).epsilon(1e-9));
  CHECK(j["assumptions"]["max_d_scenario"] == "step");
  // With l_d above the true disturbance every assumption holds and the certificate stands.
  const CliResult okr = run_cli({"certify", pb, "--gains", good, "--ld", "0.6", "--vm", "5", "--simulate"});
  INFO(okr.describe());
  CHECK(okr.exit_code == 0);
  CHECK_THAT(okr.out, Contains("satisfied Assumptions 1 and 2"));
}

TEST_CASE("Gains written in joint degrees and the same gains in SI get the same certificate", "[certify]") {
  TempDir dir;
  const std::string pb = data_path("problems/paper-case1.yaml");
  const std::string deg = data_path("configs/paper-npdsmc-degrees.yaml");  // every gain per joint degree
  // The SI copy, written by hand from the docs/design.md §5 conversion with s_e = 180/pi (joint degrees), s_o = 1.
  const double s = 180.0 / M_PI;
  const std::string si = dir.write(
      "si.yaml",
      fmt::format("controller: npdsmc\nunits: {{position: joint_rad, torque: joint_Nm}}\n"
                  "gains: {{K_p0: {:.17g}, K_d0: {:.17g}, K_pmin: {:.17g}, K_pmax: {:.17g}, K_dmin: {:.17g}, "
                  "K_dmax: {:.17g}, lambda: 0.5, alpha_1: 0.4, alpha_2: 0.6, delta_1: {:.17g}, delta_2: {:.17g}, "
                  "H: 2.0}}\n",
                  2.2 * std::pow(s, 0.4), 0.5 * std::pow(s, 0.6), 1.2 * s, 3.0 * s, 0.3 * s, 0.7 * s, 0.2 / s,
                  0.7 / s));
  for (const char* ld : {"0", "0.4"}) {
    const json a = parse(run_cli({"certify", pb, "--gains", deg, "--ld", ld, "--json"}));
    const json b = parse(run_cli({"certify", pb, "--gains", si, "--ld", ld, "--json"}));
    CHECK(a["holds"] == b["holds"]);
    for (int i = 0; i < 3; ++i) {
      CHECK(a["inequalities"][i]["holds"] == b["inequalities"][i]["holds"]);
      // The two files agree to the 17th digit of each gain; margins then agree far below 1e-12 relative.
      CHECK(a["inequalities"][i]["margin"].get<double>() ==
            Approx(b["inequalities"][i]["margin"].get<double>()).epsilon(1e-12));
    }
  }
}

TEST_CASE("bounds prints every constant with unit, source and method, and --out round-trips through certify",
          "[certify]") {
  TempDir dir;
  const std::string pb = data_path("problems/paper-case1.yaml");
  const std::string out = dir.file("bounds.yaml");
  const CliResult r = run_cli({"bounds", pb, "--gains", data_path("configs/paper-npdsmc.yaml"), "--out", out});
  INFO(r.describe());
  CHECK(r.exit_code == 0);
  for (const char* s : {"beta_1", "beta_2", "K_c", "K_G", "V_m", "mu", "l_d", "alpha_traj", "kg m^2", "LN_BOBYQA",
                        "estimated", "q = ("})
    CHECK_THAT(r.out, Contains(s));
  REQUIRE(std::filesystem::exists(out));
  CHECK_THAT(read_text(out), Contains("kind: deltatune-bounds"));
  // certify with the written file and the same estimates: identical verdict and margins.
  const json a =
      parse(run_cli({"certify", pb, "--gains", data_path("configs/paper-npdsmc.yaml"), "--ld", "0", "--json"}));
  const json b = parse(run_cli(
      {"certify", pb, "--gains", data_path("configs/paper-npdsmc.yaml"), "--ld", "0", "--bounds", out, "--json"}));
  for (int i = 0; i < 3; ++i)  // the file stores 17 significant digits
    CHECK(a["inequalities"][i]["margin"].get<double>() ==
          Approx(b["inequalities"][i]["margin"].get<double>()).epsilon(1e-12));
  // A single-point path: V_m = alpha_traj = 0 through the command line too.
  const std::string still =
      dir.write("still.yaml", "name: still\n" + robot_block() +
                                  "trajectory:\n  start: [0.0, 0.0, -0.4]\n  v_max: 1\n  a_max: 1\n  segments: []\n");
  const json sj = parse(run_cli({"bounds", still, "--lambda", "3", "--json"}));
  CHECK(sj["bounds"]["V_m"]["value"].get<double>() == 0.0);
  CHECK(sj["bounds"]["alpha_traj"]["value"].get<double>() == 0.0);
  CHECK(sj["bounds"]["mu"]["value"].get<double>() == 0.0);
}

TEST_CASE("Bad inputs to bounds and certify: one-line error naming file and key, exit 2, nothing written",
          "[certify]") {
  TempDir dir;
  const std::string pb = data_path("problems/paper-case1.yaml");
  const std::string gains = data_path("configs/paper-npdsmc.yaml");
  const std::string out = dir.file("never.json");
  const std::string bout = dir.file("never.yaml");

  SECTION("a bounds file with a missing value") {
    const std::string bf =
        dir.write("b.yaml", "kind: deltatune-bounds\nbounds:\n  mu: {unit: \"N m s/rad\", source: fitted}\n");
    expect_input_error({"certify", pb, "--gains", gains, "--bounds", bf, "--out", out}, {bf, "bounds.mu.value"}, out);
    expect_input_error({"bounds", pb, "--bounds", bf, "--out", bout}, {bf, "bounds.mu.value"}, bout);
  }
  SECTION("a bounds file with a negative value") {
    const std::string bf =
        dir.write("b.yaml", "kind: deltatune-bounds\nbounds:\n  l_d: {value: -0.2, unit: \"N m\"}\n");
    expect_input_error({"certify", pb, "--gains", gains, "--bounds", bf, "--out", out},
                       {bf, "bounds.l_d.value", ">= 0"}, out);
  }
  SECTION("lambda <= 0") {
    const std::string text = read_text(gains);
    const std::string g = dir.write("g.yaml", replace_once(text, "lambda: 0.5", "lambda: 0.0"));
    expect_input_error({"certify", pb, "--gains", g, "--out", out}, {g, "gains.lambda"}, out);
    const std::string gn = dir.write("gn.yaml", replace_once(text, "lambda: 0.5", "lambda: -1"));
    expect_input_error({"certify", pb, "--gains", gn}, {gn, "gains.lambda"});
    expect_input_error({"bounds", pb, "--lambda", "0", "--out", bout}, {"--lambda"}, bout);
  }
  SECTION("gains with K_dmin > K_dmax") {
    const std::string g = dir.write("g.yaml", replace_once(read_text(gains), "K_dmin: 0.3", "K_dmin: 0.9"));
    expect_input_error({"certify", pb, "--gains", g, "--out", out}, {g, "gains.K_dmin", "K_dmax"}, out);
  }
  SECTION("a region that contains a singularity") {
    // A joint box from -1.5 to 1.5 rad holds folded and stretched arms: singular or outside the workspace.
    const std::string p = dir.write("box.yaml", read_text(pb) + "region:\n  box: {lo: -1.5, hi: 1.5}\n");
    expect_input_error({"certify", p, "--gains", gains, "--region", "box", "--out", out}, {p, "region.box", "q = ("},
                       out);
    expect_input_error({"bounds", p, "--region", "box", "--out", bout}, {p, "region.box"}, bout);
    // The tube widened to 1 rad reaches them too; the key is the option that set it.
    expect_input_error({"certify", pb, "--gains", gains, "--tube-margin", "1", "--out", out}, {pb, "--tube-margin"},
                       out);
    // --region box without a box in the problem.
    expect_input_error({"bounds", pb, "--region", "box"}, {pb, "region.box"});
  }
  SECTION("bad options") {
    expect_input_error({"certify", pb, "--gains", gains, "--safety", "0.5"}, {"--safety"});
    expect_input_error({"certify", pb, "--gains", gains, "--ld", "-1"}, {"--ld"});
    expect_input_error({"certify", pb, "--gains", gains, "--region", "ball"}, {"--region", "tube or box"});
    expect_input_error({"certify", pb, "--gains", gains, "--out", dir.file("no/such/dir/x.json")}, {"--out"});
  }
  for (const auto& e : dir.entries()) CHECK(e.find("never") == std::string::npos);  // no output, no temporary
}

TEST_CASE("The shipped paper gain sets get a certificate on both paper cases", "[certify]") {
  // l_d = 0.4 N m: just above the largest disturbance of the shipped scenarios other than the payload one
  // (sine 0.35 N m); the verdict for the NPD-SMC set is the one stated in the README: (15) fails.
  for (const char* pb : {"problems/paper-case1.yaml", "problems/paper-case2.yaml"}) {
    for (const char* g : {"configs/paper-npdsmc.yaml", "configs/paper-pdsmc.yaml", "configs/paper-npd.yaml"}) {
      const CliResult r = run_cli({"certify", data_path(pb), "--gains", data_path(g), "--ld", "0.4", "--json"});
      const json j = parse(r);
      INFO(pb << " " << g << "\n" << r.describe());
      CHECK(r.exit_code == 1);
      CHECK_FALSE(j["inequalities"][0]["holds"].get<bool>());  // (15): H = 2 N m is below the right side
      CHECK(j["inequalities"][1]["holds"].get<bool>());         // (16) and (17) hold with wide margins
      CHECK(j["inequalities"][2]["holds"].get<bool>());
      CHECK_THAT(j["verdict_text"].get<std::string>(), Contains("(15) fails by"));
    }
  }
}

TEST_CASE("certify: the margins are part of the verdict, --margins off drops them, and bad targets name their option",
          "[certify]") {
  // The previous release's zero-delay gains: (15)-(17) hold, but the loop is unstable at the default plant's delay.
  const std::string pb = data_path("problems/paper-case1.yaml"),
                    g = data_path("tests/data/tuned-paper-case1-zero-delay.yaml");
  const CliResult on = run_cli({"certify", pb, "--gains", g, "--ld", "0.4157", "--json"});
  INFO(on.describe());
  CHECK(on.exit_code == 1);
  const json j = parse(on);
  CHECK(j["algebra_holds"].get<bool>());
  CHECK_FALSE(j["margins"]["holds"].get<bool>());
  CHECK(j["margins"]["worst"]["spectral_radius_extra"].get<double>() > 1.0);
  const CliResult off = run_cli({"certify", pb, "--gains", g, "--ld", "0.4157", "--margins", "off"});
  CHECK(off.exit_code == 0);
  CHECK_THAT(off.out, !Contains("Sampled-data margins"));
  for (const auto& [opt, val] : {std::pair{"--pm", "0"}, std::pair{"--gm", "-1"}, std::pair{"--ms", "0.5"},
                                 std::pair{"--extra-delay", "-1"}, std::pair{"--margins", "maybe"}}) {
    const CliResult bad = run_cli({"certify", pb, "--gains", g, "--ld", "0.4157", opt, val});
    INFO(opt << " " << val << "\n" << bad.describe());
    CHECK(bad.exit_code == 2);
    CHECK_THAT(bad.err, Contains(opt));
  }
}

namespace {
// Bad input to certify: exit 2, one line on stderr with every needle, nothing on stdout (no verdict at all).
void check_refused(const CliResult& r, const std::vector<std::string>& needles) {
  INFO(r.describe());
  CHECK(r.exit_code == 2);
  CHECK(r.err_lines() == 1);
  CHECK(r.out.empty());
  for (const auto& n : needles) CHECK_THAT(r.err, Contains(n));
}
// The reference's peak joint speed max ||qdot_d|| [rad/s]: bounds' V_m with velocity margin 1 and safety 1.
double peak_reference_speed(const std::string& problem) {
  const CliResult r = run_cli({"bounds", problem, "--velocity-margin", "1", "--json"});
  REQUIRE(r.exit_code == 0);
  return parse(r)["bounds"]["V_m"]["value"].get<double>();
}
}  // namespace

TEST_CASE("certify refuses a V_m below the reference's own peak joint speed, from --vm or a bounds file", "[certify]") {
  TempDir dir;
  const std::string problem = dir.write("p.yaml", slow_problem());
  const std::string gains = dir.write("g.yaml", good_gains());
  const double peak = peak_reference_speed(problem);
  REQUIRE(peak > 0);
  check_refused(run_cli({"certify", problem, "--gains", gains, "--ld", "0.6", "--vm", "0"}),
                {"--vm 0: expected V_m >= ", " rad/s, the peak joint speed"});
  check_refused(
      run_cli({"certify", problem, "--gains", gains, "--ld", "0.6", "--vm", fmt::format("{:.17g}", 0.99 * peak)}),
      {"--vm ", "expected V_m >= "});
  check_refused(run_cli({"certify", problem, "--gains", gains, "--ld", "0.6", "--vm", "2e6"}),
                {"--vm 2000000: expected a bound >= 0 and <= 1e+06 rad/s"});
  const std::string bounds =
      dir.write("b.yaml", "kind: deltatune-bounds\nbounds:\n  V_m: {value: 1.0e-9, unit: rad/s}\n");
  check_refused(run_cli({"certify", problem, "--gains", gains, "--ld", "0.6", "--bounds", bounds}),
                {bounds + ": bounds.V_m.value 1e-09: expected V_m >= "});
  // Just above the peak the certificate is computed (holding or not: exit 0 or 1).
  const CliResult ok =
      run_cli({"certify", problem, "--gains", gains, "--ld", "0.6", "--vm", fmt::format("{:.17g}", 1.01 * peak)});
  INFO(ok.describe());
  CHECK((ok.exit_code == 0 || ok.exit_code == 1));
}

TEST_CASE("certify refuses a gain beyond 1e6 in SI naming the key", "[certify]") {
  TempDir dir;
  const std::string problem = dir.write("p.yaml", slow_problem());
  const std::string gains = dir.write("g.yaml", replace_once(good_gains(), "K_p0: 200", "K_p0: 1.0e308"));
  check_refused(run_cli({"certify", problem, "--gains", gains, "--ld", "0.6"}),
                {gains + ": gains.K_p0 = 1e+308", "expected |K_p0| <= 1e+06"});
}

TEST_CASE("certify prints its suggested fixes in the gains file's own units", "[certify]") {
  TempDir dir;
  const std::string problem = dir.write("p.yaml", slow_problem());
  // good_gains with H far too small, written per motor-side N m (the SI values over r_g = 12).
  const std::string gains = dir.write(
      "g.yaml",
      "controller: npdsmc\nunits: {position: joint_rad, torque: motor_Nm}\n"
      "gains: {K_p0: 16.5, K_d0: 0.25, K_pmin: 8.5, K_pmax: 25, K_dmin: 0.5, K_dmax: 0.5, lambda: 0.5, alpha_1: 1, "
      "alpha_2: 1, delta_1: 0.01, delta_2: 0.01, H: 0.01}\n");
  const std::vector<std::string> args{"certify", problem, "--gains", gains, "--ld", "0.6", "--margins", "off"};
  std::vector<std::string> json_args = args;
  json_args.push_back("--json");
  const CliResult rj = run_cli(json_args);
  REQUIRE(rj.exit_code == 1);
  const json j = parse(rj);
  const json& c15 = j["inequalities"][0];
  REQUIRE(c15["holds"] == false);
  const json& fix = c15["changes"][0];
  REQUIRE(fix["gain"] == "H");
  CHECK(fix["unit"] == "N m");  // the JSON stays SI
  const double per_file_unit = j["gains_si"]["H"].get<double>() / 0.01;  // SI N m per motor_Nm of this file
  CHECK(per_file_unit == Approx(12.0));
  const CliResult r = run_cli(args);
  INFO(r.describe());
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Contains(fmt::format("fix:   H > {:.6g} motor_Nm (now 0.01 motor_Nm",
                                         fix["threshold"].get<double>() / per_file_unit)));
  CHECK_THAT(r.out, !Contains("(now 0.12 N m"));
}

TEST_CASE("certify explains sgn chatter only for gains that switch with sgn", "[certify]") {
  TempDir dir;
  const std::string problem = dir.write("p.yaml", slow_problem());
  const std::string sgn = dir.write("sgn.yaml", good_gains());
  const std::string sat = dir.write("sat.yaml", good_gains() + "switching: sat\nboundary_layer: 5\n");
  const CliResult rs = run_cli({"certify", problem, "--gains", sgn, "--ld", "0.6", "--simulate", "--json"});
  const CliResult rt = run_cli({"certify", problem, "--gains", sat, "--ld", "0.6", "--simulate", "--json"});
  const std::string notes_sgn = parse(rs)["notes"].dump(), notes_sat = parse(rt)["notes"].dump();
  CHECK_THAT(notes_sgn, Contains("sgn(s) chatters") && Contains("with sgn sampled at"));
  CHECK_THAT(notes_sat, !Contains("chatters") && !Contains("with sgn sampled at"));
  CHECK_THAT(notes_sat, Contains("sat(s / phi), phi = 5 rad/s"));
}

// ---- the certify job from C++ (theorem/certify.hpp)

namespace {

using deltatune::test::Loaded;
using deltatune::test::load;

// The shipped gains files (a tune config, configs/tune-*.yaml, is not one) and the problems each is checked on:
// paper-case1 for every one, and paper-case2 for the set tuned on it.
std::vector<std::pair<std::string, std::string>> shipped_pairs() {
  std::vector<std::pair<std::string, std::string>> pairs;
  for (const auto& e : std::filesystem::directory_iterator(data_path("configs"))) {
    const std::string name = e.path().filename().string();
    if (e.path().extension() != ".yaml" || name.rfind("tune-", 0) == 0) continue;
    pairs.emplace_back("problems/paper-case1.yaml", "configs/" + name);
    if (name.find("case2") != std::string::npos) pairs.emplace_back("problems/paper-case2.yaml", "configs/" + name);
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace

TEST_CASE("certify job: the tuned set is certified with the l_d its gains file records, and says so", "[certify]") {
  using namespace deltatune;
  const Loaded in = load("problems/paper-case1.yaml", "configs/tuned-paper-case1.yaml");
  const CertifyResult r = certify(in.setup, in.gains, CertifyOptions{});
  REQUIRE(r.bounds.l_d);
  CHECK(r.l_d_origin == LdOrigin::recorded);
  CHECK(r.bounds.l_d->raw == 0.4157);  // the note: "l_d 0.4157 N m simulated"
  CHECK(r.bounds.l_d->value == 0.4157);
  CHECK(r.bounds.l_d->source == "recorded");
  CHECK_THAT(r.l_d_text, Contains("0.4157") && Contains("simulated") && Contains("tuned-paper-case1.yaml"));
  CHECK(r.holds);
  CHECK(r.exit_code() == 0);
  CHECK(r.certificate.holds);
  REQUIRE(r.certificate.margins);
  CHECK(r.certificate.margins->holds);
  CHECK_FALSE(r.certificate.assumptions);  // no simulation unless asked
  CHECK(r.controller == ControllerType::npdsmc);
  CHECK_THAT(r.verdict, Catch::Matchers::StartsWith("CERTIFIED: (15), (16) and (17) hold"));
  CHECK(r.feedforward_statement.empty());

  // The same l_d given: the same certificate, named as given.
  CertifyOptions given;
  given.l_d = GivenBound{0.4157, "the caller"};
  const CertifyResult g = certify(in.setup, in.gains, given);
  CHECK(g.l_d_origin == LdOrigin::given);
  CHECK(g.bounds.l_d->method == "given (the caller)");
  CHECK(g.certificate.inequalities[0].margin == r.certificate.inequalities[0].margin);
  // (15)'s right side is linear in l_d with slope 1; (16) and (17) do not see it.
  CertifyOptions small;
  small.l_d = GivenBound{0.05, "the caller"};
  const CertifyResult s = certify(in.setup, in.gains, small);
  CHECK(s.certificate.inequalities[0].rhs ==
        Approx(r.certificate.inequalities[0].rhs - (0.4157 - 0.05)).epsilon(1e-12));
  CHECK(s.certificate.inequalities[1].margin == r.certificate.inequalities[1].margin);
  CHECK(s.certificate.inequalities[2].margin == r.certificate.inequalities[2].margin);
}

TEST_CASE("certify job: without an l_d (15) is not checked and the set is not certified", "[certify]") {
  using namespace deltatune;
  const Loaded tuned = load("problems/paper-case1.yaml", "configs/tuned-paper-case1.yaml");
  CertifyOptions o;
  o.use_recorded_l_d = false;
  const CertifyResult r = certify(tuned.setup, tuned.gains, o);
  CHECK(r.l_d_origin == LdOrigin::none);
  CHECK_FALSE(r.bounds.l_d);
  CHECK_FALSE(r.certificate.inequalities[0].checkable);
  CHECK_FALSE(r.holds);
  CHECK(r.exit_code() == 1);
  CHECK_THAT(r.verdict, Contains("(15) not checkable without l_d"));
  CHECK_THAT(r.l_d_text, Contains("unknown") && Contains("--ld"));

  const Loaded paper = load("problems/paper-case1.yaml", "configs/paper-npdsmc.yaml");  // its note records no l_d
  CHECK_FALSE(recorded_l_d(paper.gains));
  const CertifyResult p = certify(paper.setup, paper.gains, CertifyOptions{});
  CHECK(p.l_d_origin == LdOrigin::none);
  CHECK_FALSE(p.holds);
}

TEST_CASE("certify job: a simulated l_d is 1.2 x the largest ||d(t)|| times the safety, from one function",
          "[certify]") {
  using namespace deltatune;
  SimulationEvidence ev;
  ev.max_d_norm = 0.5;
  ev.max_d_scenario = "windy";
  const BoundEstimate e = simulated_l_d(ev, 2.0);
  CHECK(e.raw == Approx(0.6));
  CHECK(e.value == Approx(1.2));
  CHECK(e.safety == 2.0);
  CHECK(e.source == "simulated");
  CHECK_THAT(e.method, Contains("windy"));

  // --simulate without any other l_d: the job takes it from its first evidence run.
  TempDir dir;
  const std::string pb = dir.write("p.yaml", slow_problem());
  ProblemSetup setup(load_problem(pb));
  const GainsFile gf = load_gains(dir.write("g.yaml", good_gains()), 1.0);
  CertifyOptions o;
  o.simulate = true;
  o.bounds.samples = 500;
  const CertifyResult r = certify(setup, gf, o);
  CHECK(r.l_d_origin == LdOrigin::simulated);
  REQUIRE(r.certificate.assumptions);
  // The step scenario's ||d|| = 0.3 sqrt(3) N m exactly (slow_problem), the largest of the two.
  CHECK(r.certificate.assumptions->max_d_norm == Approx(0.3 * std::sqrt(3.0)).epsilon(1e-6));
  CHECK(r.bounds.l_d->raw == Approx(1.2 * 0.3 * std::sqrt(3.0)).epsilon(1e-6));
  CHECK(r.certificate.assumptions->assumption_2 == std::optional<bool>(true));
  CHECK(r.traces.empty());  // traces only when asked
}

TEST_CASE("certify job: the options are checked, and the note's l_d is read as tune writes it", "[certify]") {
  using namespace deltatune;
  std::string why;
  CertifyOptions o;
  CHECK(o.IsValid(&why));
  o.l_d = GivenBound{-1, "x"};
  CHECK_FALSE(o.IsValid(&why));
  CHECK_THAT(why, Contains("l_d"));
  o.l_d.reset();
  o.traces = true;
  CHECK_FALSE(o.IsValid(&why));
  CHECK_THAT(why, Contains("traces"));
  o.traces = false;
  o.bounds.safety = 0.5;
  CHECK_FALSE(o.IsValid(&why));
  CHECK_THAT(why, Contains("safety"));
  const Loaded in = load("problems/paper-case1.yaml", "configs/tuned-paper-case1.yaml");
  CHECK_THROWS_AS(certify(in.setup, in.gains, o), std::invalid_argument);

  GainsFile gf;
  gf.note =
      "tuned by deltatune tune on x (seed 1, 5 evaluations, 1 thread(s), l_d 1e-05 N m fitted, termination converged)";
  REQUIRE(recorded_l_d(gf));
  CHECK(recorded_l_d(gf)->value == 1e-05);
  CHECK(recorded_l_d(gf)->source == "fitted");
  gf.note = "hand-chosen gains, l_d unknown";
  CHECK_FALSE(recorded_l_d(gf));
}

TEST_CASE("certify and export and compare agree on the verdict of every shipped gains file", "[certify][cli]") {
  using namespace deltatune;
  const auto pairs = shipped_pairs();
  REQUIRE(pairs.size() >= 12);
  int certified = 0, recorded = 0;
  for (const auto& [pb, g] : pairs) {
    INFO(pb << " " << g);
    // Library: the job as certify's defaults run it, against what the gains file records.
    const Loaded in = load(pb, g);
    const CertifyResult r = certify(in.setup, in.gains, CertifyOptions{});
    CHECK((r.l_d_origin == LdOrigin::recorded) == recorded_l_d(in.gains).has_value());
    if (r.l_d_origin != LdOrigin::recorded) CHECK_FALSE(r.holds);  // (15) unchecked: never certified
    recorded += r.l_d_origin == LdOrigin::recorded;
    certified += r.holds;
    // The two commands.
    const CliResult c = run_cli({"certify", data_path(pb), "--gains", data_path(g), "--json"});
    const CliResult e = run_cli({"export", data_path(g), "--format", "json", "--problem", data_path(pb)});
    INFO(c.describe() << "\n" << e.describe());
    REQUIRE(c.exit_code <= 1);
    REQUIRE(e.exit_code == 0);
    const json cj = parse(c), ej = json::parse(e.out);
    const json& cert = ej["provenance"]["certificate"];
    CHECK(cj["holds"].get<bool>() == r.holds);
    CHECK((c.exit_code == 0) == r.holds);
    CHECK(cert["certified"].get<bool>() == r.holds);
    CHECK(cert["verdict_text"] == cj["verdict_text"]);
    CHECK(ej["verdict"] == cj["verdict"]);  // one verdict object, the same schema and values
    CHECK(cj["verdict"]["holds"].get<bool>() == r.holds);
    CHECK(cert["holds"] == cj["algebra_holds"]);
    CHECK(cj["l_d_origin"]["kind"] == to_string(r.l_d_origin));
    // The verdict: a header, four parts and the overall line; for a set not certified then certify's advice.
    CHECK((r.holds ? e.err_lines() == 6 : e.err_lines() >= 6));
    CHECK_THAT(e.err, Contains(r.holds ? "(certified)" : "(not certified)"));
    // compare gives the set the same verdict (its law from the file, as certify takes it).
    const CliResult m = run_cli({"compare", data_path(pb), "--gains", data_path(g), "--json"});
    INFO(m.describe());
    REQUIRE(m.exit_code == 0);
    const json mj = parse(m);
    CHECK(mj["controllers"][0]["verdict"] == cj["verdict"]);
  }
  CHECK(recorded == 6);  // the five tuned-*.yaml on case 1 and tuned-paper-case2 on case 2
  CHECK(certified >= 2);
}
