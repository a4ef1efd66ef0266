// The NLopt adapter and the tuning loop (DESIGN §9). The only file that includes nlopt.hpp.
#include <deltatune/theorem/certificate.hpp>
#include <deltatune/tune/tuner.hpp>

#include <nlopt.hpp>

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
    if (f.log_scale && !(f.lo > 0)) return fail(fmt::format("free.{}: log scale needs a lower bound > 0, got {}", n, f.lo));
    for (std::size_t j = 0; j < i; ++j)
      if (free[j].index == f.index) return fail(fmt::format("free.{}: listed twice", n));
  }
  if (!(torque_weight >= 0)) return fail("objective.torque_weight: expected a weight >= 0");
  if (!(chattering_weight >= 0)) return fail("objective.chattering_weight: expected a weight >= 0");
  if (!(cvar_fraction > 0 && cvar_fraction <= 1)) return fail("objective.cvar_fraction: expected a fraction in (0, 1]");
  if (!(max_saturated_fraction >= 0 && max_saturated_fraction <= 1))
    return fail("constraints.max_saturated_fraction: expected a fraction in [0, 1]");
  if (l_d && !(*l_d >= 0)) return fail("constraints.l_d: expected a bound >= 0 N m");
  if (!(l_d_safety >= 1)) return fail("constraints.l_d_safety: expected a factor >= 1");
  if (!bounds.is_valid(&e)) return fail("bounds." + e);
  const std::string g = global_algorithm, l = local_algorithm;
  if (g != "lhs" && g != "random" && g != "isres" && g != "direct" && g != "none")
    return fail(fmt::format("algorithm.global: unknown algorithm '{}': expected one of {}", g, kGlobalAlgorithms));
  if (l != "cobyla" && l != "bobyqa" && l != "neldermead" && l != "none")
    return fail(fmt::format("algorithm.local: unknown algorithm '{}': expected one of {}", l, kLocalAlgorithms));
  if (budget < 1) return fail(fmt::format("algorithm.budget: expected at least 1 evaluation, got {}", budget));
  if (!(global_fraction >= 0 && global_fraction <= 1)) return fail("algorithm.global_fraction: expected a fraction in [0, 1]");
  if (!(time_limit >= 0)) return fail("algorithm.time_limit: expected a time >= 0 s");
  if (batch < 1) return fail("algorithm.batch: expected at least 1");
  return true;
}

std::vector<std::string> constraint_names(const TuneConfig&) {
  return {"c15", "c16", "c17", "order_p", "order_d", "saturation", "assumption_1"};
}

namespace {

using Clock = std::chrono::steady_clock;

// A fixed set of worker threads running index-parallel loops; the calling thread takes part. Results are written
// by index, so the outcome does not depend on the thread count or scheduling.
class WorkerPool {
 public:
  explicit WorkerPool(int threads) {
    for (int i = 1; i < threads; ++i) workers_.emplace_back([this] { loop(); });
  }
  ~WorkerPool() {
    {
      std::lock_guard<std::mutex> lk(m_);
      quit_ = true;
    }
    cv_.notify_all();
    for (auto& t : workers_) t.join();
  }
  void run(std::size_t n, const std::function<void(std::size_t)>& f) {
    if (workers_.empty() || n <= 1) {
      for (std::size_t i = 0; i < n; ++i) f(i);
      return;
    }
    {
      std::lock_guard<std::mutex> lk(m_);
      job_ = &f;
      n_ = n;
      next_ = 0;
      done_ = 0;
      ++generation_;
    }
    cv_.notify_all();
    work();
    std::unique_lock<std::mutex> lk(m_);
    done_cv_.wait(lk, [&] { return done_ == n_; });
    job_ = nullptr;
  }

 private:
  void work() {
    for (;;) {
      std::size_t i;
      const std::function<void(std::size_t)>* job;
      {
        std::lock_guard<std::mutex> lk(m_);
        if (!job_ || next_ >= n_) return;
        i = next_++;
        job = job_;
      }
      (*job)(i);
      {
        std::lock_guard<std::mutex> lk(m_);
        if (++done_ == n_) done_cv_.notify_all();
      }
    }
  }
  void loop() {
    std::size_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lk(m_);
        cv_.wait(lk, [&] { return quit_ || (generation_ != seen && job_ != nullptr); });
        if (quit_) return;
        seen = generation_;
      }
      work();
    }
  }
  std::vector<std::thread> workers_;
  std::mutex m_;
  std::condition_variable cv_, done_cv_;
  const std::function<void(std::size_t)>* job_ = nullptr;
  std::size_t n_ = 0, next_ = 0, done_ = 0, generation_ = 0;
  bool quit_ = false;
};

