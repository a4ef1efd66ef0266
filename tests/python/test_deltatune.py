"""The Python module against the command line (the independent truth here: the CLI's own output for the same
inputs), closed forms on the arrays, and the error and Ctrl-C behaviour."""
import csv
import filecmp
import math
import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import deltatune as dt
from conftest import CLI, SOURCE, cli, cli_json

PROBLEM = "problems/paper-case1.yaml"
GAINS = "configs/tuned-paper-case1.yaml"
METRICS = ["rmse", "rmse_x", "rmse_y", "rmse_z", "max_error", "max_settled_error", "rms_torque", "peak_torque",
           "chattering", "saturated_fraction", "max_qdot_norm", "max_d_norm", "final_error"]


@pytest.fixture(scope="module")
def problem():
    os.chdir(SOURCE)
    return dt.Problem.load(PROBLEM)


@pytest.fixture(scope="module")
def gains(problem):
    return dt.Gains.load(GAINS, problem)


def test_problem_and_gains_fields(problem, gains):
    assert problem.name == "paper-case1" and problem.path == PROBLEM
    assert problem.scenarios[0] == "nominal" and "friction" in problem.scenarios
    assert problem.period == 1e-3
    assert gains.controller == "npdsmc"
    # The SI fields are what the CLI's JSON reports (gains_si of simulate --json).
    si = cli_json("simulate", PROBLEM, "--gains", GAINS)["gains_si"]
    for k in ["K_p0", "K_d0", "K_pmin", "K_pmax", "lambda", "alpha_1", "delta_2", "H"]:
        assert getattr(gains, k) == si[k], k


def test_gains_in_degrees_convert_to_si(problem):
    # configs/paper-npdsmc-degrees.yaml states the paper's gains in degrees: K_pmin [N m/deg] = K_pmin [N m/rad] *
    # pi / 180, so the SI values are the degree file's times 180 / pi.
    deg = dt.Gains.load("configs/paper-npdsmc-degrees.yaml", problem)
    raw = {}
    for line in open(SOURCE / "configs/paper-npdsmc-degrees.yaml"):
        key, _, value = line.partition(":")
        if key.strip() == "K_pmin" and value.split("#")[0].strip():
            raw["K_pmin"] = float(value.split("#")[0])
    assert deg.K_pmin == pytest.approx(raw["K_pmin"] * 180 / math.pi, rel=1e-12)


def test_gains_set_save_load(problem, gains, tmp_path):
    g = dt.Gains.load(GAINS, problem)
    g.K_p0 = 12.5
    g.H = 0.75
    g.note = "edited from Python"
    g.save(str(tmp_path / "g.yaml"))
    back = dt.Gains.load(str(tmp_path / "g.yaml"), problem)
    assert back.K_p0 == 12.5 and back.H == 0.75 and back.note == "edited from Python"
    assert back.K_d0 == gains.K_d0 and back.controller == "npdsmc"
    # The file simulates as the CLI reads it.
    run = dt.simulate(problem, back)
    assert run.rmse == cli_json("simulate", PROBLEM, "--gains", str(tmp_path / "g.yaml"))["metrics"]["rmse"]


def test_simulate_equals_cli(problem, gains):
    run = dt.simulate(problem, gains)
    j = cli_json("simulate", PROBLEM, "--gains", GAINS)
    assert run.summary == j  # the whole document
    assert set(j["metrics"]) <= set(METRICS)
    for k in j["metrics"]:  # to the last bit (JSON's shortest round-trip numbers)
        assert getattr(run, k) == j["metrics"][k], k
    assert run.status == "ok" and run.ok


def test_simulate_scenario_equals_cli(problem, gains):
    run = dt.simulate(problem, gains, scenario="friction", controller="npd")
    j = cli_json("simulate", PROBLEM, "--gains", GAINS, "--scenario", "friction", "--controller", "npd")
    assert run.summary == j
    assert run.rmse == j["metrics"]["rmse"]


