// The figures show the bad news and the tables read as numbers: properties of the written gnuplot data and scripts
// (a failing bar has a visible height, the torque limit is drawn at the problem's limit, a scenario has one colour in
// every figure, integer tics on the delay sweep, the path view in the path's own plane), every CSV a report writes
// parses as floats in its value columns, and a report lists the warnings of its command.
#include "test_helpers.hpp"

#include <deltatune/fit/fit.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/plot.hpp>
#include <deltatune/report/report.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/theorem/certify.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>

namespace fs = std::filesystem;
using namespace deltatune;
using namespace deltatune::test;

namespace {

const report::Figure* figure_of(const report::Document& doc, const std::string& name) {
  for (const auto& s : doc.sections)
    for (const auto& b : s.blocks)
      if (const auto* f = std::get_if<report::Figure>(&b); f && f->name == name) return f;
  return nullptr;
}

/// Legend title -> colour of every titled series of a figure.
std::map<std::string, std::string> colours_by_title(const report::Figure& f) {
  std::map<std::string, std::string> m;
  for (const auto& p : f.panels)
    for (const auto& s : p.series)
      if (!s.title.empty()) m[s.title] = s.color;
  return m;
}

/// The certify job with simulate and traces on paper-case1 (scenario evidence, delay sweep, traced runs).
struct CertifiedCase {
  ProblemSetup setup{load_problem(data_path("problems/paper-case1.yaml"))};
  CertifyResult result;
  CertifiedCase() {
    CertifyOptions o;
    o.simulate = true;
    o.traces = true;
    result = certify(setup, load_gains(data_path("configs/paper-npdsmc.yaml"), setup.problem.robot.gear_ratio), o);
  }
};

/// A number with nothing after it (what pandas' float parser accepts; an empty field is a missing value).
bool is_number(const std::string& s) {
  if (s.empty()) return true;
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

/// The columns of report tables that hold names or words, not values.
const std::set<std::string> kTextColumns = {"run",       "status",       "scenario",   "inequality", "left side",
                                            "unit",      "verdict",      "expression", "term",       "bound",
                                            "source",    "how",          "parameter",  "note",       "clause",
                                            "A1",        "A2",           "gain",       "range",      "loop",
                                            "status after", "scenario added"};

/// Every CSV of a report folder: each column not in kTextColumns parses as floats. Returns the number of CSVs.
int check_numeric_csvs(const std::string& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".csv") continue;
    ++n;
    const std::string text = read_text(e.path().string());
    std::vector<std::vector<std::string>> rows;
    std::string cur;
    std::vector<std::string> row;
    bool quoted = false;
    for (char c : text) {  // a small RFC 4180 reader (quoted fields hold commas)
      if (quoted) {
        if (c == '"') quoted = false;
        else cur += c;
      } else if (c == '"') {
        quoted = true;
      } else if (c == ',') {
        row.push_back(cur);
        cur.clear();
      } else if (c == '\n') {
        row.push_back(cur);
        cur.clear();
        rows.push_back(row);
        row.clear();
      } else {
        cur += c;
      }
    }
    REQUIRE(!rows.empty());
    const auto& header = rows.front();
    for (std::size_t r = 1; r < rows.size(); ++r) {
      REQUIRE(rows[r].size() == header.size());
      for (std::size_t c = 0; c < header.size(); ++c) {
        if (kTextColumns.count(header[c])) continue;
        INFO(e.path().filename().string() << " row " << r << " column '" << header[c] << "': '" << rows[r][c] << "'");
        CHECK(is_number(rows[r][c]));
      }
    }
  }
  return n;
}

}  // namespace

