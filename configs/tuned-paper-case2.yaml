controller: npdsmc
note: "tuned by deltatune tune on paper-case2 (seed 1, 1284 evaluations, 1 thread(s), l_d 0.4157 N m simulated, termination converged)"
units:
  position: joint_rad   # errors in joint-side rad, velocities in rad/s
  torque: joint_Nm      # joint-side N m
gains:
  K_p0: 1152.3261601943593   # N m/rad^alpha_1
  K_d0: 0.35590360596180348   # N m s^alpha_2/rad^alpha_2
  K_pmin: 72.106790395735146   # N m/rad
  K_pmax: 1996.5716316924638   # N m/rad
  K_dmin: 2.969013405476423   # N m s/rad
  K_dmax: 6.8461209026606547   # N m s/rad
  lambda: 0.095947892225974357   # 1/s
  alpha_1: 0.75708703221811313   # -
  alpha_2: 0.40506120695590186   # -
  delta_1: 0.0032627241473918009   # rad
  delta_2: 0.051199808934012589   # rad/s
  H: 2.9326829516609498   # N m
switching: sat
boundary_layer: 1   # phi [rad/s]