def test_trace_shapes_units_and_csv(problem, gains, tmp_path):
    run = dt.simulate(problem, gains)
    n = run.steps
    assert run.t.shape == (n,)
    for col in ["q", "q_d", "tau", "x", "x_d", "qdot", "qdot_d", "d", "s"]:
        assert getattr(run, col).shape == (n, 3), col
    assert run.tau_ff.shape == (0, 3)  # no feedforward
    assert np.allclose(np.diff(run.t), problem.period, rtol=0, atol=1e-12)  # one row per control period [s]
    e = np.linalg.norm(run.x - run.x_d, axis=1)  # metres: RMSE (34) recomputed from the arrays
    assert math.sqrt(np.mean(e ** 2)) == pytest.approx(run.rmse, rel=1e-12)
    assert e.max() == pytest.approx(run.max_error, rel=1e-12)
    assert np.abs(run.tau).max() == pytest.approx(run.peak_torque, rel=1e-12)  # N m, joint side
    assert np.abs(run.tau).max() <= problem.torque_limit
    # The same samples as the CLI's trace.csv (printed to its precision).
    cli("simulate", PROBLEM, "--gains", GAINS, "--out", str(tmp_path))
    rows = list(csv.DictReader(open(tmp_path / "trace.csv")))
    assert len(rows) == n
    q1 = np.array([float(r["q1"]) for r in rows])
    tau3 = np.array([float(r["tau3"]) for r in rows])
    assert np.allclose(q1, run.q[:, 0], rtol=1e-8, atol=1e-12)
    assert np.allclose(tau3, run.tau[:, 2], rtol=1e-8, atol=1e-12)
    with pytest.raises(AttributeError, match="no trace"):
        dt.simulate(problem, gains, trace=False).q


def test_batch_equals_single_runs(problem, gains):
    other = dt.Gains.load("configs/paper-npdsmc.yaml", problem)
    scenarios = problem.scenarios
    runs = dt.simulate_batch(problem, [gains, other], scenarios, trace=True)
    assert len(runs) == 2 and all(len(r) == len(scenarios) for r in runs)
    for g, row in zip([gains, other], runs):
        for name, b in zip(scenarios, row):
            s = dt.simulate(problem, g, scenario=name)
            assert b.status == s.status, name
            for k in METRICS:
                assert getattr(b, k) == getattr(s, k), (name, k)
            assert np.array_equal(b.q, s.q) and np.array_equal(b.tau, s.tau), name


def test_certify_equals_cli(problem, gains):
    assert dt.certify(problem, gains) == cli_json("certify", PROBLEM, "--gains", GAINS)
    assert dt.certify(problem, gains, simulate=True) == cli_json("certify", PROBLEM, "--gains", GAINS, "--simulate")
    paper = "configs/paper-npdsmc.yaml"
    got = dt.certify(problem, dt.Gains.load(paper, problem), margins=False)
    assert got == cli_json("certify", PROBLEM, "--gains", paper, "--margins", "off", expect=1)


def test_export_equals_cli(problem, gains):
    for fmt in ("ros2", "json", "header"):
        e = dt.export(gains, fmt, problem)
        assert e["text"] == cli("export", GAINS, "--format", fmt, "--problem", PROBLEM)[0]
        assert e["certified"] is dt.certify(problem, gains)["verdict"]["holds"]
        assert e["verdict"] == dt.certify(problem, gains)["verdict"]
    bare = dt.export(gains, "header")
    assert bare["verdict"] is None and bare["certified"] is False
    assert bare["text"] == cli("export", GAINS, "--format", "header")[0]
    with pytest.raises(dt.InputError, match="--format xml: expected ros2, json or header"):
        dt.export(gains, "xml", problem)


def test_margins_equal_cli_and_frequency_response(problem, gains):
    m = dt.margins(problem, gains)
    fr = m.pop("frequency_response")
    assert m == cli_json("margins", PROBLEM, "--gains", GAINS)
    w, L = fr["omega"], fr["L"]
    assert w.shape == (400,) and L.shape == (400,) and L.dtype == np.complex128
    assert w[-1] == pytest.approx(math.pi / problem.period, rel=1e-15)  # up to the Nyquist frequency [rad/s]
    assert np.all(np.diff(w) > 0)
    assert np.allclose(fr["mag_db"], 20 * np.log10(np.abs(L)), rtol=1e-12)
    assert np.allclose(fr["sensitivity_db"], -20 * np.log10(np.abs(1 + L)), rtol=1e-9, atol=1e-9)


def test_tune_gains_file_byte_for_byte(problem, tmp_path):
    cli("tune", PROBLEM, "--budget", "400", "--seed", "3", "--out", str(tmp_path / "cli.yaml"),
        "--history", str(tmp_path / "cli.csv"))
    seen = []
    r = dt.tune(problem, budget=400, seed=3, progress=lambda *a: seen.append(a))
    assert r.feasible and r.termination != "interrupted" and not r.interrupted
    r.save(str(tmp_path / "py.yaml"))
    assert filecmp.cmp(tmp_path / "cli.yaml", tmp_path / "py.yaml", shallow=False)
    # The history: one row per evaluation, as the CLI's --history has them.
    h = r.history
    assert len(h["eval"]) == r.evaluations == 400 and len(seen) == 400
    assert h["values"].shape == (400, len(h["value_names"]))
    assert h["constraints"].shape == (400, len(h["constraint_names"]))
    rows = list(csv.DictReader(open(tmp_path / "cli.csv")))
    assert [float(x["cost"]) for x in rows] == pytest.approx(list(h["cost"]), rel=1e-9)
    # The best is the cheapest feasible evaluation; the summary is tune --json's.
    assert r.cost == min(h["cost"][h["feasible"]])
    s = r.summary
    j = cli_json("tune", PROBLEM, "--budget", "400", "--seed", "3", "--out", str(tmp_path / "cli2.yaml"))
    for k in ["gains_si", "cost", "feasible", "termination", "l_d", "certificate_holds", "evidence_holds", "margins"]:
        assert s[k] == j[k], k
    assert r.certified == j["certificate_holds"]


