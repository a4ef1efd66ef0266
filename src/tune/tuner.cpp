// The NLopt adapter and the tuning loop (docs/design.md §9). With src/falsify/, the only code that includes nlopt.hpp.
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

#include <nlopt.hpp>

#include "../sim/spread_simulations.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <fmt/format.h>
#include <mutex>
#include <numeric>
#include <random>
#include <stdexcept>
#include <thread>

namespace deltatune {

const char* const kGlobalAlgorithms = "lhs, random, isres, direct, none";
const char* const kLocalAlgorithms = "cobyla, bobyqa, neldermead, none";

const char* to_string(Aggregation a) {
  switch (a) {
    case Aggregation::mean: return "mean";
    case Aggregation::max: return "max";
    case Aggregation::cvar: return "cvar";
    case Aggregation::quantile: return "quantile";
  }
  return "?";
}
const char* to_string(ConstraintMode c) { return c == ConstraintMode::theorem ? "theorem" : "off"; }
const char* to_string(TuneTermination t) {
  switch (t) {
    case TuneTermination::converged: return "converged";
    case TuneTermination::budget: return "budget";
    case TuneTermination::time_limit: return "time_limit";
    case TuneTermination::interrupted: return "interrupted";
    case TuneTermination::no_feasible: return "no_feasible";
    case TuneTermination::failed: return "failed";
  }
  return "?";
}

bool TuneConfig::is_valid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  std::string e;
  if (!start.is_valid(&e)) return fail("start: " + e);
  for (std::size_t i = 0; i < free.size(); ++i) {
    const FreeGain& f = free[i];
    const char* n = tunable_name(f.index);
    if (!(std::isfinite(f.lo) && std::isfinite(f.hi)) || !(f.lo < f.hi))
      return fail(fmt::format("free.{}: range [{}, {}]: expected lower < upper", n, f.lo, f.hi));
    if (f.log_scale && !(f.lo > 0))
      return fail(fmt::format("free.{}: log scale needs a lower bound > 0, got {}", n, f.lo));
    for (std::size_t j = 0; j < i; ++j)
      if (free[j].index == f.index) return fail(fmt::format("free.{}: listed twice", n));
  }
  if (!(torque_weight >= 0)) return fail("objective.torque_weight: expected a weight >= 0");
  if (!(chattering_weight >= 0)) return fail("objective.chattering_weight: expected a weight >= 0");
  if (!(cvar_fraction > 0 && cvar_fraction <= 1)) return fail("objective.cvar_fraction: expected a fraction in (0, 1]");
  if (!(quantile > 0 && quantile <= 1)) return fail("objective.quantile: expected a fraction in (0, 1]");
  if (!(max_saturated_fraction >= 0 && max_saturated_fraction <= 1))
    return fail("constraints.max_saturated_fraction: expected a fraction in [0, 1]");
  if (l_d && !(*l_d >= 0)) return fail("constraints.l_d: expected a bound >= 0 N m");
  if (!(l_d_safety >= 1)) return fail("constraints.l_d_safety: expected a factor >= 1");
  if (margins && !margins->is_valid(&e, "constraints.margins")) return fail(e);
  if (!bounds.is_valid(&e)) return fail("bounds." + e);
  const std::string g = global_algorithm, l = local_algorithm;
  if (g != "lhs" && g != "random" && g != "isres" && g != "direct" && g != "none")
    return fail(fmt::format("algorithm.global: unknown algorithm '{}': expected one of {}", g, kGlobalAlgorithms));
  if (l != "cobyla" && l != "bobyqa" && l != "neldermead" && l != "none")
    return fail(fmt::format("algorithm.local: unknown algorithm '{}': expected one of {}", l, kLocalAlgorithms));
  if (budget < 1 || budget > kMaxTuneBudget)
    return fail(fmt::format("algorithm.budget: expected 1 to {} evaluations, got {}", kMaxTuneBudget, budget));
  if (!(global_fraction >= 0 && global_fraction <= 1))
    return fail("algorithm.global_fraction: expected a fraction in [0, 1]");
  if (!(time_limit >= 0)) return fail("algorithm.time_limit: expected a time >= 0 s");
  if (batch < 1) return fail("algorithm.batch: expected at least 1");
  return true;
}

std::vector<std::string> constraint_names(const TuneConfig& cfg) {
  std::vector<std::string> n{"c15", "c16", "c17", "order_p", "order_d", "saturation", "assumption_1"};
  if (cfg.margins) n.insert(n.end(), {"pm", "gm", "ms", "stability", "extra_delay"});
  return n;
}

double aggregate_scenarios(std::vector<double> v, const TuneConfig& cfg) {
  if (v.empty()) return 0.0;
  const double cvar_fraction = cfg.cvar_fraction;
  switch (cfg.aggregation) {
    case Aggregation::mean: return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    case Aggregation::max: return *std::max_element(v.begin(), v.end());
    case Aggregation::cvar: {
      // Conditional value at risk: the mean of the worst ceil(fraction * n) scenarios.
      std::sort(v.begin(), v.end(), std::greater<>());
      const std::size_t k =
          std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(cvar_fraction * v.size() - 1e-12)));
      return std::accumulate(v.begin(), v.begin() + static_cast<long>(k), 0.0) / static_cast<double>(k);
    }
    case Aggregation::quantile: return rank_quantile(std::move(v), cfg.quantile);
  }
  return 0.0;
}

