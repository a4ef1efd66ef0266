controller: npdsmc
note: "tuned by deltatune tune on pick-place-cycle (seed 1, 3594 evaluations, 2 thread(s), l_d 0.4618 N m simulated, termination converged)"
units:
  position: joint_rad     # errors in joint-side rad
  velocity: joint_rad_s   # velocity errors in joint-side rad/s
  torque: joint_Nm        # joint-side N m
gains:
  K_p0: 1861.2708160982882   # N m/rad^alpha_1
  K_d0: 0.15595808790524954   # N m s^alpha_2/rad^alpha_2
  K_pmin: 31.801339763265204   # N m/rad
  K_pmax: 133.62114945020912   # N m/rad
  K_dmin: 1.2170565380102669   # N m s/rad
  K_dmax: 1.2266439881300382   # N m s/rad
  lambda: 1.0993793614743206   # 1/s
  alpha_1: 0.58876928649657301   # -
  alpha_2: 0.68027369379307823   # -
  delta_1: 0.036102682180780769   # rad
  delta_2: 0.19022981972881875   # rad/s
  H: 3.2870672650728596   # N m
switching: sat
boundary_layer: 11.350811131424233   # phi [rad/s]
