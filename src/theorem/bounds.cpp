// Bound estimation for the theorem (15)-(17): dense sampling of the region, then local refinement with NLopt's
// LN_BOBYQA (docs/design.md §8). NLopt is used here only as a local maximiser behind this file; no NLopt type leaves
// it.
#include <deltatune/theorem/bounds.hpp>
#include <deltatune/base/name_table.hpp>

#include <deltatune/base/errors.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <nlopt.hpp>

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <stdexcept>

namespace deltatune {

namespace {
constexpr NameOf<Region> kRegionNames[] = {{Region::tube, "tube"}, {Region::box, "box"}};
}  // namespace

const char* to_string(Region r) { return name_in(kRegionNames, r); }

Region parse_region(std::string_view name) {
  if (const Region* r = value_in(kRegionNames, name)) return *r;
  throw std::invalid_argument(
      fmt::format("unknown region '{}': expected {}", name, names_in(kRegionNames, ", ", " or ")));
}

bool BoundsOptions::is_valid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(std::isfinite(tube_margin) && tube_margin >= 0.0 && tube_margin <= 1.0))
    return fail(fmt::format("tube_margin = {}: expected an angle in [0, 1] rad", tube_margin));
  if (!(std::isfinite(velocity_margin) && velocity_margin >= 1.0 && velocity_margin <= 100.0))
    return fail(fmt::format("velocity_margin = {}: expected a factor in [1, 100] (V_m must cover max ||qdot_d||)",
                            velocity_margin));
  if (samples < 8 || samples > 10'000'000)
    return fail(fmt::format("samples = {}: expected an integer in [8, 1e7]", samples));
  if (directions < 3 || directions > 100'000)
    return fail(fmt::format("directions = {}: expected an integer in [3, 1e5]", directions));
  if (refine_starts < 0 || refine_starts > 1000)
    return fail(fmt::format("refine_starts = {}: expected an integer in [0, 1000]", refine_starts));
  if (refine_max_evals < 10 || refine_max_evals > 1'000'000)
    return fail(fmt::format("refine_max_evals = {}: expected an integer in [10, 1e6]", refine_max_evals));
  if (!(refine_xtol > 0.0 && refine_xtol <= 0.1))
    return fail(fmt::format("refine_xtol = {}: expected a tolerance in (0, 0.1]", refine_xtol));
  if (!(std::isfinite(safety) && safety >= 1.0 && safety <= 100.0))
    return fail(
        fmt::format("safety = {}: expected a factor in [1, 100] (a factor < 1 would shrink the bounds)", safety));
  return true;
}

namespace {

constexpr int kBeta1 = 0, kBeta2 = 1, kKG = 2, kKc = 3;  // quantity indices

// The region as a box of optimisation variables x -> q.
//   box:  x = q in [lo, hi].
//   tube: x = (t, delta) with t in [0, T] (omitted when the trajectory has one sample) and delta in
//         [-margin, margin]^3 (omitted when margin = 0); q = q_d(t) + delta, q_d linear between samples.
struct RegionMap {
  bool tube = false;
  const Trajectory* traj = nullptr;
  bool has_t = false, has_delta = true;
  double margin = 0;
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();

