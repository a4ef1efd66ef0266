// The one verdict (verdict/verdict.hpp): each part against an independent recount (the certificate's terms from
// the certify JSON, the margin figures against their targets, the spec's share recounted from its runs), and the
// same verdict JSON from certify, export and tune (its start gains and its result).

#include <algorithm>
#include <fmt/format.h>
#include <deltatune/io/json_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/verdict/verdict.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <string>

#include "test_helpers.hpp"
#include "test_loaded.hpp"

using deltatune::test::CliResult;
using deltatune::test::data_path;
using deltatune::test::read_text;
using deltatune::test::run_cli;
using deltatune::test::TempDir;
using Catch::Matchers::Contains;
using json = nlohmann::json;

namespace {

using deltatune::test::Loaded;
using deltatune::test::load;

const json* number(const json& part, const std::string& name) {
  for (const json& n : part["numbers"])
    if (n["name"] == name) return &n;
  return nullptr;
}

json parse(const CliResult& r) {
  INFO(r.describe());
  json j;
  REQUIRE_NOTHROW(j = json::parse(r.out));
  return j;
}

}  // namespace

TEST_CASE("verdict: the theorem and margins parts against the certificate's own terms and figures", "[verdict]") {
  using namespace deltatune;
  for (const char* g : {"configs/tuned-paper-case1.yaml", "configs/paper-npdsmc.yaml"}) {
    INFO(g);
    const Loaded in = load("problems/paper-case1.yaml", g);
    const VerdictResult v = judge(in.setup, in.gains, VerdictOptions{});
    const json c = json::parse(certificate_json(v, in.setup, "p.yaml", in.gains).dump());
    const json& parts = c["verdict"]["parts"];
    // (15)-(17) recomputed from the JSON's terms: right side = sum of the terms, margin = left - right.
    bool all_hold = true, all_checkable = true;
    for (const json& q : c["inequalities"]) {
      double rhs = 0;
      for (const json& t : q["terms"]) rhs += t["value"].get<double>();
      const bool checkable = q["checkable"].get<bool>();
      all_checkable = all_checkable && checkable;
      if (!checkable) continue;
      CHECK(rhs == Approx(q["rhs"].get<double>()).epsilon(1e-12));
      const double margin = q["lhs"].get<double>() - rhs;
      CHECK(margin == Approx(q["margin"].get<double>()).epsilon(1e-9).margin(1e-12));
      all_hold = all_hold && margin > 0;
      const json* n = number(parts["theorem"], "margin_" + q["id"].get<std::string>());
      REQUIRE(n);
      CHECK((*n)["value"].get<double>() == q["margin"].get<double>());
    }
    const std::string theorem = parts["theorem"]["status"];
    CHECK(theorem == (!all_hold ? "fails" : all_checkable ? "holds" : "not_checked"));
    if (theorem == "not_checked") {
      CHECK_THAT(parts["theorem"]["check_with"].get<std::string>(), Contains("--ld"));
      CHECK_FALSE(number(parts["theorem"], "l_d"));
    } else {
      // The l_d used and where it came from: recorded by tune, simulated, so by construction.
      const json* ld = number(parts["theorem"], "l_d");
      REQUIRE(ld);
      CHECK((*ld)["value"].get<double>() == c["bounds"]["l_d"]["value"].get<double>());
      CHECK_THAT((*ld)["source"].get<std::string>(), Contains("recorded") && Contains("by construction"));
    }
    // The margins part: the worst figures against the targets, recounted.
    const json& m = c["margins"];
    const json& w = m["worst"];
    const json& t = m["targets"];
    const bool met = w["pm_deg"].get<double>() >= t["pm_deg"].get<double>() &&
                     w["gm_db"].get<double>() >= t["gm_db"].get<double>() &&
                     w["ms"].get<double>() <= t["ms"].get<double>() && w["spectral_radius"].get<double>() < 1 &&
                     w["spectral_radius_extra"].get<double>() < 1;
    CHECK(parts["margins"]["status"] == (met ? "holds" : "fails"));
    CHECK((*number(parts["margins"], "worst_pm_deg"))["value"] == w["pm_deg"]);
    CHECK(parts["margins"]["misses"].size() == m["failures"].size());
    // Not simulated: the simulation and spec parts name the option that checks them.
    for (const char* p : {"simulation", "spec"}) {
      CHECK(parts[p]["status"] == "not_checked");
      CHECK_THAT(parts[p]["check_with"].get<std::string>(), Contains("--simulate"));
    }
    CHECK(c["verdict"]["holds"].get<bool>() == (theorem == "holds" && met));
    CHECK(c["holds"] == c["verdict"]["holds"]);
    CHECK_THAT(c["verdict_text"].get<std::string>(), Contains("Not checked: ") && Contains("simulation (--simulate)"));
  }
}

