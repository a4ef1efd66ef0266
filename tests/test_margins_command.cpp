// Frequency responses, the worst loop of each margin and the `margins` command, against independent truth: the
// transfer function at each frequency, crossings read off the arrays, a dense |S| sweep, the CSVs read back, and
// certify's own numbers for the same gains.

#include <deltatune/io/json_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/report/margin_figures.hpp>
#include <deltatune/report/margins_report.hpp>
#include <deltatune/theorem/margins_job.hpp>

#include <cmath>
#include <complex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "test_helpers.hpp"
#include "test_loop_options.hpp"

using namespace deltatune;
using namespace deltatune::test;
using Catch::Matchers::Contains;

namespace {

using test::loop_1ms;

// The closed form of the header, written out here: measured velocity, and the backward difference.
std::complex<double> closed_form(const LoopOptions& lp, double J, double kp, double kd, double w) {
  const double T = lp.period;
  const std::complex<double> z = std::polar(1.0, w * T), zd = std::pow(z, -lp.delay_steps);
  const std::complex<double> zm1 = z - 1.0;
  if (!lp.backward_difference()) return zd * (kp * T * T * (z + 1.0) + 2.0 * kd * T * zm1) / (2.0 * J * zm1 * zm1);
  return zd * T * (z + 1.0) * (kp * T * z + kd * (z - 1.0)) / (2.0 * J * z * (z - 1.0) * (z - 1.0));
}

double interp_log(double w0, double w1, double y0, double y1) {  // where y crosses 0 between w0 and w1, log w
  const double t = y0 / (y0 - y1);
  return w0 * std::pow(w1 / w0, t);
}

// A table's CSV: every cell after the first column a float (checked; the first one too when first_numeric), the
// cells as written.
std::vector<std::vector<std::string>> read_numeric_csv_cells(const std::string& text, std::vector<std::string>* header,
                                                             bool first_numeric = false) {
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  header->clear();
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) header->push_back(c);
  std::vector<std::vector<std::string>> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> row;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) {
      if (!row.empty() || first_numeric) {
        std::size_t used = 0;
        std::stod(c, &used);  // throws on an empty or non-numeric cell
        REQUIRE(used == c.size());
      }
      row.push_back(c);
    }
    REQUIRE(row.size() == header->size());
    rows.push_back(row);
  }
  return rows;
}

// A CSV whose every cell is a float (checked), read as numbers.
std::vector<std::vector<double>> read_numeric_csv(const std::string& text, std::vector<std::string>* header) {
  std::vector<std::vector<double>> rows;
  for (const auto& cells : read_numeric_csv_cells(text, header, true)) {
    rows.emplace_back();
    for (const std::string& c : cells) rows.back().push_back(std::stod(c));
  }
  return rows;
}

const char* kFragile = "tests/data/tuned-paper-case1-zero-delay.yaml";

MarginsJobResult fragile_job() {
  ProblemSetup setup(load_problem(data_path("problems/paper-case1.yaml")));
  const GainsFile gf = load_gains(data_path(kFragile), setup.problem.robot.gear_ratio);
  MarginsJobOptions o;
  o.type = ControllerType::npdsmc;
  o.si = gf.si;
  return run_margins_job(setup, o);
}

}  // namespace

TEST_CASE("margins: the frequency response is the loop's transfer function at each frequency, its phase unwrapped",
          "[margins]") {
  for (const bool bd : {false, true})
    for (const int d : {0, 1, 3}) {
      const LoopOptions l = loop_1ms(d, bd);
      const std::vector<double> w = log_frequencies(l, 0.1, 3000);
      REQUIRE(w.back() == M_PI / l.period);
      const FrequencyResponse r = frequency_response(l, 0.0048, 120, 1.4, w);
      REQUIRE(r.L.size() == w.size());
      for (std::size_t i = 0; i + 1 < w.size(); ++i) {  // the last is z = -1, where L = 0 with the backward difference
        INFO("delay " << d << " bd " << bd << " w " << w[i]);
        CHECK(r.L[i] == loop_response(l, 0.0048, 120, 1.4, w[i]));
        CHECK(std::abs(r.L[i] - closed_form(l, 0.0048, 120, 1.4, w[i])) <= 1e-10 * std::abs(r.L[i]));
        CHECK(r.mag_db[i] == Approx(20 * std::log10(std::abs(r.L[i]))).epsilon(1e-12));
        CHECK(r.sensitivity_db[i] == Approx(-20 * std::log10(std::abs(1.0 + r.L[i]))).margin(1e-12));
        const double k = (r.phase_deg[i] - std::arg(r.L[i]) * 180 / M_PI) / 360;  // the same angle, whole turns apart
        CHECK(std::abs(k - std::round(k)) < 1e-9);
        if (i > 0) CHECK(std::abs(r.phase_deg[i] - r.phase_deg[i - 1]) < 180);
      }
      CHECK(r.phase_deg[0] <= 0);
      CHECK(r.phase_deg[0] > -360);
    }
}