  int dim() const { return tube ? (has_t ? 1 : 0) + (has_delta ? 3 : 0) : 3; }
  void bounds(std::vector<double>& l, std::vector<double>& h) const {
    l.clear();
    h.clear();
    if (!tube) {
      for (int i = 0; i < 3; ++i) l.push_back(lo[i]), h.push_back(hi[i]);
      return;
    }
    if (has_t) l.push_back(0.0), h.push_back(traj->duration());
    if (has_delta)
      for (int i = 0; i < 3; ++i) l.push_back(-margin), h.push_back(margin);
  }
  Vec3 qd_at(double t) const {
    const auto& s = traj->samples();
    const double T = traj->period();
    const double u = std::clamp(t / T, 0.0, static_cast<double>(s.size() - 1));
    const std::size_t k = std::min(static_cast<std::size_t>(u), s.size() - 1);
    if (k + 1 >= s.size()) return s.back().q;
    const double f = u - static_cast<double>(k);
    return (1.0 - f) * s[k].q + f * s[k + 1].q;
  }
  double t_of(const double* x) const { return tube && has_t ? x[0] : (tube ? 0.0 : -1.0); }
  Vec3 q_of(const double* x) const {
    if (!tube) return Vec3(x[0], x[1], x[2]);
    Vec3 q = has_t ? qd_at(x[0]) : traj->samples().front().q;
    if (has_delta) q += Vec3(x[has_t ? 1 : 0], x[has_t ? 2 : 1], x[has_t ? 3 : 2]);
    return q;
  }
  std::string key() const { return tube ? "tube_margin" : "region.box"; }
};

[[noreturn]] void throw_singular(const RegionMap& rm, KinStatus st, const Vec3& q, double t) {
  const std::string what = st == KinStatus::unreachable
                               ? std::string("a configuration outside the workspace (no forward kinematics)")
                               : fmt::format("a {}", to_string(st));
  const std::string at = fmt::format("q = ({:.4f}, {:.4f}, {:.4f}) rad", q[0], q[1], q[2]);
  if (rm.tube)
    throw std::invalid_argument(
        fmt::format("tube_margin: the tube of {} rad around q_d contains {} at {} (t = {:.3f} s); "
                    "the theorem's constants are unbounded there: reduce the tube margin",
                    rm.margin, what, at, t));
  throw std::invalid_argument(fmt::format("region.box: the joint box contains {} at {}; the theorem's constants are "
                                          "unbounded there: shrink the box",
                                          what, at));
}

// Accurate extremal eigenvalues of the symmetric M (iterative solver).
void eig_minmax(const Mat3& M, double& lmin, double& lmax) {
  Eigen::SelfAdjointEigenSolver<Mat3> es(M, Eigen::EigenvaluesOnly);
  lmin = es.eigenvalues()[0];
  lmax = es.eigenvalues()[2];
}

// Fibonacci points on the upper unit hemisphere (z > 0): ||C(q, -v)|| = ||C(q, v)|| so half the sphere suffices.
std::vector<Vec3> hemisphere(int n) {
  std::vector<Vec3> d;
  d.reserve(n);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = (i + 0.5) / n;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double ph = golden * i;
    d.emplace_back(r * std::cos(ph), r * std::sin(ph), z);
  }
  return d;
}

