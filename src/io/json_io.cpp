#include <deltatune/io/json_io.hpp>

#include <deltatune/base/check.hpp>
#include <deltatune/bench/bench.hpp>
#include <deltatune/sim/batch.hpp>

#include <fmt/format.h>

#include <cmath>

namespace deltatune {

std::string json_text(const Json& j) { return j.dump(2, ' ', false, Json::error_handler_t::replace) + "\n"; }

// ---- common types

Json vec_json(const Vec3& v) { return Json::array({v[0], v[1], v[2]}); }
Json jnum(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }
Json mat_json(const Mat3& m) {
  Json a = Json::array();
  for (int i = 0; i < 3; ++i) a.push_back({m(i, 0), m(i, 1), m(i, 2)});
  return a;
}
Json gains_json(const Gains& g) {
  Json j;
  for (int i = 0; i < 12; ++i) j[kGainNames[i]] = gain_value(g, i);
  j["switching"] = to_string(g.switching);
  j["boundary_layer"] = g.phi;
  return j;
}
Json metrics_json(const Metrics& m) {
  return Json{{"rmse_x", m.rmse_x},
              {"rmse_y", m.rmse_y},
              {"rmse_z", m.rmse_z},
              {"rmse", m.rmse},
              {"max_error", m.max_error},
              {"final_error", m.final_error},
              {"rms_torque", m.rms_torque},
              {"peak_torque", m.peak_torque},
              {"chattering", m.chattering},
              {"saturated_fraction", m.saturated_fraction},
              {"max_qdot_norm", m.max_qdot_norm},
              {"max_d_norm", m.max_d_norm}};
}

// ---- certify, bounds, margins, export

namespace {
std::string g6(double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string("(non-finite)"); }
}  // namespace

Json bound_json(const BoundEstimate& e) {
  return Json{{"value", jnum(e.value)},
              {"unit", e.unit},
              {"source", e.source},
              {"method", e.method},
              {"samples", e.samples},
              {"safety", jnum(e.safety)},
              {"raw", jnum(e.raw)},
              {"argmax_q", e.has_argmax ? vec_json(e.argmax_q) : Json(nullptr)},
              {"argmax_t", e.has_argmax && e.argmax_t >= 0 ? Json(e.argmax_t) : Json(nullptr)}};
}

Json bounds_json(const TheoremBounds& b, std::optional<double> alpha, double alpha_t, std::optional<double> lambda) {
  Json j;
  j["beta_1"] = bound_json(b.beta_1);
  j["beta_2"] = bound_json(b.beta_2);
  j["K_c"] = bound_json(b.K_c);
  j["K_G"] = bound_json(b.K_G);
  j["V_m"] = bound_json(b.V_m);
  j["mu"] = bound_json(b.mu);
  j["l_d"] = b.l_d ? bound_json(*b.l_d) : Json(nullptr);
  if (alpha)
    j["alpha_traj"] =
        Json{{"value", jnum(*alpha)},
             {"unit", "rad/s^2"},
             {"source", "estimated"},
             {"method",
              fmt::format("max ||qddot_d + lambda qdot_d|| over the trajectory samples, lambda = {} 1/s", g6(*lambda))},
             {"lambda", jnum(*lambda)},
             {"safety", 1.0},
             {"argmax_t", alpha_t}};
  else
    j["alpha_traj"] = nullptr;
  return j;
}

Json region_json(const TheoremBounds& b) {
  return Json{{"kind", to_string(b.region)},
              {"tube_margin_rad", b.region == Region::tube ? Json(b.tube_margin) : Json(nullptr)},
              {"box_lo_rad", b.box ? vec_json(b.box->lo) : Json(nullptr)},
              {"box_hi_rad", b.box ? vec_json(b.box->hi) : Json(nullptr)},
              {"joint_lo_rad", vec_json(b.region_lo)},
              {"joint_hi_rad", vec_json(b.region_hi)}};
}

Json inequality_json(const InequalityCheck& c) {
  Json terms = Json::array();
  for (const auto& [n, v] : c.terms) terms.push_back({{"name", n}, {"value", jnum(v)}});
  Json ch = Json::array();
  for (const auto& g : c.changes)
    ch.push_back({{"gain", g.gain},
                  {"relation", g.relation},
                  {"threshold", jnum(g.threshold)},
                  {"current", jnum(g.current)},
                  {"unit", g.unit},
                  {"relative_change", jnum(g.relative_change)},
                  {"valid_alone", g.valid_alone},
                  {"note", g.note}});
  return Json{{"id", c.id},
              {"expression", c.expression},
              {"unit", c.unit},
              {"lhs_name", c.lhs_name},
              {"lhs", jnum(c.lhs)},
              {"rhs", jnum(c.rhs)},
              {"terms", terms},
              {"margin", jnum(c.margin)},
              {"relative_margin", jnum(c.relative_margin)},
              {"holds", c.holds},
              {"checkable", c.checkable},
              {"suggestion", c.suggestion},
              {"changes", ch}};
}

Json evidence_json(const SimulationEvidence& ev) {
  Json sc = Json::array();
  for (const auto& s : ev.scenarios)
    sc.push_back({{"scenario", s.scenario},
                  {"status", to_string(s.status)},
                  {"message", s.message},
                  {"steps", s.steps},
                  {"max_qdot_norm", jnum(s.max_qdot_norm)},
                  {"t_max_qdot", jnum(s.t_max_qdot)},
                  {"assumption_1_holds", s.assumption_1},
                  {"max_d_norm", jnum(s.max_d_norm)},
                  {"t_max_d", jnum(s.t_max_d)},
                  {"assumption_2_holds", s.assumption_2 ? Json(*s.assumption_2) : Json(nullptr)},
                  {"vdot_positive_fraction", jnum(s.vdot_positive_fraction)},
                  {"max_vdot", jnum(s.max_vdot)},
                  {"t_max_vdot", jnum(s.t_max_vdot)},
                  {"V_start", jnum(s.V_start)},
                  {"V_max", jnum(s.V_max)},
                  {"V_end", jnum(s.V_end)},
                  {"rmse_m", jnum(s.rmse_m)},
                  {"final_error_m", jnum(s.final_error_m)},
                  {"rms_joint_error_rad", jnum(s.rms_joint_error_rad)},
                  {"final_joint_error_rad", jnum(s.final_joint_error_rad)},
                  {"max_q_tilde_inf_rad", jnum(s.max_q_tilde_inf)},
                  {"inside_region", s.inside_region},
                  {"holds", s.holds()}});
  return Json{{"scenarios", sc},
              {"assumption_1_holds", ev.assumption_1},
              {"assumption_2_holds", ev.assumption_2 ? Json(*ev.assumption_2) : Json(nullptr)},
              {"all_finished", ev.all_finished},
              {"inside_region", ev.inside_region},
              {"max_qdot_norm", jnum(ev.max_qdot_norm)},
              {"max_qdot_scenario", ev.max_qdot_scenario},
              {"max_d_norm", jnum(ev.max_d_norm)},
              {"max_d_scenario", ev.max_d_scenario},
              {"holds", ev.holds()},
              {"units",
               {{"qdot", "rad/s"},
                {"d", "N m"},
                {"V", "J"},
                {"vdot", "W"},
                {"t", "s"},
                {"error_m", "m"},
                {"error_rad", "rad"}}}};
}

Json samples_json(const SampleStatistics& st, const Problem& pb) {
  Json runs = Json::array();
  for (const SampledOutcome& o : st.runs)
    runs.push_back({{"scenario", o.scenario},
                    {"status", to_string(o.status)},
                    {"rmse", o.rmse},
                    {"peak_torque", o.peak_torque},
                    {"rho", jnum(o.rho)},
                    {"binding", o.binding}});
  return {{"count", pb.monte_carlo.count},
          {"seed", pb.monte_carlo.seed},
          {"spec", st.has_spec},
          {"meeting", st.meeting},
          {"fraction", st.fraction},
          {"wilson_95", {st.ci_lo, st.ci_hi}},
          {"rmse_median", rmse_quantile(st, 0.5)},
          {"rmse_p99", rmse_quantile(st, 0.99)},
          {"runs", runs}};
}

Json loop_json(const LoopMargins& l) {
  return Json{{"J", jnum(l.J)},
              {"k_p", jnum(l.k_p)},
              {"k_d", jnum(l.k_d)},
              {"gm_db", jnum(l.gm_db)},
              {"gm_up_db", jnum(l.gm_up_db)},
              {"gm_down_db", jnum(l.gm_down_db)},
              {"pm_deg", jnum(l.pm_deg)},
              {"wc", jnum(l.wc)},
              {"delay_margin_s", jnum(l.delay_margin_s)},
              {"delay_margin_periods", jnum(l.delay_margin_periods)},
              {"ms", jnum(l.ms)},
              {"disk_alpha", jnum(l.disk_alpha)},
              {"disk_gain_range", {jnum(l.disk_gain_lo), jnum(l.disk_gain_hi)}},
              {"disk_phase_deg", jnum(l.disk_phase_deg)},
              {"spectral_radius", jnum(l.spectral_radius)},
              {"spectral_radius_extra", jnum(l.spectral_radius_extra)}};
}

namespace {
Json targets_json(const MarginTargets& t) {
  return Json{{"pm_deg", t.pm_deg}, {"gm_db", t.gm_db}, {"ms", t.ms}, {"extra_delay", t.extra_delay}};
}
}  // namespace

Json margins_json(const MarginAnalysis& m) {
  Json op = Json::array();
  for (const auto& l : m.operating_point) op.push_back(loop_json(l));
  Json j{
      {"targets", targets_json(m.targets)},
      {"loop",
       {{"period_s", m.loop.period},
        {"delay_steps", m.loop.delay_steps},
        {"delay_kind", to_string(m.loop.delay_kind)},
        {"velocity", m.loop.backward_difference() ? "backward_difference" : "measured"}}},
      {"box",
       {{"J", {m.J_lo, m.J_hi}},
        {"k_p", {jnum(m.kp_lo), jnum(m.kp_hi)}},
        {"k_d", {jnum(m.kd_lo), jnum(m.kd_hi)}},
        {"k_p_operating", jnum(m.kp_op)},
        {"k_d_operating", jnum(m.kd_op)}}},
      {"operating_point", op},
      {"worst",
       {{"gm_db", jnum(m.worst_gm_db)},
        {"pm_deg", jnum(m.worst_pm_deg)},
        {"wc", jnum(m.worst_wc)},
        {"delay_margin_s", jnum(m.worst_delay_margin_s)},
        {"delay_margin_periods", jnum(m.worst_delay_margin_periods)},
        {"ms", jnum(m.worst_ms)},
        {"disk_alpha", jnum(m.worst_disk_alpha)},
        {"spectral_radius", jnum(m.worst_spectral_radius)},
        {"spectral_radius_extra", jnum(m.worst_spectral_radius_extra)},
        {"binding", m.binding},
        {"where", {{"J", jnum(m.where.J)}, {"k_p", jnum(m.where.k_p)}, {"k_d", jnum(m.where.k_d)}}}}},
      {"holds", m.holds},
      {"failures", m.failures},
      {"units", {{"J", "kg m^2"}, {"k_p", "N m/rad"}, {"k_d", "N m s/rad"}, {"wc", "rad/s"}, {"delay_margin_s", "s"}}}};
  if (m.chatter)
    j["chatter"] = {{"predicted", m.chatter->predicted},
                    {"frequency_hz", jnum(m.chatter->frequency_hz)},
                    {"amplitude_s", jnum(m.chatter->amplitude_s)},
                    {"amplitude_q_rad", jnum(m.chatter->amplitude_q)},
                    {"torque_index", jnum(m.chatter->torque_index)}};
  else
    j["chatter"] = nullptr;
  return j;
}

Json margins_summary_json(const MarginAnalysis& m, bool enforced) {
  return {{"enforced", enforced},
          {"holds", m.holds},
          {"targets", targets_json(m.targets)},
          {"delay", m.loop.delay_steps},
          {"extra_delay", m.targets.extra_delay},
          {"worst_pm_deg", jnum(m.worst_pm_deg)},
          {"worst_gm_db", jnum(m.worst_gm_db)},
          {"worst_ms", jnum(m.worst_ms)},
          {"worst_delay_margin_periods", jnum(m.worst_delay_margin_periods)},
          {"worst_spectral_radius", jnum(m.worst_spectral_radius)},
          {"worst_spectral_radius_extra", jnum(m.worst_spectral_radius_extra)},
          {"binding", m.binding},
          {"failures", m.failures}};
}

Json delay_sweep_json(const DelaySweep& sw) {
  Json sc = Json::array();
  for (const auto& s : sw.scenarios) {
    Json st = Json::array();
    for (auto x : s.status) st.push_back(to_string(x));
    Json rm = Json::array();
    for (double r : s.rmse) rm.push_back(jnum(r));
    sc.push_back({{"scenario", s.scenario},
                  {"base_delay", s.base_delay},
                  {"delays", s.delays},
                  {"rmse_m", rm},
                  {"saturated_fraction", s.saturated_fraction},
                  {"status", st},
                  {"first_event_delay", s.first_event_delay < 0 ? Json(nullptr) : Json(s.first_event_delay)},
                  {"event", s.event}});
  }
  return Json{{"scenarios", sc},
              {"predicted_first_unstable", sw.predicted_first_unstable},
              {"required_delay", sw.required_delay},
              {"holds", sw.holds}};
}

Json certificate_json(const VerdictResult& v, const ProblemSetup& setup, const std::string& problem_file,
                      const GainsFile& gf) {
  const CertifyResult& r = v.certify;
  const Certificate& cert = r.certificate;
  const TheoremBounds& b = r.bounds;
  const Feedforward& ff = gf.feedforward;
  Json j{
      {"schema", "deltatune-certificate/1"},
      {"problem", setup.problem.name},
      {"problem_file", problem_file},
      {"gains_file", gf.path},
      {"controller", to_string(r.controller)},
      {"gains_units", {{"position", gf.units.position}, {"velocity", gf.units.velocity}, {"torque", gf.units.torque}}},
      {"gains_si", gains_json(r.theorem_gains)},
      {"bounds", bounds_json(b, cert.alpha_traj, r.alpha_t, r.theorem_gains.lambda)},
      {"region", region_json(b)},
      {"inequalities", Json::array()},
      {"algebra_holds", cert.holds}};
  for (const auto& c : cert.inequalities) j["inequalities"].push_back(inequality_json(c));
  if (cert.assumptions) j["assumptions"] = evidence_json(*cert.assumptions);
  j["margins"] = cert.margins ? margins_json(*cert.margins) : Json(nullptr);
  j["delay_sweep"] = cert.delay_sweep ? delay_sweep_json(*cert.delay_sweep) : Json(nullptr);
  j["sampled_plants"] = r.samples ? samples_json(*r.samples, setup.problem) : Json(nullptr);
  j["holds"] = v.verdict.holds;
  j["verdict"] = verdict_json(v.verdict);
  j["verdict_text"] = verdict_line(v);
  j["l_d_origin"] = {{"kind", to_string(r.l_d_origin)}, {"text", r.l_d_text}};
  j["notes"] = r.notes;
  j["feedforward"] = {{"kind", to_string(ff.kind)},
                      {"model", ff.source},
                      {"theorem_scope", ff.enabled() ? "tau = (10) alone: the loop with feedforward is not covered"
                                                     : "tau = (10): the loop that runs"},
                      {"statement", ff.enabled() ? Json(r.feedforward_statement) : Json(nullptr)}};
  if (v.effective_law) j["effective_law"] = effective_law_json(*v.effective_law);
  if (v.theorem_advice) j["advice"] = advice_json(v.margin_advice, *v.theorem_advice);
  return j;
}

Json bounds_document_json(const TheoremBounds& b, const ProblemSetup& setup, const std::string& problem_file,
                          std::optional<double> alpha, double alpha_t, std::optional<double> lambda) {
  return Json{{"schema", "deltatune-bounds/1"},
              {"problem", setup.problem.name},
              {"problem_file", problem_file},
              {"region", region_json(b)},
              {"safety", b.safety},
              {"max_qdot_d", b.max_qdot_d},
              {"bounds", bounds_json(b, alpha, alpha_t, lambda)},
              {"notes", b.notes}};
}

namespace {
Json export_certificate_json(const VerdictResult& v) {
  const CertifyResult& r = v.certify;
  const Certificate& c = r.certificate;
  return {{"holds", c.holds},
          {"l_d", r.bounds.l_d ? Json(r.bounds.l_d->value) : Json(nullptr)},
          {"l_d_source", r.bounds.l_d ? Json(r.bounds.l_d->source) : Json(nullptr)},
          {"margins", {c.inequalities[0].margin, c.inequalities[1].margin, c.inequalities[2].margin}},
          {"certified", v.verdict.holds},
          {"verdict_text", verdict_line(v)}};
}
}  // namespace

std::string export_json_text(const GainsFile& gf, ControllerType type, const ExportProvenance& p) {
  Json g = Json::object();
  for (int i = 0; i < 12; ++i) g[kGainNames[i]] = gain_value(gf.si, i);
  Json j{{"format", "deltatune-gains/1"},
         {"controller", to_string(type)},
         {"switching", to_string(gf.si.switching)},
         {"units", "SI joint side (rad, rad/s, N m)"},
         {"gains", g},
         {"boundary_layer", gf.si.phi},
         {"feedforward", to_string(gf.feedforward.kind)}};
  Json prov{{"source", p.source}, {"note", p.note}, {"seed", p.seed}, {"lines", p.lines}};
  if (p.problem && p.verdict) {
    j["loop"] = {{"period_s", p.loop.period},
                 {"delay_steps", p.loop.delay_steps},
                 {"delay_kind", to_string(p.loop.delay_kind)},
                 {"torque_limit_Nm", p.loop.torque_limit}};
    prov["problem"] = *p.problem;
    prov["certificate"] = export_certificate_json(*p.verdict);
    if (const auto& m = p.verdict->certify.certificate.margins)
      prov["margins"] = {{"worst_pm_deg", m->worst_pm_deg},
                         {"worst_gm_db", m->worst_gm_db},
                         {"worst_ms", m->worst_ms},
                         {"delay_margin_periods", m->worst_delay_margin_periods},
                         {"holds", m->holds}};
  }
  if (p.effective_law) prov["effective_law"] = effective_law_json(*p.effective_law);
  j["provenance"] = prov;
  if (p.verdict) j["verdict"] = verdict_json(p.verdict->verdict);
  // Invalid UTF-8 in the note or a path becomes U+FFFD (nlohmann's dump would throw on it).
  return json_text(j);
}

// ---- verdict

namespace {
Json verdict_part_json(const VerdictPart& p) {
  Json numbers = Json::array();
  for (const VerdictNumber& n : p.numbers)
    numbers.push_back({{"name", n.name}, {"value", jnum(n.value)}, {"unit", n.unit}, {"source", n.source}});
  return {{"status", to_string(p.status)},
          {"why", p.why},
          {"check_with", p.check_with.empty() ? Json(nullptr) : Json(p.check_with)},
          {"misses", p.misses},
          {"numbers", numbers}};
}
}  // namespace

Json verdict_json(const Verdict& v) {
  return {{"holds", v.holds},
          {"parts",
           {{"theorem", verdict_part_json(v.theorem)},
            {"margins", verdict_part_json(v.margins)},
            {"simulation", verdict_part_json(v.simulation)},
            {"spec", verdict_part_json(v.spec)}}}};
}

// ---- tune, fit, falsify

Json falsify_round_json(const FalsifyRound& r) {
  return {{"round", r.round},
          {"feasible", r.feasible},
          {"nominal_rmse", r.nominal_rmse},
          {"tune_evaluations", r.tune_evaluations},
          {"falsify_evaluations", r.falsify_evaluations},
          {"worst_rho", jnum(r.worst_rho)},
          {"binding", r.binding},
          {"added", r.added},
          {"point", r.point},
          {"note", r.note}};
}

Json tune_json(const std::string& problem, const TuneJobResult& run, const std::vector<FalsifyRound>& rounds,
               const TuneJsonFiles& files) {
  const TuneSummary& s = run.summary;
  Json j{{"problem", problem},
         {"controller", to_string(run.cfg.controller)},
         {"seed", s.seed},
         {"threads", s.threads},
         {"evaluations", s.evaluations},
         {"skipped", s.skipped},
         {"wall_s", s.wall_s},
         {"evaluations_per_s", s.wall_s > 0 ? s.evaluations / s.wall_s : 0.0},
         {"termination", to_string(s.termination)},
         {"message", s.message},
         {"feasible", s.feasible},
         {"gains_file", files.gains_file},
         {"gains_si", gains_json(s.best)},
         {"cost", s.best_result.cost},
         {"start_cost", s.start_result.cost},
         {"l_d", s.best_result.l_d_used},
         {"l_d_source", s.l_d_source},
         {"tightest", s.tightest},
         {"certificate_holds", run.certificate.holds},
         {"evidence_holds", run.evidence.holds()},
         {"margins", s.margins ? margins_summary_json(*s.margins, run.cfg.margins.has_value()) : Json(nullptr)},
         {"scenarios", Json::array()},
         {"falsify_rounds", Json::array()}};
  if (files.write_failed) {
    j["write_error"] = files.write_error;
    j["gains_fallback_file"] = files.fallback_file;
  }
  for (const FalsifyRound& r : rounds) j["falsify_rounds"].push_back(falsify_round_json(r));
  if (run.start_verdict) j["start_verdict"] = verdict_json(run.start_verdict->verdict);
  if (run.verdict) j["verdict"] = verdict_json(run.verdict->verdict);
  for (std::size_t i = 0; i < s.best_result.scenarios.size(); ++i) {
    const auto& af = s.best_result.scenarios[i];
    const auto& bf = s.start_result.scenarios[i];
    j["scenarios"].push_back({{"name", af.scenario},
                              {"before", metrics_json(bf.metrics)},
                              {"before_status", to_string(bf.status)},
                              {"after", metrics_json(af.metrics)},
                              {"after_status", to_string(af.status)}});
  }
  if (run.effective_law) j["effective_law"] = effective_law_json(*run.effective_law);
  j["advice"] = advice_json(run.margin_advice, run.theorem_advice);
  return j;
}

Json fit_bound_json(const FitBound& b, const char* unit) {
  return Json{{"value", jnum(b.value)}, {"unit", unit}, {"note", b.note}};
}

Json fit_json(const FitSummary& s, const FitJsonCommand& a) {
  Json params = Json::array();
  for (const auto& p : s.parameters)
    params.push_back({{"name", p.name},
                      {"unit", p.unit},
                      {"nominal", jnum(p.nominal)},
                      {"value", jnum(p.value)},
                      {"std_error", p.std_error ? jnum(*p.std_error) : Json(nullptr)},
                      {"status", to_string(p.status)},
                      {"note", p.note}});
  Json periodic = Json::array();
  for (const auto& pc : s.periodic) {
    Json se = Json::array();
    for (const auto& v : pc.amplitude_se) se.push_back(v ? jnum(*v) : Json(nullptr));
    periodic.push_back({{"frequency_Hz", pc.frequency},
                        {"detected", pc.detected},
                        {"residual_share", jnum(pc.residual_share)},
                        {"amplitude_Nm", {pc.amplitude[0], pc.amplitude[1], pc.amplitude[2]}},
                        {"amplitude_std_error_Nm", se},
                        {"phase_rad", {pc.phase[0], pc.phase[1], pc.phase[2]}}});
  }
  Json bounds{{"mu", fit_bound_json(s.mu, "N m s/rad")},
              {"K_c", fit_bound_json(s.K_c, "kg m^2/rad")},
              {"V_m", fit_bound_json(s.V_m, "rad/s")},
              {"l_d", s.l_d ? fit_bound_json(*s.l_d, "N m") : Json(nullptr)}};
  if (s.beta_1) bounds["beta_1"] = fit_bound_json(*s.beta_1, "kg m^2");
  if (s.beta_2) bounds["beta_2"] = fit_bound_json(*s.beta_2, "kg m^2");
  if (s.K_G) bounds["K_G"] = fit_bound_json(*s.K_G, "N m");
  const FitOptions& o = s.options;
  return Json{{"schema", "deltatune-fit/1"},
              {"termination", to_string(s.termination)},
              {"message", s.message},
              {"problem_file", a.problem_file},
              {"log",
               {{"file", s.log_path},
                {"samples", s.samples},
                {"t_start_s", s.t_start},
                {"t_end_s", s.t_end},
                {"period_s", s.period},
                {"jitter", s.jitter},
                {"units", {{"t", s.units.t}, {"q", s.units.q}, {"tau", s.units.tau}}},
                {"torques", s.has_torque},
                {"velocities", s.has_velocity},
                {"velocity_check_rms_rad_s", s.velocity_check_rms ? jnum(*s.velocity_check_rms) : Json(nullptr)}}},
              {"options",
               {{"window", o.filter.window},
                {"order", o.filter.order},
                {"torque_hold", a.torque_hold},
                {"identify", o.identify},
                {"reference", to_string(o.reference)},
                {"quantile", o.quantile},
                {"coulomb_velocity_rad_s", o.coulomb_velocity},
                {"min_speed_rad_s", o.min_speed},
                {"loss", to_string(o.loss)},
                {"hf_correction", o.torque_hf_correction},
                {"periodic", a.periodic}}},
              {"identification",
               {{"run", s.identification_run},
                {"solver", to_string(s.solver)},
                {"solver_message", s.solver_message},
                {"iterations", s.iterations},
                {"residuals", s.identification_rows},
                {"samples", s.identification_samples},
                {"sample_stride", s.identification_stride},
                {"residual_rms_Nm", jnum(s.residual_rms)},
                {"sigma_Nm", jnum(s.sigma)},
                {"loss_scale_Nm", jnum(s.loss_scale)},
                {"condition_number", jnum(s.condition_number)},
                {"parameters", params},
                {"periodic_disturbance", periodic}}},
              {"reference_model",
               {{"I_b", s.reference_model.I_b}, {"m_nt", s.reference_model.m_nt}, {"k_b", s.reference_model.k_b}}},
              {"bounds", bounds},
              {"l_d_quantile",
               s.l_d_quantile ? Json{{"q", o.quantile},
                                     {"value", *s.l_d_quantile},
                                     {"upper_95", s.l_d_quantile_upper ? Json(*s.l_d_quantile_upper) : Json(nullptr)}}
                              : Json(nullptr)},
              {"hf_correction_applied", s.hf_correction_applied},
              {"notes", s.notes},
              {"warnings", s.warnings},
              {"checks",
               {{"motion_time_s", jnum(s.motion_time)},
                {"window_motion_share", jnum(s.window_share)},
                {"torque_model_ratio", s.torque_scale ? jnum(*s.torque_scale) : Json(nullptr)},
                {"velocity_derivative_ratio", s.velocity_scale ? jnum(*s.velocity_scale) : Json(nullptr)}}},
              {"out", a.out.empty() ? Json(nullptr) : Json(a.out)},
              {"wall_time_s",
               {{"total", s.time_total},
                {"filters", s.time_filter},
                {"identification", s.time_identify},
                {"ceres_setup", s.time_ceres_setup},
                {"ceres_solve", s.time_ceres_solve},
                {"covariance", s.time_covariance},
                {"bounds", s.time_bounds}}}};
}

Json falsify_clauses_json(const std::vector<ClauseValue>& cs) {
  Json a = Json::array();
  for (const ClauseValue& c : cs)
    a.push_back(
        {{"clause", c.name}, {"unit", c.unit}, {"value", jnum(c.value)}, {"bound", c.bound}, {"rho", jnum(c.rho)}});
  return a;
}

Json falsify_result_json(const FalsifyTarget& t, const FalsifyResult& r) {
  Json point = Json::object();
  for (std::size_t i = 0; i < t.set.dims.size(); ++i) point[t.set.dims[i].name] = r.worst.values[i];
  return {{"method", to_string(r.method)},
          {"seed", r.seed},
          {"threads", r.threads},
          {"evaluations", r.evaluations},
          {"wall_s", r.wall_s},
          {"termination", to_string(r.termination)},
          {"message", r.message},
          {"counterexample", r.counterexample()},
          {"worst_rho", jnum(r.worst.rho)},
          {"binding", r.worst.binding},
          {"worst_point", point},
          {"worst_status", to_string(r.worst.run.status)},
          {"clauses", falsify_clauses_json(r.worst.clauses)}};
}

Json falsify_json(const FalsifyJsonCommand& c, const FalsifyTarget& t, const FalsifyResult& r,
                  const FalsifyResult* baseline, const SampleStatistics* samples) {
  Json j{{"problem", c.problem},
         {"problem_file", c.problem_file},
         {"gains_file", c.gains_file},
         {"controller", to_string(c.controller)},
         {"budget", c.budget},
         {"result", falsify_result_json(t, r)},
         {"out", c.out}};
  if (baseline) j["random_baseline"] = falsify_result_json(t, *baseline);
  if (samples)
    j["sampled_plants"] = {{"count", samples->runs.size()},
                           {"meeting", samples->meeting},
                           {"fraction", samples->fraction},
                           {"wilson_95", {samples->ci_lo, samples->ci_hi}}};
  return j;
}

// ---- margins (frequency response)

Json margins_loop_json(const LoopMargins& l) {
  return Json{{"J", jnum(l.J)},
              {"k_p", jnum(l.k_p)},
              {"k_d", jnum(l.k_d)},
              {"pm_deg", jnum(l.pm_deg)},
              {"wc_rad_s", jnum(l.wc)},
              {"gm_db", jnum(l.gm_db)},
              {"gm_up_db", jnum(l.gm_up_db)},
              {"gm_down_db", jnum(l.gm_down_db)},
              {"w_gm_rad_s", jnum(l.w_gm)},
              {"delay_margin_s", jnum(l.delay_margin_s)},
              {"delay_margin_periods", jnum(l.delay_margin_periods)},
              {"ms", jnum(l.ms)},
              {"w_ms_rad_s", jnum(l.w_ms)},
              {"disk_alpha", jnum(l.disk_alpha)},
              {"spectral_radius", jnum(l.spectral_radius)},
              {"spectral_radius_extra", jnum(l.spectral_radius_extra)},
              {"stable", l.stable()}};
}

Json margins_command_json(const MarginsJsonCommand& c, const MarginsJobResult& r) {
  const MarginAnalysis& a = r.analysis;
  Json op = Json::array(), worst = Json::array();
  for (const LoopMargins& l : a.operating_point) op.push_back(margins_loop_json(l));
  for (const WorstLoop& w : r.worst) {
    Json j{{"role", w.role}};
    j.update(margins_loop_json(w.loop));
    worst.push_back(j);
  }
  const LoopMargins& shown = loop_to_show(a);
  Json j{
      {"schema", "deltatune-margins/1"},
      {"problem", c.problem},
      {"problem_file", c.problem_file},
      {"gains_file", c.gains_file},
      {"controller", to_string(c.controller)},
      {"loop", {{"period_s", r.loop.period}, {"delay_steps", r.loop.delay_steps},
                {"velocity", r.loop.backward_difference() ? "backward_difference" : "measured"}}},
      {"box", {{"J", {jnum(a.J_lo), jnum(a.J_hi)}}, {"k_p", {jnum(a.kp_lo), jnum(a.kp_hi)}},
               {"k_d", {jnum(a.kd_lo), jnum(a.kd_hi)}}, {"k_p_operating", jnum(a.kp_op)},
               {"k_d_operating", jnum(a.kd_op)}}},
      {"targets", {{"pm_deg", a.targets.pm_deg}, {"gm_db", a.targets.gm_db}, {"ms", a.targets.ms},
                   {"extra_delay", a.targets.extra_delay}}},
      {"operating_point", op},
      {"worst_loops", worst},
      {"shown_loop", {{"role", shown.stable() ? "binding" : "unstable"}, {"J", jnum(shown.J)},
                      {"k_p", jnum(shown.k_p)}, {"k_d", jnum(shown.k_d)}}},
      {"worst", {{"pm_deg", jnum(a.worst_pm_deg)}, {"wc_rad_s", jnum(a.worst_wc)}, {"gm_db", jnum(a.worst_gm_db)},
                 {"ms", jnum(a.worst_ms)}, {"delay_margin_s", jnum(a.worst_delay_margin_s)},
                 {"delay_margin_periods", jnum(a.worst_delay_margin_periods)},
                 {"spectral_radius", jnum(a.worst_spectral_radius)},
                 {"spectral_radius_extra", jnum(a.worst_spectral_radius_extra)}, {"binding", a.binding}}},
      {"holds", a.holds},
      {"failures", a.failures},
      {"units", {{"J", "kg m^2"}, {"k_p", "N m/rad"}, {"k_d", "N m s/rad"}, {"pm_deg", "deg"}, {"gm_db", "dB"},
                 {"delay_margin_s", "s"}, {"frequencies", "rad/s"}}}};
  if (r.steps.n > 0) j["step_responses"] = step_responses_json(r.steps);
  return j;
}

// ---- step responses

Json step_summary_json(const StepSummary& s) {
  return Json{{"final_value", jnum(s.final_value)},
              {"peak", jnum(s.peak)},
              {"peak_time_s", jnum(s.peak_time_s)},
              {"overshoot_pct", jnum(s.overshoot_pct)},
              {"settling_time_s", s.settled ? jnum(s.settling_time_s) : Json(nullptr)}};
}

Json step_responses_json(const StepResponses& s) {
  Json linear = Json::array();
  for (const LoopStepResponses& l : s.loops)
    linear.push_back(Json{{"role", l.role},
                          {"J", jnum(l.loop.J)},
                          {"k_p", jnum(l.loop.k_p)},
                          {"k_d", jnum(l.loop.k_d)},
                          {"reference", step_summary_json(l.reference.summary)},
                          {"disturbance", step_summary_json(l.disturbance.summary)}});
  auto nonlinear = [](const NonlinearStep& n, const char* size_key) {
    Json j{{size_key, jnum(n.size)}, {"status", to_string(n.status)}, {"message", n.message}};
    j.update(step_summary_json(n.response.summary));
    return j;
  };
  Json rest = nullptr;
  if (s.at_rest.ok)
    rest = Json{{"modes_J", {s.at_rest.inertia[0], s.at_rest.inertia[1], s.at_rest.inertia[2]}},
                {"weights", {s.at_rest.weight[0], s.at_rest.weight[1], s.at_rest.weight[2]}},
                {"reference", step_summary_json(s.at_rest.reference.summary)},
                {"disturbance", step_summary_json(s.at_rest.disturbance.summary)}};
  return Json{{"samples", s.n},
              {"period_s", s.period},
              {"linear", linear},
              {"linear_at_rest", rest},
              {"nonlinear", {{"joint", s.reference.joint + 1},
                             {"reference", nonlinear(s.reference, "step_rad")},
                             {"disturbance", nonlinear(s.disturbance, "step_Nm")}}},
              {"units", {{"reference", "q / q_step [-]"}, {"disturbance", "rad per N m"}}}};
}

// ---- simulate, compare, model, workspace

Json feedforward_json(const Feedforward& ff) {
  Json j{{"kind", to_string(ff.kind)}, {"model", ff.source}, {"timing", to_string(ff.timing)}};
  if (ff.model) {
    const FeedforwardModel& m = *ff.model;
    j["parameters"] = {{"I_b", m.I_b},
                       {"m_nt", m.m_nt},
                       {"k_b", m.k_b},
                       {"viscous", {m.viscous[0], m.viscous[1], m.viscous[2]}},
                       {"coulomb", {m.coulomb[0], m.coulomb[1], m.coulomb[2]}},
                       {"coulomb_velocity", m.coulomb_velocity}};
    j["units"] = {{"I_b", "kg m^2"},        {"m_nt", "kg"},     {"k_b", "N m"},
                  {"viscous", "N m s/rad"}, {"coulomb", "N m"}, {"coulomb_velocity", "rad/s"}};
  }
  return j;
}

Json simulate_json(const SimulateJsonCommand& command, const Scenario& scenario, const Gains& si,
                   const Feedforward& ff, const SimOptions& options, const SimResult& result, double duration) {
  return Json{{"problem", command.problem},
              {"problem_file", command.problem_file},
              {"controller", to_string(command.controller)},
              {"gains_file", command.gains_file},
              {"gains_si", gains_json(si)},
              {"feedforward", feedforward_json(ff)},
              {"scenario", scenario.name},
              {"disturbance_seed", scenario.plant.disturbance.seed},
              {"period_s", scenario.plant.loop.period},
              {"substeps", options.substeps},
              {"integrator", to_string(options.integrator)},
              {"status", to_string(result.status)},
              {"message", result.message},
              {"end_time_s", result.end_time},
              {"duration_s", duration},
              {"metrics", metrics_json(result.metrics)}};
}

namespace {
// The tracking figures of one compare row, in the compare documents' order: the RMSEs, the peak torque, the RMS
// torque (when `rms_torque`) and the chattering index.
void put_run_figures(Json& j, const Metrics& m, bool rms_torque) {
  for (const auto& [k, v] : {std::pair<const char*, double>{"rmse_x", m.rmse_x}, {"rmse_y", m.rmse_y},
                             {"rmse_z", m.rmse_z}, {"rmse", m.rmse}, {"peak_torque", m.peak_torque}})
    j[k] = v;
  if (rms_torque) j["rms_torque"] = m.rms_torque;
  j["chattering"] = m.chattering;
}

}  // namespace

Json compare_json(const std::string& problem, const std::string& scenario, const std::vector<ControllerRun>& runs,
                  const std::vector<VerdictResult>* verdicts) {
  DELTATUNE_DEMAND(!verdicts || verdicts->size() == runs.size(), "one verdict per run");
  Json j{{"problem", problem}, {"scenario", scenario}, {"controllers", Json::array()}};
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const ControllerRun& r = runs[i];
    const Metrics& m = r.result.metrics;
    j["controllers"].push_back({{"name", to_string(r.type)},
                                {"label", r.label},
                                {"gains_file", r.gains_path},
                                {"feedforward", feedforward_json(r.feedforward)},
                                {"status", to_string(r.result.status)}});
    put_run_figures(j["controllers"].back(), m, true);
    if (verdicts) {
      j["controllers"].back()["verdict"] = verdict_json((*verdicts)[i].verdict);
      j["controllers"].back()["verdict_text"] = verdict_line((*verdicts)[i]);
    }
  }
  return j;
}

