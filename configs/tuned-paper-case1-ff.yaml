controller: npdsmc
note: "tuned by deltatune tune on paper-case1 (seed 1, 3569 evaluations, 1 thread(s), l_d 0.4157 N m simulated, termination converged)"
units:
  position: joint_rad     # errors in joint-side rad
  velocity: joint_rad_s   # velocity errors in joint-side rad/s
  torque: joint_Nm        # joint-side N m
gains:
  K_p0: 729.15788844397434   # N m/rad^alpha_1
  K_d0: 0.12175598986467945   # N m s^alpha_2/rad^alpha_2
  K_pmin: 17.644231674135938   # N m/rad
  K_pmax: 150.38073803187942   # N m/rad
  K_dmin: 1.2377105425759318   # N m s/rad
  K_dmax: 1.2634094051321394   # N m s/rad
  lambda: 1.4812941629933396   # 1/s
  alpha_1: 0.54097556904400346   # -
  alpha_2: 0.66284395155774467   # -
  delta_1: 0.04874708984267595   # rad
  delta_2: 0.11901830720516827   # rad/s
  H: 3.0444412864299637   # N m
switching: sat
boundary_layer: 7.7014737833823101   # phi [rad/s]
feedforward: inverse_dynamics   # tau = tau_ff + (10), saturated as a sum
feedforward_model: "nominal"   # nominal, or a bounds file from `fit --out` (relative to this file)