// An orthonormal basis (v0, p1, p2) and the direction at angles (a, b) around v0:
// v = cos a cos b v0 + cos a sin b p1 + sin a p2, (a, b) in [-pi/2, pi/2]^2 covers the hemisphere v . v0 >= 0.
struct DirFrame {
  Vec3 v0, p1, p2;
  explicit DirFrame(const Vec3& v) : v0(v.normalized()) {
    const Vec3 ref = std::abs(v0.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    p1 = v0.cross(ref).normalized();
    p2 = v0.cross(p1);
  }
  Vec3 dir(double a, double b) const {
    return std::cos(a) * std::cos(b) * v0 + std::cos(a) * std::sin(b) * p1 + std::sin(a) * p2;
  }
};

struct Candidate {
  double value = -HUGE_VAL;  // the maximised objective (-lambda_min for beta_1)
  std::vector<double> x;     // region variables
  Vec3 dir = Vec3::UnitZ();  // K_c only
};

// Keeps the best `cap` candidates (largest value first).
struct TopK {
  std::size_t cap;
  std::vector<Candidate> c;
  explicit TopK(std::size_t k) : cap(k) {}
  void offer(double v, const double* x, int n, const Vec3& dir) {
    if (c.size() >= cap && v <= c.back().value) return;
    Candidate cd{v, std::vector<double>(x, x + n), dir};
    auto it = std::upper_bound(c.begin(), c.end(), v, [](double val, const Candidate& a) { return val > a.value; });
    c.insert(it, std::move(cd));
    if (c.size() > cap) c.pop_back();
  }
};

struct Best {
  double value = -HUGE_VAL;
  Vec3 q = Vec3::Zero(), dir = Vec3::Zero();
  double t = -1;
  void offer(double v, const Vec3& qq, double tt, const Vec3& d = Vec3::Zero()) {
    if (v > value) value = v, q = qq, t = tt, dir = d;
  }
};

// Shared state of one refinement run (NLopt callback data).
struct RefineCtx {
  const DeltaModel* model;
  const RegionMap* rm;
  int quantity;
  int nq;                  // region variables; K_c adds two angles after them
  const DirFrame* frame;   // K_c only
  DeltaData data;
  Best* best;
  long evals = 0;
  bool singular = false;
  KinStatus sing_status = KinStatus::ok;
  Vec3 sing_q = Vec3::Zero();
  double sing_t = 0;
  nlopt::opt* opt = nullptr;
};

double refine_objective(unsigned n, const double* x, double* grad, void* p) {
  (void)n;
  (void)grad;  // derivative-free
  auto& c = *static_cast<RefineCtx*>(p);
  ++c.evals;
  const Vec3 q = c.rm->q_of(x);
  const double t = c.rm->t_of(x);
  if (c.quantity == kKc) {
    const Vec3 v = c.frame->dir(x[c.nq], x[c.nq + 1]);
    const KinStatus st = compute_dynamics(*c.model, c.data, q, v);
    if (st != KinStatus::ok) {
      c.singular = true, c.sing_status = st, c.sing_q = q, c.sing_t = t;
      c.opt->force_stop();
      return 0.0;
    }
    const double val = spectral_norm(c.data.C);  // ||C(q, v)|| with ||v|| = 1
    c.best->offer(val, q, t, v);
    return val;
  }
  const KinStatus st = compute_dynamics(*c.model, c.data, q, Vec3::Zero());
  if (st != KinStatus::ok) {
    c.singular = true, c.sing_status = st, c.sing_q = q, c.sing_t = t;
    c.opt->force_stop();
    return 0.0;
  }
  double val;
  if (c.quantity == kKG) {
    val = c.data.G.norm();
  } else {
    double lmin, lmax;
    eig_minmax(c.data.M, lmin, lmax);
    val = c.quantity == kBeta1 ? -lmin : lmax;
  }
  c.best->offer(val, q, t);
  return val;
}

// Picks up to n seeds from the top candidates, skipping ones within 5% of the variable ranges of a chosen seed.
std::vector<const Candidate*> diverse_seeds(const TopK& top, int n, const std::vector<double>& lo,
                                            const std::vector<double>& hi) {
  std::vector<const Candidate*> out;
  for (const auto& c : top.c) {
    if (static_cast<int>(out.size()) >= n) break;
    bool near = false;
    for (const Candidate* s : out) {
      bool all_close = true;
      for (std::size_t i = 0; i < lo.size() && all_close; ++i) {
        const double range = hi[i] - lo[i];
        all_close = range <= 0 || std::abs(c.x[i] - s->x[i]) <= 0.05 * range;
      }
      if (all_close && (c.dir - s->dir).norm() < 0.2) near = true;
    }
    if (!near) out.push_back(&c);
  }
  return out;
}

// Locally maximises one quantity from the seeds. Returns the number of model evaluations.
long refine(const DeltaModel& model, const RegionMap& rm, int quantity, const std::vector<const Candidate*>& seeds,
            const BoundsOptions& opt, Best& best) {
  const int nq = rm.dim();
  const int n = nq + (quantity == kKc ? 2 : 0);
  if (n == 0) return 0;
  std::vector<double> lo, hi;
  rm.bounds(lo, hi);
  if (quantity == kKc) {
    lo.push_back(-M_PI / 2), hi.push_back(M_PI / 2);
    lo.push_back(-M_PI / 2), hi.push_back(M_PI / 2);
  }
  long evals = 0;
  for (const Candidate* s : seeds) {
    const DirFrame frame(s->dir);
    // BOBYQA needs two or more variables; a one-variable region (tube with zero margin) uses COBYLA.
    nlopt::opt o(n >= 2 ? nlopt::LN_BOBYQA : nlopt::LN_COBYLA, static_cast<unsigned>(n));
    RefineCtx ctx{&model, &rm, quantity, nq, &frame, DeltaData{}, &best};
    ctx.opt = &o;
    o.set_lower_bounds(lo);
    o.set_upper_bounds(hi);
    o.set_max_objective(refine_objective, &ctx);
    o.set_xtol_rel(opt.refine_xtol);
    o.set_ftol_rel(1e-15);
    o.set_maxeval(opt.refine_max_evals);
    std::vector<double> x = s->x, step(n);
    if (quantity == kKc) x.push_back(0.0), x.push_back(0.0);
    for (int i = 0; i < n; ++i) {
      const double range = hi[i] - lo[i];
      // A tenth of the range (a quarter for the angles) as the first trust-region radius; a fixed variable
      // (range 0) cannot occur: RegionMap omits them.
      step[i] = std::max(range * (i >= nq ? 0.05 : 0.1), 1e-9);
      x[i] = std::clamp(x[i], lo[i], hi[i]);
    }
    o.set_initial_step(step);
    double f = 0;
    try {
      o.optimize(x, f);
    } catch (const std::exception&) {
      // roundoff-limited or forced stop: the best point seen is already recorded in `best`.
    }
    evals += ctx.evals;
    if (ctx.singular) throw_singular(rm, ctx.sing_status, ctx.sing_q, ctx.sing_t);
  }
  return evals;
}

BoundEstimate make_estimate(const char* name, double raw, double safety, bool divide) {
  BoundEstimate e;
  e.unit = bound_unit(name);
  e.source = "estimated";
  e.raw = raw;
  e.safety = safety;
  e.value = divide ? raw / safety : raw * safety;
  return e;
}

void set_safety_value(BoundEstimate& e, double safety, bool divide) {
  e.safety = safety;
  e.value = divide ? e.raw / safety : e.raw * safety;
}

void rederive_mu(TheoremBounds& b, const std::string& why) {
  if (b.mu.source != "estimated") return;
  b.mu.raw = b.K_c.raw * b.V_m.raw;
  set_safety_value(b.mu, b.safety, false);
  b.mu.method = fmt::format("K_c x V_m = {:.6g} x {:.6g} (P2: ||C(q, qdot)|| <= K_c ||qdot|| <= K_c V_m){}", b.K_c.raw,
                            b.V_m.raw, why.empty() ? "" : ", " + why);
  b.mu.has_argmax = b.K_c.has_argmax;
  b.mu.argmax_q = b.K_c.argmax_q;
  b.mu.samples = b.K_c.samples;
}

BoundEstimate* member(TheoremBounds& b, const std::string& name) {
  if (name == "beta_1") return &b.beta_1;
  if (name == "beta_2") return &b.beta_2;
  if (name == "K_c") return &b.K_c;
  if (name == "K_G") return &b.K_G;
  if (name == "V_m") return &b.V_m;
  if (name == "mu") return &b.mu;
  if (name == "l_d") {
    if (!b.l_d) b.l_d.emplace();
    return &*b.l_d;
  }
  return nullptr;
}

}  // namespace