TEST_CASE("margins: PM, GM and M_s read off the frequency-response arrays agree with loop_margins", "[margins]") {
  struct Case {
    int delay;
    bool bd;
    double J, kp, kd;
  };
  for (const Case c :
       {Case{1, false, 0.0048, 120, 1.4}, Case{2, false, 0.0075, 300, 2.0}, Case{1, true, 0.0048, 80, 0.9}}) {
    const LoopOptions l = loop_1ms(c.delay, c.bd);
    const LoopMargins m = loop_margins(l, c.J, c.kp, c.kd, 1);
    std::vector<double> w = log_frequencies(l, 0.01, 200000);
    if (c.bd) w.pop_back();
    const FrequencyResponse r = frequency_response(l, c.J, c.kp, c.kd, w);
    double pm = 1e9, wc = 0, gm_up = 1e9, ms = 0;
    for (std::size_t i = 0; i + 1 < w.size(); ++i) {
      if ((r.mag_db[i] < 0) != (r.mag_db[i + 1] < 0)) {  // gain crossover: PM = 180 + phase (mod 360)
        const double x = interp_log(w[i], w[i + 1], r.mag_db[i], r.mag_db[i + 1]);
        const double t = std::log(x / w[i]) / std::log(w[i + 1] / w[i]);
        double p = 180 + r.phase_deg[i] + t * (r.phase_deg[i + 1] - r.phase_deg[i]);
        p -= 360 * std::round(p / 360);
        if (p < pm) pm = p, wc = x;
      }
      // Phase crossover (angle through -180 mod 360) with |L| < 1: GM = -|L| in dB.
      const double a = r.phase_deg[i] + 180, b = r.phase_deg[i + 1] + 180;
      const double ka = std::floor(a / 360), kb = std::floor(b / 360);
      if (ka != kb) {
        const double edge = 360 * std::max(ka, kb);
        const double x = interp_log(w[i], w[i + 1], a - edge, b - edge);
        const double t = std::log(x / w[i]) / std::log(w[i + 1] / w[i]);
        const double mag = r.mag_db[i] + t * (r.mag_db[i + 1] - r.mag_db[i]);
        if (mag < 0) gm_up = std::min(gm_up, -mag);
      }
    }
    // z = -1 (pi/T) is a phase crossover of its own when L is real and negative there (measured velocity).
    if (!c.bd && r.L.back().real() < 0 && r.mag_db.back() < 0) gm_up = std::min(gm_up, -r.mag_db.back());
    for (double s : r.sensitivity_db) ms = std::max(ms, std::pow(10.0, s / 20));
    INFO("delay " << c.delay << " bd " << c.bd);
    CHECK(pm == Approx(m.pm_deg).margin(1e-3));
    CHECK(wc == Approx(m.wc).epsilon(1e-5));
    CHECK(gm_up == Approx(m.gm_up_db).margin(1e-3));
    CHECK(ms == Approx(m.ms).epsilon(1e-6));
  }
}