namespace {

using Clock = std::chrono::steady_clock;
using detail::WorkerPool;


// Which gains a law uses (the others do not change its torque). phi only matters with sat switching.
bool law_uses(ControllerType t, Switching sw, int index) {
  const std::string n = tunable_name(index);
  if (n == "phi" && sw != Switching::sat) return false;
  switch (t) {
    case ControllerType::npdsmc: return true;
    case ControllerType::npd: return n != "H" && n != "phi";
    case ControllerType::pdsmc: return n == "K_p0" || n == "K_d0" || n == "lambda" || n == "H" || n == "phi";
    case ControllerType::pd: return n == "K_p0" || n == "K_d0";
  }
  return true;
}


double graded(double lhs, double rhs) {
  // -(lhs - rhs) / (|lhs| + |rhs|): in [-1, 1], <= 0 exactly when the inequality holds (ties count as failing
  // through the strictness margin below).
  const double den = std::abs(lhs) + std::abs(rhs) + 1e-300;
  return -(lhs - rhs) / den;
}

double violation(const std::vector<double>& c) {
  double v = 0;
  for (double x : c) v += std::max(0.0, x);
  return v;
}

// The sampled-data margins of candidates, before they are simulated (theorem/margins.hpp): the loop of the problem's
// base plant, J over [beta_1, beta_2] of the bounds, the corners of the gain box (MarginSearch{2}).
class MarginCheck {
 public:
  MarginCheck(const ProblemSetup& setup, const TuneConfig& cfg, const TheoremBounds& bounds)
      : cfg_(cfg), loop_(setup.problem.plant.loop), J_lo_(bounds.beta_1.value), J_hi_(bounds.beta_2.value) {
    if (cfg.margins && !(J_lo_ > 0 && J_hi_ >= J_lo_))
      throw std::invalid_argument(fmt::format(
          "constraints.margins: need 0 < beta_1 <= beta_2, got beta_1 {} and beta_2 {} kg m^2", J_lo_, J_hi_));
  }
  bool enabled() const { return cfg_.margins.has_value(); }

  MarginConstraints constraints(const Gains& g) const {
    return margin_constraints(analyse_margins(cfg_.controller, g, J_lo_, J_hi_, loop_, *cfg_.margins, MarginSearch{2}));
  }
  // Failed by far: not worth simulating (kSkipMargin, tuner.hpp).
  static bool fails_by_far(const MarginConstraints& m) {
    return m.stability > 0 || std::max({m.pm, m.gm, m.ms, m.extra_delay}) > kSkipMargin;
  }

 private:
  const TuneConfig& cfg_;
  LoopOptions loop_;
  double J_lo_, J_hi_;
};

// The objective and constraints of many candidates at once, scenario runs spread over the pool. The margins come
// first; a candidate that fails them by far is not simulated.
class Evaluator {
 public:
  Evaluator(const ProblemSetup& setup, const TuneConfig& cfg, const TheoremBounds& bounds,
            const std::optional<double>& fixed_l_d, const TuneOptions& o)
      : setup_(setup),
        cfg_(cfg),
        bounds_(bounds),
        fixed_l_d_(fixed_l_d),
        pool_(std::max(1, o.threads)),
        cluster_(o.cluster),
        stop_(o.stop),
        surrogate_(o.surrogate),
        margins_(setup, cfg, bounds),
        batch_width_(o.batch_width) {
    if (cfg.scenarios.empty()) {
      for (const auto& s : setup.problem.scenarios) scenarios_.push_back(&s);
    } else {
      for (const auto& n : cfg.scenarios) scenarios_.push_back(&setup.problem.scenario(n));
    }
    opt_ = setup.problem.sim;
    opt_.feedforward = cfg.feedforward;
    opt_.record_trace = false;
    opt_.compute_disturbance = !fixed_l_d_.has_value();
  }