PointConstants point_constants(const DeltaModel& model, const Vec3& q) {
  PointConstants pc;
  DeltaData d;
  pc.status = compute_dynamics(model, d, q, Vec3::Zero());
  if (pc.status != KinStatus::ok) return pc;
  eig_minmax(d.M, pc.lambda_min_M, pc.lambda_max_M);
  pc.norm_G = d.G.norm();
  return pc;
}

double coriolis_norm(const DeltaModel& model, const Vec3& q, const Vec3& v) {
  DeltaData d;
  if (compute_dynamics(model, d, q, v.normalized()) != KinStatus::ok) return 0.0;
  return spectral_norm(d.C);
}

double alpha_traj(const Trajectory& traj, double lambda, double* t_argmax) {
  // (9): alpha >= ||qddot_d + lambda qdot_d|| for all t, evaluated at the control samples.
  double best = 0.0;
  std::size_t kb = 0;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const double v = (traj[k].qddot + lambda * traj[k].qdot).norm();
    if (v > best) best = v, kb = k;
  }
  if (t_argmax) *t_argmax = static_cast<double>(kb) * traj.period();
  return best;
}

double alpha_traj(const Trajectory& traj, double lambda) { return alpha_traj(traj, lambda, nullptr); }

namespace {

// The region's variables: the box's three joint angles, or the tube's time along q_d and offsets from it.
RegionMap region_map_of(const Trajectory& traj, const BoundsOptions& opt, const std::optional<JointBox>& box) {
  RegionMap rm;
  rm.traj = &traj;
  rm.tube = opt.region == Region::tube;
  if (!rm.tube) {
    if (!box)
      throw std::invalid_argument("region.box: --region box needs a `region: box: {lo, hi}` block in the problem file");
    for (int i = 0; i < 3; ++i)
      if (!(std::isfinite(box->lo[i]) && std::isfinite(box->hi[i]) && box->lo[i] < box->hi[i]))
        throw std::invalid_argument(fmt::format("region.box: expected finite lo < hi for joint {}", i + 1));
    rm.lo = box->lo;
    rm.hi = box->hi;
  } else {
    rm.margin = opt.tube_margin;
    rm.has_t = traj.size() > 1;
    rm.has_delta = opt.tube_margin > 0.0;
  }
  return rm;
}

// The sampling grid: each point is one x of the region variables.
struct SampleGrid {
  std::vector<std::vector<double>> axes;  // per-variable grid values (box, or tube offsets)
  std::vector<double> knots;              // tube: sample times
  std::string text;
};

std::vector<double> linspace(double a, double c, int n) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = n == 1 ? 0.5 * (a + c) : a + (c - a) * i / (n - 1);
  return v;
}

