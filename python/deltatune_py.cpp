// The Python module `deltatune` (docs/python.md): the library's jobs with numpy arrays. Each function converts its
// arguments, calls one library job with the GIL released, and converts the result; every dict it returns is the
// JSON document the command line's --json prints for the same inputs (the same io/json_io function, read back with
// json.loads). Errors: InputError (and a job's std::invalid_argument) -> deltatune.InputError (a ValueError) with the
// command line's one-line message; OutputError -> OSError. Ctrl-C: tune and falsify stop at their next evaluation
// and return the best so far (as the command line's SIGINT does); fit raises KeyboardInterrupt (nothing kept).
#include <pybind11/complex.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <deltatune/base/atomic_file.hpp>
#include <deltatune/base/errors.hpp>
#include <deltatune/falsify/falsifier.hpp>
#include <deltatune/fit/fit.hpp>
#include <deltatune/fit/identify.hpp>
#include <deltatune/fit/log.hpp>
#include <deltatune/io/bounds_io.hpp>
#include <deltatune/io/export_job.hpp>
#include <deltatune/io/json_io.hpp>
#include <deltatune/io/problem_io.hpp>
#include <deltatune/io/tune_config_io.hpp>
#include <deltatune/sim/batch.hpp>
#include <deltatune/sim/experiment.hpp>
#include <deltatune/sim/sample_statistics.hpp>
#include <deltatune/theorem/certify.hpp>
#include <deltatune/verdict/verdict.hpp>
#include <deltatune/fit/fit_job.hpp>
#include <deltatune/theorem/margins_job.hpp>
#include <deltatune/tune/tune_job.hpp>

#include <atomic>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fmt/format.h>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace py = pybind11;
using namespace deltatune;

namespace {

// ---- conversions

// The command line's one-line form of a message: control characters escaped (\x0a).
std::string one_line(const std::string& msg) {
  std::string s;
  for (const char c : msg) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) s += fmt::format("\\x{:02x}", u);
    else s += c;
  }
  return s;
}

// A JSON document as Python objects: json.loads of the text the command line prints.
py::object to_python(const Json& j) { return py::module_::import("json").attr("loads")(json_text(j)); }

// (n,) array of doubles, copied once.
py::array_t<double> array_of(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

// (n, 3) array of a column of Vec3, copied once.
py::array_t<double> array_of(const std::vector<Vec3>& v) {
  py::array_t<double> a({static_cast<py::ssize_t>(v.size()), py::ssize_t{3}});
  double* p = a.mutable_data();
  for (const Vec3& x : v)
    for (int i = 0; i < 3; ++i) *p++ = x[i];
  return a;
}

ControllerType controller_of(const std::optional<std::string>& name, const GainsFile& gf) {
  if (!name) return gf.controller.value_or(ControllerType::npdsmc);
  try {
    return parse_controller(*name);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("controller: ") + e.what());
  }
}

// A path under the source tree (configs/): as given when it exists from the working folder, else relative to the
// source tree the module was built from (the command line's rule).
std::string resolve_data_path(const std::string& rel) {
  namespace fs = std::filesystem;
  if (fs::exists(rel)) return rel;
  const fs::path alt = fs::path(DELTATUNE_SOURCE_DIR) / rel;
  return fs::exists(alt) ? alt.string() : rel;
}

// ---- Ctrl-C and progress: a job's callback on the calling thread takes the GIL, calls the user's progress, and
// runs Python's signal handlers (PyErr_CheckSignals); a KeyboardInterrupt (or an exception from the user's
// callback) sets the job's stop flag, and the job stops at its next check keeping the best so far.
struct Interrupt {
  std::atomic<bool> stop{false};
  std::optional<py::error_already_set> error;  ///< the user's callback raised (re-raised after the job)
  bool keyboard = false;                      ///< Ctrl-C

  // Calls fn (may be None or null) with the GIL held; then the signal check.
  template <class... A>
  void check(const py::object& fn, A&&... args) {
    if (stop.load()) return;
    py::gil_scoped_acquire gil;
    try {
      if (fn && !fn.is_none()) fn(std::forward<A>(args)...);
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    } catch (py::error_already_set& e) {
      if (e.matches(PyExc_KeyboardInterrupt)) keyboard = true;
      else error = std::move(e);
      stop = true;
    }
  }
  void rethrow_user_error() {
    if (error) throw *error;
  }
};

// ---- Problem

struct PyProblem {
  std::shared_ptr<const ProblemSetup> setup;
  const Problem& pb() const { return setup->problem; }
};

PyProblem load_problem_py(const std::string& path) {
  py::gil_scoped_release nogil;
  return {std::make_shared<const ProblemSetup>(load_problem(path))};
}

const Scenario& scenario_of(const PyProblem& p, const std::optional<std::string>& name) {
  return name ? p.pb().scenario(*name) : p.pb().scenarios.front();
}

std::vector<std::string> scenario_names(const PyProblem& p) {
  std::vector<std::string> v;
  for (const Scenario& s : p.pb().scenarios) v.push_back(s.name);
  return v;
}

