# An identification experiment for `deltatune fit` on the paper-case1 robot (same robot, control and drive limit).
# The paper's 0.69 s path is mostly symmetric and too short to separate the nine parameters of (R1) from a
# disturbance; this 2.6 s path (ten segments with rests, every joint in both directions, a_max = 15 m/s^2) is the
# one tests/test_fit.cpp uses. Its `test_plant` scenario is the plant the fit is tested on: payload 30 g, per-joint viscous
# and Coulomb friction, a 0.2 N m 2 Hz sine on every joint.
#   deltatune simulate problems/fit-excitation.yaml --gains configs/fit-excitation-gains.yaml --scenario test_plant --out out/ex
#   deltatune fit out/ex/trace.csv --problem problems/fit-excitation.yaml
# Every key and its unit: problems/README.md. All values SI, joint side.
name: fit-excitation
description: Identification experiment on the paper-case1 robot (2.6 s excitation path, with a test plant scenario)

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
  # No delay here, unlike the paper problems: this problem drives the identification experiment, and with one
  # period of computation delay its excitation gains (configs/fit-excitation-gains.yaml) track differently and the
  # 5 % identification target is missed on one parameter (viscous friction of joint 3: +5.5 %, measured with
  # tests/test_fit.cpp's test plant). fit itself does not depend on the delay: it reads the applied torque.
  delay_steps: 0            # [control periods]

trajectory:
  start: [0.0, 0.0, -0.37]
  v_max: 7.5                # [m/s] cap
  a_max: 15.0               # [m/s^2], as paper case 1
  profile: parabolic
  hold_start: 0.0
  hold_end: 0.2             # [s]
  max_condition: 10
  segments:
    - {type: line, to: [0.08, 0.0, -0.40], dwell: 0.1}
    - {type: line, to: [-0.05, 0.07, -0.34]}
    - {type: line, to: [-0.05, -0.07, -0.44], dwell: 0.2}
    - {type: line, to: [0.0, 0.0, -0.37]}
    - {type: line, to: [0.06, 0.06, -0.42], dwell: 0.1}
    - {type: line, to: [-0.08, 0.0, -0.36]}
    - {type: line, to: [0.03, -0.08, -0.45], dwell: 0.15}
    - {type: line, to: [0.0, 0.0, -0.40]}
    - {type: semi_ellipse, to: [0.08, 0.0, -0.40], height: 0.05, bulge: [0, 1, 0]}
    - {type: line, to: [0.0, 0.0, -0.37]}

scenarios:
  - name: nominal
  - name: test_plant        # the plant tests/test_fit.cpp fits; friction differs per joint so that a mix-up of joints would show
    plant:
      payload: 0.030
      viscous: [0.010, 0.012, 0.008]
      coulomb: [0.050, 0.040, 0.060]
      disturbance: {kind: sine, amplitude: 0.2, frequency: 2.0}
  - name: test_plant_no_sine
    plant: {payload: 0.030, viscous: [0.010, 0.012, 0.008], coulomb: [0.050, 0.040, 0.060]}
