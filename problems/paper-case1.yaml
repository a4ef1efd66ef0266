# Paper case 1 (Boudjedir, Boukhetala, Bouri, NPD plus sliding mode control on a Delta robot, §4):
# "nominal" trajectory with v_max = 7.5 m/s and a_max = 15 m/s^2, 1 ms control period.
# Every key and its unit: problems/README.md. All values SI, joint side.
name: paper-case1
description: Paper case 1 (a_max 15 m/s^2), default robot with the swapped reading of Table 1's arm lengths

# The paper's measured tracking errors on its robot (Boudjedir, Boukhetala, Bouri, Table 2 (case 1)), in m, with its
# gains (configs/paper-*.yaml). `compare --readings` prints them beside our simulation; see problems/README.md.
paper_results:
  source: "Boudjedir, Boukhetala, Bouri, Table 2 (case 1), measured"
  npd:    {rmse_x: 4.3980e-4, rmse_y: 2.9400e-4, rmse_z: 2.9315e-4, rmse: 6.0481e-4}
  pdsmc:  {rmse_x: 5.5766e-4, rmse_y: 3.5341e-4, rmse_z: 3.6034e-4, rmse: 7.5214e-4}
  npdsmc: {rmse_x: 3.7585e-4, rmse_y: 2.2682e-4, rmse_z: 2.9430e-4, rmse: 5.0485e-4}

robot:
  # Table 1 prints upper arm 0.380 m and forearm 0.205 m. Read literally, the paper's path lies next to a parallel
  # singularity (see paper-case1-literal.yaml). We use the swapped reading (docs/design.md §4): L_A = 0.205 m, L_B = 0.380 m,
  # which is well conditioned and matches the usual Delta proportion L_B / L_A ~ 2.
  base_radius: 0.165        # R [m]: not in the paper; docs/design.md §4 default (R - r = 0.13 m)
  plate_radius: 0.035       # r [m]: not in the paper; docs/design.md §4 default
  upper_arm_length: 0.205   # L_A [m]
  forearm_length: 0.380     # L_B [m]
  plate_mass: 0.042         # m_n [kg], Table 1
  upper_arm_mass: 0.098     # m_br [kg], Table 1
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

scenarios:                  # plant variants for robust tuning and certification; the first is the nominal one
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

# What `deltatune falsify` searches, over the plant above (problems/README.md, "uncertainty set and specification").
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

# What every plant of the set must give: an RMSE within twice the paper's best measured on case 1 (NPD-SMC, 0.50 mm,
# Table 2), and no more than 2 mm error once the start transient is over. Kept as a user of this robot would demand
# it, not loosened to what feedback alone reaches (docs/design.md §8, "The default problem's spec, kept"): the
# shipped configs/tuned-paper-case1.yaml meets it on every named scenario but not over the whole set, where the
# margin targets (PM 45 deg) bind; the set tuned with inverse-dynamics feedforward
# (configs/tuned-paper-case1-ff.yaml) meets it. The verdict's spec part says which (certify --simulate
# --falsify-budget N, and tune).
spec:
  rmse: 0.001                     # [m] RMSE (34) over the run
  max_error: 0.002                # [m] after the first 0.1 s (the initial error's transient)
  settle_time: 0.1                # [s]
  max_saturated_fraction: 0.01    # [-] at most 1 % of the control steps at the torque limit
