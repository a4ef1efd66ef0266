# A robust PD with inverse-dynamics feedforward from the nominal model (sim/feedforward.hpp):
#   tau = sat( M^(q_d) qddot_d + C^(q_d, qdot_d) qdot_d + G^(q_d) + (10) ).
# The feedback is a plain PD, K_p = 139 N m/rad, K_d = 1.5 N m s/rad: at one period of computation delay (the
# default plant) its sampled-data margins are PM 46 deg and GM 9.6 dB, and it stays stable up to three periods of
# delay (tests/test_sim.cpp). Feedforward does not change those margins; it supplies the torque the path needs, so
# the feedback only corrects what the model gets wrong. The model `nominal` is the problem's robot; a
# bounds file from `deltatune fit --out` (path relative to this file) uses the parameters fit identified.
# Set `feedforward: none` for the same loop without feedforward.
controller: pd
note: "Robust PD (PM 46 deg, GM 9.6 dB at one period of computation delay) with inverse-dynamics feedforward from the nominal model"
units:
  position: joint_rad       # K_p0, K_pmin, K_pmax [N m/rad], delta_1 [rad]
  velocity: joint_rad_s     # K_d0, K_dmin, K_dmax [N m s/rad], delta_2 [rad/s]
  torque: joint_Nm          # H [N m] (unused by PD)
gains:
  K_p0: 139
  K_d0: 1.5
  K_pmin: 139
  K_pmax: 139
  K_dmin: 1.5
  K_dmax: 1.5
  lambda: 1.0
  alpha_1: 1.0
  alpha_2: 1.0
  delta_1: 0.01
  delta_2: 0.1
  H: 0.0
switching: sgn
boundary_layer: 0.0
feedforward: inverse_dynamics   # none | gravity | inverse_dynamics
feedforward_model: nominal      # nominal | a bounds file from `fit --out`