void bind_problem(py::module_& m) {
  py::class_<PyProblem>(m, "Problem", "A problem file: robot, plant and scenarios, loop, trajectory, spec (read-only).")
      .def_static("load", &load_problem_py, py::arg("path"), "Reads and validates a problem file (InputError).")
      .def_property_readonly("name", [](const PyProblem& p) { return p.pb().name; })
      .def_property_readonly("path", [](const PyProblem& p) { return p.pb().path; })
      .def_property_readonly("scenarios", &scenario_names, "Scenario names, the nominal one first.")
      .def_property_readonly("period", [](const PyProblem& p) { return p.pb().period(); }, "Control period [s].")
      .def_property_readonly("duration", [](const PyProblem& p) { return p.setup->trajectory.duration(); },
                             "Trajectory duration [s].")
      .def_property_readonly("gear_ratio", [](const PyProblem& p) { return p.pb().robot.gear_ratio; })
      .def_property_readonly("torque_limit", [](const PyProblem& p) { return p.pb().plant.loop.torque_limit; },
                             "Joint-side drive limit [N m].")
      .def("__repr__",
           [](const PyProblem& p) { return fmt::format("<deltatune.Problem {} ({})>", p.pb().name, p.pb().path); });
}

// ---- Gains

GainsFile load_gains_py(const std::string& path, const std::optional<PyProblem>& problem) {
  return load_gains(path, problem ? problem->pb().robot.gear_ratio : DeltaParams{}.gear_ratio);
}

void save_gains(const GainsFile& g, const std::string& path) {
  write_file_atomic(path, gains_to_yaml(g.si, g.controller, g.note, g.feedforward, path));
}

void set_feedforward(GainsFile& g, const std::string& kind, const std::string& model) {
  Feedforward ff;
  try {
    ff.kind = parse_feedforward_kind(kind);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("feedforward: ") + e.what());
  }
  if (model != "nominal") {
    ff.model = load_feedforward_model(model);
    ff.source = model;
  }
  g.feedforward = ff;
}

void bind_gains(py::module_& m) {
  py::class_<GainsFile> c(m, "Gains", "A gain set in SI joint-side units, with its law, note and feedforward.");
  c.def(py::init<>())
      .def_static("load", &load_gains_py, py::arg("path"), py::arg("problem") = py::none(),
                  "Reads a gains file in any units: block; motor-side units use the problem's gear ratio (the paper "
                  "robot's without a problem).")
      .def("save", &save_gains, py::arg("path"), "Writes the gains file (SI) exactly as `tune --out` writes it.")
      .def("set_feedforward", &set_feedforward, py::arg("kind"), py::arg("model") = "nominal",
           "kind none | gravity | inverse_dynamics; model nominal or a bounds file from fit (FitResult.save).")
      .def_readwrite("note", &GainsFile::note)
      .def_readonly("path", &GainsFile::path)
      .def_property(
          "controller",
          [](const GainsFile& g) -> std::optional<std::string> {
            if (!g.controller) return std::nullopt;
            return std::string(to_string(*g.controller));
          },
          [](GainsFile& g, const std::optional<std::string>& name) {
            g.controller = name ? std::optional<ControllerType>(controller_of(name, g)) : std::nullopt;
          })
      .def_property(
          "switching", [](const GainsFile& g) { return std::string(to_string(g.si.switching)); },
          [](GainsFile& g, const std::string& s) { g.si.switching = parse_switching(s); })
      .def_property_readonly("feedforward",
                             [](const GainsFile& g) { return std::string(to_string(g.feedforward.kind)); })
      .def_property_readonly("feedforward_model", [](const GainsFile& g) { return g.feedforward.source; });
  static std::vector<std::string> docs;  // the properties' doc strings, alive as long as the module
  docs.reserve(kPhiIndex + 1);
  for (int index = 0; index <= kPhiIndex; ++index) {  // the twelve gains, then phi
    docs.push_back(fmt::format("[{}], SI joint side", index < 12 ? kGainUnits[index] : "rad/s"));
    c.def_property(
        tunable_name(index), [index](const GainsFile& g) { return gain_value(g.si, index); },
        [index](GainsFile& g, double v) { gain_ref(g.si, index) = v; }, docs.back().c_str());
  }
  c.def("to_dict", [](const GainsFile& g) { return to_python(gains_json(g.si)); },
        "The SI gains as tune --json has them.");
  c.def("__repr__", [](const GainsFile& g) {
    std::string s = "<deltatune.Gains";
    for (int i = 0; i < 12; ++i) s += fmt::format(" {}={:g}", kGainNames[i], gain_value(g.si, i));
    return s + ">";
  });
}

// ---- simulate

struct PyRun {
  SimResult result;  ///< without its trace (copied into `arrays`)
  py::dict arrays;
  py::object summary = py::none();  ///< simulate --json's document
};

