# Paper case 1 with Table 1 read LITERALLY (docs/design.md §4): upper arm L_A = 0.380 m, forearm L_B = 0.205 m.
# Compare with paper-case1.yaml (the swapped reading, our default). Every key and its unit: problems/README.md.
#
# What differs from paper-case1.yaml, and why (found by trying, not by taste):
#   1. robot.upper_arm_length 0.380 and robot.forearm_length 0.205, as Table 1 prints them. Nothing else in the
#      robot changes: same radii (R = 0.165 m, r = 0.035 m), masses, motor and gear ratio.
#   2. The path is paper-case1's path moved 20 mm DOWN (every point z - 0.020 m): same shape, same lengths, same
#      timing. With these lengths and radii the robot has a parallel singularity (det A = 0, the forearms coplanar)
#      on a surface that crosses the workspace axis at z = -0.372 m, and paper-case1's path (z from -0.36 at the
#      top of its arc to -0.43 m) passes through it, so no value of max_condition makes it feasible: the loader
#      stops with "parallel singularity". Scanning vertical offsets in 5 mm steps (then 1 mm), the path loads
#      for offsets of -15 mm (max cond J = 59) or lower, and for +60 mm (cond 57) or higher. The closest offset
#      with cond J <= 40 is -16 mm (cond 42 is just over); we take the round -20 mm, where max cond J = 19.5.
#      (docs/design.md §4's "cond J up to 30 at z = -0.37" is of this order; with our radii the singular surface lies
#      exactly on the paper's start height.) Changing the radii instead does not help: R from 0.12 to 0.30 m
#      with r = 0.035 m all put a singularity on the unshifted path; only R - r ~ 0.065 m clears it (cond 22),
#      an implausibly small base.
#   3. trajectory.max_condition raised from 10 to 40: the shifted path reaches cond J = 19.5 near its start
#      (z = -0.39 m, closest to the singular surface) and 40 leaves a factor 2 for small edits of the path.
#   4. trajectory.torque_check off: near the singular surface the nominal model needs 3.49 N m at joint 3
#      (t = 0.245 s), above the 3.4 N m limit, so this path saturates the motors by construction.
# With the paper's gains all three controllers of `compare` finish this path; the z error is larger than in
# paper-case1 (the upper arm is 1.85x longer, so the same joint error moves the plate further, and J varies fast
# near the singular surface). Report whatever comes out; do not read it as the paper's robot, whose radii are
# unknown.
name: paper-case1-literal
description: Paper case 1 (a_max 15 m/s^2) with Table 1's arm lengths read literally; path moved 20 mm down to clear a parallel singularity

robot:
  # Table 1 as printed: upper arm 0.380 m, forearm 0.205 m (L_B / L_A = 0.54, unusual for a Delta robot).
  base_radius: 0.165        # R [m]: not in the paper; docs/design.md §4 default, as in paper-case1.yaml
  plate_radius: 0.035       # r [m]: not in the paper; docs/design.md §4 default
  upper_arm_length: 0.380   # L_A [m], Table 1 "upper arm" read literally
  forearm_length: 0.205     # L_B [m], Table 1 "forearm" read literally
  plate_mass: 0.042         # m_n [kg], Table 1
  upper_arm_mass: 0.098     # m_br [kg], Table 1 (I_arm defaults to m_br L_A^2 / 3 = 4.7e-3 kg m^2)
  forearm_mass: 0.028       # m_fb [kg] per arm (parallelogram pair), Table 1
  elbow_mass: 0.015         # m_c [kg], Table 1
  forearm_split: 0.6666666666666666  # rho: 2/3 of m_fb lumped at the elbow, 1/3 at the plate (Codourey)
  # Yaskawa Minertia UGTMEM-03 (30 W): rotor inertia of order 1.7e-6 kg m^2 (docs/design.md §4; not given in the paper)
  motor_inertia: 1.7e-6     # I_m [kg m^2], motor side; reflected I_m r_g^2 = 2.45e-4 kg m^2
  gear_ratio: 12            # r_g, belt transmission (paper §4)
  payload: 0.0              # [kg]
  gravity: 9.81             # [m/s^2]

control:
  period: 0.001             # T_s [s], paper §4: 1 ms
  substeps: 1               # integration steps per control period, as paper-case1.yaml
  integrator: verlet        # as paper-case1.yaml

plant:                      # the actual robot of the "nominal" scenario: the nominal model, motors saturating
  torque_limit: 3.4         # [N m] joint side: ~0.29 N m motor peak x r_g = 12 (docs/design.md §4, "Motor")
  # One period of computation delay: a real 1 kHz servo computes the torque from the sample it has just read, and
  # that torque acts from the next period on. Gains tuned without it sit on the stability edge of the real loop
  # (see README, "Robust gains"). The law compares q(k - 1) with q_d(k - 1) (problems/README.md, delay_kind).
  delay_steps: 1            # [control periods]
  delay_kind: computation

trajectory:
  # paper-case1's reading of Fig. 2 moved 20 mm down (see the header): from (0, 0, -0.39) m to (0, 0, -0.45) m
  # through a line, a semi-ellipse bulging upward and a line. Path length about 0.32 m, as in paper-case1.
  start: [0.0, 0.0, -0.39]
  v_max: 7.5                # [m/s] cap (never reached on segments this short)
  a_max: 15.0               # [m/s^2]
  profile: parabolic
  hold_start: 0.0
  hold_end: 0.2             # [s] rest at the end so that the final error settles
  max_condition: 40         # raised from 10: this path reaches cond J = 19.5 (header, point 3)
  torque_check: false       # the nominal model needs 3.49 N m > 3.4 N m here (header, point 4)
  segments:
    - {type: line, to: [-0.06, -0.03, -0.42]}
    - {type: semi_ellipse, to: [0.06, 0.03, -0.42], height: 0.04, bulge: [0, 0, 1]}
    - {type: line, to: [0.0, 0.0, -0.45]}

scenarios:                  # the same plant variants as paper-case1.yaml; the first is the nominal one
  - name: nominal
  - name: payload_30g
    plant: {payload: 0.030}
  - name: friction
    plant: {viscous: 0.01, coulomb: 0.05}
  - name: sine_disturbance
    plant: {disturbance: {kind: sine, amplitude: 0.2, frequency: 2.0}}
  - name: noise_encoder
    plant: {encoder_counts: 4096, disturbance: {kind: noise, amplitude: 0.05, bandwidth: 20, seed: 7}}
  - name: one_more_delay    # the nominal robot with one period more delay than the plant: gains must not be fragile
    plant: {delay_steps: 2}