SampleGrid sample_grid(const RegionMap& rm, const Trajectory& traj, const BoundsOptions& opt) {
  SampleGrid g;
  if (!rm.tube) {
    const int n = std::max(2, static_cast<int>(std::floor(std::cbrt(static_cast<double>(opt.samples)) + 1e-9)));
    for (int i = 0; i < 3; ++i) g.axes.push_back(linspace(rm.lo[i], rm.hi[i], n));
    g.text = fmt::format("box grid {}^3", n);
    return g;
  }
  // Knots along q_d: a new knot when q_d has moved by half the margin (0.005 rad at least) in the inf-norm, so
  // the offset boxes of consecutive knots overlap.
  const double spacing = std::max(opt.tube_margin, 0.01) / 2.0;
  std::vector<std::size_t> kk{0};
  for (std::size_t k = 1; k < traj.size(); ++k)
    if ((traj[k].q - traj[kk.back()].q).cwiseAbs().maxCoeff() >= spacing || k + 1 == traj.size()) kk.push_back(k);
  if (traj.size() > 1 && kk.back() != traj.size() - 1) kk.push_back(traj.size() - 1);
  int n_off = 1;
  if (rm.has_delta) {
    // Budget: at least 3 offsets per axis (corners and centre), then thin the knots if needed.
    n_off = std::max(3, static_cast<int>(std::floor(std::cbrt(static_cast<double>(opt.samples) / kk.size()) + 1e-9)));
    const std::size_t max_knots = std::max<std::size_t>(2, opt.samples / (n_off * n_off * n_off));
    if (kk.size() > max_knots) {
      std::vector<std::size_t> thin;
      const double stride = static_cast<double>(kk.size() - 1) / static_cast<double>(max_knots - 1);
      for (std::size_t j = 0; j < max_knots; ++j) thin.push_back(kk[static_cast<std::size_t>(std::lround(j * stride))]);
      kk = thin;
    }
    for (int i = 0; i < 3; ++i) g.axes.push_back(linspace(-rm.margin, rm.margin, n_off));
  }
  for (std::size_t k : kk) g.knots.push_back(static_cast<double>(k) * traj.period());
  if (!rm.has_t) g.knots.assign(1, 0.0);
  g.text = rm.has_delta ? fmt::format("tube grid {} knots x {}^3 offsets", g.knots.size(), n_off)
                        : fmt::format("tube grid {} knots on q_d", g.knots.size());
  return g;
}

