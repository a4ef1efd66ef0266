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

# What `deltatune falsify` searches, over the plant above (problems/README.md, "uncertainty set and specification").
# Each range says what the robot of the paper may meet that the nominal model does not have.
uncertainty:
  payload: [0.0, 0.06]            # [kg] the product (50 g) and 20 % more: a heavier batch or a wet gripper
  plate_mass_scale: [0.8, 1.2]    # [-] Table 1 masses +-20 %: screws, bearings, glue not weighed
  arm_mass_scale: [0.8, 1.2]      # [-] same for the upper arms and elbows
  motor_inertia_scale: [0.5, 2.0] # [-] the rotor inertia is not in the paper: a factor 2 either way
  viscous: [0.0, 0.02]            # [N m s/rad] joint side, every joint: belt and bearing drag
  coulomb: [0.0, 0.1]             # [N m] joint side, every joint: up to 3 % of the torque limit
  delay_steps: [1, 2]             # [periods] the computation delay, and one more (a late servo cycle)
  encoder_counts: [0, 4096]       # ideal sensor, or a 4096-count incremental encoder on the motor
  disturbance:                    # one family at a time, joint side, the same on every joint
    sine: {amplitude: [0.0, 0.2], frequency: [0.5, 10.0], phase: [0.0, 6.2832]}   # [N m], [Hz], [rad]
    step: {amplitude: [-0.2, 0.2], onset: [0.0, 0.5]}                              # [N m], [s]
    noise: {amplitude: [0.0, 0.05], bandwidth: [5.0, 50.0]}                        # [N m] std, [Hz]
  initial_error: [-0.005, 0.005]  # [rad] per joint: homing error at the start (0.3 deg)

# What every plant of the set must give: a placing error of at most 2 mm anywhere on the cycle after the start
# transient (a 2 mm gripper tolerance), and an RMSE of at most 1.5 mm.
spec:
  rmse: 0.0015                    # [m] RMSE (34) over the run
  max_error: 0.002                # [m] after the first 0.1 s (the initial error's transient)
  settle_time: 0.1                # [s] the start transient of the initial error
  max_saturated_fraction: 0.01    # [-] at most 1 % of the control steps at the torque limit