Json compare_tuned_json(const std::string& problem, const std::string& scenario, std::uint64_t seed,
                        const std::vector<ControllerRun>& runs, const std::vector<TuneSummary>& tunes) {
  DELTATUNE_DEMAND(runs.size() == tunes.size(), "one tune summary per run");
  Json j{{"problem", problem}, {"scenario", scenario}, {"tuned", true}, {"seed", seed}, {"controllers", Json::array()}};
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const Metrics& m = runs[i].result.metrics;
    const TuneSummary& ts = tunes[i];
    j["controllers"].push_back({{"name", to_string(runs[i].type)},
                                {"status", to_string(runs[i].result.status)},
                                {"feasible", ts.feasible},
                                {"evaluations", ts.evaluations}});
    put_run_figures(j["controllers"].back(), m, true);
    j["controllers"].back()["gains_si"] = gains_json(ts.best);
  }
  return j;
}

namespace {
Json optional_text_json(const std::optional<std::string>& s) { return s ? Json(*s) : Json(nullptr); }

Json paper_results_json(const PaperResults& paper, const std::optional<std::string>& ranking) {
  Json pj{{"source", paper.source}, {"controllers", Json::array()}};
  for (const auto& [type, res] : paper.laws) {
    Json c{{"name", to_string(type)}, {"rmse", res.rmse}};
    if (res.rmse_x) c["rmse_x"] = *res.rmse_x;
    if (res.rmse_y) c["rmse_y"] = *res.rmse_y;
    if (res.rmse_z) c["rmse_z"] = *res.rmse_z;
    pj["controllers"].push_back(c);
  }
  pj["ranking"] = optional_text_json(ranking);
  return pj;
}
}  // namespace

