controller: npdsmc
note: "tuned by deltatune tune on paper-case1 (seed 1, 3678 evaluations, 1 thread(s), l_d 0.4157 N m simulated, termination converged)"
units:
  position: joint_rad     # errors in joint-side rad
  velocity: joint_rad_s   # velocity errors in joint-side rad/s
  torque: joint_Nm        # joint-side N m
gains:
  K_p0: 1160.7428373349424   # N m/rad^alpha_1
  K_d0: 0.4998166167064394   # N m s^alpha_2/rad^alpha_2
  K_pmin: 26.230580155944139   # N m/rad
  K_pmax: 149.89638050488162   # N m/rad
  K_dmin: 1.2658383128223856   # N m s/rad
  K_dmax: 1.3048218620073908   # N m s/rad
  lambda: 1.4779988145440843   # 1/s
  alpha_1: 0.60336798663500746   # -
  alpha_2: 0.65730764574042944   # -
  delta_1: 0.04346871781778814   # rad
  delta_2: 0.14769247740774585   # rad/s
  H: 3.076862221405225   # N m
switching: sat
boundary_layer: 7.5408052710005533   # phi [rad/s]
