# ALL-DEGREES READING, kept for checking: the paper's numbers with every gain per joint-side degree (velocities
, 7x the peak.
#   * position: Table 2 gives NPD an RMSE of 0.6 mm, i.e. a action, so K_p ~ 0.2 / 0.003 ~ 70 N m/rad
#     is needed; K_pmin = 1.2 N m/deg = 69 N m/rad gives exactly that. Joint radians give 1.2 N # per deg/s). The shipped configs/paper-npdsmc.yaml read the derivative channel per rad/s instead, a reading
# inferred fromr's NPD-SMCout 0.29 N m x r_g 12 = 3.4 N m); in motor-side N m it would be 24 N m joint side, 7x the peak.
#   * position: Table 2 gives NPD an RMSE of 0.6 mm, i.e. a action, so K_p ~ 0.2 / 0.003 ~ 70 N m/rad
#     is needed; K_pmin = 1.2 N m/deg = 69 N m/rad gives exactly that. Joint radians give 1.2 N m/rad (70 mrad sag),
#     motor-side radians 14 N m/rad (14 mrad), motor-side degrees 825 N m/rad.
# The same reading is applied to every gain, velocities included (docs/design.md §5 conversion), with no adjustment.
controller: npdsmc
note: "All-degrees reading of the paper gains, assumed joint-side degr 0.5
  alpha_1: 0.4
  alpha_2: 0.6
  delta_1: 0.2
  delta_2: 0.7
  H: 2.0
switching: sgn
boundary_layer: 0.0
