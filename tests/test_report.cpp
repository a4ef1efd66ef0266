// Reports and plots: every report writes its files; every image referenced from index.html exists and is
// a valid PNG of plausible size; every plot's CSV has the expected columns and row count; the report tables are
// the console tables; a missing (or failing) gnuplot leaves tables, CSVs and scripts and says why, no crash.
#include "test_helpers.hpp"

#include <deltatune/fit/fit.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/plot.hpp>
#include <deltatune/report/report.hpp>
#include <deltatune/report/reports.hpp>
#include <deltatune/report/tables.hpp>
#include <deltatune/sim/experiment.hpp>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <regex>
#include <set>
#include <sys/stat.h>

namespace fs = std::filesystem;
using namespace deltatune;
using namespace deltatune::test;

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::vector<std::string> lines_of(const std::string& s) {
  auto v = split(s, '\n');
  if (!v.empty() && v.back().empty()) v.pop_back();
  return v;
}

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

Csv read_csv(const std::string& path) {
  Csv c;
  const auto ls = lines_of(read_text(path));
  REQUIRE_FALSE(ls.empty());
  c.header = split(ls[0], ',');
  for (std::size_t i = 1; i < ls.size(); ++i) c.rows.push_back(split(ls[i], ','));
  return c;
}

std::vector<std::string> matches(const std::string& text, const std::string& re) {
  std::vector<std::string> out;
  const std::regex r(re);
  for (auto it = std::sregex_iterator(text.begin(), text.end(), r); it != std::sregex_iterator(); ++it)
    out.push_back((*it)[1]);
  return out;
}

/// Every <img src> of index.html: a relative path to an existing, valid PNG (8-byte signature, IHDR with a
/// plausible size: 200-4000 px each side; > 1 kB). Returns the image names.
std::set<std::string> check_images(const std::string& dir) {
  const std::string html = read_text((fs::path(dir) / "index.html").string());
  std::set<std::string> names;
  for (const auto& src : matches(html, "<img src=\"([^\"]+)\"")) {
    INFO("image " << src);
    CHECK(src.find('/') == std::string::npos);  // beside index.html: relative, offline
    const std::string p = (fs::path(dir) / src).string();
    REQUIRE(fs::exists(p));
    CHECK(fs::file_size(p) > 1024);
    int w = 0, h = 0;
    REQUIRE(report::read_png_size(p, &w, &h));
    CHECK(w >= 200);
    CHECK(w <= 4000);
    CHECK(h >= 200);
    CHECK(h <= 4000);
    names.insert(src);
  }
  return names;
}

/// index.html uses nothing from the network and no scripts; report.md shows the same images.
void check_self_contained(const std::string& dir) {
  const std::string html = read_text((fs::path(dir) / "index.html").string());
  CHECK(html.find("<script") == std::string::npos);
  CHECK(html.find("<link") == std::string::npos);
  CHECK(html.find("http://") == std::string::npos);
  CHECK(html.find("https://") == std::string::npos);
  CHECK(html.find("@import") == std::string::npos);
  CHECK(html.find("url(") == std::string::npos);
  const std::string md = read_text((fs::path(dir) / "report.md").string());
  const auto hi = matches(html, "<img src=\"([^\"]+)\"");
  const auto mi = matches(md, "!\\[[^\\]]*\\]\\(([^)]+)\\)");
  CHECK(std::set<std::string>(hi.begin(), hi.end()) == std::set<std::string>(mi.begin(), mi.end()));
  CHECK(hi.size() == mi.size());
}

bool gnuplot_available() { return report::find_gnuplot().found; }

/// Runs the CLI with PATH replaced, for "gnuplot missing".
CliResult run_cli_with_path(const std::vector<std::string>& args, const std::string& path_value,
                            const std::string& cwd = "") {
  return run_cli(args, cwd, &path_value);
}

/// The three paper gain sets on paper-case1's nominal scenario, traced.
std::vector<ControllerRun> paper_runs(const ProblemSetup& setup) {
  const double rg = setup.problem.robot.gear_ratio;
  std::vector<std::pair<ControllerType, GainsFile>> sets{
      {ControllerType::npd, load_gains(data_path("configs/paper-npd.yaml"), rg)},
      {ControllerType::pdsmc, load_gains(data_path("configs/paper-pdsmc.yaml"), rg)},
      {ControllerType::npdsmc, load_gains(data_path("configs/paper-npdsmc.yaml"), rg)}};
  SimOptions o = setup.problem.sim;
  o.record_trace = true;
  return compare_controllers(setup, setup.problem.scenarios.front(), sets, o);
}

std::size_t ceil_div(std::size_t n, std::size_t k) { return (n + k - 1) / k; }

}  // namespace

TEST_CASE("A data table writes its header and rows as CSV, a NaN as an empty field", "[report]") {
  report::DataTable t;
  t.columns = {"t_s", "a_mm", "b_mm"};
  t.rows = {{0.0, 1.5, 2.0}, {0.001, std::numeric_limits<double>::quiet_NaN(), -3.25}};
  CHECK(t.to_csv() == "t_s,a_mm,b_mm\n0,1.5,2\n0.001,,-3.25\n");
  CHECK(t.column("b_mm") == 2);
  CHECK_THROWS_AS(t.column("nope"), std::invalid_argument);
}

