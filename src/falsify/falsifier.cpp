// The falsification search (docs/design.md §12): start, NLopt global phase, discrete sweep, NLopt local phase.
#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/base/name_table.hpp>

#include <nlopt.hpp>

#include "../sim/spread_simulations.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <random>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr NameOf<FalsifyMethod> kFalsifyMethodNames[] = {{FalsifyMethod::optimiser, "nlopt"},
                                                         {FalsifyMethod::random, "random"}};
}  // namespace

const char* to_string(FalsifyMethod m) { return name_in(kFalsifyMethodNames, m); }

FalsifyMethod parse_falsify_method(const std::string& n) {
  if (n == "optimiser") return FalsifyMethod::optimiser;  // the enumerator's own name, accepted too
  if (const FalsifyMethod* m = value_in(kFalsifyMethodNames, n)) return *m;
  throw std::invalid_argument(
      fmt::format("unknown method '{}': expected {}", n, names_in(kFalsifyMethodNames, ", ", " or ")));
}

const char* to_string(FalsifyTermination t) {
  switch (t) {
    case FalsifyTermination::budget: return "budget";
    case FalsifyTermination::converged: return "converged";
    case FalsifyTermination::interrupted: return "interrupted";
  }
  return "?";
}

std::vector<double> FalsifyResult::worst_so_far() const {
  std::vector<double> out;
  out.reserve(history.size());
  double w = std::numeric_limits<double>::infinity();
  for (const FalsifyEvaluation& e : history) out.push_back(w = std::min(w, e.rho));
  return out;
}

namespace {

// The plant at a point, before it is simulated.
FalsifyCase case_at(const FalsifyTarget& t, const std::vector<double>& values, std::uint64_t seed) {
  FalsifyCase c;
  c.values = values;
  c.plant = t.set.plant_at(t.base, values, seed);
  return c;
}

SimOptions case_options(const FalsifyTarget& t, bool record_trace) {
  SimOptions o = t.setup->problem.sim;
  o.feedforward = t.feedforward;
  o.settle_time = t.spec.settle_time;
  o.compute_disturbance = t.spec.l_d.has_value();
  o.record_trace = record_trace;
  return o;
}

SimResult simulate_case(const FalsifyTarget& t, const FalsifyCase& c, bool record_trace) {
  const ProblemSetup& s = *t.setup;
  return simulate(s.model, s.trajectory, t.controller, t.gains, Scenario{"falsify", c.plant},
                  case_options(t, record_trace));
}

// The spec's clauses and rho of a simulated case.
void judge(const FalsifyTarget& t, FalsifyCase& c) {
  c.clauses = evaluate_spec(t.spec, c.run, t.setup->trajectory.duration());
  c.rho = robustness(c.clauses, &c.binding);
}

}  // namespace

FalsifyCase evaluate_point(const FalsifyTarget& t, const std::vector<double>& values, std::uint64_t seed,
                           bool record_trace) {
  FalsifyCase c = case_at(t, values, seed);
  c.run = simulate_case(t, c, record_trace);
  judge(t, c);
  return c;
}

namespace {

using Clock = std::chrono::steady_clock;
struct StopSearch {};  // the stop flag or the budget: unwinds our loops; NLopt gets nlopt::forced_stop

class Search {
 public:
  Search(const FalsifyTarget& t, const FalsifyOptions& o)
      : t_(t), o_(o), n_(t.set.dims.size()), pool_(o.threads), t0_(Clock::now()) {
    out_.method = o.method;
    out_.seed = o.seed;
    out_.threads = o.threads;
    out_.worst.rho = std::numeric_limits<double>::infinity();
  }

