# A problem built to need counterexample-guided tuning (tests/test_falsify.cpp): the plant has no delay, so gains
# tuned on it alone (with the margin constraints off, tests/data/tune-cegis.yaml) sit near the stability edge, and
# the uncertainty set lets the delay reach 2 periods. The spec's RMSE bound is met by gains that tolerate the delay.
name: falsify-delay
robot: {from: ../../problems/paper-case1.yaml}
control: {period: 0.001, substeps: 1, integrator: verlet}
plant: {torque_limit: 3.4, delay_steps: 0}
trajectory:
  start: [0.0, 0.0, -0.37]
  v_max: 7.5
  a_max: 15.0
  profile: parabolic
  hold_end: 0.05
  max_condition: 10
  segments:
    - {type: line, to: [-0.06, -0.03, -0.40]}
    - {type: line, to: [0.0, 0.0, -0.43]}
uncertainty:
  delay_steps: [0, 2]
spec:
  rmse: 0.002
