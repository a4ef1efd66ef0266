# The paper's NPD gains: the NPD-SMC set of §4 without the sliding term (NPD = (10) without H, docs/design.md §5), from
# Boudjedir, Boukhetala, Bouri, "Nonlinear PD plus sliding mode control with application to a parallel delta robot".
#
# Unit reading (the paper states none). Inferred from Table 2: this is a calibration of an unstated unit, not of
# the model. Of the readings we tried (`deltatune compare problems/paper-case1.yaml --readings` prints them beside
# the paper's Tables 2 and 3), this one comes closest to Table 2. On paper-case1 with one period of computation
# delay NPD / PD-SMC / NPD-SMC give 0.669 / 0.730 / 0.581 mm against the measured 0.605 / 0.752 / 0.505 mm, Table
# 2's ranking; without delay 0.648 / 0.619 / 0.536 mm (NPD-SMC best and within 7 %, but PD-SMC ahead of NPD).
# Every gain per degree gives 2.36 / 4.99 / 4.43 mm without delay, chattering at the torque limit, and the numbers
# read as SI 15.1 / 3.94 / 4.67 mm. The reading:
#   proportional channel per joint-side DEGREE: K_p0 in N m/deg^alpha_1, K_pmin, K_pmax in N m/deg, delta_1 in deg;
#   derivative channel per joint-side rad/s, SI as printed: K_d0 in N m s^alpha_2/rad^alpha_2, K_dmin, K_dmax in
#     N m s/rad, delta_2 in rad/s;
#   lambda = 0.5 1/s and H = 2 N m as printed, torques joint-side N m.
# The sliding variable s = q~' + lambda q~ is formed in the velocity channel's angle unit (rad), so lambda stays in
# 1/s (problems/README.md, gains file). Converting lambda by the degree/radian ratio too (28.6 1/s) puts PD-SMC
# ahead of NPD-SMC (case 1, no delay: 0.415 against 0.443 mm), so lambda acts on consistently scaled errors.
# Why degrees for the proportional channel, from the paper's own numbers: Table 2 gives NPD an RMSE of 0.6 mm, a
# joint error of order 0.6 mm / 0.2 m = 3 mrad, while gravity loads each joint with |G| ~ 0.2 N m; NPD has no
# integral action, so K_p ~ 0.2 / 0.003 ~ 70 N m/rad, which K_pmin = 1.2 N m/deg = 69 N m/rad gives. H = 2 N m
# joint side is below the drives' 3.4 N m peak (about 0.29 N m motor side x r_g 12).
# The other readings, kept for checking: configs/paper-*-degrees.yaml (every gain per joint-side degree, which
# makes the sampled loop chatter at the torque limit) and the same numbers read as SI (built by `--readings`).
controller: npd
note: "Paper NPD gains (H unused): proportional channel per joint deg, derivative channel per joint rad/s, joint N m (reading inferred from Table 2; see configs/paper-npdsmc.yaml)"
units:
  position: joint_deg       # K_p0 [N m/deg^alpha_1], K_pmin, K_pmax [N m/deg], delta_1 [deg]
  velocity: joint_rad_s     # K_d0 [N m s^alpha_2/rad^alpha_2], K_dmin, K_dmax [N m s/rad], delta_2 [rad/s]
  torque: joint_Nm          # H [N m]
gains:
  K_p0: 2.2
  K_d0: 0.5
  K_pmin: 1.2
  K_pmax: 3.0
  K_dmin: 0.3
  K_dmax: 0.7
  lambda: 0.5
  alpha_1: 0.4
  alpha_2: 0.6
  delta_1: 0.2
  delta_2: 0.7
  H: 2.0
switching: sgn
boundary_layer: 0.0