Json compare_readings_json(const std::string& problem, const std::string& problem_file, const Scenario& scenario,
                           const ReadingsResult& readings, const std::optional<PaperResults>& paper) {
  Json j{{"problem", problem},
         {"problem_file", problem_file},
         {"scenario", scenario.name},
         {"delay_steps", scenario.plant.loop.delay_steps},
         {"delay_kind", to_string(scenario.plant.loop.delay_kind)},
         {"units", {{"rmse", "m"}, {"peak_torque", "N m"}, {"chattering", "N m"}}},
         {"readings", Json::array()}};
  for (const ReadingRow& row : readings.rows) {
    Json r{{"name", row.name}, {"gains", row.files}, {"controllers", Json::array()}};
    for (const auto& run : row.runs) {
      const Metrics& m = run.result.metrics;
      r["controllers"].push_back({{"name", to_string(run.type)},
                                  {"gains_file", run.gains_path},
                                  {"status", to_string(run.result.status)}});
    put_run_figures(r["controllers"].back(), m, false);
    }
    r["ranking"] = optional_text_json(row.ranking);
    j["readings"].push_back(r);
  }
  j["paper_results"] = paper ? paper_results_json(*paper, readings.paper_ranking) : Json(nullptr);
  return j;
}

Json model_json(const Vec3& q, const Vec3& qdot, KinStatus status, const DeltaData& d) {
  return Json{
      {"q", vec_json(q)},
      {"qdot", vec_json(qdot)},
      {"status", to_string(status)},
      {"x", vec_json(d.x)},
      {"J", mat_json(d.J)},
      {"Jdot", mat_json(d.Jdot)},
      {"M", mat_json(d.M)},
      {"C", mat_json(d.C)},
      {"G", vec_json(d.G)},
      {"units", {{"x", "m"}, {"J", "m/rad"}, {"Jdot", "m/(rad s)"}, {"M", "kg m^2"}, {"C", "kg m^2/s"}, {"G", "N m"}}}};
}