  /// may_skip = false simulates every candidate whatever its margins (the start point), and runs to the end;
  /// otherwise a stop request abandons the batch (nullopt). The margins and the scenario runs are spread over the
  /// cluster's ranks and the pool's threads (spread.hpp).
  std::optional<std::vector<CandidateResult>> evaluate(const std::vector<Gains>& cands, bool may_skip = true) {
    const std::atomic<bool>* stop = may_skip ? stop_ : nullptr;
    detail::Fingerprint fp;
    for (const Gains& g : cands)
      for (int i = 0; i <= kPhiIndex; ++i) fp.add(gain_value(g, i));
    std::vector<MarginConstraints> mc(cands.size());
    if (margins_.enabled()) {
      auto m = detail::spread<MarginConstraints>(
          cluster_, pool_, cands.size(), [&](std::size_t c) { return margins_.constraints(cands[c]); }, fp.value(),
          stop);
      if (!m) return std::nullopt;
      mc = std::move(*m);
    }
    std::vector<std::size_t> simulated;  // candidates to simulate, in order
    for (std::size_t c = 0; c < cands.size(); ++c)
      if (!(may_skip && margins_.enabled() && MarginCheck::fails_by_far(mc[c]))) simulated.push_back(c);
    const std::size_t ns = surrogate_ ? 0 : scenarios_.size();
    // Every candidate's scenario runs, in order: they fill the batched simulator's lanes (spread_simulations).
    std::vector<detail::SimRun> sim_runs;
    for (std::size_t c : simulated)
      for (std::size_t s = 0; s < ns; ++s) sim_runs.push_back({&cands[c], scenarios_[s]});
    const detail::SimCall call{&setup_.model, &setup_.trajectory, cfg_.controller, &opt_, batch_width_};
    const auto spread_runs = detail::spread_simulations<SimResult>(
        cluster_, pool_, call, sim_runs, [](std::size_t, SimResult&& r) { return std::move(r); },
        fp.add(simulated.size()).value(), stop);
    if (!spread_runs) return std::nullopt;
    const std::vector<SimResult>& runs = *spread_runs;
    std::vector<CandidateResult> out(cands.size());
    std::size_t next = 0;  // position in `simulated`
    for (std::size_t c = 0; c < cands.size(); ++c) {
      const bool run = next < simulated.size() && simulated[next] == c;
      out[c] = run ? finish(cands[c], runs.data() + next * ns, ns) : skipped(cands[c]);
      if (run) ++next;
      if (margins_.enabled()) append(mc[c], out[c]);
    }
    return out;
  }

 private:
  CandidateResult finish(const Gains& g, const SimResult* runs, std::size_t ns) const {
    CandidateResult r;
    const double dur = setup_.trajectory.duration();
    std::vector<double> rmse, torque, chat;
    double max_sat = 0, max_qdot = 0, max_d = 0;
    for (std::size_t s = 0; s < ns; ++s) {
      const SimResult& sr = runs[s];
      r.scenarios.push_back({scenarios_[s]->name, sr.status, sr.metrics, scenarios_[s]->sampled});
      rmse.push_back(sr.rmse_or_penalty(dur));
      torque.push_back(sr.metrics.rms_torque);
      chat.push_back(sr.metrics.chattering);
      max_sat = std::max(max_sat, sr.status == SimStatus::ok ? sr.metrics.saturated_fraction : 1.0);
      max_qdot = std::max(max_qdot, sr.status == SimStatus::ok ? sr.metrics.max_qdot_norm : 1e3);
      max_d = std::max(max_d, sr.metrics.max_d_norm);
    }
    if (surrogate_) {
      r.cost = surrogate_(g);
    } else {
      r.cost = aggregate_scenarios(rmse, cfg_) + cfg_.torque_weight * aggregate_scenarios(torque, cfg_) +
               cfg_.chattering_weight * aggregate_scenarios(chat, cfg_);
    }
    if (!std::isfinite(r.cost)) r.cost = 10.0;
    r.l_d_used = fixed_l_d_ ? *fixed_l_d_ : cfg_.l_d_safety * max_d;
    theorem_constraints(g, r);
    if (!surrogate_) {
      r.constraints[5] = max_sat - cfg_.max_saturated_fraction;
      if (cfg_.constraints == ConstraintMode::theorem && cfg_.assumption_1)
        r.constraints[6] = max_qdot / std::max(bounds_.V_m.value, 1e-300) - 1.0;
    }
    bool all_ok = true;
    for (std::size_t s = 0; s < ns; ++s) all_ok = all_ok && runs[s].status == SimStatus::ok;
    r.feasible = all_ok && violation(r.constraints) == 0.0;
    return r;
  }

  // Not simulated: the cost of runs that never start, (15) with the given l_d or l_d = 0 (simulated l_d unknown:
  // a lower bound of the true right side), saturation and Assumption 1 not measured (0). Never feasible.
  CandidateResult skipped(const Gains& g) const {
    CandidateResult r;
    r.skipped = true;
    r.cost = kSkippedCost;
    r.l_d_used = fixed_l_d_ ? *fixed_l_d_ : 0.0;
    theorem_constraints(g, r);
    r.constraints[5] = r.constraints[6] = 0.0;
    r.feasible = false;
    return r;
  }