TEST_CASE("The metrics table prints tracking errors in mm and torques in N m, its CSV numbers only", "[report]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  const auto runs = paper_runs(setup);
  std::string expected =
      fmt::format("{:<9} {:>12} {:>12} {:>12} {:>12} {:>12} {:>11} {:>10}  {}\n", "", "RMSE_x [mm]", "RMSE_y [mm]",
                  "RMSE_z [mm]", "RMSE [mm]", "max err [mm]", "peak [N m]", "chat [N m]", "status");
  std::string csv = "run,rmse_x_mm,rmse_y_mm,rmse_z_mm,rmse_mm,max_error_mm,peak_torque_Nm,chattering_Nm,status\n";
  for (const auto& r : runs) {
    const Metrics& m = r.result.metrics;
    expected += fmt::format("{:<9} {:>12.4f} {:>12.4f} {:>12.4f} {:>12.4f} {:>12.4f} {:>11.3f} {:>10.4f}  {}\n",
                            r.label, 1e3 * m.rmse_x, 1e3 * m.rmse_y, 1e3 * m.rmse_z, 1e3 * m.rmse, 1e3 * m.max_error,
                            m.peak_torque, m.chattering, "ok");
    csv += fmt::format("{},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.3f},{:.4f},ok\n", r.label, 1e3 * m.rmse_x,
                       1e3 * m.rmse_y, 1e3 * m.rmse_z, 1e3 * m.rmse, 1e3 * m.max_error, m.peak_torque, m.chattering);
  }
  CHECK(report::metrics_table(runs).to_text() == expected);
  CHECK(report::metrics_table(runs).to_csv() == csv);
}

TEST_CASE("A text table pads every column but the last to its widest cell", "[report]") {
  report::TextTable t;
  t.columns = {{"scenario", 6, true, ""}, {"v", 4}, {"note", 0, true, "  "}};
  t.rows = {{"a-very-long-scenario-name", "1.5", "x"}, {"b", "22.25", "y"}};
  CHECK(t.to_text() == "scenario                      v  note\n"
                       "a-very-long-scenario-name   1.5  x\n"
                       "b                         22.25  y\n");
}

TEST_CASE("A gnuplot script reads its CSV, skips the header and draws every series with its title and colour",
          "[report]") {
  report::Figure f;
  f.name = "demo";
  f.title = "Demo \"quoted\"";
  f.data.columns = {"t_s", "y_mm"};
  f.data.rows = {{0, 1}, {1, 2}};
  report::Panel p;
  p.xlabel = "t [s]";
  p.ylabel = "y [mm]";
  report::Series s;
  s.title = "NPD";
  s.color = report::series_color("NPD");
  s.x = 0;
  s.y = 1;
  p.series.push_back(s);
  report::RefLine l;
  l.title = "l_d";
  l.value = 1.5;
  p.lines.push_back(l);
  f.panels.push_back(p);
  std::string err;
  REQUIRE(report::is_valid(f, &err));
  const std::string gp = report::gnuplot_script(f);
  // Every text single-quoted (gnuplot expands backquotes in double quotes); a quote is the constant "'".
  CHECK(gp.find("plot 'demo.csv' skip 1 using 1:2") != std::string::npos);
  CHECK(gp.find("title 'NPD'") != std::string::npos);
  CHECK(gp.find("lc rgb '#2ca02c'") == std::string::npos);       // NPD is blue, not NPD-SMC's green
  CHECK(gp.find(report::series_color("NPD")) != std::string::npos);
  CHECK(gp.find("set xlabel 't [s]'") != std::string::npos);
  CHECK(gp.find("'Demo \"quoted\"'") != std::string::npos);
  CHECK(gp.find("1.5 with lines") != std::string::npos);  // the reference line and its legend entry
  // Column out of range: invalid, named.
  f.panels[0].series[0].y = 5;
  CHECK_FALSE(report::is_valid(f, &err));
  CHECK(err.find("demo") != std::string::npos);
  // Each controller keeps one colour everywhere, and they differ.
  const std::set<std::string> colors{report::series_color("NPD"), report::series_color("PD-SMC"),
                                     report::series_color("NPD-SMC"), report::series_color("PD")};
  CHECK(colors.size() == 4);
}

