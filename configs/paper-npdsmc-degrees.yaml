# ALL-DEGREES READING, kept for checking: the paper's numbers with every gain per joint-side degree (velocities
# per deg/s). The shipped configs/paper-npdsmc.yaml read the derivative channel per rad/s instead, a reading
# inferred from Table 2; `deltatune compare PROBLEM --readings` runs both, and the numbers read as SI.
# With this reading the derivative gains (17-40 N m s/rad) exceed the 1 ms sampled-derivative stability limit
# 2M/T ~ 10 N m s/rad, and in simulation the three paper laws chatter at the 3.4 N m torque limit.
#
# The paper's NPD-SMC gains (Boudjedir et al., §4: "The controller gains are selected as ...").
#
# Unit assumption (the paper states none; docs/design.md §5 shows they cannot be SI joint side):
#   position errors in joint-side DEGREES (velocity errors in deg/s), torques in joint-side N m.
# Why, from the paper's own numbers and not from our simulation:
#   * torque: H = 2 must be a torque the drives can deliver. In joint-side N m it is below the motors' peak
#     (about 0.29 N m x r_g 12 = 3.4 N m); in motor-side N m it would be 24 N m joint side, 7x the peak.
#   * position: Table 2 gives NPD an RMSE of 0.6 mm, i.e. a joint error of order 0.6 mm / 0.2 m = 3 mrad, while
#     gravity loads each joint with |G| ~ 0.2 N m. NPD has no integral action, so K_p ~ 0.2 / 0.003 ~ 70 N m/rad
#     is needed; K_pmin = 1.2 N m/deg = 69 N m/rad gives exactly that. Joint radians give 1.2 N m/rad (70 mrad sag),
#     motor-side radians 14 N m/rad (14 mrad), motor-side degrees 825 N m/rad.
# The same reading is applied to every gain, velocities included (docs/design.md §5 conversion), with no adjustment.
controller: npdsmc
note: "All-degrees reading of the paper gains, assumed joint-side degrees and joint-side N m (see file comments)"
units:
  position: joint_deg
  velocity: joint_deg_s
  torque: joint_Nm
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
