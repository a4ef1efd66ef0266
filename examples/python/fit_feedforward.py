#!/usr/bin/env python3
"""Fit -> feedforward -> simulate: identify the plant from a logged run, then feed the identified model forward.

1. An "experiment": the excitation path of problems/fit-excitation.yaml on its test plant (friction the nominal
   model lacks), simulated with feedback only; its trace is the log.
2. fit(): the log as a dict of numpy arrays (t, q, tau, dq, qd in SI) -> identified parameters and the theorem's
   bounds, saved as a bounds file (out/python/fitted-bounds.yaml).
3. The same gains with inverse-dynamics feedforward from the fitted model, simulated on the same plant: the tracking
   error with and without it (out/python/fit_feedforward.png).

  PYTHONPATH=build/python MPLBACKEND=Agg python3 examples/python/fit_feedforward.py
"""
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import deltatune as dt

ROOT = Path(__file__).resolve().parents[2]
OUT = Path("out/python")
OUT.mkdir(parents=True, exist_ok=True)

pb = dt.Problem.load(str(ROOT / "problems/fit-excitation.yaml"))
gains = dt.Gains.load(str(ROOT / "configs/fit-excitation-gains.yaml"), pb)

log = dt.simulate(pb, gains, scenario="test_plant")
fit = dt.fit({"t": log.t, "q": log.q, "tau": log.tau, "dq": log.qdot, "qd": log.q_d}, pb)
if not fit.success:
    raise SystemExit(f"fit failed: {fit.message}")
print(fit.message)
for p in fit.summary["identification"]["parameters"]:
    print(f"  {p['name']:<10} {p['value']:>12.6g} {p['unit']:<10} (nominal {p['nominal']:.6g}, {p['status']})")
bounds = OUT / "fitted-bounds.yaml"
fit.save(str(bounds))

ff = dt.Gains.load(str(ROOT / "configs/fit-excitation-gains.yaml"), pb)
ff.set_feedforward("inverse_dynamics", str(bounds))
runs = {"feedback only": log, "+ fitted inverse dynamics": dt.simulate(pb, ff, scenario="test_plant")}

fig, ax = plt.subplots(figsize=(7, 4))
for label, run in runs.items():
    print(f"{label:<26} RMSE {1e3 * run.rmse:.4f} mm, peak torque {run.peak_torque:.3f} N m")
    ax.plot(run.t, 1e3 * np.linalg.norm(run.x - run.x_d, axis=1), label=f"{label} ({1e3 * run.rmse:.3f} mm RMSE)")
ax.set_xlabel("t [s]")
ax.set_ylabel("|x - x_d| [mm]")
ax.set_title(f"{pb.name}, scenario test_plant")
ax.grid(True)
ax.legend()
fig.tight_layout()
fig.savefig(OUT / "fit_feedforward.png", dpi=120)
print(f"Wrote {bounds} and {OUT / 'fit_feedforward.png'}")
