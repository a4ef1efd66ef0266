# Tuning over a Monte Carlo scenario set (problems/paper-case1-monte-carlo.yaml): configs/tune-default.yaml with the
# objective on the 99th percentile of the scenarios' RMSE instead of their mean, and a budget for 1000 plants
# (every key: configs/README.md). SI, joint side.
controller: npdsmc
start: paper-npdsmc.yaml      # start point and fixed gains: the paper's set (converted to SI from its units)
switching: sat                # Remark 5: sat(s/phi) instead of sgn(s); see configs/README.md for why
boundary_layer: 1.0           # phi [rad/s]

free:                         # ranges in SI (docs/design.md §5: good gains are of order K_p 100-400, K_d 2-8, H ~ 1)
  K_p0:    {range: [5.0, 2000.0], scale: log}    # N m/rad^alpha_1
  K_d0:    {range: [0.1, 50.0],   scale: log}    # N m s^alpha_2/rad^alpha_2
  K_pmin:  {range: [10.0, 1000.0], scale: log}   # N m/rad
  K_pmax:  {range: [20.0, 2000.0], scale: log}   # N m/rad
  K_dmin:  {range: [0.2, 12.0],   scale: log}    # N m s/rad
  K_dmax:  {range: [0.5, 15.0],   scale: log}    # N m s/rad
  lambda:  {range: [0.05, 5.0],   scale: log}    # 1/s
  alpha_1: {range: [0.2, 1.0],    scale: linear}
  alpha_2: {range: [0.2, 1.0],    scale: linear}
  delta_1: {range: [1.0e-4, 0.05], scale: log}   # rad
  delta_2: {range: [1.0e-3, 1.0], scale: log}    # rad/s
  H:       {range: [0.05, 3.4],   scale: log}    # N m
  phi:     {range: [0.5, 100.0],  scale: log}    # rad/s, the boundary layer (start: boundary_layer); its slope H/phi
                                                 # adds to K_d in the sampled loop, so the margins bound it from below

objective:
  torque_weight: 0.0          # m per N m of RMS torque
  chattering_weight: 1.0e-5   # m per N m of mean |delta tau| per step: 1 N m of chatter costs as much as 10 um RMSE
  aggregation: quantile       # the 99th percentile of the scenarios (objective.quantile)
  cvar_fraction: 0.5
  quantile: 0.99
  scenarios: []               # empty: every scenario of the problem

constraints:
  mode: theorem               # (15)-(17) enforced; `off` drops them (and Assumption 1), not the margins below
  max_saturated_fraction: 0.0 # no control step at the torque limit
  assumption_1: true          # max ||qdot|| <= V_m on every run
  l_d: simulated              # max ||d(t)|| over the scenario runs of each candidate, times l_d_safety
  l_d_safety: 1.2
  margins:                    # sampled-data margins of the linearised loop (`off` drops them); any law, any mode
    pm_deg: 45.0              # phase margin >= 45 deg
    gm_db: 7.6                # gain margin >= 7.6 dB (both ways)
    ms: 2.0                   # peak sensitivity M_s <= 2
    extra_delay: 1            # still stable with this many periods more delay than the plant has

bounds:                       # how beta_1, beta_2, K_c, K_G, V_m are estimated (see `deltatune bounds`)
  region: tube
  tube_margin: 0.05           # rad
  velocity_margin: 1.2
  safety: 1.0

algorithm:
  global: lhs                 # lhs | random | isres | direct | none
  local: cobyla               # cobyla | bobyqa | neldermead | none
  budget: 400                 # evaluations, each simulating every scenario (1001 here: about 0.15 s per evaluation)
  global_fraction: 0.5
  time_limit: 120             # s
  batch: 32