TEST_CASE("A compare report writes tables, CSVs with the expected columns and rows, scripts and valid PNGs",
          "[report]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  report::RunReportInput in;
  in.setup = &setup;
  in.scenario = setup.problem.scenarios.front().name;
  in.runs = paper_runs(setup);
  in.stride = 3;
  const std::size_t n = in.runs.front().result.trace->t.size();
  REQUIRE(n > 100);
  TempDir dir;
  const auto sum = report::write_report(report::run_report(in), dir.path(), {});

  for (const char* f : {"index.html", "report.md", "metrics.csv"}) CHECK(fs::exists(dir.file(f)));
  CHECK(sum.figures == 7);
  for (const char* name : {"error_x", "error_y", "error_z", "torques", "path_3d", "path_xz", "sliding"}) {
    INFO(name);
    CHECK(fs::exists(dir.file(std::string(name) + ".csv")));
    CHECK(fs::exists(dir.file(std::string(name) + ".gp")));
  }
  // Error figures: t_s and one column per controller, every 3rd sample.
  for (const char* ax : {"x", "y", "z"}) {
    const Csv c = read_csv(dir.file(std::string("error_") + ax + ".csv"));
    CHECK(c.header == std::vector<std::string>{"t_s", fmt::format("NPD_e_{}_mm", ax), fmt::format("PD-SMC_e_{}_mm", ax),
                                               fmt::format("NPD-SMC_e_{}_mm", ax)});
    CHECK(c.rows.size() == ceil_div(n, 3));
    // Row k is sample 3k: its time and its error, in mm.
    const auto& tr = *in.runs[0].result.trace;
    const std::size_t k = c.rows.size() / 2;
    const int a = ax[0] - 'x';
    CHECK(std::stod(c.rows[k][0]) == Approx(tr.t[3 * k]).margin(1e-9));  // 9 significant digits in the CSV
    CHECK(std::stod(c.rows[k][1]) == Approx(1e3 * (tr.x_d[3 * k][a] - tr.x[3 * k][a])).epsilon(1e-7).margin(1e-9));
  }
  // Path figures: desired then each controller's x, y, z in mm.
  for (const char* f : {"path_3d", "path_xz"}) {
    const Csv c = read_csv(dir.file(std::string(f) + ".csv"));
    CHECK(c.header.size() == 1 + 3 + 3 * 3);
    CHECK(c.header[1] == "desired_x_mm");
    CHECK(c.header[12] == "NPD-SMC_z_mm");
    CHECK(c.rows.size() == ceil_div(n, 3));
  }
  // Torques and s: mean, min, max per controller and joint over windows of an even number of samples.
  for (const char* f : {"torques", "sliding"}) {
    const Csv c = read_csv(dir.file(std::string(f) + ".csv"));
    CHECK(c.header.size() == 1 + 3 * 3 * 3);
    const std::size_t rows = c.rows.size();
    CHECK(rows >= n / 40);
    CHECK(rows <= n / 2 + 1);
    for (const auto& r : c.rows) {
      REQUIRE(r.size() == c.header.size());
      for (std::size_t i = 1; i + 2 < r.size(); i += 3) {
        const double mean = std::stod(r[i]), lo = std::stod(r[i + 1]), hi = std::stod(r[i + 2]);
        CHECK(lo <= mean + 1e-9);  // 9 significant digits
        CHECK(mean <= hi + 1e-9);
      }
    }
  }
  CHECK(read_csv(dir.file("torques.csv")).header[1] == "NPD_tau1_Nm_mean");
  CHECK(read_csv(dir.file("sliding.csv")).header[3] == "NPD_s1_radps_max");
  check_self_contained(dir.path());
  if (!gnuplot_available()) {
    WARN("gnuplot not installed: PNG checks skipped (scripts/bootstrap installs gnuplot-nox)");
    CHECK(sum.plots_skipped);
    return;
  }
  CHECK(sum.plots_made == 7);
  CHECK(sum.plot_errors.empty());
  CHECK(check_images(dir.path()).size() == 7);
}

TEST_CASE("Without gnuplot a report keeps its tables, CSVs and scripts and says plots were skipped and why",
          "[report]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  report::RunReportInput in;
  in.setup = &setup;
  in.scenario = "nominal";
  in.runs = paper_runs(setup);
  TempDir dir;
  report::ReportOptions o;
  o.gnuplot = dir.file("no-such-gnuplot");
  const auto sum = report::write_report(report::run_report(in), dir.path(), o);
  CHECK(sum.plots_skipped);
  CHECK(sum.plots_made == 0);
  CHECK(sum.plot_note.find("plots skipped: gnuplot not found") != std::string::npos);
  CHECK(sum.console_line().find("plots skipped: gnuplot not found") != std::string::npos);
  for (const auto& e : dir.entries()) CHECK(fs::path(e).extension() != ".png");
  for (const char* f :
       {"index.html", "report.md", "metrics.csv", "error_x.csv", "error_x.gp", "torques.csv", "sliding.csv"})
    CHECK(fs::exists(dir.file(f)));
  const std::string html = read_text(dir.file("index.html")), md = read_text(dir.file("report.md"));
  CHECK(html.find("<img") == std::string::npos);
  CHECK(html.find("plots skipped: gnuplot not found") != std::string::npos);
  CHECK(md.find("plots skipped: gnuplot not found") != std::string::npos);
  CHECK(html.find("<td>") != std::string::npos);  // the tables are still there
  CHECK(html.find("error_x.csv") != std::string::npos);
}

