# The standard Delta benchmark, the "Adept cycle": 25 mm up, 305 mm across, 25 mm down, and back, with a stop at
# each end for the gripper. Every key and its unit: problems/README.md. All values SI, joint side.
name: pick-place-cycle
description: Adept cycle (25 / 305 / 25 mm) at z = -0.42 m with blended corners, the paper-case1 robot, 50 g products

robot: {from: paper-case1.yaml}   # the robot of the paper cases (problems/README.md, "Reusing a robot")

control:
  period: 0.001             # T_s [s]: 1 kHz, as the paper cases
  substeps: 1
  integrator: verlet

plant:                      # as paper-case1: one period of computation delay, 3.4 N m joint-side torque limit
  torque_limit: 3.4
  delay_steps: 1
  delay_kind: computation

trajectory:
  # The cycle at z = -0.42 m (pick and place) and -0.395 m (transfer), centred on the axis: `deltatune workspace
  # problems/pick-place-cycle.yaml` shows every point within 0.27 m of the axis reachable there with cond J <= 10,
  # and the ends of the 305 mm stroke lie 0.1525 m out. The corners between the vertical and horizontal moves are
  # rounded with a 10 mm radius (at most 12.5 mm fits: half of the 25 mm strokes), so the robot only stops at the
  # pick and place points, for 20 ms each (a vacuum gripper's release or grip).
  start: [-0.1525, 0.0, -0.42]
  v_max: 3.0                # [m/s]
  # [m/s^2] on the whole acceleration (tangential and centripetal). The theorem's (15) bounds it: H must exceed
  # l_d + alpha beta_2 (the trajectory term grows with the acceleration) and cannot exceed the 3.4 N m torque limit.
  # With the 50 g product, `deltatune tune` finds no certified gains at 30 m/s^2 ((15) short by 0.14 N m), gains
  # with H at the limit and 0.015 N m to spare at 25, and 0.45 N m to spare at 20 (README, "The pick-and-place cycle").
  a_max: 20.0
  blend_radius: 0.010       # [m]
  hold_start: 0.0
  hold_end: 0.1             # [s] rest after the cycle so that the final error settles
  max_condition: 10
  segments:
    - {type: line, to: [-0.1525, 0.0, -0.395]}
    - {type: line, to: [0.1525, 0.0, -0.395]}
    - {type: line, to: [0.1525, 0.0, -0.42], dwell: 0.02}   # place
    - {type: line, to: [0.1525, 0.0, -0.395]}
    - {type: line, to: [-0.1525, 0.0, -0.395]}
    - {type: line, to: [-0.1525, 0.0, -0.42]}               # back at the pick point

scenarios:                  # the first is the nominal one
  - name: nominal
  - name: product_50g       # a 50 g product the model does not know about, held for the whole cycle (the worst case)
    plant: {payload: 0.050}
  - name: friction
    plant: {viscous: 0.01, coulomb: 0.05}
  - name: noise_encoder
    plant: {encoder_counts: 4096, disturbance: {kind: noise, amplitude: 0.05, bandwidth: 20, seed: 7}}
  - name: one_more_delay    # one period more delay than the plant: gains must not be fragile
    plant: {delay_steps: 2}