def test_input_errors_carry_the_cli_message(problem, gains, tmp_path):
    _, err = cli("simulate", "problems/no-such.yaml", expect=2)
    with pytest.raises(dt.InputError) as e:
        dt.Problem.load("problems/no-such.yaml")
    assert isinstance(e.value, ValueError)
    assert "deltatune: " + str(e.value) == err.strip()
    bad = tmp_path / "bad.yaml"
    bad.write_text(open(SOURCE / PROBLEM).read().replace("control:", "control:\n  periodd: 0.001", 1))
    _, err = cli("simulate", str(bad), expect=2)
    with pytest.raises(dt.InputError) as e:
        dt.Problem.load(str(bad))
    assert "deltatune: " + str(e.value) == err.strip()
    with pytest.raises(dt.InputError, match="no scenario named|scenario"):
        dt.simulate(problem, gains, scenario="nope")
    with pytest.raises(dt.InputError, match="budget 0: expected 1 to"):
        dt.tune(problem, budget=0)
    with pytest.raises(dt.InputError, match="controller"):
        dt.simulate(problem, gains, controller="pid")
    with pytest.raises(dt.InputError, match="^method: unknown method 'x'"):
        dt.falsify(problem, gains, budget=10, method="x")
    with pytest.raises(dt.InputError, match="^threads 0: expected 1 to 256"):
        dt.falsify(problem, gains, budget=10, threads=0)
    with pytest.raises(dt.InputError, match="l_d = -1: expected a bound"):
        dt.certify(problem, gains, ld=-1)
    with pytest.raises(dt.InputError, match=r"^vm 0.1: expected V_m >= "):
        dt.certify(problem, gains, vm=0.1)