TEST_CASE("A gnuplot that fails on a figure is reported per figure and leaves no broken PNG", "[report]") {
  TempDir bin;
  // A stand-in that starts (--version) but fails on every script, as a broken installation would.
  const std::string fake =
      bin.write("gnuplot",
                "#!/bin/sh\nif [ \"$1\" = \"--version\" ]; then echo 'gnuplot 0.0 (fake)'; exit 0; fi\n"
                "echo 'line 1: fake error: unknown terminal' >&2\nexit 1\n");
  ::chmod(fake.c_str(), 0755);
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  report::RunReportInput in;
  in.setup = &setup;
  in.scenario = "nominal";
  in.runs = paper_runs(setup);
  in.runs.resize(1);
  TempDir dir;
  report::ReportOptions o;
  o.gnuplot = fake;
  const auto sum = report::write_report(report::run_report(in), dir.path(), o);
  CHECK_FALSE(sum.plots_skipped);
  CHECK(sum.plots_made == 0);
  CHECK(sum.plot_errors.size() == 7);
  CHECK(sum.plot_errors.front().find("fake error") != std::string::npos);
  for (const auto& e : dir.entries()) {
    CHECK(fs::path(e).extension() != ".png");
    CHECK(e.find(".part") == std::string::npos);
  }
  CHECK(read_text(dir.file("index.html")).find("not drawn: gnuplot exit code 1") != std::string::npos);
}

TEST_CASE("compare --report: the report's table is the console table, cell for cell, and the plots are valid",
          "[report]") {
  TempDir dir;
  const std::string out = dir.file("cmp");
  const auto r = run_cli({"compare", data_path("problems/paper-case1.yaml"), "--report", out});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("Report: " + out + "/index.html") != std::string::npos);
  const std::string md = read_text(out + "/report.md"), html = read_text(out + "/index.html");
  int rows = 0;
  for (const auto& line : lines_of(r.out)) {
    if (line.rfind("NPD ", 0) != 0 && line.rfind("PD-SMC ", 0) != 0 && line.rfind("NPD-SMC ", 0) != 0) continue;
    if (line.find("changes RMSE") != std::string::npos) continue;
    std::istringstream is(line);
    std::vector<std::string> cells;
    for (std::string c; is >> c;) cells.push_back(c);
    REQUIRE(cells.size() == 9);
    std::string md_row = "|", html_row = "<tr>";
    for (std::size_t i = 0; i < cells.size(); ++i) {
      md_row += " " + cells[i] + " |";
      html_row += (i == 0 || i == 8 ? "<td class=\"l\">" : "<td>") + cells[i] + "</td>";
    }
    INFO(md_row);
    CHECK(md.find(md_row + "\n") != std::string::npos);
    CHECK(html.find(html_row + "</tr>") != std::string::npos);
    ++rows;
  }
  CHECK(rows == 3);
  // The line under the console table is in the report too.
  const auto pos = r.out.find("NPD-SMC changes RMSE by");
  REQUIRE(pos != std::string::npos);
  CHECK(md.find(r.out.substr(pos, r.out.find('\n', pos) - pos)) != std::string::npos);
  check_self_contained(out);
  if (gnuplot_available()) CHECK(check_images(out).size() == 7);
}

