# ALL-DEGREES READING, kept for checking: the paper's numbers with every gain per joint-side degree (velocities
# per deg/s). The shipped configs/paper-pdsmc.yaml read the derivative channel per rad/s instead, a reading
# inferred from Table 2; `deltatune compare PROBLEM --readings` runs both, and the numbers read as SI.
# With this reading the derivative gains (17-40 N m s/rad) exceed the 1 ms sampled-derivative stability limit
# 2M/T ~ 10 N m s/rad, and in simulation the three paper laws chatter at the 3.4 N m torque limit.
#
# The paper's PD-SMC gains: "The gains K_p0 and K_d0 are selected for the PD-SMC controller" (§4), i.e. fixed
# K_p = K_p0 = 2.2 and K_d = K_d0 = 0.5, with the same lambda = 0.5 and H = 2.
# Unit assumption: the same as configs/paper-npdsmc-degrees.yaml (joint-side degrees, joint-side N m); see its comments.
# alpha_1 = alpha_2 = 1 because K_p0 and K_d0 are linear gains here (N m/deg, N m s/deg); the clamps then
# contain K_p0 and K_d0 and do not act.
controller: pdsmc
note: "All-degrees reading of the paper PD-SMC gains, assumed joint-side degrees and joint-side N m (see configs/paper-npdsmc-degrees.yaml)"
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
  alpha_1: 1.0
  alpha_2: 1.0
  delta_1: 0.2
  delta_2: 0.7
  H: 2.0
switching: sgn
boundary_layer: 0.0
