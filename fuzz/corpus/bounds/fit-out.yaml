kind: deltatune-bounds
bounds:
  beta_1: {value: 0.012, unit: kg m^2, source: fitted}
  beta_2: {value: 0.09, unit: kg m^2, source: estimated}
  K_c: {value: 0.4, unit: kg m^2/rad, source: estimated}
  K_G: {value: 3.1, unit: N m, source: estimated}
  V_m: {value: 2.0, unit: rad/s, source: given, note: from the trajectory}
  mu: {value: 0.05, unit: N m s/rad, source: fitted}
  l_d: {value: 0.8, unit: N m, source: fitted}
provenance:
  identification:
    parameters:
      I_b: {value: 0.0123, unit: kg m^2}
      m_nt: {value: 0.41, unit: kg}
      k_b: {value: 0.2, unit: N m}
      viscous1: {value: 0.01, unit: N m s/rad}
      coulomb1: {value: 0.05, unit: N m}
  options:
    coulomb_velocity_rad_s: 0.05