  // The first seven constraints: (15)-(17) (theorem mode) and the gain orderings; 5 and 6 left at -1 (met).
  void theorem_constraints(const Gains& g, CandidateResult& r) const {
    r.constraints.assign(7, -1.0);
    const bool theorem = cfg_.constraints == ConstraintMode::theorem;
    const ControllerType t = cfg_.controller;
    if (theorem && t != ControllerType::pd) {
      TheoremBounds b = bounds_;
      BoundEstimate ld;
      ld.value = ld.raw = r.l_d_used;
      ld.unit = "N m";
      ld.source = fixed_l_d_ ? "given" : "simulated";
      b.l_d = ld;
      const Gains tg = theorem_gains(t, g);
      const double a = alpha_traj(setup_.trajectory, tg.lambda);
      const Certificate cert = check_theorem(tg, b, a);
      // (15) applies to the laws with a sliding term; NPD is covered by (16)-(17) only (its H is 0).
      if (t != ControllerType::npd) r.constraints[0] = graded(cert.inequalities[0].lhs, cert.inequalities[0].rhs);
      r.constraints[1] = graded(cert.inequalities[1].lhs, cert.inequalities[1].rhs);
      r.constraints[2] = graded(cert.inequalities[2].lhs, cert.inequalities[2].rhs);
      // The theorem's inequalities are strict: a tie is not feasible.
      for (int i = 0; i < 3; ++i)
        if (r.constraints[i] == 0.0) r.constraints[i] = 1e-12;
    }
    if (t == ControllerType::npdsmc || t == ControllerType::npd) {
      r.constraints[3] = (g.K_pmin - g.K_pmax) / std::max(g.K_pmax, 1e-300);
      r.constraints[4] = (g.K_dmin - g.K_dmax) / std::max(g.K_dmax, 1e-300);
    }
  }

  // The margin constraints after the first seven (constraint_names order).
  static void append(const MarginConstraints& m, CandidateResult& r) {
    r.constraints.insert(r.constraints.end(), {m.pm, m.gm, m.ms, m.stability, m.extra_delay});
    if (violation({m.pm, m.gm, m.ms, m.stability, m.extra_delay}) > 0) r.feasible = false;
  }

  const ProblemSetup& setup_;
  const TuneConfig& cfg_;
  const TheoremBounds& bounds_;
  std::optional<double> fixed_l_d_;
  WorkerPool pool_;
  const Cluster* cluster_;
  const std::atomic<bool>* stop_;
  std::function<double(const Gains&)> surrogate_;
  MarginCheck margins_;
  int batch_width_;
  std::vector<const Scenario*> scenarios_;
  SimOptions opt_;
};

// Maps [0, 1]^n to gains and back (log scale for gains, docs/design.md §9).
struct Scaling {
  const TuneConfig& cfg;
  Gains decode(const double* x) const {
    Gains g = cfg.start;
    for (std::size_t i = 0; i < cfg.free.size(); ++i) {
      const FreeGain& f = cfg.free[i];
      const double u = std::clamp(x[i], 0.0, 1.0);
      gain_ref(g, f.index) = f.log_scale ? f.lo * std::pow(f.hi / f.lo, u) : f.lo + u * (f.hi - f.lo);
    }
    return g;
  }
  std::vector<double> encode(const Gains& g) const {
    std::vector<double> x(cfg.free.size());
    for (std::size_t i = 0; i < cfg.free.size(); ++i) {
      const FreeGain& f = cfg.free[i];
      const double v = std::clamp(gain_value(g, f.index), f.lo, f.hi);
      x[i] = f.log_scale ? std::log(v / f.lo) / std::log(f.hi / f.lo) : (v - f.lo) / (f.hi - f.lo);
    }
    return x;
  }
};

struct StopSearch {};  // thrown inside our own loops; NLopt gets nlopt::forced_stop

// ---- set-up: the configuration as searched

// Applies the budget override, drops the gains the law does not use, fixes the structure of the simpler laws,
// and validates. Throws std::invalid_argument naming the key.
TuneConfig searched_config(const TuneConfig& in, const TuneOptions& o) {
  TuneConfig cfg = in;
  if (o.budget) cfg.budget = *o.budget;
  // Gains the law does not use are not searched.
  cfg.free.erase(
      std::remove_if(cfg.free.begin(), cfg.free.end(),
                     [&](const FreeGain& f) { return !law_uses(cfg.controller, cfg.start.switching, f.index); }),
      cfg.free.end());
  if (cfg.controller == ControllerType::pdsmc || cfg.controller == ControllerType::pd) {
    cfg.start.alpha_1 = cfg.start.alpha_2 = 1.0;  // fixed linear gains
    cfg.free.erase(std::remove_if(cfg.free.begin(), cfg.free.end(),
                                  [](const FreeGain& f) { return f.index == 7 || f.index == 8; }), cfg.free.end());
  }
  if (cfg.controller == ControllerType::npd || cfg.controller == ControllerType::pd) cfg.start.H = 0.0;
  std::string err;
  if (!cfg.is_valid(&err)) throw std::invalid_argument(err);
  if (o.threads < 1 || o.threads > kMaxTuneThreads)
    throw std::invalid_argument(fmt::format("--threads {}: expected 1 to {}", o.threads, kMaxTuneThreads));
  if (o.batch_width != 0 && o.batch_width != 1 && o.batch_width != 4 && o.batch_width != 8)
    throw std::invalid_argument(
        fmt::format("batch_width {}: expected 0 (the widest), 1 (scalar), 4 or 8", o.batch_width));
  return cfg;
}

std::string l_d_source(const TuneConfig& cfg, const std::optional<double>& fixed_l_d) {
  return fixed_l_d ? (cfg.l_d ? "given" : "fitted") : "simulated";
}

// The ranking of two evaluations: feasible first, then the lower cost; among infeasible ones the smaller total
// violation, then the lower cost.
bool better(const CandidateResult& a, const CandidateResult& b) {
  if (a.feasible != b.feasible) return a.feasible;
  if (a.feasible) return a.cost < b.cost;
  const double va = violation(a.constraints), vb = violation(b.constraints);
  return va < vb || (va == vb && a.cost < b.cost);
}

// ---- global and local phases

// What the search hands on to the re-check and the summary.
struct SearchOutcome {
  std::vector<Evaluation> history;
  Gains best;                         ///< the best evaluation's gains (better() order)
  CandidateResult best_result, start_result;
  TuneTermination termination = TuneTermination::budget;
  std::string message;                ///< what each phase did
  double wall_s = 0;
};

// The search: evaluates candidates, keeps the record (history and best so far), checks the stop conditions, and
// runs the start point, the global phase and the local phase in that order.
class Search {
 public:
  Search(const ProblemSetup& setup, const TuneConfig& cfg, const TheoremBounds& bounds,
         const std::optional<double>& fixed_l_d, const TuneOptions& o)
      : cfg_(cfg),
        o_(o),
        t0_(Clock::now()),
        ev_(setup, cfg, bounds, fixed_l_d, o),
        sc_{cfg},
        n_(cfg.free.size()),
        budget_(cfg.budget),
        rng_(o.seed) {}