Json workspace_json(const std::string& problem, double max_condition, const WorkspaceAxis& axis,
                    const std::vector<WorkspaceLevel>& levels, double z, const WorkspaceSlice& slice,
                    const WorkspaceLevel& at_z, const WorkspaceTrajectoryJson& trajectory) {
  Json lv = Json::array();
  for (const WorkspaceLevel& l : levels)
    lv.push_back({{"z", l.z}, {"axis_condition", jnum(l.axis_condition)}, {"reach_radius", l.reach_radius},
                  {"good_radius", l.good_radius}});
  Json grid = Json::array();
  const auto n = static_cast<std::size_t>(slice.n);
  for (std::size_t iy = 0; iy < n; ++iy) {
    Json row = Json::array();
    for (std::size_t ix = 0; ix < n; ++ix) row.push_back(jnum(slice.cond[iy * n + ix]));
    grid.push_back(std::move(row));
  }
  return Json{{"problem", problem},
              {"max_condition", max_condition},
              {"units", {{"length", "m"}, {"area", "m^2"}, {"condition", "-"}}},
              {"axis", {{"reach", {axis.reach_lo, axis.reach_hi}}, {"good", {axis.good_lo, axis.good_hi}}}},
              {"levels", lv},
              {"slice",
               {{"z", z}, {"step", slice.step}, {"x0", slice.x(0)}, {"n", slice.n},
                {"reachable_area", slice.reachable_area}, {"good_area", slice.good_area},
                {"reach_radius", at_z.reach_radius}, {"good_radius", at_z.good_radius}, {"cond", grid}}},
              {"trajectory", {{"z_min", trajectory.z_min}, {"z_max", trajectory.z_max},
                              {"max_radius", trajectory.max_radius}, {"max_condition", trajectory.max_condition}}}};
}