// Calls visit(x) for every point x of the grid, in the order of its axes (the box's, or knots then offsets).
template <class F>
void for_grid_points(const RegionMap& rm, const SampleGrid& g, F visit) {
  std::vector<double> x(std::max(rm.dim(), 1));
  if (!rm.tube) {
    for (double a : g.axes[0])
      for (double c : g.axes[1])
        for (double e : g.axes[2]) {
          x[0] = a, x[1] = c, x[2] = e;
          visit(x.data());
        }
    return;
  }
  for (double t : g.knots) {
    int o = 0;
    if (rm.has_t) x[o++] = t;
    if (!rm.has_delta) {
      visit(x.data());
      continue;
    }
    for (double a : g.axes[0])
      for (double c : g.axes[1])
        for (double e : g.axes[2]) {
          x[o] = a, x[o + 1] = c, x[o + 2] = e;
          visit(x.data());
        }
  }
}

// The grid pass: every point's four quantities ranked (closed-form eigenvalues), the best kept per quantity.
struct GridScan {
  TopK top[4];
  long n_conf = 0;
  Vec3 region_lo = Vec3::Constant(HUGE_VAL), region_hi = Vec3::Constant(-HUGE_VAL);
  explicit GridScan(std::size_t cap) : top{TopK(cap), TopK(cap), TopK(cap), TopK(cap)} {}
};

void scan_grid(const DeltaModel& model, const RegionMap& rm, const SampleGrid& grid, const std::vector<Vec3>& dirs,
               GridScan& s) {
  const int nq = rm.dim();
  DeltaData d;
  Mat3 Cj[3];
  for_grid_points(rm, grid, [&](const double* x) {
    const Vec3 q = rm.q_of(x);
    const KinStatus st = compute_dynamics(model, d, q, Vec3::Zero());
    if (st != KinStatus::ok) throw_singular(rm, st, q, rm.t_of(x));
    ++s.n_conf;
    s.region_lo = s.region_lo.cwiseMin(q);
    s.region_hi = s.region_hi.cwiseMax(q);
    Eigen::SelfAdjointEigenSolver<Mat3> es;
    es.computeDirect(d.M, Eigen::EigenvaluesOnly);  // closed form: ranking only, winners are re-evaluated accurately
    const Vec3 ev = es.eigenvalues();
    s.top[kBeta1].offer(-ev[0], x, nq, Vec3::UnitZ());
    s.top[kBeta2].offer(ev[2], x, nq, Vec3::UnitZ());
    s.top[kKG].offer(d.G.norm(), x, nq, Vec3::UnitZ());
    // C(q, v) = sum_j v_j C(q, e_j): C is linear in qdot (Jdot is).
    for (int j = 0; j < 3; ++j) {
      compute_dynamics(model, d, q, Vec3::Unit(j));
      Cj[j] = d.C;
    }
    double best_c = -1.0;
    Vec3 best_dir = dirs.front();
    for (const Vec3& v : dirs) {
      const Mat3 C = v[0] * Cj[0] + v[1] * Cj[1] + v[2] * Cj[2];
      es.computeDirect(C.transpose() * C, Eigen::EigenvaluesOnly);
      const double s2 = es.eigenvalues()[2];
      if (s2 > best_c) best_c = s2, best_dir = v;
    }
    s.top[kKc].offer(std::sqrt(std::max(0.0, best_c)), x, nq, best_dir);
  });
}

// One quantity's winner: the grid's best samples re-evaluated accurately, then refined locally from diverse seeds.
struct Refined {
  Best best;
  long evals = 0;
  std::string text;
};

