#!/usr/bin/env python3
"""Gain study: how much tracking accuracy a phase-margin target costs on the paper's case 1.

For each phase-margin target the tune job searches the NPD-SMC gains (a small budget, a fixed seed), then the tuned
gains are simulated on every scenario of the problem. Prints a table and draws the nominal RMSE and the worst RMSE
over the scenarios against the target (out/python/gain_study.png).

  PYTHONPATH=build/python MPLBACKEND=Agg python3 examples/python/gain_study.py
"""
from pathlib import Path

import matplotlib.pyplot as plt

import deltatune as dt

ROOT = Path(__file__).resolve().parents[2]  # the source tree: problems/ and configs/
OUT = Path("out/python")
OUT.mkdir(parents=True, exist_ok=True)

pb = dt.Problem.load(str(ROOT / "problems/paper-case1.yaml"))
targets = [35, 40, 45, 50]  # phase margin [deg]
rows = []
print(f"{'PM target deg':>13} {'feasible':>8} {'worst PM deg':>12} {'nominal RMSE mm':>15} {'worst RMSE mm':>13}")
for pm in targets:
    res = dt.tune(pb, budget=400, seed=3, pm=pm)
    if not res.feasible:
        print(f"{pm:>13} {'no':>8}   tightest: {res.tightest}")
        continue
    runs = dt.simulate_batch(pb, [res.gains], trace=False)[0]  # every scenario, in SIMD lanes
    nominal, worst = runs[0].rmse, max(r.rmse for r in runs)
    worst_pm = res.summary["margins"]["worst_pm_deg"]
    rows.append((pm, nominal, worst))
    print(f"{pm:>13} {'yes':>8} {worst_pm:>12.1f} {1e3 * nominal:>15.4f} {1e3 * worst:>13.4f}")

fig, ax = plt.subplots(figsize=(6, 4))
ax.plot([r[0] for r in rows], [1e3 * r[1] for r in rows], "o-", label="nominal scenario")
ax.plot([r[0] for r in rows], [1e3 * r[2] for r in rows], "s--", label="worst scenario")
ax.set_xlabel("phase margin target [deg]")
ax.set_ylabel("RMSE (34) [mm]")
ax.set_title(f"{pb.name}: tuned NPD-SMC, 400 evaluations, seed 3")
ax.grid(True)
ax.legend()
fig.tight_layout()
fig.savefig(OUT / "gain_study.png", dpi=120)
print(f"Wrote {OUT / 'gain_study.png'}")
