# The tuned gains shipped before the default plant had a delay (tuned for zero delay, no margin constraints):
# kept to show what fragile gains do on a real loop (docs/results.md, "Robust gains").
controller: npdsmc
note: "tuned by deltatune tune on paper-case1 (seed 1, 1318 evaluations, 1 thread(s), l_d 0.4157 N m simulated, termination converged)"
units:
  position: joint_rad   # errors in joint-side rad, velocities in rad/s
  torque: joint_Nm      # joint-side N m
gains:
  K_p0: 89.847066549505143   # N m/rad^alpha_1
  K_d0: 1.3955541650366348   # N m s^alpha_2/rad^alpha_2
  K_pmin: 934.89737456612613   # N m/rad
  K_pmax: 1999.6341587423444   # N m/rad
  K_dmin: 0.380720974188276   # N m s/rad
  K_dmax: 0.84412361031026006   # N m s/rad
  lambda: 0.054465429769550038   # 1/s
  alpha_1: 0.28820428705764201   # -
  alpha_2: 0.75204037809348967   # -
  delta_1: 0.0035831129527150885   # rad
  delta_2: 0.26372904713763173   # rad/s
  H: 3.3995548643706068   # N m
switching: sat
boundary_layer: 1   # phi [rad/s]