// ---- bench

Json bench_scale_json(const ScaleBenchResult& r) {
  Json j{{"problem", r.problem}, {"scenarios", r.scenarios}, {"budget", r.budget}, {"same_gains", r.same_gains},
         {"runs", Json::array()}};
  const double base = r.runs.front().evals_per_s;
  for (const ScaleBenchRun& u : r.runs)
    j["runs"].push_back({{"ranks", u.ranks}, {"threads", u.threads}, {"evaluations", u.evaluations},
                         {"wall_s", u.wall_s}, {"evaluations_per_s", u.evals_per_s},
                         {"speedup", u.evals_per_s / base}});
  return j;
}

Json bench_falsify_json(const FalsifyBenchResult& r) {
  return Json{{"problem", r.problem},         {"evaluations", r.evaluations},
              {"wall_s_1_thread", r.wall_s_1_thread}, {"wall_s_2_threads", r.wall_s_2_threads},
              {"worst_rho", r.worst_rho},     {"binding", r.binding}};
}

Json bench_fit_json(const FitBenchResult& r) {
  return Json{{"log_seconds", r.log_seconds}, {"samples", r.samples}, {"fit_wall_s", r.fit_wall_s},
              {"periodic_components", r.periodic_frequencies.size()}};
}

Json bench_tune_json(const TuneBenchResult& r) {
  Json j{{"problem", r.problem}, {"batch_target", r.batch_target}, {"batch_lanes", r.batch_lanes}};
  for (const TuneBenchRun& u : r.runs) {
    const std::string key = fmt::format("{}_{}", u.width == 1 ? "scalar" : "batched", u.threads);
    j["evaluations_" + key] = u.evaluations;
    j["wall_s_" + key] = u.wall_s;
    j["evals_per_s_" + key] = u.evals_per_s();
  }
  auto eps = [&](int threads, int width) { return r.run(threads, width).evals_per_s(); };
  j["speedup_batched_1_thread"] = eps(1, 0) / eps(1, 1);
  j["speedup_batched_2_threads"] = eps(2, 0) / eps(2, 1);
  j["speedup_2_threads_scalar"] = eps(2, 1) / eps(1, 1);
  j["speedup_2_threads_batched"] = eps(2, 0) / eps(1, 0);
  j["same_result"] = r.same_result;
  j["feasible"] = r.feasible;
  j["best_cost_m"] = r.best_cost_m;
  return j;
}

