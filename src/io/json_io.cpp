#include <deltatune/io/json_io.hpp>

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

// ---- tune, fit, falsify

Json tune_margins_json(const MarginAnalysis& m, bool enforced) {
  const Json targets{{"pm_deg", m.targets.pm_deg},
                     {"gm_db", m.targets.gm_db},
                     {"ms", m.targets.ms},
                     {"extra_delay", m.targets.extra_delay}};
  return {{"enforced", enforced},
          {"holds", m.holds},
          {"targets", targets},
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
         {"margins", s.margins ? tune_margins_json(*s.margins, run.cfg.margins.has_value()) : Json(nullptr)},
         {"scenarios", Json::array()},
         {"falsify_rounds", Json::array()}};
  if (files.write_failed) {
    j["write_error"] = files.write_error;
    j["gains_fallback_file"] = files.fallback_file;
  }
  for (const FalsifyRound& r : rounds) j["falsify_rounds"].push_back(falsify_round_json(r));
  for (std::size_t i = 0; i < s.best_result.scenarios.size(); ++i) {
    const auto& af = s.best_result.scenarios[i];
    const auto& bf = s.start_result.scenarios[i];
    j["scenarios"].push_back({{"name", af.scenario},
                              {"before", metrics_json(bf.metrics)},
                              {"before_status", to_string(bf.status)},
                              {"after", metrics_json(af.metrics)},
                              {"after_status", to_string(af.status)}});
  }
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
  return Json{
      {"schema", "deltatune-margins/1"},
      {"problem", c.problem},
      {"problem_file", c.problem_file},
      {"gains_file", c.gains_file},
      {"controller", to_string(c.controller)},
      {"loop", {{"period_s", r.loop.period}, {"delay_steps", r.loop.delay},
                {"velocity", r.loop.backward_difference ? "backward_difference" : "measured"}}},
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
}

}  // namespace deltatune