  FalsifyResult run() && {
    try {
      if (o_.method == FalsifyMethod::random) {
        random_phase(o_.budget);
      } else {
        eval_batch({std::vector<double>(n_, 0.5)}, "start");
        global_phase();
        sweep_phase();
        local_phase();
        // Budget left after the local phase converged: random samples, so that every method spends its budget.
        if (evaluations() < o_.budget) {
          out_.message += "; the rest of the budget on random samples";
          random_phase(o_.budget - evaluations());
        }
      }
    } catch (const StopSearch&) {
      out_.message += fmt::format("; stopped in the {} phase", phase_);
    } catch (const nlopt::forced_stop&) {
      out_.message += fmt::format("; stopped in the {} phase", phase_);
    } catch (const std::exception& e) {
      out_.message += fmt::format("; optimiser stopped in the {} phase: {}", phase_, e.what());
    }
    if (interrupted_) out_.termination = FalsifyTermination::interrupted;
    else if (evaluations() >= o_.budget) out_.termination = FalsifyTermination::budget;
    else out_.termination = FalsifyTermination::converged;
    if (!out_.message.empty() && out_.message.rfind("; ", 0) == 0) out_.message.erase(0, 2);
    out_.evaluations = evaluations();
    out_.wall_s = wall();
    return std::move(out_);
  }

 private:
  long evaluations() const { return static_cast<long>(out_.history.size()); }
  double wall() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }
  // The budget, or the stop flag (rank 0's on a cluster, told to every rank: a collective, called in the same
  // order on every rank).
  bool should_stop() {
    bool stop = o_.stop && o_.stop->load();
    if (o_.cluster) stop = o_.cluster->from_leader(stop) != 0;
    interrupted_ = interrupted_ || stop;
    return stop || evaluations() >= o_.budget;
  }

  // Evaluates unit-cube points (as many as the budget allows) in parallel; records them in order.
  std::vector<double> eval_batch(const std::vector<std::vector<double>>& us, const char* phase) {
    phase_ = phase;
    if (should_stop()) throw StopSearch{};
    const std::size_t n = std::min<std::size_t>(us.size(), static_cast<std::size_t>(o_.budget - evaluations()));
    std::vector<FalsifyCase> cases(n);
    detail::Fingerprint fp;
    for (std::size_t i = 0; i < n; ++i) {
      cases[i] = case_at(t_, t_.set.values_at(us[i]), o_.seed);
      for (double u : us[i]) fp.add(u);
    }
    // The cases' runs go through the batched simulator together (each with the target's gains).
    std::vector<Scenario> scenarios(n);
    std::vector<detail::SimRun> sim_runs(n);
    for (std::size_t i = 0; i < n; ++i) {
      scenarios[i] = Scenario{"falsify", cases[i].plant};
      sim_runs[i] = {&t_.gains, &scenarios[i]};
    }
    const SimOptions options = case_options(t_, false);
    const detail::SimCall call{&t_.setup->model, &t_.setup->trajectory, t_.controller, &options};
    const auto runs = detail::spread_simulations<SimResult>(
        o_.cluster, pool_, call, sim_runs, [](std::size_t, SimResult&& r) { return std::move(r); }, fp.value(),
        o_.stop);
    if (!runs) {  // a stop request abandoned the batch
      interrupted_ = true;
      throw nlopt::forced_stop();
    }
    for (std::size_t i = 0; i < n; ++i) {
      cases[i].run = (*runs)[i];
      judge(t_, cases[i]);
    }
    std::vector<double> rhos;
    for (std::size_t i = 0; i < n; ++i) {
      FalsifyCase& c = cases[i];
      FalsifyEvaluation e;
      e.index = evaluations();
      e.phase = phase;
      e.values = c.values;
      e.rho = c.rho;
      e.binding = c.binding;
      out_.history.push_back(std::move(e));
      rhos.push_back(c.rho);
      if (c.rho < out_.worst.rho) {
        out_.worst = std::move(c);
        worst_u_ = us[i];
      }
    }
    if (o_.progress) o_.progress(evaluations(), o_.budget, out_.worst.rho, wall());
    return rhos;
  }
  double eval_one(const std::vector<double>& u, const char* phase) { return eval_batch({u}, phase).front(); }