Json bench_integrators_json(const IntegratorBenchResult& r) {
  Json j{{"problem", r.problem}, {"reference", "rk4 x 10"}, {"integrators", Json::array()}};
  for (const IntegratorBenchRow& row : r.rows) {
    Json d;
    for (std::size_t k = 0; k < r.scenarios.size(); ++k) d[r.scenarios[k]] = row.diff[k];
    j["integrators"].push_back({{"integrator", to_string(row.integrator)}, {"substeps", 1}, {"step_us", row.step_us},
                                {"cost_vs_verlet", row.step_us / r.rows.front().step_us}, {"worst_rmse_rel_error", d}});
  }
  return j;
}

Json bench_default_json(const DefaultBenchResult& r) {
  Json full;
  for (std::size_t i = 0; i < r.full_rtf.size(); ++i) full[r.scenarios[i]] = r.full_rtf[i];
  return Json{{"problem", r.problem},
              {"integrator", to_string(r.opt.integrator)},
              {"substeps", r.opt.substeps},
              {"compute_disturbance", r.opt.compute_disturbance},
              {"dynamics_ns", r.dyn_ns},
              {"step_us", r.step_us},
              {"realtime_factor", r.rtf},
              {"batch_target", batch_target()},
              {"batch_vectorised_tanh", batch_vectorised_tanh()},
              {"batch_scenarios", r.scenarios.size()},
              {"batch_lanes_4", batch_lanes(4)},
              {"batch_lanes_8", batch_lanes(8)},
              {"batch_realtime_factor_1", r.batch_rtf.at(1)},
              {"batch_realtime_factor_4", r.batch_rtf.at(4)},
              {"batch_realtime_factor_8", r.batch_rtf.at(8)},
              {"batch_candidates", r.candidates},
              {"batch_candidates_realtime_factor_1", r.candidates_rtf.at(1)},
              {"batch_candidates_realtime_factor_4", r.candidates_rtf.at(4)},
              {"batch_candidates_realtime_factor_8", r.candidates_rtf.at(8)},
              {"batch_realtime_factor_8_full", full},
              {"margins_tuner_us", r.margins_tuner_us},
              {"margins_certify_us", r.margins_certify_us},
              {"rmse_rel_error_sat", r.acc[0].worst_rel},
              {"rmse_rel_error_sgn", r.acc[1].worst_rel}};
}