TEST_CASE("margins: the worst loop of each margin has that margin, and an unstable loop comes first", "[margins]") {
  const MarginsJobResult r = fragile_job();
  const MarginAnalysis& a = r.analysis;
  REQUIRE_FALSE(a.holds);
  REQUIRE(a.worst_spectral_radius >= 1.0);  // unstable at the plant's delay
  REQUIRE(r.worst.size() == 5);
  CHECK(r.worst[0].role == "unstable");
  // Each loop recomputed from its (J, k_p, k_d) alone gives the worst figure of the box.
  auto again = [&](const LoopMargins& l) { return loop_margins(r.loop, l.J, l.k_p, l.k_d, a.targets.extra_delay); };
  CHECK(again(r.worst[0].loop).spectral_radius == Approx(a.worst_spectral_radius).epsilon(1e-12));
  CHECK(r.worst[1].role == "pm");
  CHECK(again(r.worst[1].loop).pm_deg == Approx(a.worst_pm_deg).epsilon(1e-12));
  CHECK(r.worst[2].role == "gm");
  CHECK(again(r.worst[2].loop).gm_db == Approx(a.worst_gm_db).epsilon(1e-12));
  CHECK(r.worst[3].role == "ms");
  CHECK(again(r.worst[3].loop).ms == Approx(a.worst_ms).epsilon(1e-12));
  CHECK(r.worst[4].role == "delay_margin");
  CHECK(again(r.worst[4].loop).delay_margin_s == Approx(a.worst_delay_margin_s).margin(1e-15));
  // The figures draw the unstable loop, not the binding one (which is a figure's least margin, here another loop).
  const LoopMargins& shown = loop_to_show(a);
  CHECK_FALSE(shown.stable());
  CHECK(shown.pm_deg <= 0);
  // A stable, well-damped loop: no unstable entry, and the figures draw the binding loop.
  Gains g;
  g.K_p0 = g.K_pmin = g.K_pmax = 60;
  g.K_d0 = g.K_dmin = g.K_dmax = 2;
  g.alpha_1 = g.alpha_2 = 1;
  const MarginAnalysis s = analyse_margins(ControllerType::pd, g, 0.0048, 0.0075, loop_1ms(1, false), MarginTargets{}, {5});
  REQUIRE(s.worst_spectral_radius < 1.0);
  CHECK(worst_loops(s).front().role == "pm");
  CHECK(loop_to_show(s).J == s.where.J);
  CHECK(loop_to_show(s).k_p == s.where.k_p);
}

TEST_CASE("margins figures: Bode, |S| and Nyquist CSVs have an omega column and numbers, the scripts the marks",
          "[margins][report]") {
  const MarginsJobResult r = fragile_job();
  const MarginAnalysis& a = r.analysis;
  const LoopMargins& l = loop_to_show(a);
  const report::Figure bode = report::bode_figure(a, l, "b", "Bode");
  std::string err;
  REQUIRE(report::is_valid(bode, &err));
  std::vector<std::string> h;
  const auto rows = read_numeric_csv(bode.data.to_csv(), &h);
  CHECK(h == std::vector<std::string>{"omega_rad_s", "mag_db", "phase_deg", "re", "im"});
  // The rows are the figure's frequencies (9 significant digits in the CSV) and L at each.
  const std::vector<double> w = report::figure_frequencies(a.loop);
  REQUIRE(rows.size() == w.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& row = rows[i];
    CHECK(row[0] == Approx(w[i]).epsilon(1e-8));
    const std::complex<double> L = loop_response(a.loop, l.J, l.k_p, l.k_d, w[i]);
    CHECK(row[3] == Approx(L.real()).epsilon(1e-8).margin(1e-12));
    CHECK(row[4] == Approx(L.imag()).epsilon(1e-8).margin(1e-12));
    CHECK(row[1] == Approx(20 * std::log10(std::abs(L))).epsilon(1e-8).margin(1e-9));
  }
  const std::string gp = report::gnuplot_script(bode);
  CHECK_THAT(gp, Contains("set logscale x"));
  CHECK_THAT(gp, Contains(fmt::format("PM {:.1f} deg", l.pm_deg)));
  CHECK_THAT(gp, Contains(fmt::format("GM {:.2f} dB", l.gm_db)));
  CHECK_THAT(gp, Contains("w_c "));
  CHECK_THAT(gp, Contains("set multiplot layout 2,1"));

  const report::Figure s = report::sensitivity_figure(a, {{"unstable", l}}, "s", "S");
  REQUIRE(report::is_valid(s, &err));
  const auto srows = read_numeric_csv(s.data.to_csv(), &h);
  CHECK(h == std::vector<std::string>{"omega_rad_s", "unstable_S_db"});
  double peak = -1e9;
  for (const auto& row : srows) peak = std::max(peak, row[1]);
  CHECK(std::pow(10.0, peak / 20) <= l.ms * (1 + 1e-6));
  CHECK_THAT(report::gnuplot_script(s), Contains(fmt::format("M_s {:.3f}", l.ms)));
  CHECK_THAT(report::gnuplot_script(s), Contains(fmt::format("M_s target {:.3g}", a.targets.ms)));

  // The certify report's Nyquist figure: the unstable loop first, frequency marks, every cell a number.
  const report::Figure ny = report::nyquist_figure(a, "n", "Nyquist");
  REQUIRE(report::is_valid(ny, &err));
  const auto nrows = read_numeric_csv(ny.data.to_csv(), &h);
  CHECK(h.front() == "omega_rad_s");
  CHECK(h[1].rfind("least_stable", 0) == 0);
  REQUIRE(ny.panels[0].series[0].title.rfind("least stable", 0) == 0);
  const std::complex<double> L0 = loop_response(a.loop, l.J, l.k_p, l.k_d, nrows[10][0]);
  CHECK(nrows[10][1] == Approx(L0.real()).epsilon(1e-8));
  const std::string ngp = report::gnuplot_script(ny);
  CHECK_THAT(ngp, Contains(" rad/s' at "));  // a labelled frequency on the curve
  CHECK_THAT(ngp, Contains("w_c "));
  CHECK_THAT(ngp, Contains("'-1' at -1, 0"));
}

