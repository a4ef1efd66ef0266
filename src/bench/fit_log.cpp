// `bench --fit --log-mib`: the long log for measuring `fit` (bench/bench.hpp).
#include <deltatune/base/errors.hpp>
#include <deltatune/bench/bench.hpp>

#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <iterator>
#include <stdexcept>

namespace deltatune {

namespace {

// Writes rows first + (k mod M) of the trace, k = 0, 1, ..., timed k h, while the file stays within `limit` bytes.
FitBenchLog write_repeated_rows(const Trace& tr, std::size_t first, std::size_t M, double h, std::size_t limit,
                                const std::string& path) {
  const std::string tmp = path + ".part";
  std::FILE* out = std::fopen(tmp.c_str(), "wb");
  if (!out) throw InputError(fmt::format("--log-out {}: cannot write {}", path, tmp));
  std::string buf = "t,q1,q2,q3,dq1,dq2,dq3,tau1,tau2,tau3\n";
  std::size_t bytes = buf.size(), samples = 0;
  std::string row;
  bool ok = true;
  while (ok) {
    const std::size_t u = first + samples % M;
    row.clear();
    fmt::format_to(std::back_inserter(row), "{:.6f}", static_cast<double>(samples) * h);
    for (const std::vector<Vec3>* v : {&tr.q, &tr.qdot, &tr.tau})
      fmt::format_to(std::back_inserter(row), ",{:.9g},{:.9g},{:.9g}", (*v)[u][0], (*v)[u][1], (*v)[u][2]);
    row += '\n';
    if (bytes + row.size() > limit) break;
    buf += row;
    bytes += row.size();
    ++samples;
    if (buf.size() >= (std::size_t(1) << 20))
      ok = std::fwrite(buf.data(), 1, buf.size(), out) == buf.size(), buf.clear();
  }
  ok = ok && std::fwrite(buf.data(), 1, buf.size(), out) == buf.size();
  ok = std::fclose(out) == 0 && ok;
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    throw InputError(fmt::format("--log-out {}: write error (disk full?)", path));
  }
  FitBenchLog w;
  w.samples = samples;
  w.bytes = bytes;
  w.seconds = static_cast<double>(samples) * h;
  w.rate_khz = 1e-3 / h;
  return w;
}

}  // namespace

FitBenchLog write_fit_bench_log(Problem pb, const Gains& tuned, double mib, const std::string& path) {
  double L = 0;
  const std::vector<SegmentSpec> stretch = fit_bench_loops(pb, 60.0, &L);
  pb.trajectory.segments = stretch;
  pb.trajectory.segments.insert(pb.trajectory.segments.end(), stretch.begin(), stretch.end());
  const ProblemSetup setup(pb);
  // The trajectory's final hold comes once, at the end: the second stretch starts one stretch's motion, P, in.
  const double h = pb.period(), L1 = L;
  L = setup.trajectory.duration() - L1;
  if (!(L > 0.5 * L1))
    throw std::runtime_error(fmt::format("bench --fit: two stretches last {} s, one {} s", L + L1, L1));
  const double f = std::max(1.0, std::round(2.0 * L)) / L;
  SimOptions so = pb.sim;
  so.record_trace = true;
  const SimResult r = simulate(setup.model, setup.trajectory, ControllerType::npdsmc, tuned, fit_bench_plant(f, h), so);
  if (r.status != SimStatus::ok)
    throw std::runtime_error("bench --fit: the log simulation did not finish: " + r.message);
  const Trace& tr = *r.trace;
  std::size_t first = 0;
  while (first < tr.t.size() && tr.t[first] < L - 0.5 * h) ++first;
  const std::size_t M = static_cast<std::size_t>(std::llround(L / h));
  if (first + M > tr.t.size())
    throw std::runtime_error("bench --fit: the simulated trace is shorter than two stretches");
  FitBenchLog w = write_repeated_rows(tr, first, M, h, static_cast<std::size_t>(mib * 1048576.0), path);
  w.stretch_s = L;
  w.sine_hz = f;
  return w;
}

}  // namespace deltatune
