# NPD-SMC gains for identification experiments (problems/fit-excitation.yaml, tests/test_fit.cpp): SI values in the
# range docs/design.md §5 reports as tracking well (K_p ~ 100-400 N m/rad, K_d ~ 2-8 N m s/rad, H ~ 1 N m) with a boundary
# layer (Remark 5), so that the logged torque is smooth. Hand-chosen, not tuned, and not certified: the point is a
# clean experiment, not the best tracking.
controller: npdsmc
note: "hand-chosen smooth NPD-SMC for identification experiments"
units:
  position: joint_rad   # errors in joint-side rad, velocities in rad/s
  torque: joint_Nm      # joint-side N m
gains:
  K_p0: 200       # N m/rad^alpha_1
  K_d0: 4         # N m s^alpha_2/rad^alpha_2
  K_pmin: 100     # N m/rad
  K_pmax: 400     # N m/rad
  K_dmin: 2       # N m s/rad
  K_dmax: 8       # N m s/rad
  lambda: 20      # 1/s
  alpha_1: 1      # -
  alpha_2: 1      # -
  delta_1: 0.01   # rad
  delta_2: 0.1    # rad/s
  H: 1            # N m
switching: sat
boundary_layer: 0.5   # phi [rad/s]