TEST_CASE("margins command: the JSON is the library's numbers, certify agrees, the report writes its figures",
          "[margins][cli]") {
  const std::string pb = data_path("problems/paper-case1.yaml"), g = data_path(kFragile);
  const CliResult cr = run_cli({"margins", pb, "--gains", g, "--json"});
  INFO(cr.describe());
  REQUIRE(cr.exit_code == 1);  // the targets are missed: the loop is unstable at the plant's delay
  const nlohmann::json j = nlohmann::json::parse(cr.out);
  const MarginsJobResult r = fragile_job();
  CHECK(j["schema"] == "deltatune-margins/1");
  CHECK(j["worst_loops"][0]["role"] == "unstable");
  CHECK(j["shown_loop"]["role"] == "unstable");
  for (std::size_t i = 0; i < r.worst.size(); ++i) {
    CHECK(j["worst_loops"][i]["role"] == r.worst[i].role);
    CHECK(j["worst_loops"][i]["J"].get<double>() == r.worst[i].loop.J);
    CHECK(j["worst_loops"][i]["pm_deg"].get<double>() == r.worst[i].loop.pm_deg);
    CHECK(j["worst_loops"][i]["ms"].get<double>() == r.worst[i].loop.ms);
  }
  CHECK(j["worst"]["pm_deg"].get<double>() == r.analysis.worst_pm_deg);
  // certify runs the same analysis (same bounds options, same search): the same worst figures.
  const CliResult ce = run_cli({"certify", pb, "--gains", g, "--ld", "0.4157", "--json"});
  const nlohmann::json c = nlohmann::json::parse(ce.out);
  for (const char* k : {"pm_deg", "gm_db", "ms", "delay_margin_s", "spectral_radius", "spectral_radius_extra"})
    CHECK(j["worst"][k].get<double>() == c["margins"]["worst"][k].get<double>());
  CHECK(j["worst"]["binding"] == c["margins"]["worst"]["binding"]);

  const CliResult text = run_cli({"margins", pb, "--gains", g});
  CHECK(text.exit_code == 1);
  CHECK_THAT(text.out, Contains("unstable"));
  CHECK(text.out.find("unstable") < text.out.find("worst PM"));  // the unstable loop first
  CHECK_THAT(text.out, Contains("MISSED"));
  CHECK_THAT(text.out, Contains("PM >= 45 deg"));

  TempDir dir;
  const CliResult rep = run_cli({"margins", pb, "--gains", data_path("configs/tuned-paper-case1.yaml"), "--report",
                                 dir.file("rep")});
  INFO(rep.describe());
  CHECK(rep.exit_code == 0);
  for (const char* f : {"margins_bode.csv", "margins_sensitivity.csv", "margins_nyquist.csv", "margins_bode.gp",
                        "index.html", "report.md"})
    CHECK(std::filesystem::exists(dir.file(std::string("rep/") + f)));
  std::vector<std::string> h;
  read_numeric_csv(read_text(dir.file("rep/margins_bode.csv")), &h);
  CHECK(h == std::vector<std::string>{"omega_rad_s", "mag_db", "phase_deg", "re", "im"});
  read_numeric_csv(read_text(dir.file("rep/margins_nyquist.csv")), &h);
  CHECK(h.front() == "omega_rad_s");
  if (report::find_gnuplot().found) CHECK(std::filesystem::exists(dir.file("rep/margins_bode.png")));

  const CliResult bad = run_cli({"margins", pb, "--gains", g, "--pm", "0"});
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.err, Contains("--pm"));
  CHECK(bad.err_lines() == 1);
}