// ---- effective law, advice

namespace {
Json gain_use_json(const GainFunctionUse& u) {
  Json share = Json::object();
  for (int i = 0; i < 4; ++i) share[to_string(static_cast<GainRegion>(i))] = jnum(u.share[i]);
  return Json{{"share", share},
              {"clamped", jnum(u.clamped)},
              {"constant", u.constant ? jnum(*u.constant) : Json(nullptr)},
              {"lo", jnum(u.lo)},
              {"hi", jnum(u.hi)}};
}
}  // namespace

Json effective_law_json(const EffectiveLaw& l) {
  Json j{{"kind", to_string(l.kind)}, {"runs", l.scenarios}, {"control_steps", l.counts.steps},
         {"k_p", gain_use_json(l.kp)}, {"k_d", gain_use_json(l.kd)}, {"switching", l.switching}};
  j["boundary_layer"] = l.boundary_layer ? Json{{"phi", jnum(l.phi)},
                                                {"s_inside", jnum(l.s_inside)},
                                                {"max_abs_s", jnum(l.counts.max_abs_s)}}
                                         : Json(nullptr);
  j["saturated"] = jnum(l.saturated);
  j["effective"] = l.k_p ? Json{{"k_p", jnum(*l.k_p)},
                                {"k_d", jnum(*l.k_d)},
                                {"k_p_formula", l.k_p_formula},
                                {"k_d_formula", l.k_d_formula}}
                         : Json(nullptr);
  j["inert"] = l.inert;
  return j;
}