  void random_phase(long count) {
    std::mt19937_64 rng(o_.seed);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    constexpr long kBatch = 32;
    for (long done = 0; done < count;) {
      const long m = std::min(kBatch, count - done);
      std::vector<std::vector<double>> us(static_cast<std::size_t>(m), std::vector<double>(n_));
      for (auto& u : us)
        for (double& x : u) x = uni(rng);
      eval_batch(us, "random");
      done += m;
    }
  }

  // The share of the budget each optimiser phase may use: the sweep gets what one pass over every discrete value
  // costs (at most a fifth of the budget); the global phase 60 % of the rest, the local phase what remains.
  long sweep_cost() const {
    long c = 0;
    for (const auto& d : t_.set.dims) c += d.is_discrete() ? d.count() : 0;
    return std::min(c, o_.budget / 5);
  }

  nlopt::result run_nlopt(nlopt::opt& opt, const std::vector<int>& free, std::vector<double> base, const char* phase,
                          long max_evals, std::vector<double>& x) {
    struct Ctx {
      Search* s;
      const std::vector<int>* free;
      std::vector<double> base;
      const char* phase;
    } ctx{this, &free, std::move(base), phase};
    const auto n = static_cast<unsigned>(free.size());
    opt.set_lower_bounds(std::vector<double>(n, 0.0));
    opt.set_upper_bounds(std::vector<double>(n, 1.0));
    opt.set_maxeval(static_cast<int>(std::max<long>(1, max_evals)));
    opt.set_min_objective(
        [](unsigned m, const double* x, double*, void* d) {
          auto* c = static_cast<Ctx*>(d);
          if (c->s->should_stop()) throw nlopt::forced_stop();
          std::vector<double> u = c->base;
          for (unsigned i = 0; i < m; ++i) u[static_cast<std::size_t>((*c->free)[i])] = x[i];
          // Finite for NLopt whatever the run did (rho is -inf only for a non-finite metric).
          return std::max(-1e9, c->s->eval_one(u, c->phase));
        },
        &ctx);
    double f = 0;
    return opt.optimize(x, f);
  }

  void global_phase() {
    const long n_global = static_cast<long>(0.6 * static_cast<double>(o_.budget - 1 - sweep_cost()));
    if (n_global < 2 || n_ == 0) return;
    nlopt::srand(o_.seed);
    nlopt::opt opt(nlopt::GN_CRS2_LM, static_cast<unsigned>(n_));
    std::vector<int> all(n_);
    for (std::size_t i = 0; i < n_; ++i) all[i] = static_cast<int>(i);
    std::vector<double> x(n_, 0.5);
    const long before = evaluations();
    const nlopt::result r = run_nlopt(opt, all, std::vector<double>(n_, 0.5), "global", n_global, x);
    out_.message +=
        fmt::format("; global (CRS2-LM): {} evaluations, NLopt result {}", evaluations() - before, static_cast<int>(r));
  }

  void sweep_phase() {
    std::vector<int> discrete;
    for (std::size_t i = 0; i < n_; ++i)
      if (t_.set.dims[i].is_discrete()) discrete.push_back(static_cast<int>(i));
    if (discrete.empty() || worst_u_.empty()) return;
    const long before = evaluations();
    for (int pass = 0; pass < 3; ++pass) {
      bool improved = false;
      for (int di : discrete) {
        const UncertainDimension& d = t_.set.dims[static_cast<std::size_t>(di)];
        std::vector<std::vector<double>> us;
        for (int k = 0; k < d.count(); ++k) {
          std::vector<double> u = worst_u_;
          u[static_cast<std::size_t>(di)] = (k + 0.5) / d.count();
          if (d.value_at(u[static_cast<std::size_t>(di)]) != d.value_at(worst_u_[static_cast<std::size_t>(di)]))
            us.push_back(u);
        }
        const double w = out_.worst.rho;
        eval_batch(us, "sweep");
        improved = improved || out_.worst.rho < w;
      }
      if (!improved) break;
    }
    out_.message += fmt::format("; discrete sweep: {} evaluations", evaluations() - before);
  }

