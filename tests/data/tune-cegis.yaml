# A small tuning config for tests/data/falsify-delay.yaml: margins off (so only the scenarios guard the delay), a
# short budget. Keys as in configs/tune-default.yaml.
controller: npdsmc
start: ../../configs/paper-npdsmc.yaml
switching: sat
boundary_layer: 1.0
free:
  K_p0:    {range: [5.0, 2000.0], scale: log}
  K_d0:    {range: [0.1, 50.0],   scale: log}
  K_pmin:  {range: [10.0, 1000.0], scale: log}
  K_pmax:  {range: [20.0, 2000.0], scale: log}
  K_dmin:  {range: [0.2, 12.0],   scale: log}
  K_dmax:  {range: [0.5, 15.0],   scale: log}
  H:       {range: [0.05, 3.4],   scale: log}
objective:
  chattering_weight: 1.0e-5
constraints:
  mode: theorem
  margins: off
algorithm:
  global: lhs
  local: cobyla
  budget: 400
  time_limit: 60