  // Never throws for an optimiser failure: it ends the search and is told in the message.
  SearchOutcome run() && {
    evaluate_start();
    try {
      global_phase();
      local_phase();
      if (evaluations() >= budget_) out_.termination = TuneTermination::budget;
    } catch (const StopSearch&) {
    } catch (const nlopt::forced_stop&) {
    } catch (const std::exception& e) {
      // NLopt's roundoff-limited and other failures: keep the best so far, say what happened.
      out_.message += fmt::format("; optimiser stopped: {}", e.what());
      if (out_.termination == TuneTermination::budget && evaluations() < budget_)
        out_.termination = TuneTermination::converged;
    }
    out_.wall_s = wall();
    return std::move(out_);
  }

 private:
  double wall() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }
  long evaluations() const { return static_cast<long>(out_.history.size()); }

  // True when the search must end (interrupt, time limit, budget); sets the termination accordingly. On a
  // cluster the interrupt and the time limit are rank 0's (its clock and its signal), told to every rank.
  bool check_stop() {
    enum : std::int64_t { go = 0, interrupted = 1, timed_out = 2 };
    std::int64_t why = (o_.stop && o_.stop->load())                        ? interrupted
                       : (cfg_.time_limit > 0 && wall() > cfg_.time_limit) ? timed_out
                                                                           : go;
    if (o_.cluster) why = o_.cluster->from_leader(why);
    if (why == interrupted) {
      out_.termination = TuneTermination::interrupted;
      return true;
    }
    if (why == timed_out) {
      out_.termination = TuneTermination::time_limit;
      return true;
    }
    if (evaluations() >= budget_) {
      out_.termination = TuneTermination::budget;
      return true;
    }
    return false;
  }

  void record(const std::vector<double>& x, const Gains& g, const CandidateResult& r, const char* phase) {
    Evaluation e;
    e.index = evaluations();
    for (const FreeGain& f : cfg_.free) e.values.push_back(gain_value(g, f.index));
    e.cost = r.cost;
    e.constraints = r.constraints;
    e.feasible = r.feasible;
    e.skipped = r.skipped;
    e.wall_s = wall();
    e.phase = phase;
    out_.history.push_back(std::move(e));
    if (std::string_view(phase) == "global" && r.feasible) global_feasible_.push_back({r.cost, x});
    if (!have_best_ || better(r, out_.best_result)) {
      have_best_ = true;
      out_.best_result = r;
      out_.best = g;
      best_x_ = x;
    }
    if (o_.progress) o_.progress(evaluations(), budget_, out_.best_result.cost, out_.best_result.feasible, wall());
  }

  std::vector<CandidateResult> eval_batch(const std::vector<std::vector<double>>& xs, const char* phase) {
    std::vector<Gains> gs;
    for (const auto& x : xs) gs.push_back(sc_.decode(x.data()));
    const auto rs = ev_.evaluate(gs);
    if (!rs) {  // a stop request abandoned the batch
      out_.termination = TuneTermination::interrupted;
      throw nlopt::forced_stop();
    }
    for (std::size_t i = 0; i < xs.size(); ++i) record(xs[i], gs[i], (*rs)[i], phase);
    return *rs;
  }

  // Evaluation 0: the start point (so the result is never worse than where the user started), always simulated
  // so that the summary can compare before and after.
  void evaluate_start() {
    const std::vector<double> x0 = sc_.encode(cfg_.start);
    const auto r0 = ev_.evaluate({cfg_.start}, false)->front();
    out_.start_result = r0;
    record(x0, cfg_.start, r0, "start");
  }