  void local_phase() {
    std::vector<int> cont;
    for (std::size_t i = 0; i < n_; ++i)
      if (!t_.set.dims[i].is_discrete()) cont.push_back(static_cast<int>(i));
    if (cont.empty() || worst_u_.empty()) return;
    const long before = evaluations();
    double step = 0.1;
    for (int restart = 0; restart < 8 && !should_stop(); ++restart) {
      nlopt::opt opt(nlopt::LN_NELDERMEAD, static_cast<unsigned>(cont.size()));
      opt.set_initial_step(step);
      opt.set_xtol_abs(1e-4);
      opt.set_ftol_abs(1e-6);
      std::vector<double> x;
      for (int i : cont) x.push_back(worst_u_[static_cast<std::size_t>(i)]);
      const double w = out_.worst.rho;
      run_nlopt(opt, cont, worst_u_, "local", o_.budget - evaluations(), x);
      // A restart from the (possibly new) worst point, wider when the last one found nothing lower.
      if (!(out_.worst.rho < w - 1e-9)) step = std::min(0.4, 2.0 * step);
    }
    out_.message += fmt::format("; local (Nelder-Mead, continuous dimensions): {} evaluations", evaluations() - before);
  }

  const FalsifyTarget& t_;
  const FalsifyOptions& o_;
  const std::size_t n_;
  detail::WorkerPool pool_;
  const Clock::time_point t0_;
  FalsifyResult out_;
  std::vector<double> worst_u_;
  const char* phase_ = "start";  // the phase of the last evaluation asked for
  bool interrupted_ = false;     // should_stop saw the (agreed) stop flag
};

void check(const FalsifyTarget& t, const FalsifyOptions& o) {
  if (!t.setup) throw std::invalid_argument("falsify: no problem");
  if (t.set.empty())
    throw std::invalid_argument("uncertainty: the problem has no uncertainty set (an `uncertainty:` block)");
  if (t.spec.empty()) throw std::invalid_argument("spec: the problem has no specification (a `spec:` block)");
  if (o.budget < 1 || o.budget > kMaxFalsifyBudget)
    throw std::invalid_argument(fmt::format("--budget {}: expected 1 to {}", o.budget, kMaxFalsifyBudget));
  if (o.threads < 1 || o.threads > 256)
    throw std::invalid_argument(fmt::format("--threads {}: expected 1 to 256", o.threads));
}

}  // namespace

FalsifyResult falsify(const FalsifyTarget& target, const FalsifyOptions& options) {
  check(target, options);
  return Search(target, options).run();
}

namespace {

std::string yaml_number(double v) { return fmt::format("{}", v); }

}  // namespace