// Which gains a law uses (the others do not change its torque).
bool law_uses(ControllerType t, int index) {
  const std::string n = tunable_name(index);
  switch (t) {
    case ControllerType::npdsmc: return true;
    case ControllerType::npd: return n != "H";
    case ControllerType::pdsmc: return n == "K_p0" || n == "K_d0" || n == "lambda" || n == "H" || n == "phi";
    case ControllerType::pd: return n == "K_p0" || n == "K_d0";
  }
  return true;
}

double aggregate(std::vector<double> v, Aggregation a, double cvar_fraction) {
  if (v.empty()) return 0.0;
  switch (a) {
    case Aggregation::mean: return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
    case Aggregation::max: return *std::max_element(v.begin(), v.end());
    case Aggregation::cvar: {
      // Conditional value at risk: the mean of the worst ceil(fraction * n) scenarios.
      std::sort(v.begin(), v.end(), std::greater<>());
      const std::size_t k = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(cvar_fraction * v.size() - 1e-12)));
      return std::accumulate(v.begin(), v.begin() + static_cast<long>(k), 0.0) / static_cast<double>(k);
    }
  }
  return 0.0;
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

// The objective and constraints of many candidates at once, scenario runs spread over the pool.
class Evaluator {
 public:
  Evaluator(const ProblemSetup& setup, const TuneConfig& cfg, const TheoremBounds& bounds,
            const std::optional<double>& fixed_l_d, int threads, const std::function<double(const Gains&)>& surrogate)
      : setup_(setup), cfg_(cfg), bounds_(bounds), fixed_l_d_(fixed_l_d), pool_(std::max(1, threads)), surrogate_(surrogate) {
    if (cfg.scenarios.empty()) {
      for (const auto& s : setup.problem.scenarios) scenarios_.push_back(&s);
    } else {
      for (const auto& n : cfg.scenarios) scenarios_.push_back(&setup.problem.scenario(n));
    }
    opt_ = setup.problem.sim;
    opt_.record_trace = false;
    opt_.compute_disturbance = !fixed_l_d_.has_value();
  }

  std::vector<CandidateResult> evaluate(const std::vector<Gains>& cands) {
    std::vector<CandidateResult> out(cands.size());
    const std::size_t ns = surrogate_ ? 0 : scenarios_.size();
    std::vector<SimResult> runs(cands.size() * ns);
    pool_.run(runs.size(), [&](std::size_t k) {
      const std::size_t c = k / ns, s = k % ns;
      runs[k] = simulate(setup_.model, setup_.trajectory, cfg_.controller, cands[c], *scenarios_[s], opt_);
    });
    for (std::size_t c = 0; c < cands.size(); ++c) out[c] = finish(cands[c], runs.data() + c * ns, ns);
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
      r.scenarios.push_back({scenarios_[s]->name, sr.status, sr.metrics});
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
      r.cost = aggregate(rmse, cfg_.aggregation, cfg_.cvar_fraction) +
               cfg_.torque_weight * aggregate(torque, cfg_.aggregation, cfg_.cvar_fraction) +
               cfg_.chattering_weight * aggregate(chat, cfg_.aggregation, cfg_.cvar_fraction);
    }
    if (!std::isfinite(r.cost)) r.cost = 10.0;
    r.l_d_used = fixed_l_d_ ? *fixed_l_d_ : cfg_.l_d_safety * max_d;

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
    if (!surrogate_) {
      r.constraints[5] = max_sat - cfg_.max_saturated_fraction;
      if (theorem && cfg_.assumption_1) r.constraints[6] = max_qdot / std::max(bounds_.V_m.value, 1e-300) - 1.0;
    }
    bool all_ok = true;
    for (std::size_t s = 0; s < ns; ++s) all_ok = all_ok && runs[s].status == SimStatus::ok;
    r.feasible = all_ok && violation(r.constraints) == 0.0;
    return r;
  }

  const ProblemSetup& setup_;
  const TuneConfig& cfg_;
  const TheoremBounds& bounds_;
  std::optional<double> fixed_l_d_;
  WorkerPool pool_;
  std::function<double(const Gains&)> surrogate_;
  std::vector<const Scenario*> scenarios_;
  SimOptions opt_;
};