def test_ctrl_c_during_tune_keeps_the_best():
    # A real SIGINT from a timer thread, in a child process (the test runner keeps its own handler).
    script = textwrap.dedent("""
        import os, signal, threading
        import deltatune as dt
        pb = dt.Problem.load("problems/paper-case1.yaml")
        threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGINT)).start()
        r = dt.tune(pb, budget=1000000, seed=3)
        h = r.history
        # The best so far: the cheapest feasible evaluation when there is one (else the least infeasible).
        kept = r.cost == min(h["cost"][h["feasible"]]) if h["feasible"].any() else not r.feasible
        print(r.termination, r.interrupted, r.evaluations, len(h["eval"]), kept)
    """)
    p = subprocess.run([sys.executable, "-c", script], cwd=SOURCE, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    termination, interrupted, evals, rows, kept = p.stdout.split()
    assert termination == "interrupted" and interrupted == "True"
    assert 0 < int(evals) < 1000000 and int(rows) == int(evals)
    assert kept == "True"


def test_ctrl_c_during_falsify_keeps_the_worst_so_far():
    script = textwrap.dedent("""
        import os, signal, threading
        import deltatune as dt
        pb = dt.Problem.load("problems/paper-case1.yaml")
        g = dt.Gains.load("configs/tuned-paper-case1.yaml", pb)
        threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()
        r = dt.falsify(pb, g, budget=1000000, seed=1)["result"]
        print(r["termination"], r["evaluations"], r["worst_rho"] is not None)
    """)
    p = subprocess.run([sys.executable, "-c", script], cwd=SOURCE, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    termination, evals, worst = p.stdout.split()
    assert termination == "interrupted" and 0 < int(evals) < 1000000 and worst == "True"


def test_jobs_release_the_gil(problem):
    # Python keeps running beside a tune in another thread: the job holds the GIL only inside its callback.
    done = threading.Event()
    worker = threading.Thread(target=lambda: (dt.tune(problem, budget=300, seed=1), done.set()))
    ticks = 0
    worker.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    worker.join()
    assert ticks > 20  # with the GIL held throughout, the loop would not run until the tune ends


def test_progress_exception_stops_and_propagates(problem):
    def progress(evals, budget, best, feasible, wall):
        if evals == 5:
            raise RuntimeError("enough")
    with pytest.raises(RuntimeError, match="enough"):
        dt.tune(problem, budget=300, seed=1, progress=progress)


def test_falsify_equals_cli(problem, gains):
    got = dt.falsify(problem, gains, budget=40, seed=2)
    j = cli_json("falsify", PROBLEM, "--gains", GAINS, "--budget", "40", "--seed", "2", expect=1)
    for doc in (got, j):  # timings differ from run to run
        doc["result"].pop("wall_s")
        doc["result"].pop("evaluations_per_s", None)
    assert got == j


@pytest.fixture(scope="module")
def excitation(tmp_path_factory):
    os.chdir(SOURCE)
    out = tmp_path_factory.mktemp("exc")
    cli("simulate", "problems/fit-excitation.yaml", "--gains", "configs/fit-excitation-gains.yaml", "--scenario",
        "test_plant", "--out", str(out))
    return out / "trace.csv"


def test_fit_file_equals_cli_and_dict_agrees(excitation, tmp_path):
    pb = dt.Problem.load("problems/fit-excitation.yaml")
    r = dt.fit(str(excitation), pb)
    assert r.success
    got, j = r.summary, cli_json("fit", str(excitation), "--problem", "problems/fit-excitation.yaml")
    assert got.pop("wall_time_s").keys() == j.pop("wall_time_s").keys()  # timings differ from run to run
    assert got == j
    r.save(str(tmp_path / "py.yaml"))
    cli("fit", str(excitation), "--problem", "problems/fit-excitation.yaml", "--out", str(tmp_path / "cli.yaml"))
    assert filecmp.cmp(tmp_path / "cli.yaml", tmp_path / "py.yaml", shallow=False)
    # The same log as arrays, straight from the run (full precision; trace.csv is rounded): the same fit closely.
    g = dt.Gains.load("configs/fit-excitation-gains.yaml", pb)
    run = dt.simulate(pb, g, scenario="test_plant")
    d = dt.fit({"t": run.t, "q": run.q, "tau": run.tau, "dq": run.qdot, "qd": run.q_d}, pb)
    assert d.success
    a, b = d.summary["identification"]["parameters"], r.summary["identification"]["parameters"]
    assert [x["name"] for x in a] == [x["name"] for x in b]
    for x, y in zip(a, b):
        assert x["status"] == y["status"], x["name"]
        assert x["value"] == pytest.approx(y["value"], rel=1e-4, abs=1e-9), x["name"]
    assert d.summary["bounds"]["l_d"]["value"] == pytest.approx(r.summary["bounds"]["l_d"]["value"], rel=1e-3)
    with pytest.raises(dt.InputError, match=r"shape \(n, 3\)"):
        dt.fit({"t": run.t, "q": run.q[:, 0]}, pb)


def test_readme_example_runs_and_prints_the_cli_numbers(tmp_path):
    # The README's "## From Python" block, run as written from a copy of the source tree's layout.
    readme = open(SOURCE / "README.md").read()
    section = readme[readme.index("## From Python"):]
    code = section[section.index("```python\n") + 10:section.index("\n```", section.index("```python\n"))]
    claim = section[section.index("prints `") + 8:]
    first, second = claim[:claim.index("`")], claim[claim.index("and `") + 5:]
    second = second[:second.index("`")]
    for d in ("problems", "configs"):
        os.symlink(SOURCE / d, tmp_path / d)
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                       env={**os.environ, "MPLBACKEND": "Agg", "PYTHONPATH": str(Path(dt.__file__).parents[1])},
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines() == [first, second]  # what the README says it prints
    assert (tmp_path / "out/tracking.png").stat().st_size > 0
    # ... and those are the command line's numbers: its gains file, and its simulate table's figures.
    text = cli("tune", PROBLEM, "--budget", "400", "--seed", "3", "--out", str(tmp_path / "cli.yaml"))[0]
    assert filecmp.cmp(tmp_path / "cli.yaml", tmp_path / "out/tuned.yaml", shallow=False)
    k_p0, h = first.split("K_p0 ")[1].split(", H ")
    assert first.startswith("budget True ") and f"K_p0 {k_p0}," in text and f", H {h}\n" in text
    table = cli("simulate", PROBLEM, "--gains", str(tmp_path / "cli.yaml"))[0]
    row = next(line for line in table.splitlines() if line.startswith("NPD-SMC")).split()
    rmse, max_err, peak = row[4], row[5], row[6]
    assert second == f"RMSE {rmse} mm, max error {max_err} mm, peak torque {peak} N m"