TEST_CASE("A failing inequality's bar has a visible height and a FAILS label, the true margin stays in the CSV",
          "[report-figures]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  CertifyResult r;
  std::size_t k = 0;
  for (const auto& [id, lhs, rhs] :
       {std::tuple{"15", 1.0, 1.0002}, std::tuple{"16", 3.0, 1.0}, std::tuple{"17", 2.0, 1.5}}) {
    InequalityCheck& q = r.certificate.inequalities[k++];
    q.id = id;
    q.lhs = lhs;
    q.rhs = rhs;
    q.margin = lhs - rhs;
    q.holds = q.margin > 0;
  }
  report::CertifyReportInput in;
  in.setup = &setup;
  in.result = &r;
  const report::Document doc = report::certify_report(in);
  const report::Figure* f = figure_of(doc, "certify_margins");
  REQUIRE(f != nullptr);
  const auto& rows = f->data.rows;
  REQUIRE(rows.size() == 3);
  const double true_pct = 100.0 * (1.0 - 1.0002) / 2.0002;  // -0.01 %: a zero-height bar before
  CHECK(rows[0][1] == Approx(true_pct));
  CHECK(std::isnan(rows[0][2]));   // not a "holds" bar
  CHECK(rows[0][3] <= -3.0);       // the failing bar is drawn at least 3 % tall, downwards
  CHECK(rows[1][2] == Approx(100.0 * 2.0 / 4.0));  // a holding bar keeps its height
  const std::string gp = report::gnuplot_script(*f);
  CHECK(gp.find("set label 'FAILS' at 1, -3 ") != std::string::npos);
  // An absolute bar width: a relative one comes from a series' own point spacing, zero for a lone failing bar.
  CHECK(gp.find("set boxwidth 0.6 absolute") != std::string::npos);
  CHECK(gp.find("relative") == std::string::npos);
}

TEST_CASE("Torque plots draw +-torque limit at the problem's limit, inside the y range", "[report-figures]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  const GainsFile g = load_gains(data_path("configs/paper-npdsmc.yaml"), setup.problem.robot.gear_ratio);
  SimOptions o = setup.problem.sim;
  o.record_trace = true;
  report::RunReportInput in;
  in.setup = &setup;
  in.scenario = setup.problem.scenarios.front().name;
  in.command = "simulate";
  const auto runs = compare_controllers(setup, setup.problem.scenarios.front(), {{ControllerType::npdsmc, g}}, o);
  in.runs = runs;
  const report::Document doc = report::run_report(in);
  const report::Figure* f = figure_of(doc, "torques");
  REQUIRE(f != nullptr);
  const double lim = setup.problem.scenarios.front().plant.loop.torque_limit;
  REQUIRE(lim == Approx(3.4));  // independent of the code under test: paper-case1's documented limit
  REQUIRE(f->panels.size() == 3);
  for (const auto& p : f->panels) {
    std::set<double> at;
    for (const auto& l : p.lines)
      if (!l.vertical) at.insert(l.value);
    CHECK(at == std::set<double>{-lim, lim});
    CHECK(p.y_min < -lim);
    CHECK(p.y_max > lim);
  }
  const std::string gp = report::gnuplot_script(*f);
  CHECK(gp.find(fmt::format("{:.9g} with lines", lim)) != std::string::npos);
  CHECK(gp.find(fmt::format("{:.9g} with lines", -lim)) != std::string::npos);
  CHECK(gp.find("torque limit +-3.4 N m") != std::string::npos);
  // The path of paper-case1 spreads most in x and z (0.12 m and 0.07 m against 0.06 m in y): the x-z view.
  CHECK(figure_of(doc, "path_xz") != nullptr);
}

TEST_CASE("One colour per scenario across every figure of the certify report", "[report-figures]") {
  const CertifiedCase c;
  report::CertifyReportInput in;
  in.setup = &c.setup;
  in.result = &c.result;
  const report::Document doc = report::certify_report(in);
  std::vector<const report::Figure*> figs;
  for (const char* n : {"certify_qdot", "certify_d", "certify_delay_sweep"}) {
    const report::Figure* f = figure_of(doc, n);
    INFO(n);
    REQUIRE(f != nullptr);
    figs.push_back(f);
  }
  std::map<std::string, std::string> first;  // scenario -> colour, from the first figure naming it
  std::set<std::string> colours;
  int compared = 0;
  for (const auto* f : figs)
    for (const auto& [title, colour] : colours_by_title(*f)) {
      bool scenario = false;
      for (const auto& s : c.setup.problem.scenarios) scenario = scenario || s.name == title;
      if (!scenario) continue;
      INFO(f->name << ": " << title);
      if (first.count(title)) {
        CHECK(first[title] == colour);
        ++compared;
      } else {
        first[title] = colour;
        colours.insert(colour);
      }
    }
  CHECK(compared >= 6);                        // the scenarios appear in more than one figure
  CHECK(colours.size() == first.size());       // distinct scenarios, distinct colours
  const report::Figure* sweep = figs[2];
  const std::string gp = report::gnuplot_script(*sweep);
  CHECK(gp.find("set format x \"%.0f\"") != std::string::npos);  // integer tics on a delay count
  const auto& sw = *c.result.certificate.delay_sweep;
  const auto& p = sweep->panels.front();
  CHECK(p.x_min < 0);
  CHECK(p.x_max > sw.predicted_first_unstable);  // the predicted-unstable line lies inside the frame
  bool pred = false;
  for (const auto& l : p.lines) pred = pred || (l.vertical && l.value == sw.predicted_first_unstable);
  CHECK(pred);
}