// Maps [0, 1]^n to gains and back (log scale for gains, DESIGN §9).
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

}  // namespace

TuneSummary tune(const ProblemSetup& setup, const TuneConfig& cfg_in, const TheoremBounds& bounds,
                 const std::optional<double>& fixed_l_d, const TuneOptions& o) {
  TuneConfig cfg = cfg_in;
  if (o.budget) cfg.budget = *o.budget;
  // Gains the law does not use are not searched.
  cfg.free.erase(std::remove_if(cfg.free.begin(), cfg.free.end(), [&](const FreeGain& f) { return !law_uses(cfg.controller, f.index); }),
                 cfg.free.end());
  if (cfg.controller == ControllerType::pdsmc || cfg.controller == ControllerType::pd) {
    cfg.start.alpha_1 = cfg.start.alpha_2 = 1.0;  // fixed linear gains
    cfg.free.erase(std::remove_if(cfg.free.begin(), cfg.free.end(),
                                  [](const FreeGain& f) { return f.index == 7 || f.index == 8; }), cfg.free.end());
  }
  if (cfg.controller == ControllerType::npd || cfg.controller == ControllerType::pd) cfg.start.H = 0.0;
  std::string err;
  if (!cfg.is_valid(&err)) throw std::invalid_argument(err);
  if (o.threads < 1) throw std::invalid_argument("--threads: expected at least 1");

  TuneSummary sum;
  sum.seed = o.seed;
  sum.threads = o.threads;
  sum.constraint_names = constraint_names(cfg);
  sum.bounds = bounds;
  sum.l_d_source = fixed_l_d ? (cfg.l_d ? "given" : "fitted") : "simulated";
  const auto t0 = Clock::now();
  auto wall = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };

  Evaluator ev(setup, cfg, bounds, fixed_l_d, o.threads, o.surrogate);
  const Scaling sc{cfg};
  const std::size_t n = cfg.free.size();
  const long budget = cfg.budget;

  bool have_best = false;
  std::vector<double> best_x;
  auto better = [](const CandidateResult& a, const CandidateResult& b) {
    if (a.feasible != b.feasible) return a.feasible;
    if (a.feasible) return a.cost < b.cost;
    const double va = violation(a.constraints), vb = violation(b.constraints);
    return va < vb || (va == vb && a.cost < b.cost);
  };
  TuneTermination stop_reason = TuneTermination::budget;
  bool stopped = false;
  auto check_stop = [&]() {
    if (o.stop && o.stop->load()) {
      stop_reason = TuneTermination::interrupted;
      return true;
    }
    if (cfg.time_limit > 0 && wall() > cfg.time_limit) {
      stop_reason = TuneTermination::time_limit;
      return true;
    }
    if (static_cast<long>(sum.history.size()) >= budget) {
      stop_reason = TuneTermination::budget;
      return true;
    }
    return false;
  };
  auto record = [&](const std::vector<double>& x, const Gains& g, const CandidateResult& r, const char* phase) {
    Evaluation e;
    e.index = static_cast<long>(sum.history.size());
    for (const FreeGain& f : cfg.free) e.values.push_back(gain_value(g, f.index));
    e.cost = r.cost;
    e.constraints = r.constraints;
    e.feasible = r.feasible;
    e.wall_s = wall();
    e.phase = phase;
    sum.history.push_back(std::move(e));
    if (!have_best || better(r, sum.best_result)) {
      have_best = true;
      sum.best_result = r;
      sum.best = g;
      best_x = x;
    }
    if (o.progress) o.progress(static_cast<long>(sum.history.size()), budget, sum.best_result.cost, sum.best_result.feasible, wall());
  };
  auto eval_batch = [&](const std::vector<std::vector<double>>& xs, const char* phase) {
    std::vector<Gains> gs;
    for (const auto& x : xs) gs.push_back(sc.decode(x.data()));
    const auto rs = ev.evaluate(gs);
    for (std::size_t i = 0; i < xs.size(); ++i) record(xs[i], gs[i], rs[i], phase);
    return rs;
  };

  // Evaluation 0: the start point (so the result is never worse than where the user started).
  {
    const std::vector<double> x0 = sc.encode(cfg.start);
    const Gains g0 = cfg.start;
    const auto r0 = ev.evaluate({g0}).front();
    sum.start_result = r0;
    record(x0, g0, r0, "start");
  }

  std::mt19937_64 rng(o.seed);
  const long n_global = n == 0 ? 0 : std::min(budget - 1, static_cast<long>(std::llround(cfg.global_fraction * budget)));
  std::string phase_msg;
  // Runs an NLopt search on [0, 1]^n from the best point so far. The objective and the constraints of one x
  // come from one evaluation (NLopt asks for them separately): the last one is cached.
  auto run_nlopt = [&](nlopt::opt& opt, const char* phase, bool penalty) {
    struct Ctx {
      std::function<CandidateResult(const double*)> eval;
      std::vector<double> last_x;
      CandidateResult last;
      bool penalty = false;
    } ctx;
    ctx.penalty = penalty;
    ctx.eval = [&](const double* x) {
      if (check_stop()) throw nlopt::forced_stop();
      std::vector<double> xv(x, x + n);
      if (ctx.last_x == xv) return ctx.last;
      ctx.last = eval_batch({xv}, phase).front();
      ctx.last_x = xv;
      return ctx.last;
    };
    opt.set_lower_bounds(std::vector<double>(n, 0.0));
    opt.set_upper_bounds(std::vector<double>(n, 1.0));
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
          &ctx, std::vector<double>(7, 0.0));
    std::vector<double> x = best_x;
    double f = 0;
    return opt.optimize(x, f);
  };
  try {
    // ---- global phase
    if (n_global > 0 && !check_stop()) {
      if (cfg.global_algorithm == "lhs" || cfg.global_algorithm == "random") {
        // Latin hypercube: each variable's [0, 1] cut into n_global strata, one sample per stratum, strata shuffled
        // independently per variable (seeded).
        std::vector<std::vector<double>> pts(n_global, std::vector<double>(n));
        std::uniform_real_distribution<double> U(0.0, 1.0);
        for (std::size_t j = 0; j < n; ++j) {
          std::vector<long> perm(n_global);
          std::iota(perm.begin(), perm.end(), 0);
          std::shuffle(perm.begin(), perm.end(), rng);
          for (long i = 0; i < n_global; ++i)
            pts[i][j] = cfg.global_algorithm == "lhs" ? (static_cast<double>(perm[i]) + U(rng)) / static_cast<double>(n_global) : U(rng);
        }
        for (long i = 0; i < n_global; i += cfg.batch) {
          if (check_stop()) throw StopSearch{};
          const long m = std::min<long>(cfg.batch, std::min(n_global - i, budget - static_cast<long>(sum.history.size())));
          if (m <= 0) break;
          eval_batch(std::vector<std::vector<double>>(pts.begin() + i, pts.begin() + i + m), "global");
        }
        phase_msg = fmt::format("{} global phase: {} samples", cfg.global_algorithm, n_global);
      } else if (cfg.global_algorithm != "none") {
        nlopt::srand(o.seed);
        nlopt::opt opt(cfg.global_algorithm == "isres" ? nlopt::GN_ISRES : nlopt::GN_ORIG_DIRECT, static_cast<unsigned>(n));
        opt.set_maxeval(static_cast<int>(n_global));
        const nlopt::result res = run_nlopt(opt, "global", false);
        phase_msg = fmt::format("{} global phase: NLopt result {}", cfg.global_algorithm, static_cast<int>(res));
      }
    }

    // ---- local phase from the best point so far
    if (n > 0 && cfg.local_algorithm != "none" && !check_stop()) {
      const long remaining = budget - static_cast<long>(sum.history.size());
      if (remaining > 0) {
        nlopt::algorithm alg = cfg.local_algorithm == "cobyla" ? nlopt::LN_COBYLA
                               : cfg.local_algorithm == "bobyqa" ? nlopt::LN_BOBYQA : nlopt::LN_NELDERMEAD;
        nlopt::opt opt(alg, static_cast<unsigned>(n));
        opt.set_maxeval(static_cast<int>(remaining));
        opt.set_xtol_rel(1e-6);
        opt.set_ftol_rel(1e-7);
        opt.set_initial_step(std::vector<double>(n, 0.05));
        // BOBYQA and Nelder-Mead take bounds only: they minimise an exact penalty instead.
        const nlopt::result res = run_nlopt(opt, "local", alg != nlopt::LN_COBYLA);
        phase_msg += fmt::format("; {} local phase: NLopt result {}", cfg.local_algorithm, static_cast<int>(res));
        if (res != nlopt::MAXEVAL_REACHED && res != nlopt::MAXTIME_REACHED) stop_reason = TuneTermination::converged;
      }
    }
    if (!stopped && static_cast<long>(sum.history.size()) >= budget) stop_reason = TuneTermination::budget;
  } catch (const StopSearch&) {
    stopped = true;
  } catch (const nlopt::forced_stop&) {
    stopped = true;
  } catch (const std::exception& e) {
    // NLopt's roundoff-limited and other failures: keep the best so far, say what happened.
    phase_msg += fmt::format("; optimiser stopped: {}", e.what());
    if (stop_reason == TuneTermination::budget && static_cast<long>(sum.history.size()) < budget)
      stop_reason = TuneTermination::converged;
  }

  sum.evaluations = static_cast<long>(sum.history.size());
  sum.wall_s = wall();
  sum.feasible = sum.best_result.feasible;
  sum.termination = stop_reason;
  if (!sum.feasible && stop_reason != TuneTermination::interrupted) sum.termination = TuneTermination::no_feasible;
  // Every violated constraint of the returned point, in its own units; the tightest is the largest scaled one.
  const auto& c = sum.best_result.constraints;
  std::optional<Certificate> cert;
  if (cfg.constraints == ConstraintMode::theorem) {
    TheoremBounds b = bounds;
    BoundEstimate ld;
    ld.value = ld.raw = sum.best_result.l_d_used;
    ld.unit = "N m";
    ld.source = sum.l_d_source;
    b.l_d = ld;
    const Gains tg = theorem_gains(cfg.controller, sum.best);
    cert = check_theorem(tg, b, alpha_traj(setup.trajectory, tg.lambda));
  }
  auto describe = [&](std::size_t i) -> std::string {
    if (i < 3 && cert) {
      const InequalityCheck& q = cert->inequalities[i];
      return fmt::format("({}) {} = {:.4g} vs {:.4g}: short by {:.4g} {}", q.id, q.lhs_name, q.lhs, q.rhs, -q.margin, q.unit);
    }
    const std::string& nm = sum.constraint_names[i];
    if (nm == "order_p") return fmt::format("K_pmin = {:.4g} > K_pmax = {:.4g} N m/rad", sum.best.K_pmin, sum.best.K_pmax);
    if (nm == "order_d") return fmt::format("K_dmin = {:.4g} > K_dmax = {:.4g} N m s/rad", sum.best.K_dmin, sum.best.K_dmax);
    if (nm == "saturation")
      return fmt::format("torque at the limit in {:.1f}% of steps (allowed {:.1f}%)",
                         100.0 * (c[i] + cfg.max_saturated_fraction), 100.0 * cfg.max_saturated_fraction);
    if (nm == "assumption_1")
      return fmt::format("Assumption 1: max ||qdot|| = {:.4g} > V_m = {:.4g} rad/s", (c[i] + 1.0) * bounds.V_m.value, bounds.V_m.value);
    return fmt::format("{} = {:.4g}", nm, c[i]);
  };
  std::string violated;
  std::size_t worst = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (c[i] > c[worst]) worst = i;
    if (c[i] > 0) violated += (violated.empty() ? "" : "; ") + describe(i);
  }
  if (!c.empty()) sum.tightest = describe(worst);
  sum.message = phase_msg;
  if (!sum.feasible)
    sum.message += fmt::format("; no feasible gain set found in {} evaluations; tightest: {}; violated: {}", sum.evaluations,
                               sum.tightest, violated.empty() ? "(a scenario run did not finish)" : violated);
  return sum;
}

}  // namespace deltatune
