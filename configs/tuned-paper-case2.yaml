controller: npdsmc
note: "tuned by deltatune tune on paper-case2 (seed 1, 3546 evaluations, 1 thread(s), l_d 0.4157 N m simulated, termination converged)"
units:
  position: joint_rad     # errors in joint-side rad
  velocity: joint_rad_s   # velocity errors in joint-side rad/s
  torque: joint_Nm        # joint-side N m
gains:
  K_p0: 738.94930559518127   # N m/rad^alpha_1
  K_d0: 0.16846998863732887   # N m s^alpha_2/rad^alpha_2
  K_pmin: 28.649637902728145   # N m/rad
  K_pmax: 149.83123816675717   # N m/rad
  K_dmin: 1.2908940913177209   # N m s/rad
  K_dmax: 1.505936942026777   # N m s/rad
  lambda: 1.0662598794274245   # 1/s
  alpha_1: 0.56288969609006245   # -
  alpha_2: 0.68137960508271989   # -
  delta_1: 0.037990988161376416   # rad
  delta_2: 0.16079658980400446   # rad/s
  H: 3.1482840645353449   # N m
switching: sat
boundary_layer: 7.9602294489936911   # phi [rad/s]