TEST_CASE("simulate --report: one curve per figure, CSV rows match the trace of --out", "[report]") {
  TempDir dir;
  const auto r = run_cli({"simulate", data_path("problems/paper-case1.yaml"), "--controller", "npdsmc", "--out",
                          dir.file("o"), "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const std::size_t n = lines_of(read_text(dir.file("o/trace.csv"))).size() - 1;
  const int k = report::auto_stride(n);
  const Csv c = read_csv(dir.file("rep/error_z.csv"));
  CHECK(c.header == std::vector<std::string>{"t_s", "NPD-SMC_e_z_mm"});
  CHECK(c.rows.size() == ceil_div(n, static_cast<std::size_t>(k)));
  CHECK(read_csv(dir.file("rep/path_3d.csv")).header.size() == 7);
  CHECK(read_csv(dir.file("rep/torques.csv")).header.size() == 10);
  // The RMS torque line under the console table is in the report.
  const auto pos = r.out.find("RMS torque");
  REQUIRE(pos != std::string::npos);
  CHECK(read_text(dir.file("rep/report.md")).find(r.out.substr(pos, r.out.find('\n', pos) - pos)) != std::string::npos);
  if (gnuplot_available()) CHECK(check_images(dir.file("rep")).size() == 7);
}

TEST_CASE("compare --report with gnuplot missing from PATH still writes tables and CSVs and says why", "[report]") {
  TempDir empty, dir;
  const std::string out = dir.file("cmp");
  const auto r = run_cli_with_path({"compare", data_path("problems/paper-case1.yaml"), "--report", out}, empty.path());
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(r.out.find("plots skipped: gnuplot not found: no executable 'gnuplot' on PATH") != std::string::npos);
  for (const char* f : {"index.html", "report.md", "metrics.csv", "error_x.csv", "error_y.csv", "error_z.csv",
                        "torques.csv", "path_3d.csv", "path_xz.csv", "sliding.csv", "sliding.gp"})
    CHECK(fs::exists(out + "/" + f));
  CHECK_FALSE(fs::exists(out + "/error_x.png"));
  CHECK(read_text(out + "/index.html").find("plots skipped") != std::string::npos);
  CHECK(read_csv(out + "/metrics.csv").rows.size() == 3);
}

TEST_CASE("A bare --report writes reports/PROBLEM-COMMAND under the working folder", "[report]") {
  TempDir cwd;
  const auto r = run_cli({"compare", data_path("problems/paper-case1.yaml"), "--report"}, cwd.path());
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  CHECK(fs::exists(cwd.file("reports/paper-case1-compare/index.html")));
  CHECK(fs::exists(cwd.file("reports/paper-case1-compare/report.md")));
}

TEST_CASE("tune --report: cost and constraint CSVs have one row per evaluation, and the before/after plot",
          "[report]") {
  TempDir dir;
  const auto r = run_cli({"tune", data_path("problems/paper-case1.yaml"), "--budget", "24", "--json", "--out",
                          dir.file("g.yaml"), "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));  // 1: no certified set in so few evaluations, still a report
  const auto j = nlohmann::json::parse(r.out);      // stdout stays pure JSON; the report line goes to stderr
  CHECK(r.err.find("Report: " + dir.file("rep") + "/index.html") != std::string::npos);
  const long evals = j["evaluations"].get<long>();
  const Csv cost = read_csv(dir.file("rep/tune_cost.csv"));
  CHECK(cost.header == std::vector<std::string>{"eval", "cost_m", "feasible", "cost_feasible_m", "cost_infeasible_m",
                                                "best_feasible_m"});
  CHECK(static_cast<long>(cost.rows.size()) == evals);
  const Csv cons = read_csv(dir.file("rep/tune_constraints.csv"));
  // eval + (15), (16), (17), two orderings, saturation, Assumption 1, and the margins: pm, gm, ms, stability, extra
  // delay
  CHECK(cons.header.size() == 13);
  CHECK(cons.header[1] == "margin_c15");
  CHECK(static_cast<long>(cons.rows.size()) == evals);
  const Csv err = read_csv(dir.file("rep/tune_error.csv"));
  CHECK(err.header.size() == 1 + 2 * 3);
  CHECK(err.header[1] == "before__start_gains__e_x_mm");
  for (const char* f : {"tune_scenarios.csv", "tune_gains.csv", "certificate.csv"})
    CHECK(fs::exists(dir.file("rep/") + f));
  CHECK(read_csv(dir.file("rep/tune_gains.csv")).rows.size() == 13);  // the twelve gains of (10), (13), (14) and phi
  check_self_contained(dir.file("rep"));
  // cost, constraints, error; and with the margins of the result its Nyquist curve and delay sweep
  if (gnuplot_available())
    CHECK(check_images(dir.file("rep")).size() == (j.contains("margins") && !j["margins"].is_null() ? 5 : 3));
}

TEST_CASE("tune --report: the console's scenario table and certificate lines are the report's cells", "[report]") {
  TempDir dir;
  const auto r = run_cli({"tune", data_path("problems/paper-case1.yaml"), "--budget", "16", "--quiet", "--out",
                          dir.file("g.yaml"), "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));
  const std::string md = read_text(dir.file("rep/report.md"));
  const std::regex cert(R"(^  \((\d+)\) (.{16}) +(\S+) > +(\S+)   margin +(\S+) (.+)  (holds|FAILS)$)");
  int scenarios = 0, inequalities = 0;
  for (const auto& line : lines_of(r.out)) {
    std::smatch m;
    if (std::regex_match(line, m, cert)) {
      std::string name = m[2], unit = m[6];
      name.erase(name.find_last_not_of(' ') + 1);
      unit.erase(unit.find_last_not_of(' ') + 1);  // the unit column is as wide as the widest unit
      const std::string row = fmt::format("| ({}) | {} | {} | {} | {} | {} | {} |", m[1].str(), name, m[3].str(),
                                          m[4].str(), m[5].str(), unit, m[7].str());
      INFO(row);
      CHECK(md.find(row + "\n") != std::string::npos);
      ++inequalities;
      continue;
    }
    // "nominal   2.9815  0.1055   0.707  0.0074  ok" (RMSE in mm, torques in N m): 6 words per scenario row
    std::istringstream is(line);
    std::vector<std::string> w;
    for (std::string c; is >> c;) w.push_back(c);
    if (w.size() != 6 || w[5] != "ok") continue;
    const std::string row = fmt::format("| {} | {} | {} | {} | {} | {} |", w[0], w[1], w[2], w[3], w[4], w[5]);
    INFO(row);
    CHECK(md.find(row + "\n") != std::string::npos);
    ++scenarios;
  }
  CHECK(scenarios == 6);  // the six scenarios of paper-case1.yaml
  CHECK(inequalities == 3);
}

TEST_CASE("A --report naming something that is not a writable folder is bad input naming the option, exit 2",
          "[report]") {
  TempDir dir;
  const std::string file = dir.write("a-file", "x");
  for (const std::string& bad : {file, file + "/sub"}) {
    for (const std::vector<std::string>& cmd :
         {std::vector<std::string>{"compare", data_path("problems/paper-case1.yaml")},
          std::vector<std::string>{"simulate", data_path("problems/paper-case1.yaml")},
          std::vector<std::string>{"tune", data_path("problems/paper-case1.yaml"), "--budget", "2", "--out",
                                   dir.file("g.yaml")}}) {
      auto args = cmd;
      args.push_back("--report");
      args.push_back(bad);
      const auto r = run_cli(args);
      INFO(r.describe());
      CHECK(r.exit_code == 2);
      CHECK(r.err_lines() == 1);
      CHECK(r.err.find("--report " + bad) != std::string::npos);
      CHECK(r.out.find("RMSE") == std::string::npos);  // checked before any work
    }
  }
}

TEST_CASE("certify --report: the margins bar chart has one bar per inequality and the tables", "[report]") {
  TempDir dir;
  const auto r = run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains",
                          data_path("configs/paper-npdsmc.yaml"), "--ld", "0.3", "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));  // the verdict does not matter here, the report does
  CHECK(r.out.find("Report: " + dir.file("rep") + "/index.html") != std::string::npos);
  const Csv m = read_csv(dir.file("rep/certify_margins.csv"));
  CHECK(m.header == std::vector<std::string>{"index", "scaled_margin_pct", "holds_pct", "fails_pct", "unchecked_pct",
                                             "margin_si", "lhs_si", "rhs_si"});
  REQUIRE(m.rows.size() == 3);
  for (const auto& row : m.rows) {
    // scaled margin = 100 (lhs - rhs) / (|lhs| + |rhs|), in [-100, 100]; exactly one of holds/fails/unchecked is set
    const double lhs = std::stod(row[6]), rhs = std::stod(row[7]), pct = std::stod(row[1]);
    CHECK(pct == Approx(100.0 * (lhs - rhs) / (std::abs(lhs) + std::abs(rhs))).epsilon(1e-6));  // 9 digits in the CSV
    CHECK(((row[2].empty() ? 0 : 1) + (row[3].empty() ? 0 : 1) + (row[4].empty() ? 0 : 1)) == 1);
  }
  for (const char* f : {"certify_inequalities.csv", "certify_terms.csv", "certify_bounds.csv"})
    CHECK(fs::exists(dir.file("rep/") + f));
  CHECK_FALSE(fs::exists(dir.file("rep/certify_qdot.csv")));  // evidence figures only with --simulate
  check_self_contained(dir.file("rep"));
  if (gnuplot_available()) CHECK(check_images(dir.file("rep")).size() == 2);  // the margins bars and the Nyquist curve
}

TEST_CASE(
    "certify --simulate --report: ||qdot|| and ||d|| per scenario, and the window maxima are the evidence's maxima",
    "[report]") {
  TempDir dir;
  const auto r =
      run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains", data_path("configs/paper-npdsmc.yaml"),
               "--ld", "0.3", "--simulate", "--json", "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE((r.exit_code == 0 || r.exit_code == 1));
  const auto j = nlohmann::json::parse(r.out);
  const auto& sc = j["assumptions"]["scenarios"];
  REQUIRE(sc.size() == 6);  // paper-case1.yaml's scenarios
  const Csv q = read_csv(dir.file("rep/certify_qdot.csv"));
  REQUIRE(q.header.size() == 1 + 3 * 6);
  CHECK(q.header[1] == "nominal_qdot_norm_radps_mean");
  const Csv d = read_csv(dir.file("rep/certify_d.csv"));
  REQUIRE(d.header.size() == 1 + 3 * 6);
  for (std::size_t s = 0; s < 5; ++s) {
    double dmax = 0, qmax = 0;
    for (const auto& row : d.rows) dmax = std::max(dmax, std::stod(row[1 + 3 * s + 2]));
    for (const auto& row : q.rows) qmax = std::max(qmax, std::stod(row[1 + 3 * s + 2]));
    INFO(sc[s]["scenario"].get<std::string>());
    // The windows cover every sample, so their max is the run's max (same deterministic run, 9 digits in the CSV).
    CHECK(dmax == Approx(sc[s]["max_d_norm"].get<double>()).epsilon(1e-7).margin(1e-12));
    CHECK(qmax == Approx(sc[s]["max_qdot_norm"].get<double>()).epsilon(1e-7).margin(1e-12));
  }
  CHECK(read_text(dir.file("rep/report.md")).find("l\\_d = 0.3 N m") != std::string::npos);  // the l_d line's legend
  if (gnuplot_available())
    CHECK(check_images(dir.file("rep")).size() == 5);  // margins bars, Nyquist, delay sweep, ||qdot||, ||d||
}

TEST_CASE("fit --report: model torque, d(t) histogram and ||C|| plot the fit's own series", "[report]") {
  TempDir dir;
  const std::string problem = data_path("problems/paper-case1.yaml");
  auto r = run_cli({"simulate", problem, "--scenario", "friction", "--out", dir.file("sim")});
  REQUIRE(r.exit_code == 0);
  const std::string log = dir.file("sim/trace.csv");
  r = run_cli({"fit", log, "--problem", problem, "--json", "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const auto j = nlohmann::json::parse(r.out);
  const std::size_t n = j["log"]["samples"].get<std::size_t>();
  const Csv t = read_csv(dir.file("rep/fit_torque.csv"));
  CHECK(t.header == std::vector<std::string>{"t_s", "tau1_measured_Nm", "tau1_model_Nm", "tau2_measured_Nm",
                                             "tau2_model_Nm", "tau3_measured_Nm", "tau3_model_Nm"});
  CHECK(t.rows.size() == ceil_div(n, static_cast<std::size_t>(report::auto_stride(n))));
  const Csv h = read_csv(dir.file("rep/fit_d_histogram.csv"));
  CHECK(h.header == std::vector<std::string>{"bin_center_Nm", "samples", "bin_lo_Nm", "bin_hi_Nm"});
  CHECK(h.rows.size() == 40);
  double total = 0;
  for (const auto& row : h.rows) total += std::stod(row[1]);
  CHECK(total == Approx(static_cast<double>(n)));  // every sample in one bin
  const Csv c = read_csv(dir.file("rep/fit_c_norm.csv"));
  CHECK(c.header == std::vector<std::string>{"t_s", "C_norm_Nms_per_rad", "qdot_norm_radps"});
  for (const char* f : {"fit_parameters.csv", "fit_bounds.csv"}) CHECK(fs::exists(dir.file("rep/") + f));
  check_self_contained(dir.file("rep"));
  if (gnuplot_available()) CHECK(check_images(dir.file("rep")).size() == 3);

  // The figures plot the fit's own series: the C-norm CSV is FitSummary::series at the report's stride, and the
  // series' maxima are the fit's l_d and mu.
  const Problem pb = load_problem(problem);
  const DeltaModel model(pb.robot);
  LogReadOptions lo;
  lo.gear_ratio = pb.robot.gear_ratio;
  const LogData data = read_log(log, lo);
  FitOptions fo;
  fo.coulomb_velocity = pb.plant.coulomb_velocity;
  fo.torque_limit = pb.plant.loop.torque_limit;
  const FitSummary s = fit_log(data, model, fo);
  const FitSeries& fs = s.series;
  REQUIRE(s.l_d);
  REQUIRE(fs.c_norm.size() == n);
  CHECK(fs.d_norm.size() == n);
  CHECK(fs.tau_model.size() == n);
  CHECK(*std::max_element(fs.d_norm.begin(), fs.d_norm.end()) == s.l_d->value);
  CHECK(*std::max_element(fs.c_norm.begin(), fs.c_norm.end()) == s.mu.value);
  const int k = report::auto_stride(n);
  for (std::size_t r = 0; r < c.rows.size(); ++r) {
    CHECK(std::stod(c.rows[r][0]) == Approx(fs.t[r * k]).epsilon(1e-9));
    CHECK(std::stod(c.rows[r][1]) == Approx(fs.c_norm[r * k]).epsilon(1e-6));
  }
  // The model torque is what the identification fits: it explains the measured one to a few percent over the whole
  // log (measured 6%; most of it near rest, where the identification leaves rows out and tanh(qdot / v_c) of a
  // filtered velocity differs from the plant's), and at least as well as the nominal model, which lacks the friction.
  double ss = 0, ss_nominal = 0;
  FitOptions nominal = fo;
  nominal.identify = {};
  const FitSummary sn = fit_log(data, model, nominal);
  for (std::size_t i = 0; i < n; ++i) {
    ss += (fs.tau_model[i] - fs.tau_measured[i]).squaredNorm();
    ss_nominal += (sn.series.tau_model[i] - sn.series.tau_measured[i]).squaredNorm();
  }
  CHECK(std::sqrt(ss / (3.0 * n)) < 0.1 * s.torque_rms);
  CHECK(ss < 0.5 * ss_nominal);
}

TEST_CASE("A run that ended early leaves empty CSV fields after its end and still plots", "[report]") {
  const ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  report::RunReportInput in;
  in.setup = &setup;
  in.scenario = "nominal";
  in.runs = paper_runs(setup);
  in.stride = 2;
  const std::size_t n = in.runs[0].result.trace->t.size();
  // As if PD-SMC had diverged half-way (a SimStatus::diverged run keeps the trace up to the failure).
  Trace& tr = *in.runs[1].result.trace;
  const std::size_t half = n / 2;
  for (auto* v : {&tr.x_d, &tr.x, &tr.q_d, &tr.qdot_d, &tr.qddot_d, &tr.q, &tr.qdot, &tr.tau, &tr.d, &tr.s})
    v->resize(half);
  tr.t.resize(half);
  in.runs[1].result.status = SimStatus::diverged;
  in.runs[1].result.message = "test: truncated";
  TempDir dir;
  const auto sum = report::write_report(report::run_report(in), dir.path(), {});
  const Csv c = read_csv(dir.file("error_x.csv"));
  REQUIRE(c.rows.size() == ceil_div(n, 2));
  CHECK_FALSE(c.rows[half / 2 - 1][2].empty());   // PD-SMC before its end
  CHECK(c.rows.back().size() == 4);
  CHECK(c.rows.back()[2].empty());                  // and empty after it
  CHECK_FALSE(c.rows.back()[3].empty());            // NPD-SMC ran to the end
  CHECK(read_text(dir.file("metrics.csv")).find("diverged (test: truncated)") != std::string::npos);
  if (gnuplot_available()) {
    CHECK(sum.plot_errors.empty());
    CHECK(check_images(dir.path()).size() == 7);
  }
}

TEST_CASE("certify --report: the console's summary table of (15)-(17) has the report's cells", "[report]") {
  TempDir dir;
  const auto r = run_cli({"certify", data_path("problems/paper-case1.yaml"), "--gains",
                          data_path("configs/tuned-paper-case1.yaml"), "--ld", "0.4157", "--report", dir.file("rep")});
  INFO(r.describe());
  REQUIRE(r.exit_code == 0);
  const std::string csv = read_text(dir.file("rep/certify_inequalities.csv"));
  int rows = 0;
  for (const auto& row : lines_of(csv)) {
    if (row.rfind("(1", 0) != 0) continue;  // data rows start with the inequality id
    // The CSV cells (quotes aside) appear, in order, on one console line of the summary table.
    std::vector<std::string> cells;
    std::string cell;
    bool quoted = false;
    for (char ch : row) {
      if (ch == '"') quoted = !quoted;
      else if (ch == ',' && !quoted) { cells.push_back(cell); cell.clear(); }
      else cell += ch;
    }
    cells.push_back(cell);
    bool found = false;
    for (const auto& line : lines_of(r.out)) {
      std::size_t pos = 0;
      bool all = true;
      for (const auto& c : cells) {
        pos = line.find(c, pos);
        if (pos == std::string::npos) { all = false; break; }
        pos += c.size();
      }
      found = found || all;
    }
    INFO(row);
    CHECK(found);
    ++rows;
  }
  CHECK(rows == 3);
}

TEST_CASE(
    "A report (--report) into a non-empty folder deltatune did not make is refused unless --force, its own report is "
    "rewritten",
    "[report]") {
  TempDir empty, dir;
  const std::string out = dir.file("mine");
  fs::create_directories(out);
  const std::string own = "my own notes, not a report\n";
  write_text(out + "/index.html", own);
  write_text(out + "/metrics.csv", own);
  const std::string problem = data_path("problems/paper-case1.yaml");
  for (const char* cmd : {"compare", "simulate"}) {
    const auto r = run_cli_with_path({cmd, problem, "--report", out}, empty.path());
    INFO(r.describe());
    CHECK(r.exit_code == 2);
    CHECK(r.err_lines() == 1);
    CHECK(r.err.find("--report " + out +
                     ": the folder is not empty and holds no earlier deltatune report (.deltatune-report)") !=
          std::string::npos);
    CHECK(r.err.find("add --force") != std::string::npos);
    CHECK(r.out.find("RMSE") == std::string::npos);  // refused before any work
  }
  // The user's files are untouched and nothing was added.
  CHECK(read_text(out + "/index.html") == own);
  CHECK(read_text(out + "/metrics.csv") == own);
  CHECK(dir.entries("mine").size() == 2);
  // --force writes into it, marks it, and replaces the files of the same names.
  const auto forced = run_cli_with_path({"compare", problem, "--report", out, "--force"}, empty.path());
  INFO(forced.describe());
  REQUIRE(forced.exit_code == 0);
  CHECK(fs::is_regular_file(out + "/.deltatune-report"));
  CHECK(read_text(out + "/index.html") != own);
  CHECK(read_csv(out + "/metrics.csv").rows.size() == 3);
  // Now deltatune's: a second report needs no --force and rewrites it.
  write_text(out + "/metrics.csv", own);
  const auto again = run_cli_with_path({"compare", problem, "--report", out}, empty.path());
  INFO(again.describe());
  CHECK(again.exit_code == 0);
  CHECK(read_csv(out + "/metrics.csv").rows.size() == 3);
  // An empty folder (or a new one) needs no --force either, and is marked.
  const std::string fresh = dir.file("fresh");
  fs::create_directories(fresh);
  const auto r = run_cli_with_path({"compare", problem, "--report", fresh}, empty.path());
  CHECK(r.exit_code == 0);
  CHECK(fs::is_regular_file(fresh + "/.deltatune-report"));
}

TEST_CASE("The shipped report folders carry deltatune's mark, so --report may regenerate them", "[report]") {
  for (const char* d : {"reports/paper-case1-compare", "reports/pick-place-cycle-workspace"}) {
    INFO(d);
    CHECK(fs::is_regular_file(data_path(std::string(d) + "/.deltatune-report")));
    CHECK_FALSE(report::is_foreign_folder(data_path(d)));
  }
}
