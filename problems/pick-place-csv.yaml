# The pick-and-place cycle of pick-place-cycle.yaml given as a planner's CSV instead of segments (every key and
# its unit: problems/README.md, "A path from a file"). The CSV holds the desired plate positions every 4 ms in mm,
# rounded to 1 um, made from `deltatune simulate problems/pick-place-cycle.yaml --out out/ppc` (its trace.csv
# columns t, xd, yd, zd, every 4th row; the awk line is in the README). The tool interpolates it with a C2 spline
# and samples it at the 1 ms control period.
name: pick-place-csv
description: The Adept cycle of pick-place-cycle.yaml read from a planner's CSV (4 ms samples, mm)

robot: {from: paper-case1.yaml}

control:
  period: 0.001
  substeps: 1
  integrator: verlet

plant:
  torque_limit: 3.4
  delay_steps: 1
  delay_kind: computation

trajectory:
  file: pick-place-cycle-planner.csv   # relative to this file's folder
  space: cartesian
  max_condition: 10

scenarios:
  - name: nominal
  - name: product_50g
    plant: {payload: 0.050}
  - name: friction
    plant: {viscous: 0.01, coulomb: 0.05}
  - name: noise_encoder
    plant: {encoder_counts: 4096, disturbance: {kind: noise, amplitude: 0.05, bandwidth: 20, seed: 7}}
  - name: one_more_delay
    plant: {delay_steps: 2}
