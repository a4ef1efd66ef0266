#include <deltatune/io/json_io.hpp>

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
  j["switching"] = g.switching == Switching::sat ? "sat" : "sgn";
  j["boundary_layer"] = g.phi;
  return j;
}
Json metrics_json(const Metrics& m) {
  return Json{{"rmse_x", m.rmse_x}, {"rmse_y", m.rmse_y}, {"rmse_z", m.rmse_z}, {"rmse", m.rmse},
              {"max_error", m.max_error}, {"final_error", m.final_error}, {"rms_torque", m.rms_torque},
              {"peak_torque", m.peak_torque}, {"chattering", m.chattering}, {"saturated_fraction", m.saturated_fraction},
              {"max_qdot_norm", m.max_qdot_norm}, {"max_d_norm", m.max_d_norm}};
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

Json margins_json(const MarginAnalysis& m, DelayKind kind) {
  Json op = Json::array();
  for (const auto& l : m.operating_point) op.push_back(loop_json(l));
  Json j{
      {"targets", targets_json(m.targets)},
      {"loop",
       {{"period_s", m.loop.period},
        {"delay_steps", m.loop.delay},
        {"delay_kind", to_string(kind)},
        {"velocity", m.loop.backward_difference ? "backward_difference" : "measured"}}},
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
          {"delay", m.loop.delay},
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

Json certificate_json(const CertifyResult& r, const ProblemSetup& setup, const std::string& problem_file,
                      const GainsFile& gf) {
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
  j["margins"] = cert.margins ? margins_json(*cert.margins, setup.problem.plant.delay_kind) : Json(nullptr);
  j["delay_sweep"] = cert.delay_sweep ? delay_sweep_json(*cert.delay_sweep) : Json(nullptr);
  j["sampled_plants"] = r.samples ? samples_json(*r.samples, setup.problem) : Json(nullptr);
  j["holds"] = r.holds;
  j["verdict"] = r.verdict;
  j["l_d_origin"] = {{"kind", to_string(r.l_d_origin)}, {"text", r.l_d_text}};
  j["notes"] = r.notes;
  j["feedforward"] = {{"kind", to_string(ff.kind)},
                      {"model", ff.source},
                      {"theorem_scope", ff.enabled() ? "tau = (10) alone: the loop with feedforward is not covered"
                                                     : "tau = (10): the loop that runs"},
                      {"statement", ff.enabled() ? Json(r.feedforward_statement) : Json(nullptr)}};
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
Json export_certificate_json(const CertifyResult& r) {
  const Certificate& c = r.certificate;
  return {{"holds", c.holds},
          {"l_d", r.bounds.l_d ? Json(r.bounds.l_d->value) : Json(nullptr)},
          {"l_d_source", r.bounds.l_d ? Json(r.bounds.l_d->source) : Json(nullptr)},
          {"margins", {c.inequalities[0].margin, c.inequalities[1].margin, c.inequalities[2].margin}},
          {"certified", r.holds},
          {"verdict", r.verdict}};
}
}  // namespace

std::string export_json_text(const GainsFile& gf, ControllerType type, const ExportProvenance& p) {
  Json g = Json::object();
  for (int i = 0; i < 12; ++i) g[kGainNames[i]] = gain_value(gf.si, i);
  Json j{{"format", "deltatune-gains/1"},
         {"controller", to_string(type)},
         {"switching", gf.si.switching == Switching::sat ? "sat" : "sgn"},
         {"units", "SI joint side (rad, rad/s, N m)"},
         {"gains", g},
         {"boundary_layer", gf.si.phi},
         {"feedforward", to_string(gf.feedforward.kind)}};
  Json prov{{"source", p.source}, {"note", p.note}, {"seed", p.seed}, {"lines", p.lines}};
  if (p.problem && p.certificate) {
    j["loop"] = {{"period_s", p.period},
                 {"delay_steps", p.delay_steps},
                 {"delay_kind", p.delay_kind},
                 {"torque_limit_Nm", p.torque_limit}};
    prov["problem"] = *p.problem;
    prov["certificate"] = export_certificate_json(*p.certificate);
    if (const auto& m = p.certificate->certificate.margins)
      prov["margins"] = {{"worst_pm_deg", m->worst_pm_deg},
                         {"worst_gm_db", m->worst_gm_db},
                         {"worst_ms", m->worst_ms},
                         {"delay_margin_periods", m->worst_delay_margin_periods},
                         {"holds", m->holds}};
  }
  j["provenance"] = prov;
  // Invalid UTF-8 in the note or a path becomes U+FFFD (nlohmann's dump would throw on it).
  return json_text(j);
}

// ---- tune, fit, falsify

}  // namespace deltatune