PyRun make_run(SimResult r) {
  PyRun run;
  if (r.trace) {
    const Trace& t = *r.trace;
    run.arrays["t"] = array_of(t.t);
    run.arrays["x_d"] = array_of(t.x_d);
    run.arrays["x"] = array_of(t.x);
    run.arrays["q_d"] = array_of(t.q_d);
    run.arrays["qdot_d"] = array_of(t.qdot_d);
    run.arrays["qddot_d"] = array_of(t.qddot_d);
    run.arrays["q"] = array_of(t.q);
    run.arrays["qdot"] = array_of(t.qdot);
    run.arrays["tau"] = array_of(t.tau);
    run.arrays["d"] = array_of(t.d);
    run.arrays["s"] = array_of(t.s);
    run.arrays["tau_ff"] = array_of(t.tau_ff);
    r.trace.reset();
  }
  run.result = std::move(r);
  return run;
}

PyRun simulate_py(const PyProblem& p, const GainsFile& g, const std::optional<std::string>& scenario,
                  const std::optional<std::string>& controller, bool trace) {
  const ControllerType type = controller_of(controller, g);
  const Scenario& sc = scenario_of(p, scenario);
  SimOptions opt = p.pb().sim;
  opt.record_trace = trace;
  opt.feedforward = g.feedforward;
  SimResult r;
  {
    py::gil_scoped_release nogil;
    r = simulate(p.setup->model, p.setup->trajectory, type, g.si, sc, opt);
  }
  const Json j = simulate_json({p.pb().name, p.pb().path, g.path, type}, sc, g.si, g.feedforward, opt, r,
                               p.setup->trajectory.duration());
  PyRun run = make_run(std::move(r));
  run.summary = to_python(j);
  return run;
}

// Every gain set on every scenario, [gains][scenario], in the SIMD lanes (simulate_batch with each run's gains).
std::vector<std::vector<PyRun>> simulate_batch_py(const PyProblem& p, const std::vector<GainsFile>& gains,
                                                  const std::optional<std::vector<std::string>>& scenarios,
                                                  const std::optional<std::string>& controller, int width, bool trace) {
  if (gains.empty()) throw InputError("simulate_batch: expected at least one gain set");
  const ControllerType type = controller_of(controller, gains.front());
  std::vector<const Scenario*> sc;
  if (scenarios)
    for (const std::string& n : *scenarios) sc.push_back(&p.pb().scenario(n));
  else
    for (const Scenario& s : p.pb().scenarios) sc.push_back(&s);
  std::vector<const Gains*> gp;
  std::vector<const Scenario*> sp;
  for (const GainsFile& g : gains)
    for (const Scenario* s : sc) {
      gp.push_back(&g.si);
      sp.push_back(s);
    }
  SimOptions opt = p.pb().sim;
  opt.record_trace = trace;
  opt.feedforward = gains.front().feedforward;
  std::vector<SimResult> rs;
  {
    py::gil_scoped_release nogil;
    rs = simulate_batch(p.setup->model, p.setup->trajectory, type, gp, sp, opt, width);
  }
  std::vector<std::vector<PyRun>> out(gains.size());
  for (std::size_t i = 0; i < rs.size(); ++i) out[i / sc.size()].push_back(make_run(std::move(rs[i])));
  return out;
}