TEST_CASE("margins report: the step responses' figures, CSVs of floats with both curves, the JSON summaries",
          "[margins][cli][step]") {
  const std::string pb = data_path("problems/paper-case1.yaml"), g = data_path("configs/tuned-paper-case1.yaml");
  TempDir dir;
  const CliResult cr = run_cli({"margins", pb, "--gains", g, "--json", "--report", dir.file("rep")});
  INFO(cr.describe());
  REQUIRE(cr.exit_code == 0);
  const nlohmann::json j = nlohmann::json::parse(cr.out);
  const nlohmann::json& sr = j["step_responses"];
  const double kp = j["box"]["k_p_operating"].get<double>();
  REQUIRE(sr["linear"].size() >= 2);
  CHECK(sr["linear"][0]["role"] == "operating lo");
  for (const auto& l : sr["linear"]) {
    CHECK(l["reference"]["final_value"].get<double>() == Approx(1.0).epsilon(1e-4));
    CHECK(l["disturbance"]["final_value"].get<double>() == Approx(1.0 / l["k_p"].get<double>()).epsilon(1e-4));
    CHECK(l["reference"]["overshoot_pct"].get<double>() >= 0);
    CHECK(l["reference"]["settling_time_s"].get<double>() > 0);
  }
  const nlohmann::json& rest = sr["linear_at_rest"];
  REQUIRE(rest.is_object());
  double weights = 0;
  for (int i = 0; i < 3; ++i) {
    weights += rest["weights"][i].get<double>();
    CHECK(rest["modes_J"][i].get<double>() >= j["box"]["J"][0].get<double>() * (1 - 1e-9));
    CHECK(rest["modes_J"][i].get<double>() <= j["box"]["J"][1].get<double>() * (1 + 1e-9));
  }
  CHECK(weights == Approx(1.0).epsilon(1e-12));
  CHECK(rest["disturbance"]["final_value"].get<double>() == Approx(1.0 / kp).epsilon(1e-4));
  CHECK(sr["nonlinear"]["joint"] == 1);
  CHECK(sr["nonlinear"]["reference"]["status"] == "ok");
  CHECK(sr["nonlinear"]["disturbance"]["step_Nm"].get<double>() == Approx(0.34));
  CHECK(sr["nonlinear"]["disturbance"]["final_value"].get<double>() == Approx(1.0 / kp).epsilon(0.02));

  const int n = sr["samples"].get<int>();
  for (const char* name : {"margins_step", "margins_disturbance"}) {
    INFO(name);
    const bool ref = std::string(name) == "margins_step";
    const std::string unit = ref ? "_q_per_step" : "_q_mrad_per_Nm";
    std::vector<std::string> h;
    const auto rows = read_numeric_csv(read_text(dir.file(std::string("rep/") + name + ".csv")), &h);
    REQUIRE(rows.size() == static_cast<std::size_t>(n));
    REQUIRE(h.size() >= 5);
    CHECK(h[0] == "t_s");
    CHECK(h[1] == "t_ms");
    CHECK(h[2] == "operating_lo" + unit);
    CHECK(h[h.size() - 2] == "at_rest" + unit);
    CHECK(h.back() == "nonlinear_joint1" + unit);
    const double final_value = ref ? 1.0 : 1e3 / kp;
    for (std::size_t k = 0; k < rows.size(); ++k) {
      CHECK(rows[k][0] == Approx(1e-3 * k).margin(1e-12));
      CHECK(rows[k][1] == Approx(1e3 * rows[k][0]).margin(1e-9));
    }
    CHECK(rows.front()[2] == 0.0);  // from rest
    CHECK(rows.back()[2] == Approx(final_value).epsilon(1e-4));
    CHECK(rows.back().back() == Approx(final_value).epsilon(0.02));
    // The script draws the first loop (column 3) and the simulation (the last column) against t [ms] (column 2).
    const std::string gp = read_text(dir.file(std::string("rep/") + name + ".gp"));
    CHECK_THAT(gp, Contains("using 2:3 with lines"));
    CHECK_THAT(gp, Contains(fmt::format("using 2:{} with lines", h.size())));
    CHECK_THAT(gp, Contains("'linear operating lo: J "));
    CHECK_THAT(gp, Contains("'nonlinear simulation, joint 1, "));
    CHECK_THAT(gp, Contains("'linear, the Delta at rest: modes J "));
    CHECK_THAT(gp, Contains(fmt::format("using 2:{} with lines", h.size() - 1)));
    CHECK_THAT(gp, Contains("t [ms]"));
    if (report::find_gnuplot().found) CHECK(std::filesystem::exists(dir.file(std::string("rep/") + name + ".png")));
  }
  std::vector<std::string> h;
  const auto table = read_numeric_csv_cells(read_text(dir.file("rep/margins_step_responses.csv")), &h);
  CHECK(h.front() == "loop");
  CHECK(table.back().front() == "nonlinear");

  const CliResult text = run_cli({"margins", pb, "--gains", g});
  CHECK_THAT(text.out, Contains("Step responses (linear loops and the simulator's joint 1: a "));
  CHECK_THAT(text.out, Contains("a 2.26 mrad reference step, a 0.34 N m input disturbance"));
  CHECK_THAT(text.out, Contains("\n  loop ") && Contains(" step final ") && Contains(" dist. final mrad/N m "));
  CHECK_THAT(text.out, Contains("\n  operating lo ") && Contains("\n  nonlinear "));
}