std::string scenario_yaml(const FalsifyTarget& t, const FalsifyResult& r, const std::string& name,
                          const std::string& header) {
  std::string out = header;
  for (const ClauseValue& c : r.worst.clauses)
    out += fmt::format("#   {:<24} value {:.6g} {}, bound {:.6g} {}, rho {:+.4f}\n", c.name, c.value, c.unit, c.bound,
                       c.unit, c.rho);
  out += "scenarios:\n";
  out += fmt::format("  - name: {}\n    plant:\n", name);
  const PlantSpec& p = r.worst.plant;
  bool disturbance = false, initial = false;
  for (const UncertainDimension& d : t.set.dims) {
    switch (d.param) {
      case UncertainParam::payload: out += fmt::format("      payload: {}\n", yaml_number(p.payload)); break;
      case UncertainParam::plate_mass_scale:
        out += fmt::format("      plate_mass_scale: {}\n", yaml_number(p.plate_mass_scale));
        break;
      case UncertainParam::arm_mass_scale:
        out += fmt::format("      arm_mass_scale: {}\n", yaml_number(p.arm_mass_scale));
        break;
      case UncertainParam::motor_inertia_scale:
        out += fmt::format("      motor_inertia_scale: {}\n", yaml_number(p.motor_inertia_scale));
        break;
      case UncertainParam::viscous: out += fmt::format("      viscous: {}\n", yaml_number(p.viscous[0])); break;
      case UncertainParam::coulomb: out += fmt::format("      coulomb: {}\n", yaml_number(p.coulomb[0])); break;
      case UncertainParam::delay_steps: out += fmt::format("      delay_steps: {}\n", p.loop.delay_steps); break;
      case UncertainParam::encoder_counts:
        out += fmt::format("      encoder_counts: {}\n", p.loop.encoder_counts);
        break;
      case UncertainParam::initial_error_1:
      case UncertainParam::initial_error_2:
      case UncertainParam::initial_error_3: initial = true; break;
      default: disturbance = true; break;
    }
  }
  if (initial)
    out += fmt::format("      initial_error: [{}, {}, {}]\n", yaml_number(p.initial_error[0]),
                       yaml_number(p.initial_error[1]), yaml_number(p.initial_error[2]));
  if (disturbance) {
    const Disturbance& d = p.disturbance;
    switch (d.kind) {
      case DisturbanceKind::none: out += "      disturbance: {kind: none}\n"; break;
      case DisturbanceKind::sine:
        out += fmt::format("      disturbance: {{kind: sine, amplitude: {}, frequency: {}, phase: {}, start: {}}}\n",
                           yaml_number(d.amplitude[0]), yaml_number(d.frequency), yaml_number(d.phase),
                           yaml_number(d.start));
        break;
      case DisturbanceKind::step:
        out += fmt::format("      disturbance: {{kind: step, amplitude: {}, start: {}}}\n", yaml_number(d.amplitude[0]),
                           yaml_number(d.start));
        break;
      case DisturbanceKind::noise:
        out += fmt::format("      disturbance: {{kind: noise, amplitude: {}, bandwidth: {}, seed: {}, start: {}}}\n",
                           yaml_number(d.amplitude[0]), yaml_number(d.bandwidth), d.seed, yaml_number(d.start));
        break;
    }
  }
  return out;
}

FalsifyTarget falsify_target(const ProblemSetup& setup, ControllerType type, const Gains& gains_si,
                             const Feedforward& ff) {
  const Problem& pb = setup.problem;
  if (pb.uncertainty.empty())
    throw InputError(fmt::format("{}: uncertainty: the problem has no `uncertainty:` block: expected the ranges to "
                                 "search (problems/README.md, \"uncertainty set and specification\")", pb.path));
  if (pb.spec.empty())
    throw InputError(fmt::format("{}: spec: the problem has no `spec:` block: expected the clauses to check "
                                 "(problems/README.md, \"uncertainty set and specification\")", pb.path));
  FalsifyTarget t;
  t.setup = &setup;
  t.controller = type;
  t.gains = gains_si;
  t.feedforward = ff;
  t.base = pb.plant;
  t.set = pb.uncertainty;
  t.spec = pb.spec;
  return t;
}

std::string dimension_value(const UncertainDimension& d, double v) {
  if (d.param == UncertainParam::disturbance_family)
    return fmt::format("{} {}", d.name, v == static_cast<double>(DisturbanceKind::sine)   ? "sine"
                                        : v == static_cast<double>(DisturbanceKind::step) ? "step"
                                                                                          : "noise");
  if (d.is_discrete()) return fmt::format("{} {:.0f} {}", d.name, v, d.unit);
  return fmt::format("{} {:.4g} {}", d.name, v, d.unit);
}

std::string point_text(const UncertaintySet& set, const std::vector<double>& values, const char* sep) {
  std::string s;
  for (std::size_t i = 0; i < set.dims.size() && i < values.size(); ++i)
    if (set.acts(i, values)) s += (s.empty() ? "" : sep) + dimension_value(set.dims[i], values[i]);
  return s;
}

}  // namespace deltatune