Refined refine_quantity(const DeltaModel& model, const RegionMap& rm, int qi, const TopK& top,
                        const BoundsOptions& opt, const std::vector<double>& lo, const std::vector<double>& hi) {
  Refined r;
  for (const Candidate& c : top.c) {
    const Vec3 q = rm.q_of(c.x.data());
    const double t = rm.t_of(c.x.data());
    if (qi == kKc) {
      r.best.offer(coriolis_norm(model, q, c.dir), q, t, c.dir);
    } else {
      const PointConstants pc = point_constants(model, q);
      r.best.offer(qi == kBeta1 ? -pc.lambda_min_M : (qi == kBeta2 ? pc.lambda_max_M : pc.norm_G), q, t);
    }
  }
  const auto seeds = diverse_seeds(top, opt.refine_starts, lo, hi);
  r.evals = refine(model, rm, qi, seeds, opt, r.best);
  const int nq = rm.dim();
  r.text = seeds.empty() || (nq == 0 && qi != kKc)
               ? std::string(" (no refinement)")
               : fmt::format(" + {} from {} best ({} evaluations)",
                             nq + (qi == kKc ? 2 : 0) >= 2 ? "LN_BOBYQA" : "LN_COBYLA", seeds.size(), r.evals);
  return r;
}

// V_m of the trajectory: the velocity margin times the largest ||qdot_d|| of its samples.
void velocity_bound(const Trajectory& traj, const BoundsOptions& opt, TheoremBounds& b) {
  std::size_t kv = 0;
  for (std::size_t k = 0; k < traj.size(); ++k)
    if (traj[k].qdot.norm() > traj[kv].qdot.norm()) kv = k;
  b.max_qdot_d = traj[kv].qdot.norm();
  b.V_m = make_estimate("V_m", opt.velocity_margin * b.max_qdot_d, opt.safety, false);
  b.V_m.samples = static_cast<long>(traj.size());
  b.V_m.method = fmt::format("velocity margin {:.3g} x max ||qdot_d|| = {:.6g} rad/s over {} trajectory samples",
                             opt.velocity_margin, b.max_qdot_d, traj.size());
  b.V_m.has_argmax = true;
  b.V_m.argmax_q = traj[kv].q;
  b.V_m.argmax_qdot = traj[kv].qdot;
  b.V_m.argmax_t = static_cast<double>(kv) * traj.period();
}

}  // namespace

TheoremBounds estimate_bounds(const DeltaModel& model, const Trajectory& traj, const BoundsOptions& opt,
                              const std::optional<JointBox>& box) {
  std::string err;
  if (!opt.is_valid(&err)) throw std::invalid_argument(err);
  if (traj.size() == 0) throw std::invalid_argument("trajectory: no samples");
  const RegionMap rm = region_map_of(traj, opt, box);

  TheoremBounds b;
  b.region = opt.region;
  b.tube_margin = rm.tube ? opt.tube_margin : 0.0;
  if (!rm.tube) b.box = box;
  b.safety = opt.safety;
  b.velocity_margin = opt.velocity_margin;

  const SampleGrid grid = sample_grid(rm, traj, opt);
  const std::vector<Vec3> dirs = hemisphere(opt.directions);
  GridScan scan(static_cast<std::size_t>(std::max(4 * opt.refine_starts, 8)));
  scan_grid(model, rm, grid, dirs, scan);
  b.region_lo = scan.region_lo;
  b.region_hi = scan.region_hi;

  std::vector<double> lo, hi;
  rm.bounds(lo, hi);
  Refined r[4];
  for (int qi = 0; qi < 4; ++qi) r[qi] = refine_quantity(model, rm, qi, scan.top[qi], opt, lo, hi);

  auto fill = [&](BoundEstimate& e, const char* name, int qi, double raw, bool divide, const std::string& what) {
    e = make_estimate(name, raw, opt.safety, divide);
    const long grid_evals = qi == kKc ? scan.n_conf * static_cast<long>(dirs.size()) : scan.n_conf;
    e.samples = grid_evals + r[qi].evals;
    e.method = fmt::format("{}: {} ({} configurations{}){}", what, grid.text, scan.n_conf,
                           qi == kKc ? fmt::format(" x {} hemisphere directions", dirs.size()) : std::string(),
                           r[qi].text);
    e.has_argmax = true;
    e.argmax_q = r[qi].best.q;
    e.argmax_t = r[qi].best.t;
    if (qi == kKc) e.argmax_qdot = r[qi].best.dir;
  };
  fill(b.beta_1, "beta_1", kBeta1, -r[kBeta1].best.value, true, "min lambda_min(M) over the region");
  fill(b.beta_2, "beta_2", kBeta2, r[kBeta2].best.value, false, "max lambda_max(M) over the region");
  fill(b.K_G, "K_G", kKG, r[kKG].best.value, false, "max ||G(q)|| over the region");
  fill(b.K_c, "K_c", kKc, std::max(0.0, r[kKc].best.value), false, "max ||C(q, v)|| over the region and unit v");

  velocity_bound(traj, opt, b);
  b.mu = make_estimate("mu", 0.0, opt.safety, false);
  rederive_mu(b, "");
  return b;
}