TEST_CASE("delay sweep: events at one delay share one stacked label inside the frame", "[margins][report-figures]") {
  DelaySweep sw;
  sw.required_delay = 2;
  sw.predicted_first_unstable = 4;
  const std::vector<std::string> names{"nominal", "payload_30g", "friction", "noise_encoder", "early"};
  for (std::size_t i = 0; i < names.size(); ++i) {
    DelaySweepScenario s;
    s.scenario = names[i];
    s.base_delay = 1;
    const int last = i + 1 == names.size() ? 2 : 4;  // "early" has its event at delay 2, the others at 4
    for (int d = 1; d <= last; ++d) {
      s.delays.push_back(d);
      s.rmse.push_back(1e-3 * (0.6 + 0.01 * i) * (d == last ? 2.5 : 1.0));
    }
    s.first_event_delay = last;
    s.event = i == 3 ? "saturated" : "rmse doubled";
    sw.scenarios.push_back(s);
  }
  const report::Figure f = report::delay_sweep_figure(sw, "sweep", "t");
  const auto& marks = f.panels.front().marks;
  REQUIRE(marks.size() == names.size());  // a dot at every event
  std::vector<double> labelled;
  for (const auto& m : marks)
    if (!m.text.empty()) labelled.push_back(m.x);
  std::sort(labelled.begin(), labelled.end());
  CHECK(labelled == std::vector<double>{2.0, 4.0});  // one label per delay
  for (const auto& m : marks) {
    if (m.text.empty()) continue;
    if (m.x == 2.0) {  // alone at its delay: the event's name, right of its point (left half of the frame)
      CHECK(m.text == "rmse doubled");
      CHECK_FALSE(m.text_left);
      CHECK(m.text_lines == 1);
      continue;
    }
    // Four events at delay 4: one line each, the highest RMSE first, standing on the highest point, ending left of
    // it (the right half of the frame).
    CHECK(m.text == "noise_encoder: saturated\nfriction: rmse doubled\npayload_30g: rmse doubled\n"
                    "nominal: rmse doubled");
    CHECK(m.text_lines == 4);
    CHECK(m.text_left);
    for (const auto& o : marks)
      if (o.x == 4.0) CHECK(o.y <= m.y);
  }
  const std::string gp = report::gnuplot_script(f);
  for (const std::string& n : {"noise_encoder: saturated", "friction: rmse doubled", "nominal: rmse doubled"}) {
    const auto at = gp.find(n);
    CHECK(at != std::string::npos);
    CHECK(gp.find(n, at + 1) == std::string::npos);  // written once
  }
  CHECK_THAT(gp, Contains("right offset -1, 3.6"));  // the 4-line block raised 3 lines onto its point
  CHECK_THAT(gp, Contains("'rmse doubled' at 2, 1.6"));
  CHECK_THAT(gp, Contains("offset 1, 0.6"));
}