  long global_samples() const {
    return n_ == 0 ? 0 : std::min(budget_ - 1, static_cast<long>(std::llround(cfg_.global_fraction * budget_)));
  }

  void global_phase() {
    const long n_global = global_samples();
    if (n_global <= 0 || check_stop()) return;
    if (cfg_.global_algorithm == "lhs" || cfg_.global_algorithm == "random") sample_phase(n_global);
    else if (cfg_.global_algorithm != "none") nlopt_global_phase(n_global);
  }

  // Latin hypercube: each variable's [0, 1] cut into n_global strata, one sample per stratum, strata shuffled
  // independently per variable (seeded); or uniform random samples. The table is one flat block (n_global x n
  // doubles, bounded through kMaxTuneBudget) drawn in the order the seed has always fixed, with the time limit and
  // interrupt checked while it is drawn. Evaluated in batches; with a time limit a batch is one candidate per
  // thread, so the limit is honoured to within one evaluation.
  void sample_phase(long n_global) {
    const std::size_t rows = static_cast<std::size_t>(n_global);
    std::vector<double> pts(rows * n_);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    std::vector<long> perm(rows);
    for (std::size_t j = 0; j < n_; ++j) {
      if (check_stop()) throw StopSearch{};
      std::iota(perm.begin(), perm.end(), 0);
      std::shuffle(perm.begin(), perm.end(), rng_);
      for (std::size_t i = 0; i < rows; ++i)
        pts[i * n_ + j] = cfg_.global_algorithm == "lhs"
                              ? (static_cast<double>(perm[i]) + U(rng_)) / static_cast<double>(n_global)
                              : U(rng_);
    }
    const long step = cfg_.time_limit > 0 ? std::min<long>(cfg_.batch, std::max(1, o_.threads)) : cfg_.batch;
    for (long i = 0; i < n_global; i += step) {
      if (check_stop()) throw StopSearch{};
      const long m = std::min<long>(step, std::min(n_global - i, budget_ - evaluations()));
      if (m <= 0) break;
      std::vector<std::vector<double>> batch(static_cast<std::size_t>(m));
      for (long k = 0; k < m; ++k) {
        const auto row = pts.begin() + static_cast<std::ptrdiff_t>((static_cast<std::size_t>(i + k)) * n_);
        batch[static_cast<std::size_t>(k)].assign(row, row + static_cast<std::ptrdiff_t>(n_));
      }
      eval_batch(batch, "global");
    }
    out_.message = fmt::format("{} global phase: {} samples", cfg_.global_algorithm, n_global);
  }

  void nlopt_global_phase(long n_global) {
    nlopt::srand(o_.seed);
    nlopt::opt opt(cfg_.global_algorithm == "isres" ? nlopt::GN_ISRES : nlopt::GN_ORIG_DIRECT,
                   static_cast<unsigned>(n_));
    opt.set_maxeval(static_cast<int>(n_global));
    const nlopt::result res = run_nlopt(opt, "global", false);
    out_.message = fmt::format("{} global phase: NLopt result {}", cfg_.global_algorithm, static_cast<int>(res));
  }

