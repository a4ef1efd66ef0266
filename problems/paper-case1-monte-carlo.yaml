# Paper case 1 with a product line's spread of plants: 1000 sampled plants (`monte_carlo:`, problems/README.md,
# "Monte Carlo scenarios") beside the nominal one, for `certify --simulate` (what share of the robots meets the
# spec?) and for `tune` with `objective.aggregation: quantile` (configs/tune-monte-carlo.yaml).
name: paper-case1-monte-carlo
description: paper-case1 with 1000 sampled plants (payload, mass and inertia spread, friction, delay, sensor, a sine disturbance)

robot: {from: paper-case1.yaml}

control:
  period: 0.001             # T_s [s], paper §4: 1 ms
  substeps: 1               # integration steps per control period (see README: chosen on measured accuracy)
  integrator: verlet        # velocity Verlet, one dynamics evaluation per period: RMSE within 0.01% of rk4 x 10 (README)

plant:                      # the actual robot of the "nominal" scenario: the nominal model, motors saturating
  torque_limit: 3.4         # [N m] joint side: ~0.29 N m motor peak x r_g = 12 (docs/design.md §4, "Motor")
  # One period of computation delay: a real 1 kHz servo computes the torque from the sample it has just read, and
  # that torque acts from the next period on. Gains tuned without it sit on the stability edge of the real loop
  # (see README, "Robust gains"). The law compares q(k - 1) with q_d(k - 1) (problems/README.md, delay_kind).
  delay_steps: 1            # [control periods]
  delay_kind: computation

trajectory:
  # Our documented reading of Fig. 2 (docs/design.md §6): from (0, 0, -0.37) m to (0, 0, -0.43) m through a line, a
  # semi-ellipse bulging upward and a line, moving in x, y and z; each segment rest to rest with a parabolic
  # (constant-acceleration) position profile. Path length about 0.31 m.
  start: [0.0, 0.0, -0.37]
  v_max: 7.5                # [m/s] cap (never reached on segments this short)
  a_max: 15.0               # [m/s^2]
  profile: parabolic
  hold_start: 0.0
  hold_end: 0.2             # [s] rest at the end so that the final error settles
  max_condition: 10
  segments:
    - {type: line, to: [-0.06, -0.03, -0.40]}
    - {type: semi_ellipse, to: [0.06, 0.03, -0.40], height: 0.04, bulge: [0, 0, 1]}
    - {type: line, to: [0.0, 0.0, -0.43]}

scenarios:
  - name: nominal

# The spread of one robot model in the field. Each sampled plant depends only on (seed, its index); friction and
# the homing error are drawn per joint, the rest once per plant.
monte_carlo:
  count: 1000
  seed: 1
  payload: {uniform: [0.0, 0.05]}                                  # [kg] parts or tools up to 50 g
  plate_mass_scale: {normal: [1.0, 0.05], truncate: [0.85, 1.15]}  # [-] 5 % manufacturing spread of the masses
  arm_mass_scale: {normal: [1.0, 0.05], truncate: [0.85, 1.15]}
  motor_inertia_scale: {uniform: [0.5, 2.0]}                       # [-] the rotor inertia is not in the paper
  viscous: {uniform: [0.0, 0.02]}                                  # [N m s/rad] per joint: belt and bearing drag
  coulomb: {uniform: [0.0, 0.1]}                                   # [N m] per joint
  delay_steps: {choice: [1, 2], weights: [9, 1]}                   # one servo cycle in ten runs late
  encoder_counts: {choice: [0, 4096]}                              # ideal sensor, or a 4096-count encoder
  initial_error: {normal: [0.0, 0.002], truncate: [-0.005, 0.005]} # [rad] per joint: homing error
  disturbance:                                                     # a cyclic load on every joint
    kind: sine
    amplitude: {uniform: [0.0, 0.2]}                               # [N m]
    frequency: {uniform: [0.5, 10.0]}                              # [Hz]
    phase: {uniform: [0.0, 6.2832]}                                # [rad]

# What `deltatune falsify` searches (the corners of the spread above, and more), over the plant above (problems/README.md, "uncertainty set and specification").
# Each range says what the robot of the paper may meet that the nominal model does not have.
uncertainty:
  payload: [0.0, 0.05]            # [kg] a picked part or a tool up to 50 g (the plate alone is 42 g)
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

# What every plant should give (the share that does is what certify --simulate reports): an RMSE within twice the paper's best measured on case 1 (NPD-SMC, 0.50 mm,
# Table 2), and no more than 2 mm error once the start transient is over.
spec:
  rmse: 0.001                     # [m] RMSE (34) over the run
  max_error: 0.002                # [m] after the first 0.1 s (the initial error's transient)
  settle_time: 0.1                # [s]
  max_saturated_fraction: 0.01    # [-] at most 1 % of the control steps at the torque limit