TEST_CASE("verdict: the spec part's share and named runs, recounted", "[verdict]") {
  using namespace deltatune;
  const Loaded in = load("problems/paper-case1-monte-carlo.yaml", "configs/tuned-paper-case1.yaml");
  VerdictOptions o;
  o.certify.simulate = true;
  const VerdictResult v = judge(in.setup, in.gains, o);
  REQUIRE(v.spec.has_spec);
  REQUIRE(v.spec.samples);
  const SampleStatistics& st = *v.spec.samples;
  REQUIRE_FALSE(st.runs.empty());
  std::size_t meeting = 0;
  for (const SampledOutcome& r : st.runs) meeting += r.rho >= 0 ? 1 : 0;
  CHECK(meeting == st.meeting);
  const json j = json::parse(verdict_json(v.verdict).dump());
  const json& spec = j["parts"]["spec"];
  const json* share = number(spec, "sampled_share");
  REQUIRE(share);
  CHECK((*share)["value"].get<double>() == Approx(double(meeting) / double(st.runs.size())));
  // The named scenarios: every one simulated against the spec, the lowest rho reported; rho recomputed for the
  // nominal one from its run.
  std::size_t named = 0;
  for (const Scenario& sc : in.setup.problem.scenarios) named += sc.sampled ? 0 : 1;
  REQUIRE(v.spec.named.size() == named);
  SimOptions so = in.setup.problem.sim;
  so.settle_time = in.setup.problem.spec.settle_time;
  const SimResult run = simulate(in.setup.model, in.setup.trajectory, ControllerType::npdsmc, in.gains.si,
                                 in.setup.problem.scenarios.front(), so);
  const double rho = robustness(evaluate_spec(in.setup.problem.spec, run, in.setup.trajectory.duration()));
  CHECK(v.spec.named.front().rho == rho);
  // The RMSE clause by hand: (bound - value) / bound.
  CHECK(rho <= (in.setup.problem.spec.rmse.value() - run.metrics.rmse) / in.setup.problem.spec.rmse.value() + 1e-12);
  double lowest = v.spec.named.front().rho;
  for (const SpecRun& r : v.spec.named) lowest = std::min(lowest, r.rho);
  CHECK((*number(spec, "named_lowest_rho"))["value"].get<double>() == lowest);
  const bool fails = lowest < 0 || meeting < st.runs.size();
  CHECK(spec["status"] == (fails ? "fails" : "holds"));
  // A miss on sampled plants counts the plants that miss it (not the share that meets it).
  const std::string missing = fmt::format("spec on {} of {} sampled plants", st.runs.size() - meeting, st.runs.size());
  const auto& misses = v.verdict.spec.misses;
  CHECK((meeting < st.runs.size()) == (std::find(misses.begin(), misses.end(), missing) != misses.end()));
  // No search was asked for: the spec part says what would search the set.
  CHECK_THAT(spec["check_with"].get<std::string>(), Contains("--falsify-budget"));
  CHECK(j["parts"]["simulation"]["status"] != "not_checked");
}