void apply_bounds_file(TheoremBounds& b, const BoundsFile& f) {
  bool kc_or_vm = false;
  for (const auto& [name, v] : f.values) {
    BoundEstimate* e = member(b, name);
    if (!e) throw std::invalid_argument(fmt::format("{}: bounds.{}: unknown bound", f.path, name));
    BoundEstimate n;
    n.unit = bound_unit(name);
    n.source = to_string(v.source);
    n.raw = v.value;
    n.samples = 0;
    n.method = fmt::format("bounds file {}{}", f.path, v.note.empty() ? "" : ": " + v.note);
    set_safety_value(n, b.safety, name == "beta_1");
    *e = n;
    kc_or_vm = kc_or_vm || name == "K_c" || name == "V_m";
  }
  if (f.values.count("mu") == 0 && kc_or_vm && b.mu.source == "estimated") {
    rederive_mu(b, "rederived after the bounds file " + f.path);
    b.notes.push_back(fmt::format("mu rederived as K_c V_m from the values of {}", f.path));
  }
}

void give_bound(TheoremBounds& b, const std::string& name, double raw_value, const std::string& key) {
  if (!bound_unit(name)) throw std::invalid_argument(fmt::format("{}: unknown bound '{}'", key, name));
  if (!(std::isfinite(raw_value) && raw_value >= 0.0))
    throw std::invalid_argument(
        fmt::format("{}: expected a finite bound >= 0 {}, got {}", key, bound_unit(name), raw_value));
  BoundEstimate* e = member(b, name);
  BoundEstimate n;
  n.unit = bound_unit(name);
  n.source = "given";
  n.raw = raw_value;
  n.method = fmt::format("given ({})", key);
  set_safety_value(n, b.safety, name == "beta_1");
  *e = n;
  if (name == "K_c" || name == "V_m") rederive_mu(b, fmt::format("{} given by {}", name, key));
}

void check_v_m_covers_reference(const TheoremBounds& b, const std::string& who) {
  if (b.V_m.raw >= b.max_qdot_d) return;
  throw InputError(
      fmt::format("{}: expected V_m >= {:.6g} rad/s, the peak joint speed ||qdot_d|| of the reference (Assumption 1 "
                  "must hold along it), and <= {:g} rad/s",
                  who, b.max_qdot_d, kMaxBoundValue));
}

BoundsFile to_bounds_file(const TheoremBounds& b, const std::string& provenance_yaml) {
  BoundsFile f;
  auto put = [&](const char* name, const BoundEstimate& e) {
    BoundValue v;
    v.value = e.raw;
    v.source = e.source == "fitted" ? BoundSource::fitted
                                    : (e.source == "given" ? BoundSource::given : BoundSource::estimated);
    v.note = e.method;
    if (e.has_argmax)
      v.note += fmt::format("; at q = ({:.5f}, {:.5f}, {:.5f}) rad", e.argmax_q[0], e.argmax_q[1], e.argmax_q[2]);
    f.values[name] = v;
  };
  put("beta_1", b.beta_1);
  put("beta_2", b.beta_2);
  put("K_c", b.K_c);
  put("K_G", b.K_G);
  put("V_m", b.V_m);
  put("mu", b.mu);
  if (b.l_d) put("l_d", *b.l_d);
  f.provenance_yaml = provenance_yaml;
  return f;
}

}  // namespace deltatune