Json advice_json(const std::vector<MarginAdvice>& margins, const TheoremAdvice& t) {
  Json m = Json::array();
  for (const MarginAdvice& v : margins)
    m.push_back({{"kind", v.kind == MarginAdviceKind::gain_scales ? "gain_scales" : "boundary_layer"},
                 {"kp_scale", jnum(v.kp_scale)},
                 {"kd_scale", jnum(v.kd_scale)},
                 {"phi_scale", jnum(v.phi_scale)},
                 {"change", v.change},
                 {"gains_si", gains_json(v.gains)},
                 {"worst_pm_deg", jnum(v.check.worst_pm_deg)},
                 {"worst_gm_db", jnum(v.check.worst_gm_db)},
                 {"worst_ms", jnum(v.check.worst_ms)},
                 {"worst_delay_margin_periods", jnum(v.check.worst_delay_margin_periods)},
                 {"holds", v.check.holds}});
  Json knobs = Json::array();
  for (const TheoremKnob& k : t.knobs)
    knobs.push_back({{"knob", k.knob},
                     {"margins", {jnum(k.margins[0]), jnum(k.margins[1]), jnum(k.margins[2])}},
                     {"text", k.text}});
  return {{"margins", m},
          {"theorem",
           {{"dominant", t.dominant},
            {"h_above_limit", t.h_above_limit},
            {"h_limit_text", t.h_limit_text},
            {"knobs", knobs},
            {"a_max_meeting_15", t.a_max_meeting_15 ? jnum(*t.a_max_meeting_15) : Json(nullptr)}}}};
}

}  // namespace deltatune