TEST_CASE("verdict: tune's start and result verdicts are certify's on the same gains", "[verdict][cli]") {
  TempDir dir;
  // The start: the shipped tuned gains without their note (no recorded l_d: simulated, as tune does for a start).
  std::string start = read_text(data_path("configs/tuned-paper-case1.yaml"));
  const auto a = start.find("note:");
  start.erase(a, start.find('\n', a) + 1 - a);
  const std::string start_file = dir.file("start.yaml");
  deltatune::test::write_text(start_file, start);
  std::string cfg = read_text(data_path("configs/tune-default.yaml"));
  cfg = deltatune::test::replace_once(cfg, "start: paper-npdsmc.yaml", "start: " + start_file);
  cfg = deltatune::test::replace_once(cfg, "boundary_layer: 1.0 ", "boundary_layer: 7.5408052710005533 ");
  const std::string cfg_file = dir.file("cfg.yaml");
  deltatune::test::write_text(cfg_file, cfg);
  const std::string pb = data_path("problems/paper-case1.yaml"), out = dir.file("tuned.yaml");
  const CliResult t = run_cli({"tune", pb, "--config", cfg_file, "--budget", "12", "--falsify-budget", "8", "--json",
                               "--quiet", "--out", out});
  const json tj = parse(t);
  REQUIRE(tj["feasible"].get<bool>());
  const CliResult cs = run_cli({"certify", pb, "--gains", start_file, "--simulate", "--json"});
  const CliResult cr = run_cli({"certify", pb, "--gains", out, "--simulate", "--falsify-budget", "8", "--json"});
  const json sj = parse(cs), rj = parse(cr);
  CHECK(tj["start_verdict"] == sj["verdict"]);
  CHECK(tj["verdict"] == rj["verdict"]);
  CHECK(tj["verdict"]["parts"]["spec"]["status"] != "not_checked");
  CHECK(cr.exit_code == (rj["verdict"]["holds"].get<bool>() ? 0 : 1));
}

TEST_CASE("verdict: the default tune explains its start and says why its spec fails and what meets it",
          "[verdict][cli]") {
  TempDir dir;
  const std::string out = dir.file("tuned.yaml");
  const CliResult t = run_cli({"tune", data_path("problems/paper-case1.yaml"), "--out", out, "--quiet"});
  INFO(t.describe());
  REQUIRE(t.exit_code == 0);
  CHECK(read_text(out) == read_text(data_path("configs/tuned-paper-case1.yaml")));
  // The start gains' verdict beside the result: the paper's set misses (15) and the margins.
  CHECK_THAT(t.out, Contains("start (") && Contains(": misses (15), PM 35.8 deg, GM 5.0 dB, M_s 2.59); tuned: "));
  // The result's spec part ends the output: it fails over the uncertainty set where PM binds, and the same gains
  // with feedforward meet it (both measured over the same search).
  CHECK_THAT(t.out, Contains("  spec        FAILS        misses the spec: 6 of 6 named scenarios meet it"));
  CHECK_THAT(t.out, Contains("The spec fails where the margins bind (PM 45.0 deg at its target 45)"));
  CHECK_THAT(t.out, Contains("inverse-dynamics feedforward meet it"));
  // certify with the same search says the same, and exits 1 on it.
  const CliResult c = run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains", out, "--simulate",
                               "--falsify-budget", "500"});
  CHECK(c.exit_code == 1);
  CHECK_THAT(c.out, Contains("but the spec fails (spec rho -0.255; see the spec line)"));
  // The search needs the simulation.
  const CliResult bad = run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains", out,
                                 "--falsify-budget", "5"});
  CHECK(bad.exit_code == 2);
  CHECK(bad.err_lines() == 1);
  CHECK_THAT(bad.err, Contains("--falsify-budget: needs --simulate"));
}

TEST_CASE("verdict: compare gives each gain set certify's verdict, on every shipped set of one law", "[verdict][cli]") {
  const std::string pb = data_path("problems/paper-case1.yaml");
  const std::vector<std::string> files{"configs/tuned-paper-case1.yaml", "configs/paper-npdsmc.yaml",
                                       "configs/tuned-paper-case2.yaml"};
  std::vector<std::string> args{"compare", pb, "--json"};
  for (const auto& f : files) {
    args.push_back("--gains");
    args.push_back(data_path(f));
  }
  const CliResult c = run_cli(args);
  REQUIRE(c.exit_code == 0);
  const json cj = parse(c);
  REQUIRE(cj["controllers"].size() == files.size());
  bool some_hold = false, some_fail = false;
  for (std::size_t i = 0; i < files.size(); ++i) {
    const CliResult r = run_cli({"certify", pb, "--gains", data_path(files[i]), "--json"});
    const json rj = parse(r);
    INFO(files[i]);
    CHECK(cj["controllers"][i]["verdict"] == rj["verdict"]);  // the same object, part by part
    CHECK(cj["controllers"][i]["verdict_text"] == rj["verdict_text"]);
    CHECK(r.exit_code == (rj["verdict"]["holds"].get<bool>() ? 0 : 1));
    (rj["verdict"]["holds"].get<bool>() ? some_hold : some_fail) = true;
  }
  CHECK(some_hold);  // the shipped tuned set holds on its problem, the paper's set misses the margins
  CHECK(some_fail);
}