  // From the best point so far, with the remaining budget. A local run that converges is followed by another
  // while budget remains: from the best point with a fresh initial step when the run improved it, else from the
  // next-best feasible global sample not yet used, or, when none is left, from the best with a doubled initial
  // step (COBYLA's simplex collapses in the narrow feasible valleys the margin constraints cut; a restart rebuilds
  // it, a new start tries another valley). At most five runs.
  void local_phase() {
    if (n_ == 0 || cfg_.local_algorithm == "none" || check_stop()) return;
    const nlopt::algorithm alg = cfg_.local_algorithm == "cobyla" ? nlopt::LN_COBYLA
                                 : cfg_.local_algorithm == "bobyqa" ? nlopt::LN_BOBYQA : nlopt::LN_NELDERMEAD;
    std::sort(global_feasible_.begin(), global_feasible_.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    std::size_t next_start = 1;  // global_feasible_[0] is (at most as good as) the best point the first run starts from
    std::vector<double> start = best_x_;
    double step = 0.05;
    constexpr int kMaxRuns = 5;
    for (int run = 0; run < kMaxRuns; ++run) {
      const long remaining = budget_ - evaluations();
      if (remaining <= 0) return;
      const double before = out_.best_result.cost;
      nlopt::opt opt(alg, static_cast<unsigned>(n_));
      opt.set_maxeval(static_cast<int>(remaining));
      opt.set_xtol_rel(1e-6);
      opt.set_ftol_rel(1e-7);
      opt.set_initial_step(std::vector<double>(n_, step));
      // BOBYQA and Nelder-Mead take bounds only: they minimise an exact penalty instead.
      const nlopt::result res = run_nlopt(opt, "local", alg != nlopt::LN_COBYLA, start);
      out_.message +=
          fmt::format("; {} local run {}: NLopt result {}", cfg_.local_algorithm, run + 1, static_cast<int>(res));
      if (res == nlopt::MAXEVAL_REACHED || res == nlopt::MAXTIME_REACHED) return;
      out_.termination = TuneTermination::converged;
      if (out_.best_result.feasible && out_.best_result.cost < before * (1 - 1e-6)) {
        start = best_x_;
        step = 0.05;
      } else if (next_start < global_feasible_.size()) {
        start = global_feasible_[next_start++].second;
        step = 0.05;
      } else {
        start = best_x_;  // no other start left: from the best again with a wider first simplex
        step = std::min(0.4, 2 * step);
      }
    }
  }

  // Runs an NLopt search on [0, 1]^n from the best point so far. The objective and the constraints of one x
  // come from one evaluation (NLopt asks for them separately): the last one is cached.
  nlopt::result run_nlopt(nlopt::opt& opt, const char* phase, bool penalty) {
    return run_nlopt(opt, phase, penalty, best_x_);
  }
  nlopt::result run_nlopt(nlopt::opt& opt, const char* phase, bool penalty, std::vector<double> x) {
    struct Ctx {
      Search* search = nullptr;
      const char* phase = "";
      std::vector<double> last_x;
      CandidateResult last;
      bool penalty = false;
      const CandidateResult& eval(const double* x) {
        if (search->check_stop()) throw nlopt::forced_stop();
        std::vector<double> xv(x, x + search->n_);
        if (last_x == xv) return last;
        last = search->eval_batch({xv}, phase).front();
        last_x = xv;
        return last;
      }
    } ctx;
    ctx.search = this;
    ctx.phase = phase;
    ctx.penalty = penalty;
    opt.set_lower_bounds(std::vector<double>(n_, 0.0));
    opt.set_upper_bounds(std::vector<double>(n_, 1.0));
    opt.set_min_objective(
        [](unsigned, const double* x, double*, void* d) {
          auto* c = static_cast<Ctx*>(d);
          const CandidateResult& r = c->eval(x);
          // Exact penalty: 1 m per unit of scaled violation.
          return c->penalty ? r.cost + violation(r.constraints) : r.cost;
        },
        &ctx);
    if (!penalty)
      opt.add_inequality_mconstraint(
          [](unsigned m, double* res, unsigned, const double* x, double*, void* d) {
            const CandidateResult r = static_cast<Ctx*>(d)->eval(x);
            for (unsigned i = 0; i < m; ++i) res[i] = r.constraints[i];
          },
          &ctx, std::vector<double>(constraint_names(cfg_).size(), 0.0));
    double f = 0;
    return opt.optimize(x, f);
  }

  const TuneConfig& cfg_;
  const TuneOptions& o_;
  const Clock::time_point t0_;
  Evaluator ev_;
  const Scaling sc_;
  const std::size_t n_;
  const long budget_;
  std::mt19937_64 rng_;
  SearchOutcome out_;
  bool have_best_ = false;
  std::vector<double> best_x_;
  std::vector<std::pair<double, std::vector<double>>>
      global_feasible_;  // (cost, x) of the global phase's feasible samples
};

// ---- re-check: the returned point with certify's code

// check_theorem on the best gains with the l_d its constraints used; none when the theorem is off.
std::optional<Certificate> recheck_theorem(const ProblemSetup& setup, const TuneConfig& cfg,
                                           const TheoremBounds& bounds, const std::string& l_d_source,
                                           const Gains& best, const CandidateResult& best_result) {
  if (cfg.constraints != ConstraintMode::theorem) return std::nullopt;
  TheoremBounds b = bounds;
  BoundEstimate ld;
  ld.value = ld.raw = best_result.l_d_used;
  ld.unit = "N m";
  ld.source = l_d_source;
  b.l_d = ld;
  const Gains tg = theorem_gains(cfg.controller, best);
  return check_theorem(tg, b, alpha_traj(setup.trajectory, tg.lambda));
}

// The margins of the best gains with certify's grid (MarginSearch{}), against the configured targets or, when the
// margins are off, the defaults (shown, not enforced).
std::optional<MarginAnalysis> recheck_margins(const ProblemSetup& setup, const TuneConfig& cfg,
                                              const TheoremBounds& bounds, const Gains& best) {
  if (!(bounds.beta_1.value > 0 && bounds.beta_2.value >= bounds.beta_1.value)) return std::nullopt;
  return analyse_margins(cfg.controller, best, bounds.beta_1.value, bounds.beta_2.value, setup.problem.plant.loop,
                         cfg.margins.value_or(MarginTargets{}), MarginSearch{});
}

// ---- summary

// A margin constraint in its own units, recovered from its graded value (margin_constraints, margins.hpp).
std::optional<std::string> describe_margin(const std::string& name, double c, const MarginTargets& t, int delay) {
  if (name == "pm") return fmt::format("phase margin {:.1f} deg < {:.1f} deg", t.pm_deg * (1.0 - c), t.pm_deg);
  if (name == "gm")
    return fmt::format("gain margin {:.2f} dB < {:.2f} dB", t.gm_db - c * std::max(t.gm_db, 1.0), t.gm_db);
  if (name == "ms") return fmt::format("peak sensitivity M_s {:.3f} > {:.3f}", t.ms * (1.0 + c), t.ms);
  if (name == "stability")
    return fmt::format("unstable at the plant's delay {}: spectral radius {:.4f}", delay, c + 1.0 - 1e-9);
  if (name == "extra_delay")
    return fmt::format("unstable at delay {} + {}: spectral radius {:.4f}", delay, t.extra_delay, c + 1.0 - 1e-9);
  return std::nullopt;
}

// One constraint of the returned point in its own units, e.g. "(16) 2 lambda K_pmin = ...: short by 3.2 N m/rad".
std::string describe_constraint(std::size_t i, const TuneSummary& sum, const TuneConfig& cfg,
                                const std::optional<Certificate>& cert, int delay) {
  const auto& c = sum.best_result.constraints;
  if (i < 3 && cert) {
    const InequalityCheck& q = cert->inequalities[i];
    return fmt::format("({}) {} = {:.4g} vs {:.4g}: short by {:.4g} {}", q.id, q.lhs_name, q.lhs, q.rhs, -q.margin,
                       q.unit);
  }
  const std::string& nm = sum.constraint_names[i];
  if (nm == "order_p")
    return fmt::format("K_pmin = {:.4g} > K_pmax = {:.4g} N m/rad", sum.best.K_pmin, sum.best.K_pmax);
  if (nm == "order_d")
    return fmt::format("K_dmin = {:.4g} > K_dmax = {:.4g} N m s/rad", sum.best.K_dmin, sum.best.K_dmax);
  if (nm == "saturation")
    return fmt::format("torque at the limit in {:.1f}% of steps (allowed {:.1f}%)",
                       100.0 * (c[i] + cfg.max_saturated_fraction), 100.0 * cfg.max_saturated_fraction);
  if (nm == "assumption_1")
    return fmt::format("Assumption 1: max ||qdot|| = {:.4g} > V_m = {:.4g} rad/s", (c[i] + 1.0) * sum.bounds.V_m.value,
                       sum.bounds.V_m.value);
  if (cfg.margins)
    if (auto m = describe_margin(nm, c[i], *cfg.margins, delay)) return *m;
  return fmt::format("{} = {:.4g}", nm, c[i]);
}

// The termination as reported, the tightest constraint (the largest scaled one) and the message with every
// violated constraint of an infeasible result.
TuneSummary summarise(SearchOutcome out, const TuneConfig& cfg, const TheoremBounds& bounds, const TuneOptions& o,
                      const std::string& l_d_source, const std::optional<Certificate>& cert,
                      std::optional<MarginAnalysis> margins, int delay) {
  TuneSummary sum;
  sum.seed = o.seed;
  sum.threads = o.threads;
  sum.constraint_names = constraint_names(cfg);
  sum.bounds = bounds;
  sum.l_d_source = l_d_source;
  sum.evaluations = static_cast<long>(out.history.size());
  sum.skipped = std::count_if(out.history.begin(), out.history.end(), [](const Evaluation& e) { return e.skipped; });
  sum.margins = std::move(margins);
  sum.history = std::move(out.history);
  sum.wall_s = out.wall_s;
  sum.best = out.best;
  sum.best_result = std::move(out.best_result);
  sum.start_result = std::move(out.start_result);
  sum.feasible = sum.best_result.feasible;
  sum.termination = out.termination;
  if (!sum.feasible && out.termination != TuneTermination::interrupted) sum.termination = TuneTermination::no_feasible;
  const auto& c = sum.best_result.constraints;
  std::string violated;
  std::size_t worst = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (c[i] > c[worst]) worst = i;
    if (c[i] > 0) violated += (violated.empty() ? "" : "; ") + describe_constraint(i, sum, cfg, cert, delay);
  }
  if (!c.empty()) sum.tightest = describe_constraint(worst, sum, cfg, cert, delay);
  sum.message = out.message;
  if (!sum.feasible)
    sum.message +=
        fmt::format("; no feasible gain set found in {} evaluations; tightest: {}; violated: {}", sum.evaluations,
                    sum.tightest, violated.empty() ? "(a scenario run did not finish)" : violated);
  return sum;
}

}  // namespace

TuneSummary tune(const ProblemSetup& setup, const TuneConfig& cfg_in, const TheoremBounds& bounds,
                 const std::optional<double>& fixed_l_d, const TuneOptions& o) {
  const TuneConfig cfg = searched_config(cfg_in, o);
  SearchOutcome out = Search(setup, cfg, bounds, fixed_l_d, o).run();
  const std::string source = l_d_source(cfg, fixed_l_d);
  const std::optional<Certificate> cert = recheck_theorem(setup, cfg, bounds, source, out.best, out.best_result);
  std::optional<MarginAnalysis> margins = recheck_margins(setup, cfg, bounds, out.best);
  return summarise(std::move(out), cfg, bounds, o, source, cert, std::move(margins),
                   setup.problem.plant.loop.delay_steps);
}

}  // namespace deltatune