void bind_run(py::module_& m) {
  py::class_<PyRun> c(m, "Run", "One closed-loop run: status, metrics [SI] and the trace as numpy arrays.");
  c.def_property_readonly("status", [](const PyRun& r) { return std::string(to_string(r.result.status)); })
      .def_property_readonly("ok", [](const PyRun& r) { return r.result.status == SimStatus::ok; })
      .def_property_readonly("message", [](const PyRun& r) { return r.result.message; })
      .def_property_readonly("end_time", [](const PyRun& r) { return r.result.end_time; })
      .def_property_readonly("steps", [](const PyRun& r) { return r.result.steps; })
      .def_readonly("summary", &PyRun::summary, "simulate --json's document (None for a batch run).")
      .def_readonly("arrays", &PyRun::arrays, "Every trace column by name (empty without a trace).");
#define DELTATUNE_METRIC(name) \
  c.def_property_readonly(#name, [](const PyRun& r) { return r.result.metrics.name; });
  DELTATUNE_METRIC(rmse) DELTATUNE_METRIC(rmse_x) DELTATUNE_METRIC(rmse_y) DELTATUNE_METRIC(rmse_z)
  DELTATUNE_METRIC(max_error) DELTATUNE_METRIC(max_settled_error) DELTATUNE_METRIC(rms_torque)
  DELTATUNE_METRIC(peak_torque) DELTATUNE_METRIC(chattering) DELTATUNE_METRIC(saturated_fraction)
  DELTATUNE_METRIC(max_qdot_norm) DELTATUNE_METRIC(max_d_norm) DELTATUNE_METRIC(final_error)
#undef DELTATUNE_METRIC
  for (const char* col : {"t", "x_d", "x", "q_d", "qdot_d", "qddot_d", "q", "qdot", "tau", "d", "s", "tau_ff"})
    c.def_property_readonly(col, [col](const PyRun& r) -> py::object {
      if (!r.arrays.contains(col))
        throw py::attribute_error(fmt::format("{}: the run has no trace (trace=False)", col));
      return r.arrays[col];
    });
  c.def("__repr__", [](const PyRun& r) {
    return fmt::format("<deltatune.Run {} rmse={:.6g} m>", to_string(r.result.status), r.result.metrics.rmse);
  });
  m.def("simulate", &simulate_py, py::arg("problem"), py::arg("gains"), py::arg("scenario") = py::none(),
        py::arg("controller") = py::none(), py::arg("trace") = true,
        "One closed-loop run (the first scenario by default; the gains' law, else npdsmc).");
  m.def("simulate_batch", &simulate_batch_py, py::arg("problem"), py::arg("gains"), py::arg("scenarios") = py::none(),
        py::arg("controller") = py::none(), py::arg("width") = 0, py::arg("trace") = false,
        "Every gain set on every scenario (all by default) in SIMD lanes: runs[i][j] for gains i, scenario j; each "
        "equals simulate() bit for bit.");
}

// ---- certify, margins

std::optional<GivenBound> given(const std::optional<double>& v, const char* by) {
  if (!v) return std::nullopt;
  return GivenBound{*v, by};
}

MarginTargets targets_of(std::optional<double> pm, std::optional<double> gm, std::optional<double> ms,
                         std::optional<int> extra_delay) {
  MarginTargets t;
  if (pm) t.pm_deg = *pm;
  if (gm) t.gm_db = *gm;
  if (ms) t.ms = *ms;
  if (extra_delay) t.extra_delay = *extra_delay;
  return t;
}

py::object certify_py(const PyProblem& p, const GainsFile& g, const std::optional<std::string>& controller,
                      std::optional<double> ld, std::optional<double> vm, const std::optional<std::string>& bounds,
                      bool simulate, bool margins, std::optional<double> pm, std::optional<double> gm,
                      std::optional<double> ms, std::optional<int> extra_delay, long falsify_budget) {
  CertifyOptions o;
  o.controller = controller_of(controller, g);
  if (bounds) o.bounds_file = load_bounds(*bounds);
  o.l_d = given(ld, "ld");
  o.V_m = given(vm, "vm");
  o.margins = margins;
  o.targets = targets_of(pm, gm, ms, extra_delay);
  o.simulate = simulate;
  VerdictOptions vo;  // as `certify` builds them
  vo.certify = o;
  vo.falsify_budget = falsify_budget;
  std::optional<VerdictResult> r;
  {
    py::gil_scoped_release nogil;
    r = judge(*p.setup, g, vo);
  }
  return to_python(certificate_json(*r, *p.setup, p.pb().path, g));
}

py::dict margins_py(const PyProblem& p, const GainsFile& g, const std::optional<std::string>& controller,
                    const std::optional<std::string>& bounds, std::optional<double> pm, std::optional<double> gm,
                    std::optional<double> ms, std::optional<int> extra_delay, int points) {
  if (points < 2) throw InputError(fmt::format("points {}: expected at least 2 frequencies", points));
  MarginsJobOptions o;
  o.type = controller_of(controller, g);
  o.si = g.si;
  o.targets = targets_of(pm, gm, ms, extra_delay);
  std::optional<BoundsFile> bf;
  if (bounds) bf = load_bounds(*bounds);
  o.bounds_file = bf ? &*bf : nullptr;
  std::optional<MarginsJobResult> r;
  FrequencyResponse fr;
  {
    py::gil_scoped_release nogil;
    try {
      r = run_margins_job(*p.setup, o);
    } catch (const std::invalid_argument& e) {
      throw InputError(fmt::format("{}: {}", p.pb().path, e.what()));
    }
    const LoopMargins& l = loop_to_show(r->analysis);
    fr = frequency_response(r->loop, l.J, l.k_p, l.k_d, log_frequencies(r->loop, 1e-3 * M_PI / r->loop.period, points));
  }
  py::dict d = to_python(margins_command_json({p.pb().name, p.pb().path, g.path, o.type}, *r));
  py::dict f;
  f["omega"] = array_of(fr.omega);
  py::array_t<std::complex<double>> L(static_cast<py::ssize_t>(fr.L.size()));
  std::copy(fr.L.begin(), fr.L.end(), L.mutable_data());
  f["L"] = L;
  f["mag_db"] = array_of(fr.mag_db);
  f["phase_deg"] = array_of(fr.phase_deg);
  f["sensitivity_db"] = array_of(fr.sensitivity_db);
  d["frequency_response"] = f;
  return d;
}

// The export job: the file's text, with the verdict of the problem when one is given (export's own code path).
py::dict export_py(const GainsFile& g, const std::string& format, const std::optional<PyProblem>& p,
                   const std::string& name, const std::string& controller_type, const std::string& joints,
                   std::optional<double> ld) {
  ExportOptions o;
  o.format = format;
  o.name = name;
  o.ros2_type = controller_type;
  o.joints = joints;
  o.ld = ld;
  std::optional<ExportResult> r;
  {
    py::gil_scoped_release nogil;
    r = run_export_job(g, p ? p->setup.get() : nullptr, o);
  }
  py::dict d;
  d["text"] = r->text;
  d["certified"] = r->certified();
  d["verdict"] = r->provenance.verdict ? py::object(to_python(verdict_json(r->provenance.verdict->verdict)))
                                       : py::object(py::none());
  return d;
}

void bind_theorem(py::module_& m) {
  m.def("certify", &certify_py, py::arg("problem"), py::arg("gains"), py::arg("controller") = py::none(),
        py::arg("ld") = py::none(), py::arg("vm") = py::none(), py::arg("bounds") = py::none(),
        py::arg("simulate") = false, py::arg("margins") = true, py::arg("pm") = py::none(), py::arg("gm") = py::none(),
        py::arg("ms") = py::none(), py::arg("extra_delay") = py::none(), py::arg("falsify_budget") = 0,
        "The certificate (deltatune-certificate/1) with its verdict, the document `certify --json` prints.");
  m.def("margins", &margins_py, py::arg("problem"), py::arg("gains"), py::arg("controller") = py::none(),
        py::arg("bounds") = py::none(), py::arg("pm") = py::none(), py::arg("gm") = py::none(),
        py::arg("ms") = py::none(), py::arg("extra_delay") = py::none(), py::arg("points") = 400,
        "`margins --json`'s document, plus frequency_response: omega [rad/s] up to pi/T, the complex loop gain L, "
        "mag_db, phase_deg and sensitivity_db of the loop the figures draw.");
  m.def("export", &export_py, py::arg("gains"), py::arg("format"), py::arg("problem") = py::none(),
        py::arg("name") = "npdsmc_controller", py::arg("controller_type") = "", py::arg("joints") = "",
        py::arg("ld") = py::none(),
        "The export job: {'text': the file `deltatune export` writes (ros2, json or header), 'certified', 'verdict' "
        "(with a problem: certify's verdict object, else None)}.");
}

// ---- tune

struct PyTuneResult {
  std::shared_ptr<const TuneJobResult> run;
  std::string problem;  ///< the problem's name (the gains file's note names it)
  std::string note;     ///< the gains file's note (empty when no feasible gain set was found)
  bool keyboard_interrupt = false;
  const TuneSummary& s() const { return run->summary; }
};

GainsFile tuned_gains(const PyTuneResult& r) {
  GainsFile g;
  g.si = g.user = r.s().best;
  g.controller = r.run->cfg.controller;
  g.note = r.note;
  g.feedforward = r.run->cfg.feedforward;
  return g;
}

void save_tuned(const PyTuneResult& r, const std::string& path) {
  if (!r.s().feasible)
    throw InputError(fmt::format("{}: no gains file: the tune found no feasible gain set; tightest: {}", path,
                                 r.s().tightest));
  write_file_atomic(path, gains_to_yaml(r.s().best, r.run->cfg.controller, r.note, r.run->cfg.feedforward, path));
}

// The history as columns: eval, cost, feasible, skipped, wall_s (n,), values (n, free gains), constraints (n, m),
// phase (list), and the names of the value and constraint columns.
py::dict tune_history(const PyTuneResult& r) {
  const std::vector<Evaluation>& h = r.s().history;
  const std::size_t nv = r.run->cfg.free.size(), nc = r.s().constraint_names.size();
  py::array_t<long> eval(static_cast<py::ssize_t>(h.size()));
  py::array_t<bool> feasible(static_cast<py::ssize_t>(h.size())), skipped(static_cast<py::ssize_t>(h.size()));
  py::array_t<double> values({h.size(), nv}), constraints({h.size(), nc});
  std::vector<double> cost, wall;
  py::list phase;
  for (std::size_t i = 0; i < h.size(); ++i) {
    eval.mutable_data()[i] = h[i].index;
    feasible.mutable_data()[i] = h[i].feasible;
    skipped.mutable_data()[i] = h[i].skipped;
    for (std::size_t k = 0; k < nv; ++k) values.mutable_data()[i * nv + k] = h[i].values[k];
    for (std::size_t k = 0; k < nc; ++k)
      constraints.mutable_data()[i * nc + k] = k < h[i].constraints.size() ? h[i].constraints[k] : NAN;
    cost.push_back(h[i].cost);
    wall.push_back(h[i].wall_s);
    phase.append(h[i].phase);
  }
  py::list names;
  for (const FreeGain& f : r.run->cfg.free) names.append(tunable_name(f.index));
  py::dict d;
  d["eval"] = eval;
  d["phase"] = phase;
  d["values"] = values;
  d["value_names"] = names;
  d["cost"] = array_of(cost);
  d["constraints"] = constraints;
  d["constraint_names"] = r.s().constraint_names;
  d["feasible"] = feasible;
  d["skipped"] = skipped;
  d["wall_s"] = array_of(wall);
  return d;
}

// Margin targets replacing the config's (each switches constraints.margins on).
struct MarginOverrides {
  std::optional<double> pm, gm, ms;
  std::optional<int> extra_delay;
};

TuneJobOptions tune_options(const PyProblem& p, const std::optional<std::string>& config, std::uint64_t seed,
                            std::optional<long> budget, int threads, const std::optional<std::string>& controller,
                            const std::optional<std::string>& bounds, const MarginOverrides& mo) {
  TuneJobOptions o;
  o.pm_deg = mo.pm;
  o.gm_db = mo.gm;
  o.ms = mo.ms;
  o.extra_delay = mo.extra_delay;
  o.config_path = config ? *config : resolve_data_path("configs/tune-default.yaml");
  o.config = load_tune_config(o.config_path, p.pb().robot.gear_ratio);
  if (controller) o.controller = controller_of(controller, GainsFile{});
  if (budget && (*budget < 1 || *budget > kMaxTuneBudget))  // 0 is the job's "the config's": None says that here
    throw InputError(fmt::format("budget {}: expected 1 to {} evaluations (None for the config's budget)", *budget,
                                 kMaxTuneBudget));
  o.budget = budget.value_or(0);
  o.threads = threads;
  o.seed = seed;
  if (bounds) o.bounds_file = load_bounds(*bounds);
  o.with_evidence = true;
  return o;
}

PyTuneResult tune_py(const PyProblem& p, const std::optional<std::string>& config, std::uint64_t seed,
                     std::optional<long> budget, int threads, const std::optional<std::string>& controller,
                     const std::optional<std::string>& bounds, std::optional<double> pm, std::optional<double> gm,
                     std::optional<double> ms, std::optional<int> extra_delay, const py::object& progress) {
  TuneJobOptions o = tune_options(p, config, seed, budget, threads, controller, bounds, {pm, gm, ms, extra_delay});
  Interrupt irq;
  o.stop = &irq.stop;
  o.progress = [&irq, &progress](long evals, long total, double best, bool feasible, double wall) {
    irq.check(progress, evals, total, best, feasible, wall);
  };
  auto run = std::make_shared<TuneJobResult>();
  {
    py::gil_scoped_release nogil;
    *run = run_tune_job(*p.setup, o);
  }
  irq.rethrow_user_error();
  PyTuneResult r{run, p.pb().name, "", irq.keyboard};
  if (run->summary.feasible) r.note = tuned_gains_note(r.problem, run->summary);
  return r;
}

void bind_tune(py::module_& m) {
  py::class_<PyTuneResult>(m, "TuneResult", "A tune job's result: the best gains, the history, the re-check.")
      .def_property_readonly("gains", &tuned_gains, "The best gain set (feasible if any), with the gains file's note.")
      .def_property_readonly("feasible", [](const PyTuneResult& r) { return r.s().feasible; })
      .def_property_readonly("termination",
                             [](const PyTuneResult& r) { return std::string(to_string(r.s().termination)); })
      .def_property_readonly("interrupted", [](const PyTuneResult& r) { return r.keyboard_interrupt; },
                             "Ctrl-C stopped the search (termination 'interrupted'; the best so far is kept).")
      .def_property_readonly("evaluations", [](const PyTuneResult& r) { return r.s().evaluations; })
      .def_property_readonly("seed", [](const PyTuneResult& r) { return r.s().seed; })
      .def_property_readonly("cost", [](const PyTuneResult& r) { return r.s().best_result.cost; }, "[m]")
      .def_property_readonly("message", [](const PyTuneResult& r) { return r.s().message; })
      .def_property_readonly("tightest", [](const PyTuneResult& r) { return r.s().tightest; })
      .def_property_readonly("certified", [](const PyTuneResult& r) { return r.run->certificate.holds; },
                             "The theorem's re-check of the result holds (certify's code).")
      .def_property_readonly("history", &tune_history)
      .def_property_readonly("summary", [](const PyTuneResult& r) {
        return to_python(tune_json(r.problem, *r.run, {}, TuneJsonFiles{}));
      }, "`tune --json`'s document (gains_file empty: nothing is written).")
      .def("save", &save_tuned, py::arg("path"), "The gains file, byte for byte what `tune --out PATH` writes.")
      .def("save_history", [](const PyTuneResult& r, const std::string& path) {
        write_file_atomic(path, tune_history_csv(r.s(), r.run->cfg));
      }, py::arg("path"), "What `tune --history PATH` writes.");
  m.def("tune", &tune_py, py::arg("problem"), py::arg("config") = py::none(), py::arg("seed") = 1,
        py::arg("budget") = py::none(), py::arg("threads") = 1, py::arg("controller") = py::none(),
        py::arg("bounds") = py::none(), py::arg("pm") = py::none(), py::arg("gm") = py::none(),
        py::arg("ms") = py::none(), py::arg("extra_delay") = py::none(), py::arg("progress") = py::none(),
        "The tune job (configs/tune-default.yaml by default). progress(evals, budget, best_cost, feasible, wall_s) "
        "is called after every evaluation; Ctrl-C stops the search and returns the best so far.");
}

// ---- fit

// A dict of arrays as a log's text: t (n,), q (n, 3) [rad], optional tau (n, 3) [N m], dq (n, 3) [rad/s] and
// qd (n, 3) [rad], SI joint side; the log reader then checks it as it checks a file.
using LogArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::string log_text(const py::dict& d) {
  const auto col = [&](const char* k, int w) -> std::optional<LogArray> {
    if (!d.contains(k)) return std::nullopt;
    auto a = LogArray::ensure(d[k]);
    if (!a || (w == 1 ? a.ndim() != 1 : (a.ndim() != 2 || a.shape(1) != 3)))
      throw InputError(fmt::format("log[\"{}\"]: expected an array of shape {}", k, w == 1 ? "(n,)" : "(n, 3)"));
    return a;
  };
  const auto t = col("t", 1), q = col("q", 3), tau = col("tau", 3), dq = col("dq", 3), qd = col("qd", 3);
  if (!t || !q) throw InputError("log: expected the arrays t (n,) and q (n, 3), with tau, dq, qd (n, 3) optional");
  const py::ssize_t n = t->shape(0);
  std::string out = "t,q1,q2,q3";
  const std::pair<const char*, const std::optional<LogArray>*> extra[] = {{"tau", &tau}, {"dq", &dq}, {"qd", &qd}};
  for (const auto& [name, a] : extra) {
    if (!*a) continue;
    for (int i = 1; i <= 3; ++i) out += fmt::format(",{}{}", name, i);
  }
  out += "\n";
  for (const auto* a : {&q, &tau, &dq, &qd})
    if (*a && (*a)->shape(0) != n) throw InputError("log: every array must have as many rows as t");
  for (py::ssize_t k = 0; k < n; ++k) {
    out += fmt::format("{:.17g}", t->at(k));
    for (const auto* a : {&q, &tau, &dq, &qd})
      if (*a)
        for (int i = 0; i < 3; ++i) out += fmt::format(",{:.17g}", (*a)->at(k, i));
    out += "\n";
  }
  return out;
}

struct PyFitResult {
  FitSummary summary;
  std::string problem_file;
  FitJsonCommand command;
};

FitOptions fit_options(const PyProblem& p, const std::string& identify, double quantile, int window, int order,
                       const std::string& loss, const std::string& torque_hold, const std::string& periodic) {
  FitOptions o;
  o.filter = {window, order};
  o.identify = parse_identify_list(identify);
  o.loss = parse_robust_loss(loss);
  parse_periodic(periodic, o);
  if (torque_hold != "zoh" && torque_hold != "sample")
    throw InputError(fmt::format("torque_hold {}: expected zoh or sample", torque_hold));
  o.torque_hold = torque_hold == "zoh" ? InputHold::zoh : InputHold::sample;
  o.quantile = quantile;
  o.coulomb_velocity = p.pb().plant.coulomb_velocity;
  o.torque_limit = p.pb().plant.loop.torque_limit;
  if (std::string err; !o.IsValid(&err)) throw InputError(err);
  return o;
}

PyFitResult fit_py(const py::object& log, const PyProblem& p, const std::string& identify, double quantile, int window,
                   int order, const std::string& loss, const std::string& torque_hold, const std::string& periodic,
                   double safety, bool resample, bool exclude_glitches) {
  FitJobOptions jo;  // as `fit` builds them: the job reads the log with the problem's ranges and puts V_m's margin on
  jo.fit = fit_options(p, identify, quantile, window, order, loss, torque_hold, periodic);
  jo.safety = safety;
  jo.resample = resample;
  jo.exclude_glitches = exclude_glitches;
  const bool is_dict = py::isinstance<py::dict>(log);
  if (is_dict) jo.log_text = log_text(log.cast<py::dict>());
  jo.log = is_dict ? std::string("log") : py::str(log).cast<std::string>();
  if (std::string err; !jo.IsValid(&err)) throw InputError(err);
  Interrupt irq;
  jo.fit.progress = [&irq](const FitProgress&) {
    irq.check(py::object());  // no callback: the signal check only
    return !irq.stop.load();
  };
  bool interrupted = false;
  PyFitResult r{{}, p.pb().path, {p.pb().path, torque_hold, periodic, ""}};
  {
    py::gil_scoped_release nogil;
    try {
      r.summary = run_fit_job(*p.setup, jo);
    } catch (const FitInterrupted&) {
      interrupted = true;
    }
  }
  if (interrupted) {
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw py::error_already_set();
  }
  return r;
}

void bind_fit(py::module_& m) {
  py::class_<PyFitResult>(m, "FitResult", "A fit of a log: identified parameters and the theorem's bounds.")
      .def_property_readonly("success", [](const PyFitResult& r) {
        return r.summary.termination == FitSummary::Termination::success;
      })
      .def_property_readonly("message", [](const PyFitResult& r) { return r.summary.message; })
      .def_property_readonly("warnings", [](const PyFitResult& r) { return r.summary.warnings; })
      .def_property_readonly("report", [](const PyFitResult& r) { return r.summary.FullReport(); },
                             "The text `fit` prints.")
      .def_property_readonly("summary", [](const PyFitResult& r) { return to_python(fit_json(r.summary, r.command)); },
                             "`fit --json`'s document (deltatune-fit/1).")
      .def("save", [](const PyFitResult& r, const std::string& path) {
        if (r.summary.termination != FitSummary::Termination::success)
          throw InputError(fmt::format("{}: no bounds file: the fit failed: {}", path, r.summary.message));
        write_file_atomic(path, bounds_to_yaml(fit_bounds_file(r.summary, r.problem_file)));
      }, py::arg("path"), "The bounds file `fit --out PATH` writes (certify/tune bounds=, Gains.set_feedforward).");
  const FitOptions d;
  m.def("fit", &fit_py, py::arg("log"), py::arg("problem"), py::arg("identify") = "all", py::arg("quantile") = 0.999,
        py::arg("window") = d.filter.window, py::arg("order") = d.filter.order, py::arg("loss") = "huber",
        py::arg("torque_hold") = "zoh", py::arg("periodic") = "auto", py::arg("safety") = kFitVmSafety,
        py::arg("resample") = false, py::arg("exclude_glitches") = false,
        "Fits a log: a CSV path (as `fit` reads it) or a dict of SI arrays t (n,), q, and optionally tau, dq, qd "
        "(n, 3). Ctrl-C raises KeyboardInterrupt.");
}

// ---- falsify

py::object falsify_py(const PyProblem& p, const GainsFile& g, long budget, std::uint64_t seed,
                      const std::string& method, int threads, const std::optional<std::string>& controller,
                      const py::object& progress) {
  if (budget < 1 || budget > kMaxFalsifyBudget)
    throw InputError(fmt::format("budget {}: expected 1 to {} evaluations", budget, kMaxFalsifyBudget));
  if (threads < 1 || threads > kMaxTuneThreads)
    throw InputError(fmt::format("threads {}: expected 1 to {}", threads, kMaxTuneThreads));
  const ControllerType type = controller_of(controller, g);
  FalsifyOptions o;
  o.budget = budget;
  o.seed = seed;
  o.threads = threads;
  try {
    o.method = parse_falsify_method(method);
  } catch (const std::invalid_argument& e) {
    throw InputError(std::string("method: ") + e.what());
  }
  Interrupt irq;
  o.stop = &irq.stop;
  o.progress = [&irq, &progress](long evals, long total, double worst, double wall) {
    irq.check(progress, evals, total, worst, wall);
  };
  const FalsifyTarget target = falsify_target(*p.setup, type, g.si, g.feedforward);
  std::optional<FalsifyResult> r;
  std::optional<SampleStatistics> samples;
  {
    py::gil_scoped_release nogil;
    r = falsify(target, o);
    if (p.pb().monte_carlo.count > 0 && r->termination != FalsifyTermination::interrupted)
      samples = sample_statistics(*p.setup, type, g.si, g.feedforward, target.spec, nullptr);
  }
  irq.rethrow_user_error();
  const FalsifyJsonCommand c{p.pb().name, p.pb().path, g.path, "", type, budget};
  return to_python(falsify_json(c, target, *r, nullptr, samples ? &*samples : nullptr));
}

void bind_falsify(py::module_& m) {
  m.def("falsify", &falsify_py, py::arg("problem"), py::arg("gains"), py::arg("budget") = 2000, py::arg("seed") = 1,
        py::arg("method") = "nlopt", py::arg("threads") = 1, py::arg("controller") = py::none(),
        py::arg("progress") = py::none(),
        "Searches the problem's uncertainty set for the plant that breaks its spec: `falsify --json`'s document. "
        "Ctrl-C stops the search and returns the worst case so far.");
}

}  // namespace

PYBIND11_MODULE(_deltatune, m) {
  m.doc() = "deltatune's library jobs (docs/python.md)";
  m.attr("__version__") = "0.1.0";
  // Created once and kept for the life of the process (the translator below raises it).
  static py::handle input_error = py::exception<InputError>(m, "InputError", PyExc_ValueError).release();
  input_error.attr("__module__") = "deltatune";
  py::register_exception_translator([](std::exception_ptr e) {
    try {
      if (e) std::rethrow_exception(e);
    } catch (const InputError& x) {
      PyErr_SetString(input_error.ptr(), one_line(x.what()).c_str());
    } catch (const std::invalid_argument& x) {
      PyErr_SetString(input_error.ptr(), one_line(x.what()).c_str());
    } catch (const OutputError& x) {
      PyErr_SetString(PyExc_OSError, one_line(x.what()).c_str());
    }
  });
  bind_problem(m);
  bind_gains(m);
  bind_run(m);
  bind_theorem(m);
  bind_tune(m);
  bind_fit(m);
  bind_falsify(m);
}
