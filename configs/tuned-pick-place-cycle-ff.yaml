controller: npdsmc
note: "tuned by deltatune tune on pick-place-cycle (seed 1, 3495 evaluations, 2 thread(s), l_d 0.3675 N m simulated, termination converged)"
units:
  position: joint_rad     # errors in joint-side rad
  velocity: joint_rad_s   # velocity errors in joint-side rad/s
  torque: joint_Nm        # joint-side N m
gains:
  K_p0: 1745.0851910435947   # N m/rad^alpha_1
  K_d0: 0.19906507351427116   # N m s^alpha_2/rad^alpha_2
  K_pmin: 26.637115671779235   # N m/rad
  K_pmax: 133.8617853364828   # N m/rad
  K_dmin: 1.1663820638071456   # N m s/rad
  K_dmax: 1.195643898381451   # N m s/rad
  lambda: 1.6672961559983328   # 1/s
  alpha_1: 0.56293423452262581   # -
  alpha_2: 0.64344123335090853   # -
  delta_1: 0.03597275193286241   # rad
  delta_2: 0.14996551762837976   # rad/s
  H: 3.1091707810444098   # N m
switching: sat
boundary_layer: 9.867814755459527   # phi [rad/s]
feedforward: inverse_dynamics   # tau = tau_ff + (10), saturated as a sum
feedforward_model: "nominal"   # nominal, or a bounds file from `fit --out` (relative to this file)