TEST_CASE("The delay sweep marks each scenario's first event and keeps a far predicted delay in view",
          "[report-figures]") {
  DelaySweep sw;
  sw.required_delay = 2;
  sw.predicted_first_unstable = 7;
  DelaySweepScenario s;
  s.scenario = "nominal";
  s.delays = {1, 2, 3};
  s.rmse = {1e-3, 1.1e-3, 3e-3};
  s.first_event_delay = 3;
  s.event = "rmse doubled";
  sw.scenarios = {s};
  const report::Figure f = report::delay_sweep_figure(sw, "sweep", "t", {"#123456"});
  const auto& p = f.panels.front();
  CHECK(p.x_max >= 7.5);
  REQUIRE(p.marks.size() == 1);
  CHECK(p.marks[0].x == 3);
  CHECK(p.marks[0].y == Approx(3.0));
  CHECK(p.marks[0].text == "rmse doubled");
  CHECK(p.series.front().color == "#123456");
  CHECK(f.data.rows.size() == 8);  // delays 0..7: integer rows up to the predicted delay
}

TEST_CASE("A circle at constant z is shown in the x-y plane", "[report-figures]") {
  TempDir dir;
  std::string yaml = read_text(data_path("problems/paper-case1.yaml"));
  const auto a = yaml.find("  start: [0.0, 0.0, -0.37]");
  const auto b = yaml.find("\nscenarios:");
  REQUIRE(a != std::string::npos);
  REQUIRE(b != std::string::npos);
  yaml = yaml.substr(0, a) +
         "  start: [0.05, 0.0, -0.40]\n  v_max: 1.0\n  a_max: 15.0\n  profile: parabolic\n  hold_end: 0.05\n"
         "  segments:\n"
         "    - {type: semi_ellipse, to: [-0.05, 0.0, -0.40], height: 0.05, bulge: [0, 1, 0]}\n"
         "    - {type: semi_ellipse, to: [0.05, 0.0, -0.40], height: 0.05, bulge: [0, -1, 0]}\n" +
         yaml.substr(b);
  const std::string problem = dir.write("circle.yaml", yaml);
  const auto r = run_cli({"simulate", problem, "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(fs::exists(dir.file("rep/path_xy.csv")));
  CHECK_FALSE(fs::exists(dir.file("rep/path_xz.csv")));
  const std::string gp = read_text(dir.file("rep/path_xy.gp"));
  CHECK(gp.find("set size ratio -1") != std::string::npos);  // equal scales
  CHECK(gp.find("set xlabel 'x [mm]'") != std::string::npos);
  CHECK(gp.find("set ylabel 'y [mm]'") != std::string::npos);
  CHECK(read_text(dir.file("rep/path_3d.gp")).find("set view equal xyz") != std::string::npos);
}

TEST_CASE("Every CSV of the compare, certify and tune reports reads as numbers in its value columns",
          "[report-figures]") {
  TempDir dir;
  const std::string pb = data_path("problems/paper-case1.yaml");
  const std::vector<std::vector<std::string>> cmds = {
      {"compare", pb, "--report", dir.file("compare")},
      {"certify", pb, "--gains", data_path("configs/paper-npdsmc.yaml"), "--simulate", "--report", dir.file("certify")},
      {"tune", pb, "--budget", "12", "--quiet", "--out", dir.file("g.yaml"), "--report", dir.file("tune")},
      {"margins", pb, "--gains", data_path("configs/paper-npdsmc.yaml"), "--report", dir.file("margins")}};
  for (const auto& cmd : cmds) {
    const auto r = run_cli(cmd);
    INFO(r.describe());
    REQUIRE((r.exit_code == 0 || r.exit_code == 1));
    const int n = check_numeric_csvs(cmd.back());
    CHECK(n >= 4);
  }
  // The tables with units in their headers, not in their cells.
  const std::string metrics = read_text(dir.file("compare/metrics.csv"));
  CHECK(metrics.rfind("run,rmse_x_mm,rmse_y_mm,rmse_z_mm,rmse_mm,max_error_mm,peak_torque_Nm,chattering_Nm,status\n",
                      0) == 0);
  const std::string scen = read_text(dir.file("tune/tune_scenarios.csv"));
  CHECK(scen.rfind("scenario,rmse_before_mm,rmse_after_mm,peak_torque_after_Nm,chattering_after_Nm,status after\n",
                   0) == 0);
  CHECK(scen.find(" m,") == std::string::npos);
  // One precision for the control period: "1 ms", never "1.0000000000000002 ms".
  const std::string md = read_text(dir.file("compare/report.md"));
  CHECK(md.find("control period 1 ms") != std::string::npos);
  CHECK(md.find("00000000") == std::string::npos);
}

TEST_CASE("A report lists its command's warnings at the top, in HTML and Markdown", "[report-figures]") {
  TempDir dir;
  report::Document doc;
  doc.title = "t";
  doc.warnings = {"uneven time stamps: 3 gaps", "a second warning"};
  doc.add_section("S").paragraph("p");
  report::ReportOptions o;
  o.plots = false;
  report::write_report(doc, dir.file("rep"), o);
  const std::string html = read_text(dir.file("rep/index.html"));
  const std::string md = read_text(dir.file("rep/report.md"));
  for (const auto& w : doc.warnings) {
    CHECK(html.find("<li>" + w + "</li>") != std::string::npos);
    CHECK(md.find("- " + w + "\n") != std::string::npos);
  }
  CHECK(html.find("Warnings") < html.find("<h2"));  // before the first section
  // fit's warnings (what `fit` prints on stderr) are the fit report's.
  FitSummary fs;
  fs.warnings = {"3 glitches in column tau2 replaced", "the window is short"};
  report::FitReportInput fin;
  fin.summary = &fs;
  CHECK(report::fit_report(fin).warnings == fs.warnings);
  // simulate's saturation warning: the same text as the console's.
  Metrics m;
  m.saturated_fraction = 0.123;
  CHECK(report::saturation_warning(m) == "12.3 % of the control steps have a joint at the torque limit");
  m.saturated_fraction = 0.05;
  CHECK(report::saturation_warning(m).empty());
}

TEST_CASE("compare --gains A --gains B runs two sets of one law side by side, labelled from the files or --label",
          "[report-figures]") {
  TempDir dir;
  const std::string pb = data_path("problems/paper-case1.yaml");
  const std::string a = data_path("configs/paper-npdsmc.yaml"), b = data_path("configs/tuned-paper-case1.yaml");
  const auto r = run_cli({"compare", pb, "--gains", a, "--gains", b, "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  // Both NPD-SMC: the labels are the file stems, the table has one row per set, the figures one curve per set.
  CHECK(r.out.find("\npaper-npdsmc ") != std::string::npos);
  CHECK(r.out.find("\ntuned-paper-case1 ") != std::string::npos);
  CHECK(r.out.find("tuned-paper-case1 changes RMSE by") != std::string::npos);
  const std::string err = read_text(dir.file("rep/error_x.csv"));
  CHECK(err.rfind("t_s,paper-npdsmc_e_x_mm,tuned-paper-case1_e_x_mm\n", 0) == 0);
  const std::string gp = read_text(dir.file("rep/error_x.gp"));
  CHECK(gp.find("title 'paper-npdsmc'") != std::string::npos);
  CHECK(gp.find("lc rgb '#2ca02c' title 'paper-npdsmc'") !=
        std::string::npos);  // the first NPD-SMC set keeps the law's colour
  const auto j = run_cli({"compare", pb, "--gains", a, "--gains", b, "--label", "paper", "--label", "tuned", "--json"});
  INFO(j.describe());
  REQUIRE(j.exit_code == 0);
  const auto doc = nlohmann::json::parse(j.out);
  REQUIRE(doc["controllers"].size() == 2);
  CHECK(doc["controllers"][0]["label"] == "paper");
  CHECK(doc["controllers"][1]["label"] == "tuned");
  CHECK(doc["controllers"][0]["name"] == "npdsmc");
  CHECK(doc["controllers"][1]["name"] == "npdsmc");
  CHECK(doc["controllers"][0]["rmse"].get<double>() != doc["controllers"][1]["rmse"].get<double>());
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"compare", pb, "--gains", a, "--npd", a},
        std::vector<std::string>{"compare", pb, "--gains", a, "--gains", b, "--label", "one"},
        std::vector<std::string>{"compare", pb, "--gains", a, "--gains", b, "--label", "x", "--label", "x"},
        std::vector<std::string>{"compare", pb, "--label", "x"}}) {
    const auto e = run_cli(bad);
    INFO(e.describe());
    CHECK(e.exit_code == 2);
    CHECK(e.err_lines() == 1);
  }
}
